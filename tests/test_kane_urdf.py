"""hrsm.kane's own URDF reader and dynamics against Pinocchio on standard serial arms.

Both sides read the same URDF independently (ElementTree for hrsm.kane, urdfdom for
Pinocchio), so agreement checks the parser (origins, rpy, axes, inertial frames, fixed-link
lumping) as well as eqs. (5)-(6): M against CRBA, F_t^I against RNEA(q, v, 0) with zero
gravity, and u̇ = M⁻¹(τ - F_t^I) against ABA. The attitude-free base is Pinocchio's
spherical root joint (``buildModelFromUrdf(path, JointModelSpherical())``).
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hrsm.errors import UrdfError
from hrsm.kane import (
    KaneChain,
    bias_forces,
    forward_dynamics,
    forward_kinematics,
    integrate_configuration,
    mass_matrix,
)

ROBOTS_DIR = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix"
    / "share"
    / "example-robot-data"
    / "robots"
)
#: Serial arms with only revolute (and fixed) joints in example-robot-data.
SERIAL_ARMS = [
    "ur_description/urdf/ur5_robot.urdf",
    "xarm_description/urdf/xarm7.urdf",
    "so_arm_description/urdf/so101.urdf",
    "z1_description/urdf/z1.urdf",
]
N_STATES = 50
RELATIVE_TOLERANCE = 1e-9


def _pinocchio_model(path: Path, base_motion: str) -> pin.Model:
    if base_motion == "attitude":
        model = pin.buildModelFromUrdf(str(path), pin.JointModelSpherical())
    else:
        model = pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion.Zero()
    return model


def _random_state(
    rng: np.random.Generator, chain: KaneChain
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    angles = rng.uniform(-np.pi, np.pi, size=chain.n_joints)
    if chain.base_motion == "attitude":
        quaternion = rng.normal(size=4)
        q = np.concatenate([quaternion / np.linalg.norm(quaternion), angles])
    else:
        q = angles
    return q, rng.normal(size=chain.nv), rng.normal(size=chain.nv)


def _relative_error(actual: np.ndarray, expected: np.ndarray) -> float:
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), 1e-300))


def _compare_with_pinocchio(chain: KaneChain, model: pin.Model, seed: int) -> None:
    assert (model.nq, model.nv) == (chain.nq, chain.nv), (
        f"Pinocchio has nq, nv = {model.nq}, {model.nv}; hrsm.kane has {chain.nq}, {chain.nv}"
    )
    data = model.createData()
    rng = np.random.default_rng(seed)
    for index in range(N_STATES):
        q, v, tau = _random_state(rng, chain)
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        h_pin = pin.rnea(model, data, q, v, np.zeros(model.nv))
        a_pin = pin.aba(model, data, q, v, tau)
        M_kane = mass_matrix(chain, q)
        h_kane = bias_forces(chain, q, v)
        a_kane = forward_dynamics(chain, q, v, tau)
        error_M = _relative_error(M_kane, M_pin)
        error_h = _relative_error(h_kane, h_pin)
        error_a = _relative_error(a_kane, a_pin)
        assert error_M < RELATIVE_TOLERANCE, (
            f"Wrong mass matrix M (eq. 5) vs pin.crba at state {index}: "
            f"relative error {error_M:.2e}"
        )
        assert error_h < RELATIVE_TOLERANCE, (
            f"Wrong bias forces F_t^I (eq. 6) vs pin.rnea(q, v, 0) at state {index}: "
            f"relative error {error_h:.2e}"
        )
        assert error_a < RELATIVE_TOLERANCE, (
            f"Wrong forward dynamics M^-1 (tau - F_t^I) vs pin.aba at state {index}: "
            f"relative error {error_a:.2e}"
        )
        pin.forwardKinematics(model, data, q)
        placements = forward_kinematics(chain, q)
        first = 1 if chain.base_motion == "fixed" else 0  # joint 0 is Pinocchio's universe
        for body, (R, p) in enumerate(placements[first:], start=first):
            joint_id = body + (1 if chain.base_motion == "attitude" else 0)
            np.testing.assert_allclose(
                R, data.oMi[joint_id].rotation, atol=1e-12, err_msg=f"Wrong rotation of body {body}"
            )
            np.testing.assert_allclose(
                p,
                data.oMi[joint_id].translation,
                atol=1e-12,
                err_msg=f"Wrong origin of body {body}",
            )


def test_robots_dir_exists() -> None:
    missing = [arm for arm in SERIAL_ARMS if not (ROBOTS_DIR / arm).is_file()]
    assert not missing, f"example-robot-data URDFs not found under {ROBOTS_DIR}: {missing}"


@pytest.mark.parametrize("base_motion", ["fixed", "attitude"])
@pytest.mark.parametrize("arm", SERIAL_ARMS, ids=[Path(arm).stem for arm in SERIAL_ARMS])
def test_example_robot_matches_pinocchio(arm: str, base_motion: str) -> None:
    path = ROBOTS_DIR / arm
    chain = KaneChain.from_urdf(path, base_motion)
    model = _pinocchio_model(path, base_motion)
    _compare_with_pinocchio(chain, model, seed=sum(map(ord, arm + base_motion)))


@pytest.mark.parametrize("seed", range(3))
def test_integrate_configuration_matches_pinocchio(seed: int) -> None:
    path = ROBOTS_DIR / SERIAL_ARMS[0]
    chain = KaneChain.from_urdf(path, "attitude")
    model = _pinocchio_model(path, "attitude")
    rng = np.random.default_rng(seed)
    q, v, _ = _random_state(rng, chain)
    dt = float(rng.uniform(0.01, 0.5))
    expected = pin.integrate(model, q, v * dt)
    actual = integrate_configuration(chain, q, v, dt)
    sign = 1.0 if actual[:4] @ expected[:4] >= 0.0 else -1.0  # q and -q are one attitude
    np.testing.assert_allclose(
        actual[:4] * sign, expected[:4], atol=1e-12, err_msg="Wrong base quaternion q ⊗ exp(ω dt)"
    )
    np.testing.assert_allclose(
        actual[4:], expected[4:], atol=1e-12, err_msg="Wrong joint angles θ + θ̇ dt"
    )


# --------------------------------------------------------------------------------------------
# a synthetic URDF that exercises what the standard arms do not: full inertias in rotated
# inertial frames, unaligned axes, massive links on fixed joints (lumped), a fixed side branch
# --------------------------------------------------------------------------------------------
def _format(values: np.ndarray) -> str:
    return " ".join(f"{value:.17g}" for value in values)


def _inertial(rng: np.random.Generator) -> str:
    a, b = rng.uniform(0.02, 0.2, size=2)
    c = rng.uniform(abs(a - b) + 0.01, a + b - 0.01)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = Q @ np.diag([a, b, c]) @ Q.T
    return (
        "<inertial>"
        f"<origin xyz='{_format(rng.uniform(-0.2, 0.2, 3))}' "
        f"rpy='{_format(rng.uniform(-2, 2, 3))}'/>"
        f"<mass value='{rng.uniform(0.5, 3.0):.17g}'/>"
        f"<inertia ixx='{inertia[0, 0]:.17g}' ixy='{inertia[0, 1]:.17g}' "
        f"ixz='{inertia[0, 2]:.17g}' iyy='{inertia[1, 1]:.17g}' "
        f"iyz='{inertia[1, 2]:.17g}' izz='{inertia[2, 2]:.17g}'/>"
        "</inertial>"
    )


def _joint(rng: np.random.Generator, name: str, kind: str, parent: str, child: str) -> str:
    axis = "" if kind == "fixed" else f"<axis xyz='{_format(rng.normal(size=3))}'/>"
    limit = "<limit effort='10' velocity='10' lower='-4' upper='4'/>" if kind != "fixed" else ""
    return (
        f"<joint name='{name}' type='{kind}'><parent link='{parent}'/><child link='{child}'/>"
        f"<origin xyz='{_format(rng.uniform(-0.4, 0.4, 3))}' "
        f"rpy='{_format(rng.uniform(-2, 2, 3))}'/>{axis}{limit}</joint>"
    )


def _synthetic_urdf(seed: int, n_joints: int = 5) -> str:
    rng = np.random.default_rng(seed)
    parts = ["<robot name='synthetic'>", f"<link name='base'>{_inertial(rng)}</link>"]
    parts.append(f"<link name='base_side'>{_inertial(rng)}</link>")
    parts.append(_joint(rng, "base_side_joint", "fixed", "base", "base_side"))
    parent = "base"
    for j in range(1, n_joints + 1):
        parts.append(f"<link name='link{j}'>{_inertial(rng)}</link>")
        parts.append(_joint(rng, f"joint{j}", "revolute", parent, f"link{j}"))
        parent = f"link{j}"
        if j % 2 == 0:  # a massive link on a fixed joint: the next joint hangs on it
            parts.append(f"<link name='link{j}_extra'>{_inertial(rng)}</link>")
            parts.append(_joint(rng, f"joint{j}_extra", "fixed", parent, f"link{j}_extra"))
            parent = f"link{j}_extra"
    parts.append("</robot>")
    return "\n".join(parts)


@pytest.mark.parametrize("base_motion", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", [0, 1])
def test_synthetic_urdf_matches_pinocchio(tmp_path: Path, seed: int, base_motion: str) -> None:
    path = tmp_path / "synthetic.urdf"
    path.write_text(_synthetic_urdf(seed))
    chain = KaneChain.from_urdf(path, base_motion)
    assert chain.n_joints == 5, f"expected 5 revolute joints, got {chain.n_joints}"
    _compare_with_pinocchio(chain, _pinocchio_model(path, base_motion), seed=100 + seed)


def test_from_urdf_lumps_fixed_children_into_parent(tmp_path: Path) -> None:
    path = tmp_path / "synthetic.urdf"
    path.write_text(_synthetic_urdf(3))
    chain = KaneChain.from_urdf(path)
    model = _pinocchio_model(path, "fixed")
    for j in range(1, chain.n_joints + 1):
        inertia = model.inertias[j]
        assert chain.masses[j - 1] == pytest.approx(inertia.mass, rel=1e-14), (
            f"Wrong lumped mass of body {j}"
        )
        np.testing.assert_allclose(
            chain.coms[j - 1], inertia.lever, atol=1e-14, err_msg=f"Wrong lumped COM of body {j}"
        )
        np.testing.assert_allclose(
            chain.inertias[j - 1],
            inertia.inertia,
            atol=1e-13,
            err_msg=f"Wrong lumped inertia about the COM of body {j}",
        )


# --------------------------------------------------------------------------------------------
# rejected URDFs
# --------------------------------------------------------------------------------------------
_LINK = (
    "<link name='{0}'><inertial><mass value='1'/>"
    "<inertia ixx='1' iyy='1' izz='1'/></inertial></link>"
)


def _revolute(name: str, parent: str, child: str, kind: str = "revolute") -> str:
    return (
        f"<joint name='{name}' type='{kind}'><parent link='{parent}'/><child link='{child}'/>"
        "<axis xyz='0 0 1'/></joint>"
    )


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            _LINK.format("a")
            + _LINK.format("b")
            + _LINK.format("c")
            + _revolute("j1", "a", "b")
            + _revolute("j2", "a", "c"),
            "branches",
        ),
        (
            _LINK.format("a") + _LINK.format("b") + _revolute("j1", "a", "b", "prismatic"),
            "prismatic",
        ),
        (_LINK.format("a") + _LINK.format("b") + _revolute("j1", "a", "x"), "unknown link"),
        (_LINK.format("a") + _LINK.format("b"), "root links"),
        (_LINK.format("a"), "no revolute"),
    ],
    ids=["branching", "prismatic", "unknown-link", "two-roots", "no-joint"],
)
def test_from_urdf_rejects_bad_chains(tmp_path: Path, body: str, message: str) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(f"<robot name='bad'>{body}</robot>")
    with pytest.raises(UrdfError, match=message):
        KaneChain.from_urdf(path)


def test_from_urdf_rejects_entities_and_missing_files(tmp_path: Path) -> None:
    path = tmp_path / "entity.urdf"
    path.write_text("<?xml version='1.0'?><!DOCTYPE r [<!ENTITY e 'x'>]><robot name='r'/>")
    with pytest.raises(UrdfError, match="DOCTYPE"):
        KaneChain.from_urdf(path)
    with pytest.raises(UrdfError, match="cannot be read"):
        KaneChain.from_urdf(tmp_path / "missing.urdf")
