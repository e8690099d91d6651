"""Why eq. (34)'s impedance cannot reach the force link's normal: the algebra on the real model.

At scenario 1's planned contact (the plan at t = 7 s and 8 s, link 14 on the truss), with
M̂ the 15x15 block of segment 1, A = n̂ᵀ J_lin(p_c) the force link's row, Λ = (A M̂⁻¹ Aᵀ)⁻¹ and
P = I − Aᵀ Λ A M̂⁻¹ (eq. 22): P Aᵀ = 0, P M̂ = M̂ N with N = I − M̂⁻¹ Aᵀ Λ A, and A N Δa = 0 for
every Δa, so the correction P M̂ Δa that eq. (34) adds moves the force link's normal by
nothing. What survives is N Δa (the other links' motion); ρ = Λ A (M⁻¹)_11 Aᵀ measures how
far the block projector is from decoupling the whole arm. docs/gentle-contact.md quotes the
numbers :func:`planned_contact_algebra` computes.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from hrsm.control import hybrid
from hrsm.control.state import ControlState, link_dof_support
from hrsm.jit import as_struct
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement
from tests.reference.projection import constraint_projector


@functools.cache
def planned_contact_algebra(t: float) -> dict[str, object]:
    """M̂, A, Λ, P, N, ρ and the impedance forcing at the plan's configuration at ``t`` [s]."""
    setup = build_scenario(load_scenario("scenario1"), "scenario1")
    config, world = setup.controller.config, setup.world
    robot = world.robot
    segment = config.segments[0]
    q = world.initial_configuration(robot.configuration(config.reference.evaluate(t)[0]))
    measurement = Measurement(
        time=t,
        arm_q=q[: robot.nq],
        arm_v=np.zeros(robot.nv),
        joint_angles=q[robot.joint_q_indices],
        joint_rates=np.zeros(robot.n_links),
        base_quaternion=None,
        base_rate=None,
        object_pose=None,
        object_twist=None,
        sensor_links=np.array([segment.force.sensor_link]),
        sensor_forces=np.zeros(1),
    )
    state = ControlState(robot)
    state.update(measurement)
    support = (robot.joint_v_indices, link_dof_support(robot))
    radius = float(robot.arm.link.capsule_radius)
    params, work = hybrid.segment_law(segment, config, support, radius)
    axis = state.target_axis(segment.force.target, segment.force.follow_object)
    link = state.link_axis(segment.force.sensor_link)
    hybrid.contact_geometry_step(
        as_struct(params), as_struct(work), *link, *axis, state.joint_jacobians, state.v
    )
    at = params.at
    M = np.array(state.M_joints)
    M_block = M[np.ix_(at, at)]
    A = work.row[at].copy()
    Lambda = 1.0 / float(A @ np.linalg.solve(M_block, A))
    N = np.eye(at.size) - np.outer(np.linalg.solve(M_block, A), Lambda * A)
    padded = np.zeros(M.shape[0])
    padded[at] = A
    rho = Lambda * float(padded @ np.linalg.solve(M, padded))
    forcing = np.zeros(at.size)  # M_H⁻¹ E Aᵀ (f_d − f_ext): the impedance joints' Aᵀ
    forcing[params.impedance_at] = A[params.impedance_at] / params.impedance_inertia
    return {
        "M": M_block,
        "A": A,
        "Lambda": Lambda,
        "P": constraint_projector(M_block, A, config.damping_threshold),
        "N": N,
        "rho": rho,
        "forcing": forcing,
        "joints": at + 1,
    }


def _m_norm(M: np.ndarray, x: np.ndarray) -> float:
    return math.sqrt(float(x @ M @ x))


@pytest.mark.parametrize("t", [7.0, 8.0])
def test_the_projector_removes_the_correction_from_the_force_links_normal(t: float) -> None:
    algebra = planned_contact_algebra(t)
    M, A, P, N = algebra["M"], algebra["A"], algebra["P"], algebra["N"]
    scale = float(np.linalg.norm(M))
    assert np.linalg.norm(A) > 0.1, "the force link must have a normal row at the contact"
    assert np.max(np.abs(P @ A)) <= 1e-9 * np.linalg.norm(A)  # P Aᵀ = 0
    assert np.max(np.abs(P @ M - M @ N)) <= 1e-9 * scale  # P M̂ = M̂ N
    rng = np.random.default_rng(int(t))
    for _ in range(20):
        correction = rng.standard_normal(A.size)
        # the acceleration of eq. (34)'s correction, M̂⁻¹ P M̂ Δa = N Δa, has no normal part
        acceleration = np.linalg.solve(M, P @ M @ correction)
        assert np.allclose(acceleration, N @ correction, atol=1e-9 * np.linalg.norm(correction))
        assert abs(A @ acceleration) <= 1e-9 * np.linalg.norm(A) * np.linalg.norm(correction)


@pytest.mark.parametrize("t", [7.0, 8.0])
def test_most_of_the_correction_survives_on_the_other_links(t: float) -> None:
    algebra = planned_contact_algebra(t)
    M, N, forcing = algebra["M"], algebra["N"], algebra["forcing"]
    surviving = _m_norm(M, N @ forcing) / _m_norm(M, forcing)
    # N is M̂-orthogonal: what goes is the M̂-projection on M̂⁻¹Aᵀ, what stays is the rest
    removed = _m_norm(M, (np.eye(N.shape[0]) - N) @ forcing) / _m_norm(M, forcing)
    assert surviving**2 + removed**2 == pytest.approx(1.0, abs=1e-9)
    assert 0.5 < surviving < 0.95, f"surviving fraction {surviving:.3f} at t = {t} s"


@pytest.mark.parametrize("t", [7.0, 8.0])
def test_the_block_projector_leaves_the_arm_coupled(t: float) -> None:
    algebra = planned_contact_algebra(t)
    assert 10.0 < algebra["Lambda"] < 25.0, f"Λ = {algebra['Lambda']:.2f} kg"
    assert algebra["rho"] > 1.2, f"ρ = {algebra['rho']:.3f}: the block M̂ would decouple"
