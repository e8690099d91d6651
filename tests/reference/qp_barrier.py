"""The array form of :func:`~hrsm.control.qp.barrier_kernel.barrier_rows_kernel`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hrsm.control.qp import Constraint, ControlState, WitnessPair, WitnessRows
from hrsm.geometry import cross_rows


def normal_rows(
    state: ControlState, joints: npt.ArrayLike, points: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """nᵀ J_p, nᵀ ṗ and nᵀ J̇_p v of many body-fixed points at once.

    Args:
        state: The robot at the state of its last update.
        joints: Joint id of each point (0: fixed in the world), shape (m,).
        points: World points [m], shape (m, 3).
        normals: World directions, shape (m, 3).

    Returns:
        (rows (m, nv), rates (m,) [m/s], drifts (m,) [m/s²]).
    """
    joints = np.asarray(joints, dtype=int)
    J = np.array([state.joint_jacobian(int(j)) for j in joints])  # (m, 6, nv)
    motion = np.array([state.joint_motion(int(j)) for j in joints])  # (m, 4, 3)
    moment = cross_rows(normals, points)  # nᵀ [p]× w = (n × p)ᵀ w
    rows = np.einsum("mi,min->mn", normals, J[:, :3]) - np.einsum("mi,min->mn", moment, J[:, 3:])
    v_o, omega, a_o, alpha = (motion[:, k] for k in range(4))
    velocity = v_o + cross_rows(omega, points)
    rates = np.einsum("mi,mi->m", normals, velocity)
    acceleration = a_o + cross_rows(alpha, points) + cross_rows(omega, velocity)
    drifts = np.einsum("mi,mi->m", normals, acceleration)
    return rows, rates, drifts


def distance_barrier(
    state: ControlState,
    pairs: Sequence[WitnessPair] | WitnessRows,
    k1: float,
    k2: float,
    d_safe: float,
) -> Constraint | None:
    """d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0 for each pair, as G x ≤ h (``DistanceBarrier``).

    Through :func:`normal_rows` (Pinocchio's ``getJointJacobian`` per point).

    With J_rel = nᵀ (J_a − J_b) (the point Jacobians of the witness points):

        d = nᵀ (p_a − p_b) − offset,  ḋ = J_rel v,  d̈ ≈ J_rel v̇ + nᵀ (J̇_a v − J̇_b v).

    Approximation: the normal's rate ṅ and the sliding of the witness points over the bodies
    are neglected (the points are taken body-fixed over one control period); the row is exact
    for a flat contact and second order in the curvature otherwise. The row is

        −J_rel v̇ ≤ nᵀ (J̇_a v − J̇_b v) + k₁ ḋ + k₂ (d − d_safe).

    Args:
        state: The robot's state.
        pairs: The witness pairs (or their stacked :class:`WitnessRows`).
        k1: [1/s], >= 0.
        k2: [1/s²], >= 0.
        d_safe: Distance to keep [m].

    Returns:
        One row per pair, or None for no pairs.
    """
    witness = pairs if isinstance(pairs, WitnessRows) else WitnessRows.of(pairs)
    m = witness.offsets.size
    if m == 0:
        return None
    normals = witness.normals
    rows, rates, drifts = normal_rows(
        state,
        np.concatenate([witness.joints_a, witness.joints_b]),
        np.concatenate([witness.points_a, witness.points_b]),
        np.concatenate([normals, normals]),
    )
    J_rel = rows[:m] - rows[m:]
    drift = drifts[:m] - drifts[m:]
    rate = rates[:m] - rates[m:]
    distance = witness.gaps()
    G = np.zeros((m, state.nx))
    G[:, : state.nv] = -J_rel
    return Constraint(G, drift + k1 * rate + k2 * (distance - d_safe))
