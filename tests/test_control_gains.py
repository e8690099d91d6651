"""The paper's gains (§6), the F_d(t) schedule, and the shared gain validators."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control import (
    AvoidanceGains,
    ForceGains,
    ForceSchedule,
    ImpedanceGains,
    PositionGains,
    SelfCollisionGains,
    scenario2_gains,
)
from hrsm.control.gains import gain_matrix, gain_vector
from hrsm.errors import InvalidParameterError
from tests.reference.impedance import index_array


def test_scenario_gains_are_the_papers() -> None:
    two = scenario2_gains()
    assert (two.force.kp, two.force.ki) == (15.0, 7.0)
    assert two.force.damping == (10.0,) * 6
    kp, kd = two.position.vectors(len(two.impedance.joints))
    assert np.all(kp == 10.0) and np.all(kd == 16.0)
    assert two.impedance.joints == tuple(range(14, 25)) and len(two.impedance.joints) == 11
    assert (two.impedance.inertia, two.impedance.damping) == (400.0, 5000.0)
    assert two.force_link == 24


def test_scenario2_force_schedule() -> None:
    schedule = scenario2_gains().force_schedule
    samples = {0.0: 0.0, 1.49: 0.0, 1.5: 5.0, 9.99: 5.0, 10.0: 10.0, 30.0: 10.0}
    for t, expected in samples.items():
        assert schedule(t) == expected, f"F_d({t}) = {schedule(t)}, expected {expected}"


def test_force_schedule_switches_at_its_times() -> None:
    """F_d(t) = values[i] from times[i] on (right-continuous), ``initial`` before."""
    schedule = ForceSchedule((1.0, 2.0, 2.5), (4.0, 6.0, 0.0), initial=1.0)
    times = np.array(schedule.times)
    for t in (-5.0, 0.999, 1.0, 1.7, 2.0, 2.4999, 2.5, 100.0):
        index = int(np.searchsorted(times, t, side="right"))
        expected = schedule.initial if index == 0 else schedule.values[index - 1]
        assert schedule(t) == expected, f"F_d({t})"
    assert ForceSchedule.constant(3.0)(-1.0) == 3.0 == ForceSchedule.constant(3.0)(1e9)


def test_bad_gains_raise_naming_the_field() -> None:
    cases = [
        (lambda: ForceGains(kp=-15.0), "force.kp"),
        (lambda: ForceGains(ki=0.0), "force.ki"),
        (lambda: ForceGains(damping=(10.0,) * 5), "force.damping"),
        (lambda: ForceGains(damping=(10.0,) * 5 + (-1.0,)), "force.damping"),
        (lambda: ForceGains(integral_force_limit=float("nan")), "force.integral_force_limit"),
        (lambda: PositionGains(kd=0.0), "position.kd"),
        (lambda: ImpedanceGains((), 100.0, 2000.0), "impedance.joints"),
        (lambda: ImpedanceGains((6, 6), 100.0, 2000.0), "impedance.joints"),
        (lambda: ImpedanceGains((6, 7), (100.0,) * 3, 2000.0), "impedance.inertia"),
        (lambda: ForceSchedule((2.0, 1.0), (5.0, 10.0)), "force_schedule.times"),
        (lambda: ForceSchedule((1.0,), (5.0, 10.0)), "force_schedule.values"),
        (lambda: ForceSchedule((1.0,), (-5.0,)), "force_schedule.values"),
        (lambda: AvoidanceGains(margin=-0.1), "avoidance.margin"),
        (lambda: SelfCollisionGains(k2=-1.0), "self_collision.k2"),
    ]
    for build, field in cases:
        with pytest.raises(InvalidParameterError) as info:
            build()
        assert info.value.field == field, f"expected field {field!r}, got {info.value.field!r}"


def test_gain_validators() -> None:
    assert np.array_equal(gain_matrix("K", 2.0, 3), 2.0 * np.eye(3))
    assert np.array_equal(gain_matrix("K", [1.0, 2.0], 2), np.diag([1.0, 2.0]))
    with pytest.raises(InvalidParameterError, match="symmetric"):
        gain_matrix("K", [[1.0, 0.1], [0.0, 1.0]], 2)
    with pytest.raises(InvalidParameterError, match="positive definite"):
        gain_matrix("K", [[1.0, 2.0], [2.0, 1.0]], 2)
    with pytest.raises(InvalidParameterError, match=r"K = \[1.0, 2.0, 3.0\]"):
        gain_vector("K", [1.0, 2.0, 3.0], 2)
    assert np.array_equal(gain_vector("K", [0.0, 1.0], 2, allow_zero=True), [0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="indices"):
        index_array("indices", [0, 0], 3)
    with pytest.raises(InvalidParameterError, match="indices"):
        index_array("indices", [True], 3)
