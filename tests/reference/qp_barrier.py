"""The array form of :func:`~hrsm.control.qp.barrier_kernel.barrier_rows_kernel`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hrsm.control.qp import Constraint, ControlState, WitnessPair, WitnessRows


def distance_barrier(
    state: ControlState,
    pairs: Sequence[WitnessPair] | WitnessRows,
    k1: float,
    k2: float,
    d_safe: float,
) -> Constraint | None:
    """d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0 for each pair, as G x ≤ h (``DistanceBarrier``).

    Through ``ControlState.normal_rows`` (Pinocchio's ``getJointJacobian`` per point).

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
    rows, rates, drifts = state.normal_rows(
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
