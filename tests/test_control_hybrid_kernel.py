"""The compiled segment law and contact task equal their array forms (1e-12, seeded states).

Two copies of the same :class:`~hrsm.control.terms.SegmentsTerm` run side by side over the
same seeded measurements: one with the compiled calls (the default), one forced onto the
array law (:meth:`SegmentHybridLaw.compute`, the reference contact task). Torques, force
integrals, impedance states and constraint rows must agree at every tick, for both
scenarios and for the options the scenarios leave off (bounded approach, skin sensing,
corrected position, force before contact, no impedance).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from hrsm.control.hybrid import SegmentHybridLaw
from hrsm.control.hybrid_kernel import (
    KERNEL_NON_FINITE,
    KERNEL_NOT_SPD,
    KERNEL_OK,
    segment_hybrid_kernel,
)
from hrsm.control.state import ControlState
from hrsm.control.terms import SegmentsTerm
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement

TOLERANCE = 1e-12


@functools.cache
def _setup(name: str):
    setup = build_scenario(load_scenario(name), name)
    return setup, setup.controller.config


def _measurements(setup, name: str, count: int, seed: int) -> list[Measurement]:
    world = setup.world
    robot = world.robot
    rng = np.random.default_rng(seed)
    bends = range(7, 15) if name == "scenario1" else range(16, 25)
    links = [s.link for s in setup.config.sensors]
    extra = [k for k in range(1, robot.n_links + 1) if k not in links]
    out = []
    for k in range(count):
        angles = np.zeros(robot.n_links)
        angles[[j - 1 for j in bends]] = math.radians(35.0)
        angles += 0.05 * rng.standard_normal(robot.n_links)
        q = world.initial_configuration(robot.configuration(angles))
        v = 0.05 * rng.standard_normal(world.nv)
        sensor_links = np.array(links + extra, dtype=int)
        forces = 8.0 + 4.0 * rng.standard_normal(sensor_links.size)
        forces[len(links) :: 2] = 0.0  # some skin links read nothing
        attitude = robot.base_v_slice.stop > 0
        out.append(
            Measurement(
                time=(5.0 if name == "scenario1" else 13.0) + 1e-3 * k,
                arm_q=q[: robot.nq],
                arm_v=v[: robot.nv],
                joint_angles=q[robot.joint_q_indices],
                joint_rates=v[robot.joint_v_indices],
                base_quaternion=q[:4] if attitude else None,
                base_rate=v[:3] if attitude else None,
                object_pose=q[world.object_q_slice] if world.free_object else None,
                object_twist=v[world.object_v_slice] if world.free_object else None,
                sensor_links=sensor_links,
                sensor_forces=forces,
            )
        )
    return out


def _variant(config, option: str):
    """The controller configuration with one option the scenarios leave off switched on."""
    if option == "as_configured":
        return config
    if option == "corrected_position":
        return dataclasses.replace(config, corrected_position=True)
    if option == "force_before_contact":
        return dataclasses.replace(config, force_before_contact=True)
    if option == "no_impedance":
        return dataclasses.replace(config, impedance=False)
    segments = []
    for segment in config.segments:
        if segment.force is not None:
            if option == "approach":
                force = dataclasses.replace(
                    segment.force, approach_speed=0.02, contact_threshold=1e6
                )
                segment = dataclasses.replace(segment, force=force)
            elif option == "skin" and segment.impedance is not None:
                segment = dataclasses.replace(segment, impedance_sensing="segment")
        segments.append(segment)
    return dataclasses.replace(config, segments=tuple(segments))


def _scale(a: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(a), initial=0.0)))


@pytest.mark.parametrize("name", ["scenario1", "scenario2"])
@pytest.mark.parametrize(
    "option",
    [
        "as_configured",
        "corrected_position",
        "force_before_contact",
        "no_impedance",
        "approach",
        "skin",
    ],
)
def test_compiled_segments_equal_the_array_law(name: str, option: str) -> None:
    setup, config = _setup(name)
    config = _variant(config, option)
    robot = setup.world.robot
    compiled, reference = SegmentsTerm(robot, config), SegmentsTerm(robot, config)
    for segment in reference._segments:  # the array law and the array contact task
        segment.kernel = None
    reference._contact_task = reference._contact_task_reference  # type: ignore[method-assign]
    states = ControlState(robot), ControlState(robot)
    for measurement in _measurements(setup, name, 12, seed=7):
        torques = []
        for term, state in zip((compiled, reference), states, strict=True):
            state.update(measurement)
            torques.append(term.torque(state, measurement))
        assert np.max(np.abs(torques[0] - torques[1])) <= TOLERANCE * _scale(torques[1])
        for row, expected in zip(compiled.primary_rows, reference.primary_rows, strict=True):
            assert np.max(np.abs(row - expected)) <= TOLERANCE * _scale(expected)
        signals, expected_signals = compiled.signals(), reference.signals()
        assert signals.keys() == expected_signals.keys()
        for key, expected in expected_signals.items():
            actual = np.asarray(signals[key], dtype=float)
            expected = np.asarray(expected, dtype=float)
            assert np.max(np.abs(actual - expected)) <= TOLERANCE * _scale(expected), key
    assert compiled.summary() == reference.summary()


def _law_inputs(rng: np.random.Generator, n: int):
    root = rng.standard_normal((n, n))
    M = root @ root.T + n * np.eye(n)
    J = rng.standard_normal((6, n))
    direction = rng.standard_normal(3)
    direction /= np.linalg.norm(direction)
    return M, J, direction


def _kernel_call(M, J, direction, law, at, status_only=False):
    n = at.size
    impedance = law.impedance
    return segment_hybrid_kernel(
        M,
        at,
        np.zeros(0, dtype=np.int64),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        law.kp,
        law.kd,
        True,
        True,
        J,
        direction,
        10.0,
        8.0,
        np.zeros(6),
        1e-3,
        False,
        0.0,
        np.array([15.0, 7.0, 2.0]),
        np.full(6, 10.0),
        np.zeros(1),
        1e-6,
        impedance is not None,
        False,
        False,
        np.zeros(0, dtype=np.int64),
        np.zeros(0),
        np.zeros((0, 0)),
        False,
        np.zeros(n),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros((n + 6, n)),
        np.zeros(n),
    )


def test_kernel_reports_a_matrix_the_array_law_solves_otherwise() -> None:
    rng = np.random.default_rng(11)
    n = 5
    M, J, direction = _law_inputs(rng, n)
    law = SegmentHybridLaw(n)
    at = np.arange(n, dtype=np.int64)
    assert _kernel_call(M, J, direction, law, at) == KERNEL_OK
    indefinite = M.copy()
    indefinite[2, 2] = -1.0
    assert _kernel_call(indefinite, J, direction, law, at) == KERNEL_NOT_SPD
    J_bad = J.copy()
    J_bad[0, 1] = math.nan
    assert _kernel_call(M, J_bad, direction, law, at) == KERNEL_NON_FINITE
