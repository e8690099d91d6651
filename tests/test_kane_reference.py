"""Self-consistency of hrsm.kane, without Pinocchio.

Partial velocities against finite differences of positions and orientations (perturbing the
base quaternion with ``integrate_configuration``), M symmetric positive definite, T = ½ uᵀ M u,
the generalised momentum of the base equal to the angular momentum about the pivot,
F_t^I against Lagrange's equations with finite-difference ∂M/∂q, conservation of energy and
angular momentum in free motion, and the named errors on malformed input.
"""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

import hrsm.kane
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.kane import (
    KaneChain,
    angular_momentum_about_origin,
    bias_forces,
    forward_dynamics,
    forward_kinematics,
    generalized_active_force,
    integrate_configuration,
    kinetic_energy,
    mass_matrix,
    partial_angular_velocities,
    partial_velocities,
)
from hrsm.params import BaseMotion, chain_arm, paper_arm

CHAINS = {
    "paper scenario 1, fixed base": lambda: KaneChain.from_arm(paper_arm(1), "fixed"),
    "paper scenario 2, attitude base": lambda: KaneChain.from_arm(paper_arm(2), "attitude"),
    "6-link xyz chain, attitude base": lambda: KaneChain.from_arm(chain_arm(6, "xyz"), "attitude"),
}


@pytest.fixture(scope="module", params=list(CHAINS), ids=list(CHAINS))
def chain(request: pytest.FixtureRequest) -> KaneChain:
    return CHAINS[request.param]()


def _random_state(rng: np.random.Generator, chain: KaneChain) -> tuple[np.ndarray, np.ndarray]:
    angles = rng.uniform(-1.5, 1.5, size=chain.n_joints)
    if chain.base_motion is BaseMotion.ATTITUDE:
        quaternion = rng.normal(size=4)
        q = np.concatenate([quaternion / np.linalg.norm(quaternion), angles])
    else:
        q = angles
    return q, rng.normal(size=chain.nv)


def _point_world(chain: KaneChain, q: np.ndarray, body: int, point: np.ndarray) -> np.ndarray:
    R, p = forward_kinematics(chain, q)[body]
    return p + R @ point


def _rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix near the identity."""
    angle = np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0))
    axis_times_sin = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axis_times_sin if angle < 1e-12 else axis_times_sin * angle / np.sin(angle)


def test_kane_is_independent_of_pinocchio() -> None:
    """hrsm.kane is a reference only if it shares no code with what it checks."""
    tree = ast.parse(inspect.getsource(hrsm.kane))
    imported = {
        alias.name.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    imported |= {
        node.module.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module
    }
    forbidden = imported & {"pinocchio", "coal", "hppfcl", "yourdfpy"}
    assert not forbidden, f"hrsm/kane.py imports {sorted(forbidden)}"
    local = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert local & {"hrsm.model", "hrsm.sim"} == set(), f"hrsm/kane.py imports {local}"


def test_from_arm_straight_configuration() -> None:
    arm = paper_arm(1)
    chain = KaneChain.from_arm(arm, "fixed")
    assert (chain.nq, chain.nv, chain.n_joints) == (24, 24, 24), "wrong dimensions"
    placements = forward_kinematics(chain, np.zeros(24))
    for j in range(1, 25):
        expected = np.asarray(arm.base.mount_position) + (j - 1) * np.asarray(
            arm.link.next_joint_position
        )
        np.testing.assert_allclose(
            placements[j][1], expected, atol=1e-14, err_msg=f"joint {j} origin at q = 0"
        )
        np.testing.assert_allclose(placements[j][0], np.eye(3), err_msg=f"body {j} at q = 0")
    attitude = KaneChain.from_arm(arm, "attitude")
    assert (attitude.nq, attitude.nv) == (28, 27), "attitude base adds a quaternion and ω_B"


@pytest.mark.parametrize("seed", range(3))
def test_mass_matrix_is_symmetric_positive_definite(chain: KaneChain, seed: int) -> None:
    q, _ = _random_state(np.random.default_rng(seed), chain)
    M = mass_matrix(chain, q)
    assert M.shape == (chain.nv, chain.nv), f"M has shape {M.shape}"
    np.testing.assert_allclose(M, M.T, atol=1e-12 * np.abs(M).max(), err_msg="M not symmetric")
    smallest = np.linalg.eigvalsh(M)[0]
    assert smallest > 0.0, f"M not positive definite: smallest eigenvalue {smallest:.3e}"


@pytest.mark.parametrize("seed", range(3))
def test_partial_velocities_match_finite_differences(chain: KaneChain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q, _ = _random_state(rng, chain)
    step = 1e-6
    for body in (0, 1, chain.n_joints // 2, chain.n_joints):
        point = rng.uniform(-0.3, 0.3, size=3)
        v_p = partial_velocities(chain, q, body, point)
        omega_p = partial_angular_velocities(chain, q, body)
        for i in range(chain.nv):
            direction = np.zeros(chain.nv)
            direction[i] = 1.0
            q_plus = integrate_configuration(chain, q, direction, step)
            q_minus = integrate_configuration(chain, q, direction, -step)
            velocity = (
                _point_world(chain, q_plus, body, point) - _point_world(chain, q_minus, body, point)
            ) / (2 * step)
            np.testing.assert_allclose(
                v_p[:, i],
                velocity,
                atol=1e-7,
                err_msg=f"Wrong partial velocity of a point on body {body}, speed {i}",
            )
            R_plus = forward_kinematics(chain, q_plus)[body][0]
            R_minus = forward_kinematics(chain, q_minus)[body][0]
            omega = _rotation_log(R_plus @ R_minus.T) / (2 * step)
            np.testing.assert_allclose(
                omega_p[:, i],
                omega,
                atol=1e-7,
                err_msg=f"Wrong partial angular velocity of body {body}, speed {i}",
            )


@pytest.mark.parametrize("seed", range(3))
def test_generalized_active_force_is_virtual_work(chain: KaneChain, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q, _ = _random_state(rng, chain)
    body = int(rng.integers(0, chain.n_joints + 1))
    point = rng.uniform(-0.3, 0.3, size=3)
    force = rng.normal(size=3)
    moment = rng.normal(size=3)
    F_A = generalized_active_force(chain, q, forces=[(body, point, force)])
    step = 1e-6
    for i in range(chain.nv):
        direction = np.zeros(chain.nv)
        direction[i] = 1.0
        displacement = (
            _point_world(chain, integrate_configuration(chain, q, direction, step), body, point)
            - _point_world(chain, integrate_configuration(chain, q, direction, -step), body, point)
        ) / (2 * step)
        assert F_A[i] == pytest.approx(displacement @ force, abs=1e-7), (
            f"F^A[{i}] of a point force on body {body} is not (∂r/∂u_{i}) · F (eq. 7)"
        )
    np.testing.assert_allclose(
        generalized_active_force(chain, q, moments=[(body, moment)]),
        partial_angular_velocities(chain, q, body).T @ moment,
        atol=1e-14,
        err_msg="F^A of a moment is not (ω^p)ᵀ T (eq. 7)",
    )
    np.testing.assert_allclose(
        generalized_active_force(chain, q),
        np.zeros(chain.nv),
        err_msg="F^A without loads is not zero",
    )


@pytest.mark.parametrize("seed", range(3))
def test_kinetic_energy_and_momentum(chain: KaneChain, seed: int) -> None:
    q, u = _random_state(np.random.default_rng(seed), chain)
    M = mass_matrix(chain, q)
    energy = kinetic_energy(chain, q, u)
    assert energy == pytest.approx(0.5 * u @ M @ u, rel=1e-12), "T != ½ uᵀ M u"
    if chain.base_motion is BaseMotion.ATTITUDE:
        R_base = forward_kinematics(chain, q)[0][0]
        np.testing.assert_allclose(
            (M @ u)[:3],
            R_base.T @ angular_momentum_about_origin(chain, q, u),
            rtol=1e-12,
            atol=1e-12,
            err_msg="The base's generalised momentum is not H_O in the base frame",
        )


@pytest.mark.parametrize("seed", range(2))
def test_bias_forces_match_lagrange_equations(seed: int) -> None:
    """Fixed base: F_t^I = Ṁ u - ½ ∂(uᵀ M u)/∂q, with ∂M/∂q_i by central differences."""
    chain = KaneChain.from_arm(chain_arm(5, "xzy"), "fixed")
    q, u = _random_state(np.random.default_rng(seed), chain)
    step = 1e-6
    dM = []
    for i in range(chain.nv):
        e = np.zeros(chain.nv)
        e[i] = step
        dM.append((mass_matrix(chain, q + e) - mass_matrix(chain, q - e)) / (2 * step))
    M_dot = sum(dM_i * u_i for dM_i, u_i in zip(dM, u, strict=True))
    lagrange = M_dot @ u - 0.5 * np.array([u @ dM_i @ u for dM_i in dM])
    np.testing.assert_allclose(
        bias_forces(chain, q, u),
        lagrange,
        atol=1e-7,
        err_msg="F_t^I (eq. 6) disagrees with Lagrange's equations",
    )


def test_free_motion_conserves_energy_and_angular_momentum() -> None:
    """Attitude base, no loads: RK4 on (q, u) keeps T and H_O constant."""
    chain = KaneChain.from_arm(chain_arm(4, "xzy"), "attitude")
    rng = np.random.default_rng(7)
    q, u = _random_state(rng, chain)
    u *= 0.5
    tau = np.zeros(chain.nv)
    energy0 = kinetic_energy(chain, q, u)
    momentum0 = angular_momentum_about_origin(chain, q, u)
    dt = 2e-3
    for _ in range(250):
        a1 = forward_dynamics(chain, q, u, tau)
        u2 = u + 0.5 * dt * a1
        a2 = forward_dynamics(chain, integrate_configuration(chain, q, u, 0.5 * dt), u2, tau)
        u3 = u + 0.5 * dt * a2
        a3 = forward_dynamics(chain, integrate_configuration(chain, q, u2, 0.5 * dt), u3, tau)
        u4 = u + dt * a3
        a4 = forward_dynamics(chain, integrate_configuration(chain, q, u3, dt), u4, tau)
        q = integrate_configuration(chain, q, (u + 2 * u2 + 2 * u3 + u4) / 6, dt)
        u = u + dt * (a1 + 2 * a2 + 2 * a3 + a4) / 6
    energy = kinetic_energy(chain, q, u)
    momentum = angular_momentum_about_origin(chain, q, u)
    assert energy == pytest.approx(energy0, rel=1e-6), (
        f"kinetic energy drifted from {energy0} to {energy} in free motion"
    )
    np.testing.assert_allclose(
        momentum,
        momentum0,
        atol=1e-6 * np.linalg.norm(momentum0),
        err_msg="angular momentum about the pivot drifted in free motion",
    )


def test_integrate_configuration_quaternion() -> None:
    chain = KaneChain.from_arm(chain_arm(2), "attitude")
    q = np.array([0.0, 0.0, 0.0, 1.0, 0.1, -0.2])
    u = np.array([0.0, 0.0, 0.5, 1.0, 2.0])
    q_new = integrate_configuration(chain, q, u, 2.0)
    np.testing.assert_allclose(
        q_new,
        [0.0, 0.0, np.sin(0.5), np.cos(0.5), 2.1, 3.8],
        atol=1e-15,
        err_msg="a base turn of 1 rad about z, and joint angles θ + θ̇ dt",
    )
    q_turned = np.concatenate([q_new[:4], q[4:]])
    q_next = integrate_configuration(chain, q_turned, np.array([1.0, 0.0, 0.0, 0.0, 0.0]), 0.3)
    R_expected = forward_kinematics(chain, q_turned)[0][0] @ np.array(
        [[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]]
    )
    np.testing.assert_allclose(
        forward_kinematics(chain, q_next)[0][0],
        R_expected,
        atol=1e-14,
        err_msg="ω_B is in the base frame: q ⊗ exp(ω dt) turns about the base's own x axis",
    )


# --------------------------------------------------------------------------------------------
# malformed input
# --------------------------------------------------------------------------------------------
def test_invalid_state_raises_named_error() -> None:
    chain = KaneChain.from_arm(chain_arm(3), "attitude")
    q = np.array([0.0, 0.0, 0.0, 1.0, 0.1, 0.2, 0.3])
    u = np.zeros(6)
    with pytest.raises(InvalidStateError, match=r"^q = .*shape \(7,\)"):
        mass_matrix(chain, q[:-1])
    with pytest.raises(InvalidStateError, match="non-finite"):
        mass_matrix(chain, np.where(np.arange(7) == 5, np.nan, q))
    with pytest.raises(InvalidStateError, match=r"q\[0:4\].*unit quaternion"):
        mass_matrix(chain, np.concatenate([[0.0, 0.0, 0.0, 2.0], q[4:]]))
    with pytest.raises(InvalidStateError, match=r"^u = .*shape \(6,\)"):
        bias_forces(chain, q, np.zeros(3))
    with pytest.raises(InvalidStateError, match=r"^u = .*non-finite"):
        kinetic_energy(chain, q, np.full(6, np.inf))
    with pytest.raises(InvalidStateError, match=r"^q = "):
        forward_kinematics(chain, "not a configuration")
    with pytest.raises(InvalidParameterError, match=r"^body = 4"):
        partial_angular_velocities(chain, q, 4)
    with pytest.raises(InvalidParameterError, match=r"^tau = "):
        forward_dynamics(chain, q, u, np.zeros(5))
    with pytest.raises(InvalidParameterError, match=r"^forces\[0\] force"):
        generalized_active_force(chain, q, forces=[(1, np.zeros(3), [np.nan, 0.0, 0.0])])


def test_invalid_chain_raises_named_error() -> None:
    good = KaneChain.from_arm(chain_arm(2), "fixed")
    arguments = {
        "joint_rotations": good.joint_rotations,
        "joint_translations": good.joint_translations,
        "joint_axes": good.joint_axes,
        "masses": good.masses,
        "coms": good.coms,
        "inertias": good.inertias,
    }
    with pytest.raises(InvalidParameterError, match=r"^masses"):
        KaneChain(**{**arguments, "masses": np.array([1.0, -1.0])})
    with pytest.raises(InvalidParameterError, match=r"^joint_axes"):
        KaneChain(**{**arguments, "joint_axes": np.zeros((2, 3))})
    with pytest.raises(InvalidParameterError, match=r"^coms"):
        KaneChain(**{**arguments, "coms": np.zeros((3, 3))})
    with pytest.raises(InvalidParameterError, match=r"^base_motion"):
        KaneChain(**arguments, base_motion="floating")
    with pytest.raises(InvalidParameterError, match=r"^base_motion = 'floating'"):
        KaneChain.from_arm(chain_arm(2), "floating")
