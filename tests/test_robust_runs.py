"""Crashes and lost runs (issue 13): every run that starts leaves a usable, honest run folder.

Short runs of the shipped scenario 1 (0.0005-0.1 s simulated), in-process through the CLI's
``app`` where the exit code matters, or in a subprocess where a signal is sent.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hrsm.cli import app
from hrsm.control import ZeroTorqueController
from hrsm.errors import (
    InvalidParameterError,
    InvalidStateError,
    RunFolderError,
    RunInterrupted,
    SimulationDiverged,
)
from hrsm.interface import Command
from hrsm.model import Robot
from hrsm.model.world import World
from hrsm.scenarios import run_scenario
from hrsm.scenarios import runner as runner_module
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.sim import SimulationConfig, Simulator
from hrsm.sim import simulator as simulator_module
from hrsm.sim.log import LogBuffer

SCENARIO1 = packaged_scenario_path("scenario1").read_text()
runner = CliRunner()


def _scenario(tmp_path: Path, name: str, *replacements: tuple[str, str]) -> Path:
    text = SCENARIO1
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


# ------------------------------------------------------------------ short logs (item 2)
@pytest.mark.parametrize("duration", [0.0005, 0.02])
def test_a_run_shorter_than_the_filter_window_writes_its_report(
    tmp_path: Path, duration: float
) -> None:
    out = tmp_path / "short"
    result = runner.invoke(
        app, ["run", "scenario1", "--duration", str(duration), "--quiet", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    for name in ("log.npz", "run.json", "metrics.json", "report.md", "replay.html"):
        assert (out / name).exists(), f"{name} missing"
    with np.load(out / "log.npz", allow_pickle=False) as log:
        assert len(log["time"]) == round(duration / 1e-3) + 1
    assert list((out / "figures").glob("*.png"))


def test_a_divergence_within_50_ms_exits_3_with_its_report(tmp_path: Path) -> None:
    noisy = _scenario(tmp_path, "noisy", ("noise_std = 0.5 ", "noise_std = 1e6 "))
    out = tmp_path / "noisy"
    result = runner.invoke(
        app, ["run", str(noisy), "--duration", "0.1", "--quiet", "--out", str(out)]
    )
    assert result.exit_code == 3, result.output
    assert "diverged" in result.output
    assert _json(out / "metrics.json")["status"] == "diverged"
    assert (out / "report.md").exists() and (out / "replay.html").exists()


# ------------------------------------------------------------------ NaN commands (item 3)
def test_nan_torques_are_a_divergence_that_saves_the_run(tmp_path: Path) -> None:
    wild = _scenario(
        tmp_path,
        "wild",
        ("noise_std = 0.5 ", "bias = 100.0\nnoise_std = 0.5 "),
        ("kp = 15.0 ", "kp = 1e307 "),
    )
    out = tmp_path / "wild"
    result = runner.invoke(
        app, ["run", str(wild), "--duration", "0.1", "--quiet", "--out", str(out)]
    )
    assert result.exit_code == 3, result.output
    assert "non-finite torques" in result.output
    info = _json(out / "run.json")
    assert info["status"] == "diverged" and "non-finite torques" in info["failure_cause"]
    assert (out / "log.npz").exists() and (out / "report.md").exists()


class _NanAfter:
    """Zero torques, then NaN on joint 3 from ``start`` on."""

    def __init__(self, n_links: int, start: float) -> None:
        self.n_links, self.start = n_links, start

    def compute(self, measurement: object) -> Command:
        torques = np.zeros(self.n_links)
        if measurement.time >= self.start:  # type: ignore[attr-defined]
            torques[2] = np.nan
        return Command(joint_torques=torques, base_torque=np.zeros(3))


def _divergence_of(controller_type: type, folder: Path) -> SimulationDiverged:
    """Run scenario 1's arm 0.02 s with ``controller_type(n_links, 0.005)``; its divergence."""
    robot = Robot.paper(1)
    world = World(robot)
    simulator = Simulator(world, controller_type(robot.n_links, 0.005), SimulationConfig())
    with pytest.raises(SimulationDiverged) as caught:
        simulator.run(
            world.initial_configuration(robot.neutral()),
            duration=0.02,
            out_dir=folder,
            progress=False,
        )
    return caught.value


def test_simulator_stops_on_a_nan_command_with_time_and_joint(tmp_path: Path) -> None:
    diverged = _divergence_of(_NanAfter, tmp_path)
    assert diverged.time == pytest.approx(0.005)
    assert "non-finite torques" in diverged.cause and "3" in diverged.cause
    assert _json(tmp_path / "run.json")["status"] == "diverged"
    with np.load(tmp_path / "log.npz") as log:  # every sample before the failed tick
        assert log["time"][-1] == pytest.approx(0.004)


class _RejectsAfter:
    """Zero torques, then an ``InvalidStateError`` from ``start`` on (a state check failing)."""

    def __init__(self, n_links: int, start: float) -> None:
        self.n_links, self.start = n_links, start

    def compute(self, measurement: object) -> Command:
        if measurement.time >= self.start:  # type: ignore[attr-defined]
            raise InvalidStateError("measurement.arm_v", float("nan"), "finite rates")
        return Command(joint_torques=np.zeros(self.n_links), base_torque=np.zeros(3))


def test_a_controller_rejecting_the_state_is_a_divergence_that_saves(tmp_path: Path) -> None:
    diverged = _divergence_of(_RejectsAfter, tmp_path)
    assert diverged.time == pytest.approx(0.005)
    assert "rejected the state" in diverged.cause and "arm_v" in diverged.cause
    assert _json(tmp_path / "run.json")["status"] == "diverged"


# ------------------------------------------------------------------ --out checked first (item 4)
@pytest.mark.parametrize("kind", ["proc", "file", "empty", "foreign"])
def test_a_bad_out_is_refused_before_simulating(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str
) -> None:
    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the simulation started before --out was checked")

    monkeypatch.setattr(Simulator, "run", never)
    target = {"proc": "/proc/hrsm-x", "file": str(tmp_path / "file"), "empty": ""}.get(kind)
    if kind == "file":
        Path(target).write_text("a regular file")
    if kind == "foreign":
        (tmp_path / "mine").mkdir()
        (tmp_path / "mine" / "thesis.tex").write_text("precious")
        target = str(tmp_path / "mine")
    result = runner.invoke(
        app, ["run", "scenario1", "--duration", "20", "--quiet", "--out", target]
    )
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "error" in result.output.lower()
    if kind == "foreign":
        assert "not an hrsm run folder" in result.output
        assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"


# ------------------------------------------------------------------ re-runs (item 5)
def test_a_rerun_replaces_the_folder_as_a_whole(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run_scenario("scenario2", out, duration=0.01, progress=False)
    assert (out / "figures" / "object_wrench.png").exists()
    outcome = run_scenario("scenario1", out, duration=0.01, progress=False)
    assert outcome.path == out
    assert not (out / "figures" / "object_wrench.png").exists(), "a stale scenario-2 figure"
    assert _json(out / "metrics.json")["scenario"] == "scenario1"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "staging left behind"


def test_an_interrupted_rerun_keeps_no_stale_completed_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    assert _json(out / "metrics.json")["status"] == "completed"
    (out / "report.md").write_text("the previous run's report")
    control = Simulator._control

    def interrupt_at_5_ms(self: Simulator, t: float) -> None:
        if t >= 0.005:
            raise KeyboardInterrupt
        control(self, t)

    monkeypatch.setattr(Simulator, "_control", interrupt_at_5_ms)
    with pytest.raises(KeyboardInterrupt) as caught:
        run_scenario("scenario1", out, duration=0.05, progress=False)
    assert Path(caught.value.path) == out  # type: ignore[attr-defined]
    assert _json(out / "run.json")["status"] == "interrupted"
    metrics = _json(out / "metrics.json")
    assert metrics["status"] == "interrupted" and metrics["interrupted_by"] == "SIGINT"
    assert not (out / "report.md").exists(), "the previous run's report.md was kept"
    with np.load(out / "log.npz") as log:  # the samples before the interrupted tick
        assert log["time"][-1] == pytest.approx(0.004)


def test_a_folder_hrsm_did_not_write_is_refused(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(RunFolderError, match="not an hrsm run folder"):
        run_scenario("scenario1", tmp_path, duration=0.01, progress=False, figures=False)
    assert (tmp_path / "notes.txt").read_text() == "keep me"


# ------------------------------------------------------------------ bounded memory (item 6)
@pytest.mark.parametrize("duration", ["1e5", "1e9"])
def test_a_huge_duration_is_refused_naming_the_limit(tmp_path: Path, duration: str) -> None:
    result = runner.invoke(
        app, ["run", "scenario1", "--duration", duration, "--quiet", "--out", str(tmp_path / "x")]
    )
    assert result.exit_code == 2, result.output
    assert "MAX_PHYSICS_STEPS" in result.output and "duration" in result.output
    assert not (tmp_path / "x").exists()


def test_a_log_beyond_the_memory_limit_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(simulator_module, "MAX_LOG_BYTES", 100_000)
    robot = Robot.paper(1)
    world = World(robot)
    simulator = Simulator(world, ZeroTorqueController(robot.n_links), SimulationConfig())
    with pytest.raises(InvalidParameterError, match="MAX_LOG_BYTES"):
        simulator.run(world.initial_configuration(robot.neutral()), duration=1.0, progress=False)


def test_the_log_grows_with_the_samples_taken_not_the_capacity() -> None:
    log = LogBuffer(10**9)  # preallocated, this would ask for 8 GB per scalar channel
    for k in range(3000):
        log.record({"time": float(k), "q": np.full(24, k, dtype=float)})
    arrays = log.arrays()
    assert arrays["time"].shape == (3000,) and arrays["q"].shape == (3000, 24)
    assert arrays["q"][2999, 0] == 2999.0 and arrays["time"][1234] == 1234.0
    assert log.bytes_per_sample == 8 * 25
    assert all(channel.nbytes <= 2 * 3000 * 24 * 8 for channel in log._channels.values())


# ------------------------------------------------------------------ signals (item 7)
RUN_SECONDS = 20.0
"""Simulated time of the interrupted run: several wall seconds at any real-time factor seen
here (5 s of scenario 1 now takes ~2.5 s, little more than the start-up the signal waits for)."""


def default_sigint() -> None:
    """Give the child a terminal's Ctrl-C.

    A test runner started in the background of a non-interactive shell (``make test &``)
    ignores SIGINT, and its children inherit that.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_run(out: Path) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "hrsm", "run", "scenario1"]
    return subprocess.Popen(
        [*command, "--duration", f"{RUN_SECONDS:g}", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=default_sigint,
    )


def _wait_for_progress(process: subprocess.Popen[bytes], timeout: float = 120.0) -> None:
    """Read stderr until the progress bar appears (the simulation loop has started)."""
    assert process.stderr is not None
    seen = b""
    deadline = time.monotonic() + timeout
    while f"/{RUN_SECONDS:.2f} s".encode() not in seen:  # the bar, drawn when the loop starts
        remaining = deadline - time.monotonic()
        if remaining <= 0 or process.poll() is not None:
            raise AssertionError(f"the run did not start: {seen.decode(errors='replace')}")
        ready, _, _ = select.select([process.stderr], [], [], remaining)
        if ready:
            seen += os.read(process.stderr.fileno(), 4096)


@pytest.mark.parametrize(
    ("signum", "code", "name"), [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")]
)
def test_a_signal_saves_the_partial_run_and_says_where(
    tmp_path: Path, signum: int, code: int, name: str
) -> None:
    out = tmp_path / "run"
    process = _start_run(out)
    try:
        _wait_for_progress(process)
        time.sleep(0.5)
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == code, stderr.decode()
    lines = [line for line in stderr.decode().splitlines() if "partial run" in line]
    assert len(lines) == 1 and str(out) in lines[0] and name in lines[0], stderr.decode()
    info = _json(out / "run.json")
    assert info["status"] == "interrupted" and info["interrupted_by"] == name
    metrics = _json(out / "metrics.json")
    assert metrics["status"] == "interrupted" and metrics["interrupted_by"] == name
    with np.load(out / "log.npz") as log:
        assert 0.0 < log["time"][-1] < RUN_SECONDS


# ------------------------------------------------------------------ compare (item 8)
@pytest.mark.parametrize("controllers", [False, True])
def test_a_compare_whose_runs_diverge_exits_3_after_writing(
    tmp_path: Path, controllers: bool
) -> None:
    noisy = _scenario(tmp_path, "noisy", ("noise_std = 0.5 ", "noise_std = 1e6 "))
    out = tmp_path / "compare"
    args = ["compare", str(noisy), "--duration", "0.05", "--quiet", "--out", str(out)]
    result = runner.invoke(app, args + (["--controllers"] if controllers else []))
    assert result.exit_code == 3, result.output
    assert (out / "comparison.md").exists()
    assert "diverged" in result.output


# ------------------------------------------------------------------ labels and progress
def test_force_phases_are_labelled_with_the_simulated_interval(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = runner.invoke(
        app, ["run", "scenario1", "--duration", "0.02", "--quiet", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    phase = _json(out / "metrics.json")["force_phases"][0]
    assert (phase["t0"], phase["t1"]) == (0.0, pytest.approx(0.02))
    assert "force 0-0.02 s" in result.output and "0-20 s" not in result.output


def test_progress_is_coarse_when_stderr_is_not_a_terminal(capfd: pytest.CaptureFixture) -> None:
    robot = Robot.paper(1)
    world = World(robot)
    simulator = Simulator(world, ZeroTorqueController(robot.n_links), SimulationConfig())
    simulator.run(world.initial_configuration(robot.neutral()), duration=2.0, progress=True)
    err = capfd.readouterr().err
    fragments = [chunk for chunk in err.replace("\n", "\r").split("\r") if chunk.strip()]
    assert fragments, "no progress at all"
    assert len(fragments) <= 3, f"{len(fragments)} progress fragments in a non-terminal log"


def test_an_interrupt_while_reporting_keeps_the_finished_simulation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(runner_module, "_figures_and_report", interrupted)
    out = tmp_path / "run"
    with pytest.raises(RunInterrupted) as caught:
        run_scenario("scenario1", out, duration=0.01, progress=False)
    assert caught.value.path == out and caught.value.time == pytest.approx(0.01)
    assert _json(out / "run.json")["status"] == "interrupted"
    assert _json(out / "metrics.json")["status"] == "interrupted"


def test_an_interrupt_before_the_simulation_leaves_the_folder_as_it_was(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    before = (out / "metrics.json").read_text()

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(runner_module, "build_scenario", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_scenario("scenario1", out, duration=0.01, progress=False)
    assert (out / "metrics.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"], "staging left behind"


def test_a_run_folder_with_foreign_files_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    (out / "my_notes.txt").write_text("keep me")
    with pytest.raises(RunFolderError, match=r"my_notes\.txt"):
        run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    assert (out / "my_notes.txt").read_text() == "keep me"
