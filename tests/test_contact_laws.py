"""Contact laws: Hertz stiffness, Flores normal force (restitution), Stribeck friction."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.testing as npt
import pytest

import hrsm.contact
from hrsm.contact import IMPACT_SPEED_FLOOR, hertz_stiffness, self_contact_material
from hrsm.errors import InvalidParameterError
from hrsm.params import PAPER_LINK, TABLE3_MATERIAL, ContactMaterial
from tests.reference.contact import (
    flores_normal_force,
    hysteresis_damping,
    stribeck_friction_coefficient,
    stribeck_friction_force,
)

MATERIAL = TABLE3_MATERIAL


def test_public_names_exist_and_are_sorted() -> None:
    names = hrsm.contact.__all__

    def isort_key(name: str) -> tuple[int, str]:  # ruff RUF022: CONSTANTS, Classes, functions
        return (0 if name.isupper() else 1 if name[0].isupper() else 2, name)

    assert list(names) == sorted(names, key=isort_key), "hrsm.contact.__all__ must be sorted"
    for name in names:
        assert hasattr(hrsm.contact, name), f"hrsm.contact.__all__ lists missing name {name!r}"


# ------------------------------------------------------------------------------------ Hertz
def test_hertz_stiffness_table3() -> None:
    e_star = 1.0 / ((1 - 0.47**2) / 7.84e6 + (1 - 0.3**2) / 70e9)
    r_star = 1.0 / (1.0 / 0.05 + 1.0 / 0.5)
    expected = 4.0 / 3.0 * e_star * math.sqrt(r_star)
    assert hertz_stiffness(MATERIAL, 0.05, 0.5) == pytest.approx(expected, rel=1e-12)
    assert hertz_stiffness(MATERIAL, 0.5, 0.05) == pytest.approx(expected, rel=1e-12)
    flat = hertz_stiffness(MATERIAL, 0.05, math.inf)
    assert flat == pytest.approx(4.0 / 3.0 * e_star * math.sqrt(0.05), rel=1e-12)
    assert flat > expected, "a flat face is stiffer than a convex one"


def test_self_contact_material_is_robot_on_robot() -> None:
    material = self_contact_material(MATERIAL)
    expected = MATERIAL.robot_elastic_modulus / (2.0 * (1.0 - MATERIAL.robot_poisson_ratio**2))
    assert material.effective_modulus == pytest.approx(expected, rel=1e-12)
    assert material.restitution == MATERIAL.restitution


@pytest.mark.parametrize(
    ("radius_a", "radius_b", "field"),
    [
        (0.0, 0.5, "radius_a"),
        (-0.05, 0.5, "radius_a"),
        (0.05, 0.0, "radius_b"),
        (0.05, float("nan"), "radius_b"),
        (math.inf, math.inf, "radius_a, radius_b"),
        ("wide", 0.5, "radius_a"),
    ],
)
def test_hertz_stiffness_rejects_bad_radii(radius_a, radius_b, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field):
        hertz_stiffness(MATERIAL, radius_a, radius_b)


# ------------------------------------------------------------------------------------ Flores
def test_flores_force_values() -> None:
    K, n, cr = 2.0e6, 1.5, 0.7
    depth = np.array([1e-4, 2e-4, 0.0, -1e-3, 1e-4])
    rate = np.array([0.0, 0.1, 0.1, 0.1, -1.0])
    impact = np.array([0.1, 0.1, 0.1, 0.1, 0.1])
    force = flores_normal_force(K, depth, rate, impact, cr, n)
    assert force.shape == (5,)
    assert force[0] == pytest.approx(K * 1e-4**n), "no damping at zero rate: f = K delta^n"
    chi = 8 * (1 - cr) * K / (5 * cr * 0.1)
    assert force[1] == pytest.approx(K * 2e-4**n + chi * 2e-4**n * 0.1), "eqs. (9)-(10)"
    assert force[2] == 0.0 and force[3] == 0.0, "no force without penetration"
    assert force[4] == 0.0, "fast separation is clamped at f_n = 0 (no pull)"
    npt.assert_allclose(hysteresis_damping(K, cr, 0.1), chi, err_msg="eq. (10)")


def test_flores_impact_speed_floor() -> None:
    slow = flores_normal_force(1e6, 1e-4, 1e-3, 0.0, 0.7, 1.5)
    floored = flores_normal_force(1e6, 1e-4, 1e-3, IMPACT_SPEED_FLOOR, 0.7, 1.5)
    assert np.isfinite(slow) and slow == pytest.approx(floored), "zero impact speed is floored"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"restitution": 0.0}, "restitution"),
        ({"restitution": 1.2}, "restitution"),
        ({"exponent": 0.0}, "exponent"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"depth": np.nan}, "depth"),
        ({"impact_speed": -0.1}, "impact_speed"),
    ],
)
def test_flores_rejects_bad_inputs(kwargs: dict, field: str) -> None:
    args = {
        "stiffness": 1e6,
        "depth": 1e-4,
        "depth_rate": 0.1,
        "impact_speed": 0.1,
        "restitution": 0.7,
        "exponent": 1.5,
    }
    args.update(kwargs)
    with pytest.raises(InvalidParameterError, match=field):
        flores_normal_force(**args)


def _bounce(
    speeds: np.ndarray, restitution: float, dt: float, mass: float = PAPER_LINK.mass
) -> np.ndarray:
    """Drop point masses of a link capsule's radius normally on a fixed cylinder, RK4.

    The state is the penetration x (negative: gap) and its rate; the impact speed is stored
    like the simulator does: at the first accepted state in contact, intermediate RK4 stages
    use their own rate until then. Returns the effective restitution v_out / v_in per speed.
    """
    K = hertz_stiffness(MATERIAL, PAPER_LINK.capsule_radius, 0.5)
    n = MATERIAL.force_exponent
    x = -5.0 * dt * speeds  # five steps of free flight before the impact
    v = speeds.copy()
    impact = np.full(speeds.shape, np.nan)
    done = np.zeros(speeds.shape, dtype=bool)
    out = np.full(speeds.shape, np.nan)

    def acceleration(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        stored = np.where(np.isnan(impact), np.maximum(v, IMPACT_SPEED_FLOOR), impact)
        return -flores_normal_force(K, x, v, stored, restitution, n) / mass

    for _ in range(int(1.0 / dt)):
        contact = x > 0.0
        impact = np.where(contact & np.isnan(impact), np.maximum(v, IMPACT_SPEED_FLOOR), impact)
        k1x, k1v = v, acceleration(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, acceleration(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, acceleration(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, acceleration(x + dt * k3x, v + dt * k3v)
        x = x + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        left = ~done & ~np.isnan(impact) & (x <= 0.0)
        out[left] = -v[left]
        done |= left
        if done.all():
            break
    assert done.all(), "every mass must leave the contact"
    return out / speeds


SPEEDS = np.array([0.05, 0.1, 0.3, 0.6, 1.0])


def test_restitution_matches_cr() -> None:
    effective = _bounce(SPEEDS, 0.7, dt=2e-5)
    npt.assert_allclose(
        effective, 0.7, rtol=0.05, err_msg="effective restitution of the Flores law vs Cr = 0.7"
    )
    halved = _bounce(SPEEDS, 0.7, dt=1e-5)
    npt.assert_allclose(halved, effective, atol=1e-3, err_msg="halving dt changes the bounce")


def test_restitution_one_keeps_energy() -> None:
    effective = _bounce(SPEEDS, 1.0, dt=2e-5)
    assert np.all(effective**2 >= 0.99), f"Cr = 1 must keep 99 % of the energy, got {effective**2}"
    nearly = _bounce(SPEEDS, 0.999, dt=2e-5)
    assert np.all(nearly**2 >= 0.99), f"Cr = 0.999 kept only {nearly**2} of the energy"


# ---------------------------------------------------------------------------------- friction
def test_stribeck_coefficient() -> None:
    mu = stribeck_friction_coefficient([0.0, 0.1, -0.1, 10.0], MATERIAL)
    npt.assert_allclose(mu[0], MATERIAL.static_friction, err_msg="mu(0) = mu_s")
    npt.assert_allclose(mu[1], 0.2 + 0.2 * math.exp(-1.0), err_msg="mu(v_s)")
    npt.assert_allclose(mu[2], mu[1], err_msg="mu depends on |v|")
    npt.assert_allclose(mu[3], MATERIAL.dynamic_friction, err_msg="mu(v >> v_s) = mu_d")


def test_friction_is_odd_bounded_and_opposes_slip() -> None:
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(500, 3))
    speeds = 10.0 ** rng.uniform(-7, 1, 500)
    slip = directions / np.linalg.norm(directions, axis=1, keepdims=True) * speeds[:, None]
    f_n = rng.uniform(0.0, 50.0, 500)
    force = stribeck_friction_force(slip, f_n, MATERIAL)
    npt.assert_allclose(
        stribeck_friction_force(-slip, f_n, MATERIAL), -force, err_msg="friction must be odd"
    )
    magnitude = np.linalg.norm(force, axis=1)
    assert np.all(magnitude <= MATERIAL.static_friction * f_n + 1e-12), "|f_t| <= mu_s f_n"
    assert np.all(np.einsum("ij,ij->i", force, slip) <= 0.0), "friction opposes the slip"
    fast = stribeck_friction_force([10.0, 0.0, 0.0], 10.0, MATERIAL)
    npt.assert_allclose(fast, [-MATERIAL.dynamic_friction * 10.0, 0, 0], err_msg="|v| >> v_s")
    npt.assert_allclose(stribeck_friction_force(np.zeros(3), 10.0, MATERIAL), 0.0)


def test_friction_is_continuous_through_zero_slip() -> None:
    direction = np.array([0.6, -0.8, 0.0])
    speeds = np.linspace(-0.05, 0.05, 20001)
    force = stribeck_friction_force(speeds[:, None] * direction, 10.0, MATERIAL)
    step = np.max(np.linalg.norm(np.diff(force, axis=0), axis=1))
    h = speeds[1] - speeds[0]
    slope = MATERIAL.static_friction * 10.0 / hrsm.contact.FRICTION_REGULARISATION_VELOCITY
    assert step <= 1.01 * slope * h, f"friction jumps by {step:.3g} N over {h:.3g} m/s"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"restitution": 0.0}, "material.restitution"),
        ({"restitution": 1.5}, "material.restitution"),
        ({"static_friction": 0.1}, "material.static_friction"),
        ({"robot_elastic_modulus": 0.0}, "material.robot_elastic_modulus"),
        ({"target_poisson_ratio": 0.5}, "material.target_poisson_ratio"),
        ({"stribeck_velocity": -0.1}, "material.stribeck_velocity"),
    ],
)
def test_material_rejects_bad_values(change: dict, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field):
        dataclasses.replace(MATERIAL, **change)


def test_friction_rejects_bad_inputs() -> None:
    with pytest.raises(InvalidParameterError, match="normal_force"):
        stribeck_friction_force(np.zeros(3), -1.0, MATERIAL)
    with pytest.raises(InvalidParameterError, match="regularisation_velocity"):
        stribeck_friction_force(np.zeros(3), 1.0, MATERIAL, regularisation_velocity=0.0)
    with pytest.raises(InvalidParameterError, match="tangential_velocity"):
        stribeck_friction_force(np.zeros(2), 1.0, MATERIAL)
    assert isinstance(ContactMaterial(), ContactMaterial)


# ------------------------------------------------------------------ the compiled hot path
@pytest.mark.parametrize("restitution", [MATERIAL.restitution, 0.3, 1.0])
def test_compiled_kernel_runs_the_array_laws(restitution: float) -> None:
    """contact_forces' Flores, Stribeck, kinematics and τ_c equal the numpy forms (1e-12)."""
    from hrsm.contact.kernel import (
        LAW_COLUMNS,
        ContactParams,
        contact_forces,
        contact_work,
    )
    from hrsm.jit import as_struct

    material = dataclasses.replace(MATERIAL, restitution=restitution)
    rng = np.random.default_rng(7)
    n, nv = 400, 6
    K = 10.0 ** rng.uniform(6, 10, n)
    depth = rng.uniform(1e-7, 5e-3, n)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = rng.normal(size=(n, 3))
    # J = identity and a random relative support m per pair: the twist of contact c is m_c ∘ v
    jacobian = np.eye(6)
    support = rng.normal(size=(n, nv)) * 10.0 ** rng.uniform(-8, 0, (n, 1))
    support[0] = 0.0  # zero slip and zero rate
    v = rng.normal(size=nv)
    stored = np.where(rng.random(n) < 0.5, np.abs(rng.normal(scale=0.3, size=n)), -1.0)
    laws = np.empty((n, len(LAW_COLUMNS)))
    laws[:] = (
        0.0,
        0.0,
        restitution,
        material.force_exponent,
        material.dynamic_friction,
        material.static_friction,
        material.stribeck_velocity,
        material.stribeck_exponent,
    )
    laws[:, 0] = laws[:, 1] = K
    none, no_pair = np.zeros(0, dtype=np.int64), np.zeros(n, dtype=bool)
    params = ContactParams(
        parents=none, kinds=none, idx_q=none, joint_rotation=np.zeros((0, 3, 3)),
        joint_translation=np.zeros((0, 3)), geometry_joint=none, axis_local=np.zeros((0, 3)),
        centre_local=np.zeros((0, 3)), half_lengths=np.zeros(0),
        pair_geometries=np.zeros((n, 2), dtype=np.int64), pair_radii=np.zeros((n, 2)),
        pair_cylinder=no_pair, pair_coal=no_pair, margin=5e-3, idx_v=none, quaternions=none,
        relative_support=support, link_radius=np.ones(n), laws=laws, on_object=no_pair,
        object_pairs=none, object_geometry=-1, face_threshold=np.full(n, math.inf),
        impact_speed_floor=IMPACT_SPEED_FLOOR, regularisation_velocity=1e-2,
    )  # fmt: skip
    work = contact_work(1, n, nv, np.zeros((n, 3)), np.zeros((n, 3)))
    work.indices[:] = np.arange(n)
    work.distances[:] = -depth
    work.points_link[:] = work.points_other[:] = points
    work.normals[:] = normals
    work.fixed[:] = True
    work.stored_speed[:] = stored
    count = contact_forces(as_struct(params), as_struct(work), n, jacobian, v)
    rows, tau = work.rows, work.tau
    assert count == n
    twist = support * v
    velocity = twist[:, :3] + np.cross(twist[:, 3:], points)
    normal_velocity = np.einsum("ij,ij->i", velocity, normals)
    slip = velocity - normal_velocity[:, None] * normals
    npt.assert_allclose(rows[:, 1], -normal_velocity, rtol=1e-12, atol=1e-300, err_msg="rate")
    npt.assert_allclose(
        rows[:, 8:11], slip, rtol=0, atol=1e-12 * np.abs(velocity).max(), err_msg="slip"
    )
    speed = np.where(stored >= 0.0, stored, np.maximum(rows[:, 1], IMPACT_SPEED_FLOOR))
    npt.assert_array_equal(rows[:, 14], speed)
    f_n = flores_normal_force(
        K, depth, rows[:, 1], speed, restitution, material.force_exponent, IMPACT_SPEED_FLOOR
    )
    npt.assert_allclose(rows[:, 15], f_n, rtol=1e-12, atol=0.0, err_msg="Flores")
    f_t = stribeck_friction_force(rows[:, 8:11], f_n, material, 1e-2)
    npt.assert_allclose(rows[:, 19:22], f_t, rtol=1e-12, atol=1e-300, err_msg="Stribeck")
    force = f_n[:, None] * normals + f_t
    npt.assert_allclose(rows[:, 16:19], force, rtol=1e-12, atol=1e-12 * np.abs(force).max())
    expected_tau = np.sum(support * np.hstack((force, np.cross(points, force))), axis=0)
    npt.assert_allclose(tau, expected_tau, rtol=0, atol=1e-12 * np.abs(expected_tau).max())
