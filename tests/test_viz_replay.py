"""Replay frames: one arrow per active contact, placements, colours, the animation, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from test_viz_runs import GRIP_FORCE, WRAP_LINKS, make_wrapped_run

import hrsm.control
import hrsm.sim
from hrsm.errors import HrsmError, InvalidParameterError
from hrsm.model import Robot
from hrsm.model.world import World
from hrsm.params import paper_arm
from hrsm.viz import Replay, ReplayError, load_replay
from hrsm.viz.replay import LONGEST_ARROW, select_samples
from hrsm.viz.scene import (
    CONTACT_COLOR,
    LINK_COLOR,
    ROOT,
    ContactFrame,
    Scene,
    arrow_path,
    link_mesh_path,
    link_path,
    pack_set_transform,
    pack_set_transforms,
)
from hrsm.viz.server import pack_batch, unpack_batch


@pytest.fixture(scope="module")
def static_replay(tmp_path_factory: pytest.TempPathFactory) -> Replay:
    return load_replay(make_wrapped_run(tmp_path_factory.mktemp("static") / "run", duration=1.0))


@pytest.fixture(scope="module")
def busy_replay(tmp_path_factory: pytest.TempPathFactory) -> Replay:
    folder = tmp_path_factory.mktemp("busy") / "run"
    return load_replay(make_wrapped_run(folder, duration=4.0, log_dt=0.005, moving=True))


@pytest.mark.parametrize("name", ["static_replay", "busy_replay"])
def test_one_arrow_per_active_contact(name: str, request: pytest.FixtureRequest) -> None:
    replay: Replay = request.getfixturevalue(name)
    flags = replay.record.log["link_in_contact"]
    frames = replay.frames
    for frame, sample in enumerate(frames.samples):
        touching = np.flatnonzero(flags[sample]) + 1
        expected = [arrow_path(int(link)) for link in touching]
        assert frames.shown_arrows(frame) == expected, f"frame {frame} (sample {sample})"
        assert len(frames.shown_arrows(frame)) == frames.active_contacts[frame]
    counts = frames.active_contacts
    if name == "static_replay":
        assert np.all(counts == len(WRAP_LINKS))
    else:  # contacts come and go
        assert counts.max() == len(WRAP_LINKS) and counts.min() < counts.max()


def test_links_in_contact_are_recoloured(busy_replay: Replay) -> None:
    flags = busy_replay.record.log["link_in_contact"]
    frames = busy_replay.frames
    for link in range(1, 25):
        colors = frames.colors[link_mesh_path(link)]
        touching = flags[frames.samples, link - 1]
        np.testing.assert_allclose(colors[touching], np.tile(CONTACT_COLOR, (touching.sum(), 1)))
        np.testing.assert_allclose(colors[~touching], np.tile(LINK_COLOR, ((~touching).sum(), 1)))


def test_link_placements_are_the_robots_capsules(busy_replay: Replay) -> None:
    """Differential check: the scene's capsule placements vs the Robot's own geometry update."""
    world = busy_replay.world
    robot = Robot.from_params(world.robot.arm, world.robot.base_motion)
    q = busy_replay.record.log["q"]
    frames = busy_replay.frames
    for frame in (0, frames.n_frames // 2, frames.n_frames - 1):
        robot.update(q[frames.samples[frame], : world.arm_nq])
        for link in range(1, 25):
            np.testing.assert_allclose(
                frames.transforms[link_path(link)][frame],
                robot.geometry_data.oMg[link - 1].homogeneous,
                atol=1e-12,
                err_msg=f"wrong placement of link {link} in frame {frame}",
            )
        base = robot.data.oMf[robot.base_frame_id].homogeneous
        np.testing.assert_allclose(frames.transforms["base"][frame], base, atol=1e-12)
        object_pose = busy_replay.record.log["q"][frames.samples[frame], world.object_q_slice]
        np.testing.assert_allclose(
            frames.transforms["object"][frame], pin.XYZQUATToSE3(object_pose).homogeneous
        )


def test_arrows_start_at_the_contact_and_follow_the_force(static_replay: Replay) -> None:
    log = static_replay.record.log
    frames = static_replay.frames
    sample = frames.samples[0]
    forces = log["link_contact_force"][sample]
    largest = float(np.linalg.norm(log["link_contact_force"][frames.samples], axis=2).max())
    assert frames.force_scale == pytest.approx(LONGEST_ARROW / largest)  # the longest arrow
    for link in WRAP_LINKS:
        path = arrow_path(link)
        group = frames.transforms[path][0]
        np.testing.assert_allclose(group[:3, 3], log["link_contact_point"][sample, link - 1])
        force = forces[link - 1]
        np.testing.assert_allclose(group[:3, 1], force / np.linalg.norm(force), atol=1e-12)
        length = frames.transforms[f"{path}/shaft"][0][1, 1]
        assert length == pytest.approx(frames.force_scale * np.linalg.norm(force))
        np.testing.assert_allclose(frames.transforms[f"{path}/head"][0][:3, 3], [0, length, 0])
    assert GRIP_FORCE * 0.8 <= largest <= GRIP_FORCE * 1.2


def test_animation_command_holds_the_frames(busy_replay: Replay) -> None:
    command = busy_replay.animation_command()
    decoded = umsgpack.unpackb(command.data)
    assert decoded["type"] == "set_animation" and decoded["options"]["play"] is True
    clips = {animation["path"]: animation["clip"] for animation in decoded["animations"]}
    frames = busy_replay.frames
    times = frames.times - frames.times[0]
    tracks = {track["name"]: track for track in clips[f"{ROOT}/{link_path(20)}"]["tracks"]}
    track_times = np.frombuffer(tracks[".position"]["times"].data, dtype="<f4")
    np.testing.assert_allclose(track_times, times, rtol=1e-6)
    assert track_times[-1] == pytest.approx(busy_replay.duration, rel=1e-6)
    positions = np.frombuffer(tracks[".position"]["values"].data, dtype="<f4").reshape(-1, 3)
    np.testing.assert_allclose(positions, frames.transforms[link_path(20)][:, :3, 3], atol=1e-5)
    quaternions = np.frombuffer(tracks[".quaternion"]["values"].data, dtype="<f4").reshape(-1, 4)
    agree = np.sum(quaternions[1:] * quaternions[:-1], axis=1)
    assert np.all(agree > 0.0), "consecutive quaternions must not flip sign (slerp the short way)"
    for frame in (0, frames.n_frames // 3, frames.n_frames - 1):
        rotation = pin.Quaternion(quaternions[frame].astype(float)).normalized().matrix()
        np.testing.assert_allclose(
            rotation, frames.transforms[link_path(20)][frame, :3, :3], atol=1e-5
        )
    visible = {t["name"]: t for t in clips[f"{ROOT}/{arrow_path(9)}"]["tracks"]}[".visible"]
    assert all(isinstance(value, bool) for value in visible["values"])
    keys = np.frombuffer(visible["times"].data, dtype="<f4")
    assert keys[0] == 0.0 and len(keys) < frames.n_frames  # keys only where it changes
    color = {t["name"]: t for t in clips[f"{ROOT}/{link_mesh_path(9)}"]["tracks"]}
    assert color[".material.color"]["interpolation"] == 2300  # THREE.InterpolateDiscrete


def test_setup_shows_the_first_frame(busy_replay: Replay) -> None:
    commands = busy_replay.setup_commands()
    types = {command.type for command in commands}
    assert types == {"set_object", "set_transform", "set_property"}
    transforms = {c.path: umsgpack.unpackb(c.data) for c in commands if c.type == "set_transform"}
    matrix = np.reshape(transforms[f"{ROOT}/{link_path(24)}"]["matrix"], (4, 4)).T
    np.testing.assert_allclose(matrix, busy_replay.frames.transforms[link_path(24)][0], atol=1e-6)
    assert busy_replay.commands()[-1].type == "set_animation"


def test_run_without_contact_channels(tmp_path: Path) -> None:
    """A real free-motion run of the simulator (no contact model): no arrows, orange links."""
    robot = Robot.from_params(paper_arm(2), "attitude")
    world = World(robot)
    q0 = world.initial_configuration(robot.neutral())
    v0 = np.zeros(world.nv)
    v0[robot.joint_v_indices] = 0.2
    config = hrsm.sim.SimulationConfig(log_dt=0.005)
    simulator = hrsm.sim.Simulator(world, hrsm.control.ZeroTorqueController(24), config)
    simulator.run(q0, v0, 0.1, out_dir=tmp_path / "run", progress=False)
    replay = load_replay(tmp_path / "run", frame_rate=100.0)
    frames = replay.frames
    assert frames.n_frames == 11
    assert not any(frames.shown_arrows(frame) for frame in range(frames.n_frames))
    assert np.all(frames.colors[link_mesh_path(1)] == LINK_COLOR)
    moved = frames.transforms[link_path(24)][-1] - frames.transforms[link_path(24)][0]
    assert np.abs(moved).max() > 1e-4
    assert "base" in frames.transforms  # the attitude-free base is animated


def test_select_samples() -> None:
    time = np.arange(30001) * 1e-3  # 30 s logged at 1 kHz
    samples = select_samples(time, 30.0)
    assert samples.size == 901 and samples[0] == 0 and samples[-1] == 30000
    np.testing.assert_allclose(np.diff(time[samples]), 1.0 / 30.0, atol=1e-3)
    coarse = np.arange(11) * 0.1  # logged slower than the frame rate: every sample
    np.testing.assert_array_equal(select_samples(coarse, 30.0), np.arange(11))
    with pytest.raises(InvalidParameterError, match="frame_rate"):
        select_samples(time, 0.0)


def test_fast_transform_packing_matches_msgpack() -> None:
    rng = np.random.default_rng(7)
    matrix = np.eye(4)
    matrix[:3, :3] = pin.Quaternion(rng.normal(size=4)).normalized().matrix()
    matrix[:3, 3] = rng.normal(size=3)
    decoded = umsgpack.unpackb(pack_set_transform("/meshcat/hrsm/arm/link_03", matrix))
    assert decoded["type"] == "set_transform" and decoded["path"] == "/meshcat/hrsm/arm/link_03"
    np.testing.assert_allclose(decoded["matrix"], matrix.T.ravel(), rtol=1e-6, atol=1e-7)
    many = pack_set_transforms(["/a", "/b"], np.stack([matrix, np.eye(4)]))
    assert many[0] == pack_set_transform("/a", matrix)
    assert umsgpack.unpackb(many[1])["matrix"] == list(np.eye(4).ravel())


def test_batch_roundtrip(static_replay: Replay) -> None:
    commands = static_replay.commands()
    assert unpack_batch(pack_batch(commands)) == commands


def test_contacts_are_read_from_mappings_and_objects(static_replay: Replay) -> None:
    n = 24
    flags = np.zeros(n, dtype=bool)
    flags[[4, 7]] = True
    points = np.zeros((n, 3))
    forces = np.zeros((n, 3))
    forces[[4, 7], 1] = 5.0

    class Evaluation:
        link_in_contact = flags
        link_contact_point = points
        link_contact_force = forces

    scene = Scene(static_replay.world)
    q = static_replay.record.log["q"][0]
    from_mapping = scene.pose(q, {"link_contact_point": points, "link_contact_force": forces})
    from_object = scene.pose(q, Evaluation())
    expected = [arrow_path(5), arrow_path(8)]
    assert from_mapping.shown_arrows() == from_object.shown_arrows() == expected
    flags_only = scene.pose(q, ContactFrame(flags))  # no points: recolour, no arrows
    assert flags_only.shown_arrows() == []
    assert flags_only.colors[link_mesh_path(5)] == CONTACT_COLOR


def test_folder_without_log_is_a_clear_error(tmp_path: Path) -> None:
    folder = tmp_path / "empty"
    folder.mkdir()
    with pytest.raises(HrsmError, match=r"has no log\.npz: not a finished or saved run"):
        load_replay(folder)
    with pytest.raises(HrsmError, match="does not exist"):
        load_replay(tmp_path / "missing")


def test_malformed_runs_name_what_is_wrong(tmp_path: Path) -> None:
    folder = make_wrapped_run(tmp_path / "run", duration=0.05)
    record = hrsm.sim.load_run(folder)
    info = dict(record.info)
    del info["arm"]
    hrsm.sim.RunRecord.save(tmp_path / "no_arm", record.log, info)
    with pytest.raises(ReplayError, match=r"run\.json has no key 'arm'"):
        load_replay(tmp_path / "no_arm")
    log = dict(record.log)
    log["q"] = log["q"][:, :5]
    hrsm.sim.RunRecord.save(tmp_path / "bad_q", log, record.info)
    with pytest.raises(ReplayError, match=r"'q' has shape \(6, 5\), expected \(T, 24\)"):
        load_replay(tmp_path / "bad_q")
    log = {name: array for name, array in record.log.items() if name != "time"}
    hrsm.sim.RunRecord.save(tmp_path / "no_time", log, record.info)
    with pytest.raises(ReplayError, match=r"log\.npz has no 'time' channel"):
        load_replay(tmp_path / "no_time")


def test_rotation_to_quaternion_matches_pinocchio(rng: np.random.Generator) -> None:
    """The vectorised conversion vs Pinocchio's, on random and half-turn rotations."""
    from hrsm.viz.replay import _quaternions  # the animation's only conversion

    rotations = [pin.Quaternion(rng.normal(size=4)).normalized().matrix() for _ in range(200)]
    for axis in np.eye(3):  # half turns: trace = -1, the w-branch would divide by ~0
        rotations.append(pin.AngleAxis(np.pi, axis).matrix())
    quaternions = _quaternions(np.asarray(rotations))
    for rotation, quaternion in zip(rotations, quaternions, strict=True):
        expected = pin.Quaternion(rotation).coeffs()  # [x, y, z, w]
        assert min(np.abs(quaternion - expected).max(), np.abs(quaternion + expected).max()) < 1e-12
