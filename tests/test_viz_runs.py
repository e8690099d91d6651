"""Synthetic run folders for the viewer tests: the scenario-1 arm wrapped around a cylinder.

Joints 6-14 of scenario 1 all turn about z (Table 1); at 0.6 rad each, links 5-14 are chords
of one circle (link 5 ends at joint 6, which turns by the same 0.6 rad). A cylinder on that
circle's axis, of radius (chord distance - capsule radius), touches all ten. Contact points and
forces are written as the simulator logs them: one aggregated contact per link, world frame,
zero where there is none.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pinocchio as pin

from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.params import paper_arm
from hrsm.sim.log import RunRecord

WRAP_LINKS = range(5, 15)  # links 5..14 touch the cylinder when wrapped
WRAP_ANGLE = 0.6  # [rad] per joint
GRIP_FORCE = 10.0  # [N] per contact


def _wrapped_angles(n_links: int, angle: float) -> np.ndarray:
    theta = np.zeros(n_links)
    theta[5:14] = angle  # joints 6..14
    return theta


def _truss(robot: Robot) -> Cylinder:
    """The cylinder the wrapped arm's links 6-14 touch."""
    q = robot.configuration(_wrapped_angles(robot.n_links, WRAP_ANGLE))
    robot.update(q)
    joints = [robot.data.oMi[robot.model.getJointId(f"joint_{j}")].translation for j in (6, 10, 14)]
    # circumcentre of three joints (the arc lies in a plane z = const)
    (ax, ay, _), (bx, by, _), (cx, cy, _) = joints
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    ux = (
        (ax**2 + ay**2) * (by - cy) + (bx**2 + by**2) * (cy - ay) + (cx**2 + cy**2) * (ay - by)
    ) / d
    uy = (
        (ax**2 + ay**2) * (cx - bx) + (bx**2 + by**2) * (ax - cx) + (cx**2 + cy**2) * (bx - ax)
    ) / d
    center = np.array([ux, uy, joints[0][2]])
    chord = robot.geometry_data.oMg[WRAP_LINKS[0] - 1].translation
    radius = float(np.linalg.norm((chord - center)[:2])) - robot.arm.link.capsule_radius
    return Cylinder("truss", radius, 1.0, tuple(center), (0.0, 0.0, 1.0))


def _info(world: World) -> dict:
    robot = world.robot
    return {
        "arm": asdict(robot.arm),
        "base_motion": robot.base_motion.value,
        "obstacles": [asdict(c) for c in world.obstacles],
        "free_object": asdict(world.free_object) if world.free_object else None,
        "layout": {
            "arm_nq": world.arm_nq,
            "arm_nv": world.arm_nv,
            "object_q": [world.object_q_slice.start, world.object_q_slice.stop],
            "object_v": [world.object_v_slice.start, world.object_v_slice.stop],
        },
        "status": "completed",
    }


def make_wrapped_run(
    folder: Path,
    duration: float = 1.0,
    log_dt: float = 0.01,
    moving: bool = False,
    with_contacts: bool = True,
) -> Path:
    """Write a run folder of the wrapped arm.

    Args:
        folder: Where to write ``log.npz`` and ``run.json``.
        duration: Simulated time [s].
        log_dt: Log period [s].
        moving: Static wrap (False), or a busy run (True): attitude-free base that rocks, the
            wrap angle breathing so contacts come and go, a drifting free object.
        with_contacts: Write the contact channels (False: as the simulator logs free motion).
    """
    arm = paper_arm(1)
    truss = _truss(Robot.from_params(arm, "fixed"))
    robot = Robot.from_params(arm, "attitude" if moving else "fixed")
    free_object = None
    if moving:
        free_object = FreeObject(Cylinder("target", 0.2, 0.8, (1.5, 3.0, 0.5), (1, 0, 0)), 100.0)
    world = World(robot, [truss], free_object)
    times = np.arange(round(duration / log_dt) + 1) * log_dt
    n = robot.n_links
    log: dict[str, list] = {
        "time": [],
        "q": [],
        "link_in_contact": [],
        "link_contact_point": [],
        "link_contact_force": [],
        "link_normal_force": [],
    }
    axis_point, radius = np.asarray(truss.center), truss.radius
    for t in times:
        angle = WRAP_ANGLE * (1.0 - 0.05 * (1.0 - math.cos(2.0 * t))) if moving else WRAP_ANGLE
        theta = _wrapped_angles(n, angle)
        if moving:
            theta[16:] = 0.4 * math.sin(1.3 * t)
            rocking = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, 0.02 * math.sin(t)))
            arm_q = robot.configuration(theta, rocking.coeffs())
        else:
            arm_q = robot.configuration(theta)
        q = world.initial_configuration(arm_q)
        if moving:
            q[world.object_q_slice.start] += 0.05 * t
        robot.update(arm_q)
        flags = np.zeros(n, dtype=bool)
        points = np.zeros((n, 3))
        forces = np.zeros((n, 3))
        for link in range(1, n + 1):
            placement = robot.geometry_data.oMg[link - 1]
            # closest point of the capsule axis to the cylinder axis (vertical): sample the chord
            ends = placement.translation + np.outer(
                np.linspace(-0.1, 0.1, 41), placement.rotation[:, 2]
            )
            radial = ends[:, :2] - axis_point[:2]
            index = int(np.argmin(np.linalg.norm(radial, axis=1)))
            gap = float(np.linalg.norm(radial[index])) - radius - robot.arm.link.capsule_radius
            if abs(ends[index, 2] - axis_point[2]) < 0.5 * truss.length and gap < 1e-6:
                normal = np.append(radial[index] / np.linalg.norm(radial[index]), 0.0)
                flags[link - 1] = True
                points[link - 1] = np.append(axis_point[:2], ends[index, 2]) + radius * normal
                forces[link - 1] = GRIP_FORCE * (1.0 + 0.2 * math.sin(3.0 * t + link)) * normal
        log["time"].append(t)
        log["q"].append(q)
        log["link_in_contact"].append(flags)
        log["link_contact_point"].append(points)
        log["link_contact_force"].append(forces)
        log["link_normal_force"].append(np.linalg.norm(forces, axis=1))
    arrays = {name: np.asarray(values) for name, values in log.items()}
    if not with_contacts:
        arrays = {name: arrays[name] for name in ("time", "q")}
    return RunRecord.save(folder, arrays, _info(world))


def test_wrapped_run_touches_links_5_to_14(tmp_path: Path) -> None:
    from hrsm.sim import load_run

    record = load_run(make_wrapped_run(tmp_path / "run", duration=0.1))
    in_contact = record.log["link_in_contact"]
    assert in_contact.shape == (11, 24)
    touching = np.flatnonzero(in_contact[0]) + 1
    assert touching.tolist() == list(WRAP_LINKS), f"wrapped links in contact: {touching}"
    forces = np.linalg.norm(record.log["link_contact_force"][0], axis=1)
    assert np.all(forces[in_contact[0]] > 0.0) and np.all(forces[~in_contact[0]] == 0.0)
