"""The scenario metrics of ``metrics.json``, computed from a run's log.

Key names and units are fixed (SI); a metric that does not apply to a run is ``None``:

    contact_transitions          make + break events on the impedance links over the run
    peak_normal_force_N          largest (unfiltered) normal force on the force link
    peak_normal_force_any_link_N largest (unfiltered) normal force on any link
    force_link_first_contact_s   first time the force link touches anything (None: never)
    force_link_final_mean_N      the force link's mean normal force over the run's last 2 s
                                 (has it settled, wherever the contact began)
    force_phases                 per F_d phase: t0, t1, target_N, and mean_N, rmse_N of the
                                 force link's normal force over the phase's last 5 s
    ee_position_rmse_m           tip position error against its reference, tracking phase
    ee_velocity_rmse_mps         tip velocity error against its reference, tracking phase
                                 (reference: see MetricsSpec.tracking_joints)
    object_position_error_final_m, object_position_error_max_m    carrying phase
    grip_contact_fraction        share of samples after the grip with >= 2 links on the object
    min_obstacle_distance_m      smallest link-obstacle distance (named obstacles)
    min_self_distance_m          smallest distance between non-adjacent links
    max_penetration_m            deepest contact penetration
    base_attitude_max_deg        largest base rotation from its initial attitude
    wall_time_s, realtime_factor

The force link's "unfiltered" force is the contact model's normal force on that link (what
the paper plots in Figs. 11, 12, 19, 20), not the noisy sensor reading the controller sees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from hrsm.model.world import World

__all__ = [
    "METRIC_KEYS",
    "ForcePhase",
    "MetricsSpec",
    "compute_metrics",
    "contact_transitions",
    "moving_average",
    "pair_distances",
]

#: The keys of :func:`compute_metrics`, in order (module docstring).
METRIC_KEYS = (
    "contact_transitions",
    "peak_normal_force_N",
    "peak_normal_force_any_link_N",
    "force_link_first_contact_s",
    "force_link_final_mean_N",
    "force_phases",
    "ee_position_rmse_m",
    "ee_velocity_rmse_mps",
    "object_position_error_final_m",
    "object_position_error_max_m",
    "grip_contact_fraction",
    "min_obstacle_distance_m",
    "min_self_distance_m",
    "max_penetration_m",
    "base_attitude_max_deg",
    "wall_time_s",
    "realtime_factor",
)


@dataclass(frozen=True)
class ForcePhase:
    """A phase of constant desired force: F_d = ``target`` [N] for t in [t0, t1) [s]."""

    t0: float
    t1: float
    target: float


@dataclass(frozen=True)
class MetricsSpec:
    """What the metrics of a scenario refer to.

    Attributes:
        impedance_links: Links whose contact make/break events are counted.
        force_link: The link carrying the force sensor.
        force_phases: The F_d schedule.
        tracking_interval: [t0, t1] of the end-effector tracking phase, or None.
        tracking_joints: The joints whose planned motion the tip should follow (scenario 1:
            the second segment, 16-24). The tip's reference is the forward kinematics of the
            measured angles of the other joints with the planned angles of these, so a
            segment is judged on its own tracking, not on where the segment it rides on
            stopped against the truss. None: the planned angles of every joint.
        carrying_interval: [t0, t1] of the object-carrying phase, or None.
        grip_start: Time from which the object must be held [s], or None.
        obstacles: Names of the obstacles whose distance is reported (empty: none).
        distance_stride: Log samples between distance evaluations (distances are computed
            offline from the logged configurations).
    """

    impedance_links: tuple[int, ...]
    force_link: int
    force_phases: tuple[ForcePhase, ...] = ()
    tracking_interval: tuple[float, float] | None = None
    tracking_joints: tuple[int, ...] | None = None
    carrying_interval: tuple[float, float] | None = None
    grip_start: float | None = None
    obstacles: tuple[str, ...] = field(default=())
    distance_stride: int = 10


def contact_transitions(in_contact: np.ndarray, links: Sequence[int]) -> int:
    """Make + break events of the given links (1-based) in a (T, n_links) boolean log."""
    if in_contact.size == 0:
        return 0
    columns = in_contact[:, np.asarray(links, dtype=int) - 1].astype(np.int8)
    return int(np.abs(np.diff(columns, axis=0)).sum())


def moving_average(signal: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (edges use the available samples).

    A window longer than the signal is cut to its length (a run of a few samples).
    """
    window = max(1, min(int(window), len(signal)))
    kernel = np.ones(window)
    total = np.convolve(signal, kernel, mode="same")
    count = np.convolve(np.ones_like(signal), kernel, mode="same")
    return total / count


def pair_distances(
    world: World, q_log: np.ndarray, stride: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance of every collision pair at every ``stride``-th logged configuration.

    Returns:
        (sample indices (S,), distances (S, n_pairs) [m]).
    """
    indices = np.arange(0, q_log.shape[0], max(1, stride))
    model, data = world.model, world.data
    geometry_model, geometry_data = world.geometry_model, world.geometry_data
    distances = np.empty((indices.size, len(geometry_model.collisionPairs)))
    for row, index in enumerate(indices):
        pin.computeDistances(model, data, geometry_model, geometry_data, q_log[index])
        distances[row] = [r.min_distance for r in geometry_data.distanceResults]
    return indices, distances


def _window(time: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (time >= t0 - 1e-9) & (time <= t1 + 1e-9)


def _tip_states(
    world: World, q_log: np.ndarray, v_log: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    robot = world.robot
    model, data = robot.model, robot.data
    positions = np.empty((rows.size, 3))
    velocities = np.empty((rows.size, 3))
    for k, row in enumerate(rows):
        q = q_log[row, : robot.nq]
        v = v_log[row, : robot.nv]
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacement(model, data, robot.tip_frame_id)
        positions[k] = data.oMf[robot.tip_frame_id].translation
        velocities[k] = pin.getFrameVelocity(
            model, data, robot.tip_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).linear
    return positions, velocities


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else float("nan")


def compute_metrics(
    world: World, log: dict[str, np.ndarray], info: dict[str, Any], spec: MetricsSpec
) -> dict[str, Any]:
    """All metrics of a run (see the module docstring for keys and units)."""
    time = log["time"]
    metrics: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    if "link_in_contact" in log:
        metrics["contact_transitions"] = contact_transitions(
            log["link_in_contact"], spec.impedance_links
        )
        force = log["link_normal_force"][:, spec.force_link - 1]
        metrics["peak_normal_force_N"] = float(force.max()) if force.size else 0.0
        every = log["link_normal_force"]
        metrics["peak_normal_force_any_link_N"] = float(every.max()) if every.size else 0.0
        touching = np.flatnonzero(log["link_in_contact"][:, spec.force_link - 1])
        metrics["force_link_first_contact_s"] = float(time[touching[0]]) if touching.size else None
        last = _window(time, float(time[-1]) - 2.0, float(time[-1]))
        metrics["force_link_final_mean_N"] = float(force[last].mean()) if last.any() else None
        phases = []
        for phase in spec.force_phases:
            end = min(phase.t1, float(time[-1]))
            if phase.t0 >= end:  # the run stopped before this phase began (or as it began:
                continue  # a phase's one sample at the run's last instant is not a phase)
            start = max(phase.t0, end - 5.0)
            window = _window(time, start, end)
            values = force[window]
            phases.append(
                {
                    "t0": phase.t0,
                    "t1": end,  # the simulated part of the phase (a short run ends early)
                    "target_N": phase.target,
                    "mean_N": float(values.mean()) if values.size else None,
                    "rmse_N": _rms(values - phase.target) if values.size else None,
                }
            )
        metrics["force_phases"] = phases
        metrics["max_penetration_m"] = float(log["max_penetration"].max())
    if spec.tracking_interval is not None and "ctrl_reference_q" in log:
        rows = np.flatnonzero(_window(time, *spec.tracking_interval))
        if rows.size:
            actual_p, actual_v = _tip_states(world, log["q"], log["v"], rows)
            reference_q = log["q"].copy()
            reference_v = log["v"].copy()
            joints = (
                np.arange(world.n_links)
                if spec.tracking_joints is None
                else np.asarray(spec.tracking_joints, dtype=int) - 1
            )
            joint_q = world.robot.joint_q_indices[joints]
            joint_v = world.robot.joint_v_indices[joints]
            reference_q[:, joint_q] = log["ctrl_reference_q"][:, joints]
            reference_v[:, joint_v] = log["ctrl_reference_v"][:, joints]
            desired_p, desired_v = _tip_states(world, reference_q, reference_v, rows)
            metrics["ee_position_rmse_m"] = _rms(np.linalg.norm(actual_p - desired_p, axis=1))
            metrics["ee_velocity_rmse_mps"] = _rms(np.linalg.norm(actual_v - desired_v, axis=1))
    if (
        spec.carrying_interval is not None
        and "ctrl_object_reference" in log
        and "object_pose" in log
    ):
        rows = _window(time, *spec.carrying_interval)
        if rows.any():
            error = np.linalg.norm(
                log["object_pose"][rows, :3] - log["ctrl_object_reference"][rows], axis=1
            )
            metrics["object_position_error_final_m"] = float(error[-1])
            metrics["object_position_error_max_m"] = float(error.max())
    if spec.grip_start is not None and "link_object_contact" in log:
        rows = time >= spec.grip_start
        if rows.any():
            held = log["link_object_contact"][rows].sum(axis=1) >= 2
            metrics["grip_contact_fraction"] = float(held.mean())
    indices, distances = pair_distances(world, log["q"], spec.distance_stride)
    del indices
    pairs = world.pairs
    names = [c.name for c in world.obstacles]
    if spec.obstacles:
        chosen = [
            pair_index
            for pair_index in pairs.link_obstacle
            if names[_obstacle_of(world, pair_index)] in spec.obstacles
        ]
        if chosen:
            metrics["min_obstacle_distance_m"] = float(distances[:, chosen].min())
    if pairs.link_link.size:
        metrics["min_self_distance_m"] = float(distances[:, pairs.link_link].min())
    if "base_quaternion" in log:
        quaternions = log["base_quaternion"]
        dots = np.clip(np.abs(quaternions @ quaternions[0]), 0.0, 1.0)
        metrics["base_attitude_max_deg"] = float(np.degrees(2.0 * np.arccos(dots)).max())
    metrics["wall_time_s"] = info.get("wall_time_s")
    metrics["realtime_factor"] = info.get("realtime_factor")
    return metrics


def _obstacle_of(world: World, pair_index: int) -> int:
    pair = world.geometry_model.collisionPairs[int(pair_index)]
    return world.obstacle_geometry_ids.index(pair.second)
