"""hrsm.kane against sympy.physics.mechanics.KanesMethod on small spatial chains.

sympy derives Kane's equations symbolically, M(q) u̇ = forcing(q, u); with no loads its
forcing is -F_t^I (paper eq. 6). The chains have non-parallel axes, fixed joint rotations,
offset centres of mass and full inertia tensors, so every term of eqs. (5)-(6) is exercised.
The attitude-free case models the base with body-fixed Euler angles as coordinates but the
base-frame angular velocity as generalised speeds, exactly hrsm.kane's (and Pinocchio's) u.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp
from sympy.physics import mechanics as me

from hrsm.kane import (
    KaneChain,
    bias_forces,
    mass_matrix,
    quaternion_to_rotation,
)

#: Norm-wise relative tolerance on M and F_t^I.
TOLERANCE = 1e-10


def _random_inertia(rng: np.random.Generator) -> np.ndarray:
    """A full, physical inertia about the COM: random principal moments, random axes."""
    a, b = rng.uniform(0.05, 0.4, size=2)
    principal = np.array([a, b, rng.uniform(abs(a - b) + 0.02, a + b - 0.02)])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag(principal) @ Q.T


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Quaternion [x, y, z, w] of a rotation matrix (Shepperd's method)."""
    trace = float(np.trace(R))
    k = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        w = 0.5 * np.sqrt(1.0 + trace)
        vector = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
        return np.array([*vector, w])
    i = k - 1
    j, m = (i + 1) % 3, (i + 2) % 3
    vector = np.zeros(3)
    vector[i] = 0.5 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[m, m])
    vector[j] = (R[j, i] + R[i, j]) / (4.0 * vector[i])
    vector[m] = (R[m, i] + R[i, m]) / (4.0 * vector[i])
    w = (R[m, j] - R[j, m]) / (4.0 * vector[i])
    return np.array([*vector, w])


@dataclass(frozen=True)
class SympyChain:
    """A chain as a hrsm KaneChain and as lambdified sympy Kane equations."""

    chain: KaneChain
    mass_matrix: Callable[..., np.ndarray]
    forcing: Callable[..., np.ndarray]
    base_rotation: Callable[..., np.ndarray] | None


def _build(axes: list[np.ndarray], seed: int, attitude: bool) -> SympyChain:
    """Random chain with the given joint axes, in hrsm.kane and in sympy."""
    rng = np.random.default_rng(seed)
    n = len(axes)
    fixed_axes = [_unit(rng.normal(size=3)) for _ in range(n)]
    fixed_angles = rng.uniform(-1.0, 1.0, size=n)
    translations = rng.uniform(-0.5, 0.5, size=(n, 3))
    masses = rng.uniform(0.5, 3.0, size=n)
    coms = rng.uniform(-0.3, 0.3, size=(n, 3))
    inertias = [_random_inertia(rng) for _ in range(n)]
    base_mass = float(rng.uniform(5.0, 10.0))
    base_com = rng.uniform(-0.2, 0.2, size=3)
    base_inertia = _random_inertia(rng) * 10.0

    chain = KaneChain(
        joint_rotations=np.array(
            [_axis_angle(a, t) for a, t in zip(fixed_axes, fixed_angles, strict=True)]
        ),
        joint_translations=translations,
        joint_axes=np.array(axes),
        masses=masses,
        coms=coms,
        inertias=np.array(inertias),
        base_motion="attitude" if attitude else "fixed",
        base_mass=base_mass,
        base_com=base_com,
        base_inertia=base_inertia,
    )

    def vec(frame: me.ReferenceFrame, values: np.ndarray) -> me.Vector:
        return sum(
            (float(c) * e for c, e in zip(values, (frame.x, frame.y, frame.z), strict=True)),
            0 * frame.x,
        )

    def rigid_inertia(frame: me.ReferenceFrame, inertia: np.ndarray) -> me.Dyadic:
        i = inertia
        return me.inertia(frame, i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[1, 2], i[0, 2])

    N = me.ReferenceFrame("N")
    origin = me.Point("O")
    origin.set_vel(N, 0)
    q = list(me.dynamicsymbols(f"q1:{n + 1}"))
    u = list(me.dynamicsymbols(f"u1:{n + 1}"))
    kd = [qi.diff() - ui for qi, ui in zip(q, u, strict=True)]
    bodies = []
    if attitude:
        angles = list(me.dynamicsymbols("qa qb qc"))
        rates = list(me.dynamicsymbols("wx wy wz"))
        base = me.ReferenceFrame("B0")
        base.orient_body_fixed(N, angles, "XYZ")
        omega = base.ang_vel_in(N)
        kd = [omega.dot(e) - w for e, w in zip((base.x, base.y, base.z), rates, strict=True)] + kd
        base.set_ang_vel(N, rates[0] * base.x + rates[1] * base.y + rates[2] * base.z)
        base_com_point = origin.locatenew("C0", vec(base, base_com))
        base_com_point.v2pt_theory(origin, N, base)
        bodies.append(
            me.RigidBody(
                "body0",
                base_com_point,
                base,
                base_mass,
                (rigid_inertia(base, base_inertia), base_com_point),
            )
        )
        coordinates, speeds = angles + q, rates + u
    else:
        base = N
        coordinates, speeds = q, u
    parent_frame, parent_point = base, origin
    for j in range(n):
        fixed = me.ReferenceFrame(f"F{j + 1}")
        fixed.orient_axis(parent_frame, vec(parent_frame, fixed_axes[j]), float(fixed_angles[j]))
        frame = me.ReferenceFrame(f"B{j + 1}")
        frame.orient_axis(fixed, vec(fixed, axes[j]), q[j])
        joint = parent_point.locatenew(f"O{j + 1}", vec(parent_frame, translations[j]))
        joint.v2pt_theory(parent_point, N, parent_frame)
        com = joint.locatenew(f"C{j + 1}", vec(frame, coms[j]))
        com.v2pt_theory(joint, N, frame)
        bodies.append(
            me.RigidBody(
                f"body{j + 1}",
                com,
                frame,
                float(masses[j]),
                (rigid_inertia(frame, inertias[j]), com),
            )
        )
        parent_frame, parent_point = frame, joint

    kane = me.KanesMethod(N, q_ind=coordinates, u_ind=speeds, kd_eqs=kd)
    kane.kanes_equations(bodies, [])
    arguments = coordinates + speeds
    M = sp.lambdify(arguments, kane.mass_matrix, cse=True)
    forcing = sp.lambdify(arguments, kane.forcing, cse=True)
    rotation = sp.lambdify(arguments[:3], N.dcm(base)) if attitude else None
    return SympyChain(chain, M, forcing, rotation)


CASES = {
    "2 links, z then a skew axis, fixed base": ([np.array([0.0, 0.0, 1.0]), "skew"], False),
    "3 links, z x y, fixed base": (
        [np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])],
        False,
    ),
    "2 links, z x, attitude base": (
        [np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])],
        True,
    ),
}


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def sympy_chain(request: pytest.FixtureRequest) -> SympyChain:
    axes, attitude = CASES[request.param]
    axes = [_unit(np.array([0.3, -0.8, 0.5])) if isinstance(a, str) else a for a in axes]
    return _build(axes, seed=len(request.param), attitude=attitude)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_mass_matrix_and_bias_match_sympy(sympy_chain: SympyChain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    chain = sympy_chain.chain
    n = chain.n_joints
    joint_angles = rng.uniform(-np.pi, np.pi, size=n)
    speeds = rng.normal(scale=2.0, size=chain.nv)
    if chain.base_motion == "attitude":
        euler = rng.uniform(-1.2, 1.2, size=3)  # away from the XYZ gimbal lock at b = ±π/2
        arguments = [*euler, *joint_angles, *speeds]
        R = np.asarray(sympy_chain.base_rotation(*euler), dtype=float)
        quaternion = _rotation_to_quaternion(R)
        np.testing.assert_allclose(
            quaternion_to_rotation(quaternion), R, atol=1e-14, err_msg="quaternion helper"
        )
        q = np.concatenate([quaternion, joint_angles])
    else:
        arguments = [*joint_angles, *speeds]
        q = joint_angles

    M_sympy = np.asarray(sympy_chain.mass_matrix(*arguments), dtype=float)
    forcing_sympy = np.asarray(sympy_chain.forcing(*arguments), dtype=float).ravel()
    M_kane = mass_matrix(chain, q)
    h_kane = bias_forces(chain, q, speeds)

    error_M = np.linalg.norm(M_kane - M_sympy) / np.linalg.norm(M_sympy)
    error_h = np.linalg.norm(h_kane + forcing_sympy) / np.linalg.norm(forcing_sympy)
    assert error_M < TOLERANCE, (
        f"Wrong mass matrix M (eq. 5) against sympy KanesMethod.mass_matrix: relative error "
        f"{error_M:.2e}\nkane:\n{M_kane}\nsympy:\n{M_sympy}"
    )
    assert error_h < TOLERANCE, (
        f"Wrong bias forces F_t^I (eq. 6) against -sympy KanesMethod.forcing: relative error "
        f"{error_h:.2e}; kane {h_kane}, -forcing {-forcing_sympy}"
    )
