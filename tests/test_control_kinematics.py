"""ArmKinematics, the once-per-period Pinocchio state of the controller, vs the direct forms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hrsm.control import link_wrench_torque
from hrsm.control.kinematics import ArmKinematics
from hrsm.control.projection import MassSolver
from hrsm.geometry import cross_rows
from hrsm.model import Robot


def _state(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return robot.random_configuration(rng, 0.6), rng.standard_normal(robot.nv) * 0.3


def test_mass_matrix_and_bias_are_the_joint_blocks(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    kinematics = ArmKinematics(paper_robot)
    q, v = _state(paper_robot, rng)
    kinematics.update(q, v)
    jv = paper_robot.joint_v_indices
    M = paper_robot.mass_matrix(q)[np.ix_(jv, jv)]
    assert np.array_equal(kinematics.M, kinematics.M.T), "M is not symmetric"
    assert np.allclose(kinematics.M, M, rtol=1e-13, atol=1e-12), "M ≠ the joint block M_θθ"
    h = paper_robot.bias_forces(q, v)[jv]
    assert np.allclose(kinematics.h, h, rtol=1e-13, atol=1e-12), "h ≠ the joint bias forces"
    assert isinstance(kinematics.mass, MassSolver) and kinematics.mass is kinematics.mass
    B = rng.standard_normal((paper_robot.n_links, 3))
    assert np.allclose(kinematics.mass.solve(B), np.linalg.solve(M, B), rtol=1e-9, atol=1e-12)


def test_link_axes_are_the_frame_origins_and_next_joints(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    kinematics = ArmKinematics(paper_robot)
    kinematics.update(*_state(paper_robot, rng))
    data = kinematics.data
    next_joint = np.asarray(paper_robot.arm.link.next_joint_position)
    starts = np.array([data.oMf[f].translation for f in paper_robot.link_frame_ids])
    ends = np.array([data.oMf[f].act(next_joint) for f in paper_robot.link_frame_ids])
    for k in (1, 7, paper_robot.n_links):  # one link, before the batch is taken
        start, end = kinematics.link_axis(k)
        assert np.array_equal(start, starts[k - 1]) and np.array_equal(end, ends[k - 1])
    all_starts, all_ends = kinematics.link_axes()
    assert np.allclose(all_starts, starts, atol=1e-14) and np.allclose(all_ends, ends, atol=1e-14)
    kinematics._chain = False  # the general path: frame placements
    kinematics._starts = kinematics._ends = None
    general_starts, general_ends = kinematics.link_axes()
    assert np.allclose(general_starts, starts, atol=1e-14)
    assert np.allclose(general_ends, ends, atol=1e-14)


def test_point_forces_map_like_the_stacked_frame_jacobians(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    kinematics = ArmKinematics(paper_robot)
    kinematics.update(*_state(paper_robot, rng))
    model, data = kinematics.model, kinematics.data
    jv = paper_robot.joint_v_indices
    jacobians = np.stack(
        [
            pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:, jv]
            for f in paper_robot.link_frame_ids
        ]
    )
    starts, _ = kinematics.link_axes()
    links = rng.integers(0, paper_robot.n_links, 40)
    points = starts[links] + rng.standard_normal((40, 3)) * 0.1
    forces = rng.standard_normal((40, 3))
    expected = link_wrench_torque(jacobians, starts, links, points, forces)
    assert np.allclose(kinematics.point_forces_torque(links, points, forces), expected, atol=1e-12)
    fixed = links.copy()
    fixed.flags.writeable = False  # a read-only link set is cached: same result, twice
    for _ in range(2):
        torque = kinematics.point_forces_torque(fixed, points, forces)
        assert np.allclose(torque, expected, atol=1e-12)
    assert np.allclose(
        kinematics.point_forces_torque(links[:3], points[:3], forces[:3]),
        (link_wrench_torque(jacobians, starts, links[:3], points[:3], forces[:3])),
        atol=1e-12,
    ), "a different link set reused the cached selection"


def test_cross_rows_is_np_cross(rng: np.random.Generator) -> None:
    a, b = rng.standard_normal((2, 50, 3))
    assert np.array_equal(cross_rows(a, b), np.cross(a, b))
