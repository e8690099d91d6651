"""The paper's figures and the Markdown reports, on a synthetic 24-link run.

The run's ``info`` comes from a real 0.05 s simulation (scenario 2's arm on an attitude base,
one obstacle, the free object, a force sensor on link 24), so ``world_from_run_info`` and the
report see a genuine ``run.json``; the channels are then replaced by 500 synthetic samples
(5 s at 10 ms) that exercise every figure.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib import image

from hrsm.analysis.figures import (
    CAPTION_WITH,
    CAPTION_WITHOUT,
    FIGURE_KINDS,
    make_comparison_figures,
    make_figures,
    tip_tracking,
)
from hrsm.analysis.metrics import ForcePhase, MetricsSpec, compute_metrics
from hrsm.analysis.report import write_comparison, write_report
from hrsm.control import ZeroTorqueController
from hrsm.errors import InvalidParameterError
from hrsm.model import Cylinder, FreeObject, Robot, World
from hrsm.sim import ForceSensorConfig, SimulationConfig, Simulator
from hrsm.sim.log import RunRecord

N_SAMPLES = 500
DT_LOG = 0.01
SPEC = MetricsSpec(
    impedance_links=tuple(range(14, 25)),
    force_link=24,
    force_phases=(ForcePhase(1.5, 3.0, 5.0), ForcePhase(3.0, 5.0, 10.0)),
    tracking_interval=(1.0, 5.0),
    carrying_interval=(3.0, 5.0),
    grip_start=2.0,
    obstacles=("truss",),
    distance_stride=25,
)
ALL_FIGURES = {kind.name for kind in FIGURE_KINDS}


@pytest.fixture(scope="module")
def simulated() -> tuple[World, dict]:
    truss = Cylinder("truss", radius=0.15, length=2.0, center=(3.0, 1.0, 0.0))
    target = Cylinder("object", radius=0.3, length=0.6, center=(2.0, 3.0, 0.0))
    world = World(Robot.paper(2, "attitude"), [truss], FreeObject(target, mass=100.0))
    config = SimulationConfig(sensors=(ForceSensorConfig(24, noise_std=0.5),))
    q0 = world.initial_configuration(world.robot.neutral())
    result = Simulator(
        world,
        ZeroTorqueController(24),
        config,
        description={"name": "synthetic", "description": "A synthetic grasp for the tests."},
    ).run(q0, duration=0.05, progress=False)
    return world, result.info


def _synthetic_log(world: World, seed: int, impedance: bool) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    robot = world.robot
    time = np.arange(N_SAMPLES) * DT_LOG
    n = robot.n_links
    # Joints 14-24 bend with a smooth reference; the arm lags it a little.
    reference_v = np.zeros((N_SAMPLES, n))
    reference_v[:, 13:] = 0.05 * np.sin(0.8 * time)[:, None] * np.linspace(0.5, 1.0, 11)
    reference_q = np.cumsum(reference_v, axis=0) * DT_LOG
    q = np.tile(world.initial_configuration(robot.neutral()), (N_SAMPLES, 1))
    v = np.zeros((N_SAMPLES, world.nv))
    lag = 0.02 if impedance else 0.08
    q[:, robot.joint_q_indices] = reference_q * (1.0 - lag)
    v[:, robot.joint_v_indices] = reference_v * (1.0 - lag)
    angle = 0.01 * np.sin(time)
    q[:, :4] = np.column_stack(
        [np.sin(angle / 2), np.zeros_like(angle), 0 * angle, np.cos(angle / 2)]
    )
    in_contact = np.zeros((N_SAMPLES, n), dtype=bool)
    chatter = rng.random((N_SAMPLES, 11)) < (0.05 if impedance else 0.4)
    in_contact[150:, 13:] = True
    in_contact[150:, 13:] ^= chatter[150:]
    object_contact = in_contact.copy()
    object_contact[:, :18] = False
    desired = np.where(time >= 3.0, 10.0, np.where(time >= 1.5, 5.0, 0.0))
    normal = np.where(in_contact, 1.0, 0.0) * (desired[:, None] + rng.normal(0, 1, (N_SAMPLES, n)))
    normal[rng.random(N_SAMPLES) < (0.0 if impedance else 0.02), 23] = 700.0
    normal = np.clip(normal, 0.0, None)
    object_pose = np.tile([2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0], (N_SAMPLES, 1))
    object_pose[:, 0] += 0.02 * np.clip(time - 3.0, 0.0, None)
    object_reference = np.zeros((N_SAMPLES, 3))
    object_reference[time >= 3.0] = object_pose[time >= 3.0, :3] + [0.01, -0.005, 0.0]
    wrench = rng.normal(0.0, 2.0, (N_SAMPLES, 6))
    return {
        "time": time,
        "q": q,
        "v": v,
        "sensor_forces": normal[:, 23:24] + rng.normal(0.0, 0.5, (N_SAMPLES, 1)),
        "base_quaternion": q[:, :4],
        "base_rpy": np.column_stack([angle, np.zeros_like(angle), np.zeros_like(angle)]),
        "object_pose": object_pose,
        "object_velocity": np.zeros((N_SAMPLES, 6)),
        "link_in_contact": in_contact,
        "link_object_contact": object_contact,
        "link_normal_force": normal,
        "link_penetration": normal * 1e-5,
        "max_penetration": normal.max(axis=1) * 1e-5,
        "object_contact_wrench": wrench,
        "ctrl_reference_q": reference_q,
        "ctrl_reference_v": reference_v,
        "ctrl_grip_force_desired": desired,
        "ctrl_grip_force_measured": normal[:, 23],
        "ctrl_object_reference": object_reference,
    }


def _assert_png(path) -> None:
    assert path.exists() and path.suffix == ".png", f"{path} was not written"
    pixels = image.imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 200 and pixels.shape[1] > 400, pixels.shape
    assert float(np.var(pixels[..., :3])) > 1e-3, f"{path.name} looks blank"


@pytest.fixture(scope="module")
def rendered(simulated, tmp_path_factory) -> tuple[dict, object, dict]:
    """A saved synthetic run with every figure drawn: (log, run folder, figures)."""
    world, info = simulated
    log = _synthetic_log(world, seed=1, impedance=True)
    run_dir = RunRecord.save(tmp_path_factory.mktemp("run"), log, info)
    return log, run_dir, make_figures(log, info, SPEC, run_dir / "figures")


def test_every_figure_is_written_and_not_blank(rendered) -> None:
    _, run_dir, figures = rendered
    assert list(figures) == [kind.name for kind in FIGURE_KINDS]
    for name, path in figures.items():
        assert path == run_dir / "figures" / f"{name}.png"
        _assert_png(path)


@pytest.mark.parametrize(
    ("removed", "skipped"),
    [
        ("link_in_contact", {"contact_states"}),
        ("link_normal_force", {"normal_force"}),
        ("ctrl_reference_q", {"ee_tracking"}),
        ("ctrl_reference_v", {"ee_tracking", "desired_joint_velocities"}),
        ("object_pose", {"object_position_error"}),
        ("ctrl_object_reference", {"object_position_error"}),
        ("object_contact_wrench", {"object_wrench"}),
        ("base_rpy", {"base_attitude"}),
    ],
)
def test_a_missing_channel_skips_exactly_its_figures(simulated, removed, skipped) -> None:
    world, info = simulated
    log = _synthetic_log(world, seed=2, impedance=False)
    del log[removed]
    kept = {kind.name for kind in FIGURE_KINDS if kind.prepare(log, info, SPEC) is not None}
    assert kept == ALL_FIGURES - skipped


def test_figures_without_their_data_are_not_written(simulated, tmp_path) -> None:
    world, info = simulated
    log = _synthetic_log(world, seed=3, impedance=False)
    for name in ("object_pose", "object_contact_wrench", "base_rpy", "link_normal_force"):
        del log[name]
    log["ctrl_reference_v"] = np.zeros_like(log["ctrl_reference_v"])  # a still reference
    figures = make_figures(log, info, SPEC, tmp_path)
    assert set(figures) == {"contact_states", "ee_tracking"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["contact_states.png", "ee_tracking.png"]
    bare = {name: log[name] for name in ("time", "q", "v")}
    assert make_figures(bare, {}, SPEC, tmp_path / "bare") == {}


def test_an_unset_object_reference_is_no_data(simulated) -> None:
    world, info = simulated
    log = _synthetic_log(world, seed=4, impedance=True)
    kind = next(k for k in FIGURE_KINDS if k.name == "object_position_error")
    error = kind.prepare(log, info, SPEC)["error"]
    assert np.isnan(error[log["time"] < 3.0]).all() and np.isfinite(error[log["time"] >= 3.0]).all()
    log["ctrl_object_reference"] = np.zeros_like(log["ctrl_object_reference"])
    assert kind.prepare(log, info, SPEC) is None


def test_tip_tracking_error_vanishes_on_the_reference(simulated) -> None:
    world, info = simulated
    log = _synthetic_log(world, seed=5, impedance=True)
    log["q"][:, world.robot.joint_q_indices] = log["ctrl_reference_q"]
    log["v"][:, world.robot.joint_v_indices] = log["ctrl_reference_v"]
    tracking = tip_tracking(log, info, max_samples=50)
    assert tracking is not None and tracking.time.size == 50
    np.testing.assert_allclose(tracking.position_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(tracking.velocity_error, 0.0, atol=1e-12)
    assert np.ptp(tracking.position[:, 0]) > 1e-3, "the tip should move with the reference"
    lagging = _synthetic_log(world, seed=5, impedance=False)
    error = tip_tracking(lagging, info, max_samples=50).position_error
    assert np.linalg.norm(error, axis=1).max() > 1e-4, "a lagging arm has a tracking error"


def test_report_lists_metrics_figures_choices_and_notes(simulated, rendered) -> None:
    world, info = simulated
    log, run_dir, figures = rendered
    spec = dataclasses.replace(SPEC, grip_start=None)  # so grip_contact_fraction is None
    metrics = compute_metrics(world, log, info, spec)
    path = write_report(
        run_dir,
        metrics,
        spec,
        figures,
        choices=["Base mass 500 kg (the paper gives none)."],
        notes=["Synthetic run for the tests."],
    )
    text = path.read_text(encoding="utf-8")
    assert path == run_dir / "report.md"
    assert text.startswith("# Run report: synthetic")
    assert "A synthetic grasp for the tests." in text
    for key in metrics:
        if key != "force_phases":
            assert f"| {key} |" in text, f"metric {key} missing from report.md"
    assert "| t0 [s] | t1 [s] | target_N | mean_N | rmse_N |" in text
    assert "| 1.5 | 3 | 5 |" in text
    for name in figures:
        assert f"](figures/{name}.png)" in text
    assert "| grip_contact_fraction | n/a |" in text, "a metric that does not apply reads n/a"
    assert "| grip from | n/a |" in text
    assert "## Modelling choices\n\n- Base mass 500 kg (the paper gives none)." in text
    assert "## Deviations and notes\n\n- Synthetic run for the tests." in text
    assert "| status | completed |" in text


def test_comparison_lays_out_without_and_with_impedance(simulated, tmp_path) -> None:
    world, info = simulated
    without = _synthetic_log(world, seed=7, impedance=False)
    with_ = _synthetic_log(world, seed=8, impedance=True)
    del with_["base_rpy"]  # drawn only when both runs have it
    runs = {"no_impedance": (without, info), "impedance": (with_, info)}
    figures = make_comparison_figures(runs, SPEC, tmp_path / "figures")
    assert set(figures) == ALL_FIGURES - {"base_attitude"}
    for path in figures.values():
        _assert_png(path)
    metrics = {
        "contact_transitions": 120,
        "peak_normal_force_N": 700.0,
        "ee_position_rmse_m": None,
        "force_phases": [{"t0": 1.5, "t1": 10.0, "target_N": 5.0, "mean_N": 4.8, "rmse_N": 1.0}],
    }
    improved = {**metrics, "contact_transitions": 12, "peak_normal_force_N": 14.0}
    claims = [
        ("Fewer contact/separation events with impedance (Fig. 18)", True, "120 -> 12 events"),
        ("Peaks above 650 N without impedance (Fig. 11)", True, "700 N"),
        ("Lower end-effector errors (Figs. 13-14)", None, "not measured"),
    ]
    path = write_comparison(tmp_path, metrics, improved, figures, "Scenario 2", claims)
    text = path.read_text(encoding="utf-8")
    assert path == tmp_path / "comparison.md"
    assert CAPTION_WITHOUT in text and CAPTION_WITH in text
    assert "| contact_transitions | 120 | 12 | 0.1 |" in text
    assert "| ee_position_rmse_m | n/a | n/a | n/a |" in text
    assert "| claim | met | measured evidence |" in text
    assert "| Fewer contact/separation events with impedance (Fig. 18) | yes | 120 -> 12" in text
    assert "| Lower end-effector errors (Figs. 13-14) | n.a. | not measured |" in text
    for name in figures:
        assert f"](figures/{name}_comparison.png)" in text


def test_comparison_needs_two_runs(simulated, tmp_path) -> None:
    world, info = simulated
    log = _synthetic_log(world, seed=9, impedance=True)
    with pytest.raises(InvalidParameterError, match="exactly two runs"):
        make_comparison_figures({"impedance": (log, info)}, SPEC, tmp_path)
    runs = {"paper": (log, info), "qp": (log, info), "impedance": (log, info)}
    with pytest.raises(InvalidParameterError, match="exactly two runs"):
        make_comparison_figures(runs, SPEC, tmp_path)
