"""The compiled segment law equals its numpy reference (1e-12, seeded states).

Two copies of the same :class:`~hrsm.control.terms.SegmentsTerm` run side by side over the
same seeded measurements: one with the kernels of :mod:`hrsm.control.hybrid`, one with the
references of ``tests/reference/hybrid.py`` on its NamedTuples. Torques, force integrals,
impedance states and constraint rows must agree at every tick, for both scenarios and for the
options the scenarios leave off (bounded approach, skin sensing, corrected position, force
before contact, no impedance). Then the kernel alone on random segments and states.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import numpy as np
import pytest

from hrsm.control import hybrid
from hrsm.control.gains import ForceGains, ImpedanceGains, PositionGains
from hrsm.control.paper_config import SkinDampingConfig
from hrsm.control.state import ControlState
from hrsm.control.terms import SegmentsTerm
from hrsm.control.terms import segments as segments_module
from hrsm.errors import InvalidStateError
from hrsm.jit import as_struct
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement
from tests.reference import hybrid as reference_law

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
    if option == "full_mass":
        return dataclasses.replace(config, projector_mass="full")
    segments = []
    for segment in config.segments:
        if segment.force is not None and option in GENTLE:
            law, skin, decoupling = GENTLE[option]
            force = dataclasses.replace(segment.force, law=law)
            if skin is not None:
                links = tuple(
                    range(
                        max(min(segment.joints), segment.force.sensor_link - 9),
                        segment.force.sensor_link + 1,
                    )
                )
                skin = SkinDampingConfig(links=links, damping=300.0, sensing=skin)
            segment = dataclasses.replace(segment, force=force, skin=skin)
            config = dataclasses.replace(config, log_decoupling=decoupling)
        elif segment.force is not None:
            if option == "approach":
                force = dataclasses.replace(
                    segment.force, approach_speed=0.02, contact_threshold=1e6
                )
                segment = dataclasses.replace(segment, force=force)
            elif option == "skin" and segment.impedance is not None:
                segment = dataclasses.replace(segment, impedance_sensing="segment")
        segments.append(segment)
    return dataclasses.replace(config, segments=tuple(segments))


#: The gentle-contact variants: (force law, skin sensing or None, log_decoupling).
GENTLE = {
    "target_impedance": ("target_impedance", None, True),
    "skin_contact": ("pi", "contact", False),
    "gentle_proximity": ("target_impedance", "proximity", True),
}


def _scale(a: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(a), initial=0.0)))


#: The kernels' module with its steps replaced by the numpy references.
_REFERENCE = types.SimpleNamespace(
    **{
        **vars(hybrid),
        **{
            name: getattr(reference_law, name)
            for name in (
                "segment_command_step",
                "contact_geometry_step",
                "skin_torque_step",
                "skin_damping_step",
                "segment_step",
            )
        },
    }
)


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
        "full_mass",
        *GENTLE,
    ],
)
def test_compiled_segments_equal_the_reference(
    name: str, option: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    setup, config = _setup(name)
    config = _variant(config, option)
    robot = setup.world.robot
    compiled, reference = SegmentsTerm(robot, config), SegmentsTerm(robot, config)
    reference._segments = [  # the references read the NamedTuples
        segment._replace(structs=(segment.params, segment.work)) for segment in reference._segments
    ]
    states = ControlState(robot), ControlState(robot)
    for measurement in _measurements(setup, name, 12, seed=7):
        torques = []
        for term, state in zip((compiled, reference), states, strict=True):
            state.update(measurement)
            with monkeypatch.context() as patch:
                if term is reference:
                    patch.setattr(segments_module, "hybrid", _REFERENCE)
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


def _random_law(rng: np.random.Generator, n_links: int, latched: bool, law: str = "pi"):
    """A segment of 5 joints with an impedance on 3, random state, its M, h and joints."""
    joints = tuple(int(j) + 1 for j in np.sort(rng.choice(n_links, 5, replace=False)))
    force = types.SimpleNamespace(
        sensor_link=joints[-1],
        gains=ForceGains(),
        law="pi" if law == "pi" else "target_impedance",
        target_inertia=None if law != "target_inertia" else 20.0,
        target_damping=None,
        target_damping_rate=20.0,
    )
    segment = types.SimpleNamespace(
        joints=joints,
        position=PositionGains(kp=tuple(rng.uniform(5, 15, 5)), kd=tuple(rng.uniform(10, 20, 5))),
        force=force,
        impedance=ImpedanceGains(joints[:3], 100.0, 2000.0),
        impedance_sensing="force_link",
        skin=None,
    )
    options = types.SimpleNamespace(
        force_control=True,
        impedance=True,
        bias_compensation=True,
        corrected_position=bool(rng.integers(2)),
        damping_threshold=1e-6,
        projector_mass="full" if law == "full_mass" else "segment",
        log_decoupling=law != "pi",
    )
    support = (np.arange(n_links, dtype=np.int64), np.ones((n_links, n_links)))
    params, work = hybrid.segment_law(segment, options, support, 0.05)
    work.flags[:] = (latched, True, False, False)
    work.force_input[:] = (10.0, 8.0 + rng.standard_normal(), 1e-3, 0.0)
    work.integral[0] = 0.1 * rng.standard_normal()
    for array in (work.dq, work.dq_rate, work.dq_acceleration):
        array[:] = 1e-3 * rng.standard_normal(array.size)
    direction = rng.standard_normal(3)
    work.normal[:] = direction / np.linalg.norm(direction)
    work.jacobian[:] = rng.standard_normal(work.jacobian.shape)
    work.velocity[:] = 0.1 * rng.standard_normal(6)
    root = rng.standard_normal((n_links, n_links))
    M = root @ root.T + n_links * np.eye(n_links)
    h = rng.standard_normal(n_links)
    joint_state = rng.standard_normal((5, n_links))
    return params, work, M, h, joint_state


def _copy(work: hybrid.SegmentWork) -> hybrid.SegmentWork:
    return hybrid.SegmentWork(*(array.copy() for array in work))


@pytest.mark.parametrize("law", ["pi", "target_impedance", "target_inertia", "full_mass"])
@pytest.mark.parametrize("seed", range(6))
def test_segment_step_equals_the_reference_on_random_states(seed: int, law: str) -> None:
    rng = np.random.default_rng(seed)
    params, work, M, h, joints = _random_law(rng, 12, latched=seed % 2 == 0, law=law)
    command = rng.standard_normal(12)
    kernel_work, reference_work = _copy(work), _copy(work)
    out, expected = np.zeros(12), np.zeros(12)
    structs = as_struct(params), as_struct(kernel_work)
    assert hybrid.segment_step(*structs, M, h, joints, command, out) == hybrid.STEP_OK
    assert reference_law.segment_step(params, reference_work, M, h, joints, command, expected) == 0
    assert np.max(np.abs(out - expected)) <= TOLERANCE * _scale(expected)
    for name, actual, wanted in zip(work._fields, kernel_work, reference_work, strict=True):
        if name not in ("scratch", "full_scratch"):
            actual, wanted = actual.astype(float), wanted.astype(float)
            assert np.max(np.abs(actual - wanted), initial=0.0) <= TOLERANCE * _scale(wanted), name
    hybrid.segment_command_step(*structs, joints, out)
    reference_law.segment_command_step(params, reference_work, joints, expected)
    assert np.max(np.abs(out - expected)) <= TOLERANCE * _scale(expected)


def test_step_reports_what_it_cannot_compute_and_changes_nothing() -> None:
    rng = np.random.default_rng(11)
    params, work, M, h, joints = _random_law(rng, 8, latched=True)
    command, out = np.zeros(8), np.zeros(8)
    indefinite = M.copy()
    indefinite[params.at[2], params.at[2]] = -1.0
    cases = [(hybrid.STEP_NOT_SPD, indefinite, None), (hybrid.STEP_NON_FINITE, M, "jacobian")]
    cases.append((hybrid.STEP_NON_FINITE_FORCE, M, "force_input"))
    for status, matrix, poisoned in cases:
        trial = _copy(work)
        if poisoned is not None:
            getattr(trial, poisoned)[1] = math.nan
        before = _copy(trial)
        assert (
            hybrid.segment_step(
                as_struct(params), as_struct(trial), matrix, h, joints, command, out
            )
            == status
        )
        assert not out.any()
        assert trial.integral[0] == before.integral[0]
        assert np.array_equal(trial.dq_rate, before.dq_rate)


def test_the_term_raises_on_a_non_finite_force_reading() -> None:
    setup, config = _setup("scenario1")
    config = _variant(config, "force_before_contact")
    robot = setup.world.robot
    term, state = SegmentsTerm(robot, config), ControlState(robot)
    measurement = _measurements(setup, "scenario1", 1, seed=3)[0]
    forces = measurement.sensor_forces.copy()
    forces[0] = math.nan
    measurement = dataclasses.replace(measurement, sensor_forces=forces)
    state.update(measurement)
    with pytest.raises(InvalidStateError, match="force input"):
        term.torque(state, measurement)
