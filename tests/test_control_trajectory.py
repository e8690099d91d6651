"""Quintic time scaling, Cartesian lines, joint trajectories and velocity bumps (eq. 36)."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control import (
    CartesianLine,
    JointTrajectory,
    JointVelocityProfile,
    QuinticTimeScaling,
    VelocityBump,
)
from hrsm.control.trajectory import QUINTIC_PEAK_RATE
from hrsm.errors import InvalidParameterError


def _central(function, t: float, h: float = 1e-6):
    return (np.asarray(function(t + h)) - np.asarray(function(t - h))) / (2.0 * h)


def test_quintic_hits_both_endpoints_at_rest() -> None:
    scaling = QuinticTimeScaling(1.0, 4.0)
    for t, expected in ((1.0, 0.0), (4.0, 1.0)):
        s, ds, dds = scaling.evaluate(t)
        assert s == pytest.approx(expected, abs=1e-15), f"s({t}) = {s}"
        assert abs(ds) < 1e-15 and abs(dds) < 1e-15, f"rate/acceleration at {t}: {ds}, {dds}"
    for t in (1.0 + 1e-9, 4.0 - 1e-9):
        _, ds, dds = scaling.evaluate(t)
        assert abs(ds) < 1e-12 and abs(dds) < 1e-7, "ṡ, s̈ not continuous at an end"
    assert scaling.evaluate(0.0) == (0.0, 0.0, 0.0)
    assert scaling.evaluate(9.0) == (1.0, 0.0, 0.0)
    _, peak, _ = scaling.evaluate(2.5)
    assert peak == pytest.approx(QUINTIC_PEAK_RATE / 3.0, rel=1e-12), "peak rate ≠ 15/(8T)"


@pytest.mark.parametrize("t", [1.3, 2.0, 2.5, 3.7])
def test_quintic_derivatives_match_finite_differences(t: float) -> None:
    scaling = QuinticTimeScaling(1.0, 4.0)
    _, ds, dds = scaling.evaluate(t)
    assert ds == pytest.approx(_central(lambda x: scaling.evaluate(x)[0], t), rel=1e-7)
    assert dds == pytest.approx(_central(lambda x: scaling.evaluate(x)[1], t), rel=1e-6, abs=1e-8)


def test_cartesian_line_eq36(rng: np.random.Generator) -> None:
    start, goal = rng.standard_normal(3), rng.standard_normal(3)
    line = CartesianLine(start, goal, 2.0, 7.0)
    assert np.allclose(line.evaluate(2.0).position, start, atol=1e-15)
    assert np.allclose(line.evaluate(7.0).position, goal, atol=1e-15)
    assert np.allclose(line.evaluate(7.0).rate, 0.0) and np.allclose(line.evaluate(2.0).rate, 0.0)
    t = 3.1
    reference = line.evaluate(t)
    direction = (reference.position - start) / np.linalg.norm(reference.position - start)
    assert np.allclose(direction, (goal - start) / np.linalg.norm(goal - start)), "not a line"
    assert np.allclose(reference.rate, _central(lambda x: line.evaluate(x).position, t), rtol=1e-7)
    assert np.allclose(
        reference.acceleration, _central(lambda x: line.evaluate(x).rate, t), rtol=1e-6
    )


def test_joint_trajectory_start_goal(rng: np.random.Generator) -> None:
    start, goal = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    trajectory = JointTrajectory(start, goal, 0.0, 3.0)
    assert trajectory.n_joints == 6
    for t, expected in ((0.0, start), (3.0, goal)):
        reference = trajectory.evaluate(t)
        assert np.allclose(reference.position, expected, atol=1e-15)
        assert np.allclose(reference.rate, 0.0) and np.allclose(reference.acceleration, 0.0)


def test_velocity_bumps_are_smooth_and_integrate_to_their_travel() -> None:
    bumps = (
        VelocityBump(0.0, 4.0, (2, 3), 0.5),
        VelocityBump(2.0, 6.0, (3, 5), (-0.2, 0.1)),
        VelocityBump.displacement(1.0, 2.0, (1,), 0.3),
    )
    start = np.array([0.1, 0.0, -0.2, 0.0, 0.3])
    profile = JointVelocityProfile(start, bumps)
    assert profile.evaluate(2.0).rate[1] == pytest.approx(0.5, rel=1e-12), "peak ≠ peak_rate"
    times = np.linspace(-1.0, 7.0, 16001)
    samples = [profile.evaluate(t) for t in times]
    q = np.array([s.position for s in samples])
    dq = np.array([s.rate for s in samples])
    integrated = start + np.concatenate(
        [np.zeros((1, 5)), np.cumsum(0.5 * (dq[1:] + dq[:-1]) * np.diff(times)[:, None], axis=0)]
    )
    assert np.abs(q - integrated).max() < 1e-6, "q_d is not the integral of q̇_d"
    travel = q[-1] - start
    expected = np.array([0.3, 0.5 * 4 / QUINTIC_PEAK_RATE, 0.0, 0.0, 0.1 * 4 / QUINTIC_PEAK_RATE])
    expected[2] = (0.5 - 0.2) * 4 / QUINTIC_PEAK_RATE
    assert np.allclose(travel, expected, atol=1e-12), f"travel {travel} ≠ {expected}"
    assert np.allclose(samples[0].rate, 0.0) and np.allclose(samples[-1].rate, 0.0)


def test_bad_trajectories_raise() -> None:
    with pytest.raises(InvalidParameterError, match="t1"):
        QuinticTimeScaling(2.0, 2.0)
    with pytest.raises(InvalidParameterError, match="goal"):
        JointTrajectory(np.zeros(3), np.zeros(4), 0.0, 1.0)
    with pytest.raises(InvalidParameterError, match=r"bumps\[0\]\.joints"):
        JointVelocityProfile(np.zeros(3), (VelocityBump(0.0, 1.0, (4,), 0.1),))
    with pytest.raises(InvalidParameterError, match=r"bump\.peak_rate"):
        VelocityBump(0.0, 1.0, (1, 2), (0.1, 0.2, 0.3))
    with pytest.raises(InvalidParameterError, match=r"bump\.joints"):
        VelocityBump(0.0, 1.0, (0,), 0.1)


def test_velocity_profile_is_the_sum_of_its_bumps(rng: np.random.Generator) -> None:
    """q_d = start + Σ_b s_b(t) travel_b, each bump on its own joints (overlaps add up)."""
    bumps = (
        VelocityBump(0.0, 3.0, (15, 16), (1.2, -0.8)),
        VelocityBump(1.0, 8.0, tuple(range(7, 15)), 0.3),
        VelocityBump(10.0, 15.0, (18, 20, 22), 0.2),
        VelocityBump(15.0, 20.0, (18, 20, 22), -0.2),
        VelocityBump(12.0, 16.0, (20,), 0.05),
    )
    start = rng.standard_normal(24)
    profile = JointVelocityProfile(start, bumps)
    for t in (-1.0, 0.0, 0.7, 2.9, 5.0, 12.5, 15.0, 15.3, 19.9, 25.0):
        expected = [start.copy(), np.zeros(24), np.zeros(24)]
        for bump in bumps:
            scaling = QuinticTimeScaling(bump.t0, bump.t1)
            rates = np.broadcast_to(np.asarray(bump.peak_rate, dtype=float), (len(bump.joints),))
            travel = rates * scaling.duration / QUINTIC_PEAK_RATE
            for values, factor in zip(expected, scaling.evaluate(t), strict=True):
                values[np.asarray(bump.joints) - 1] += factor * travel
        got = profile.evaluate(t)
        for name, value, reference in zip(("q", "q̇", "q̈"), got, expected, strict=True):
            assert np.allclose(value, reference, rtol=1e-14, atol=1e-14), f"{name}_d({t})"
    still = JointVelocityProfile(start).evaluate(3.0)
    assert np.array_equal(still.position, start) and not np.any(still.rate)


def test_compiled_velocity_profile_equals_evaluate() -> None:
    """:meth:`JointVelocityProfile.evaluate` (compiled) holds its numpy form to 1e-12."""
    from hrsm.control.trajectory import JointVelocityProfile, VelocityBump
    from tests.reference.trajectory import velocity_profile

    rng = np.random.default_rng(31)
    start = rng.uniform(-1.0, 1.0, 24)
    bumps = (
        VelocityBump.displacement(0.5, 5.0, [15], 0.17),
        VelocityBump.displacement(0.5, 5.0, range(16, 25), 0.56),
        VelocityBump.displacement(3.0, 9.0, [2, 3, 15], (0.1, -0.2, 0.3)),
        VelocityBump.displacement(12.0, 28.0, [2], 0.14),
    )
    profile = JointVelocityProfile(start, bumps)
    times = [0.0, 0.5, 0.5 + 1e-12, 1.0, 3.0, 4.99, 5.0, 7.7, 9.0, 15.0, 28.0, 40.0]
    for t in times + rng.uniform(0.0, 30.0, 40).tolist():
        got, expected = profile.evaluate(float(t)), velocity_profile(profile, t)
        for a, b in zip(got, expected, strict=True):
            assert a.shape == b.shape
            assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, float(np.max(np.abs(b))))
    empty = JointVelocityProfile(start)
    np.testing.assert_array_equal(empty.evaluate(2.0).position, start)
