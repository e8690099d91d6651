"""The viewer's port and host, and where ``hrsm bench --quick`` writes (issue 13).

The one server started here listens on 127.0.0.1 (an OS-chosen port), is started by the test
and killed by pid in ``finally``.
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_viz_server import listening_addresses
from typer.testing import CliRunner

import benchmarks.__main__ as bench_main
from hrsm.cli import app
from hrsm.errors import InvalidParameterError
from hrsm.scenarios import run_scenario
from hrsm.viz import server
from hrsm.viz.server import LoopbackBridge, ViewerError, check_port, exposure_warning

runner = CliRunner()


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "run"
    run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    return out


@pytest.mark.parametrize("port", [99999, -1, 65536, True, 7000.5])
def test_ports_outside_the_range_are_refused(port: object) -> None:
    with pytest.raises(InvalidParameterError, match="port"):
        check_port(port)
    with pytest.raises(InvalidParameterError, match="port"):
        LoopbackBridge("127.0.0.1", port)  # type: ignore[arg-type]


@pytest.mark.parametrize("port", [None, 0, 1, 7000, 65535])
def test_ports_in_the_range_are_accepted(port: int | None) -> None:
    assert check_port(port) == port


def test_view_with_port_99999_is_exit_2(saved_run: Path) -> None:
    result = runner.invoke(app, ["view", str(saved_run), "--no-browser", "--port", "99999"])
    assert result.exit_code == 2, result.output
    assert "port = 99999" in result.output and ":99999" not in result.output.replace(
        "port = 99999", ""
    )


def test_view_with_port_0_prints_the_port_it_listens_on(saved_run: Path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "hrsm", "view", str(saved_run), "--no-browser", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert process.stdout is not None
        seen = b""
        deadline = time.monotonic() + 120.0
        while b"/static/" not in seen:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or process.poll() is not None:
                raise AssertionError(f"no URL printed: {seen!r}")
            ready, _, _ = select.select([process.stdout], [], [], remaining)
            if ready:
                seen += os.read(process.stdout.fileno(), 4096)
        line = next(x for x in seen.decode().splitlines() if "/static/" in x)
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        assert port != 0
        assert port in {p for _, p in listening_addresses(process.pid)}, line
        assert "warning" not in seen.decode()
    finally:
        process.kill()
        process.wait()


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.10", "myhost.example"])
def test_a_non_loopback_host_is_warned_about(host: str) -> None:
    warning = exposure_warning(host)
    assert warning is not None and "reachable from other machines" in warning and host in warning


@pytest.mark.parametrize("host", ["127.0.0.1", "::1", "localhost", "127.0.0.2"])
def test_a_loopback_host_is_not_warned_about(host: str) -> None:
    assert exposure_warning(host) is None


def test_serve_prints_the_warning_before_listening(
    saved_run: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class NoServer:
        def __init__(self, host: str, port: int | None) -> None:
            raise ViewerError("not starting a server on another interface in a test")

    monkeypatch.setattr(server, "LoopbackBridge", NoServer)
    lines: list[str] = []
    with pytest.raises(ViewerError):
        server.serve(saved_run, host="0.0.0.0", open_browser=False, echo=lines.append)
    assert len(lines) == 1 and "reachable from other machines" in lines[0]


# ------------------------------------------------------------------ bench --quick
def _fake_suites(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    calls: list[bool] = []
    results = {
        "bench_dynamics": {"scaling_exponent": {"aba": 1.0}, "n24": {"aba": {"speedup": 2.0}}},
        "bench_contact": {"scaling_exponent": {"contact_model_evaluate": 0.3}},
        "bench_simulation": {"physics_step_us": 1.0, "physics_step_over_cpp_floor": 1.0},
        "bench_control": {
            "paper_tick": {"scenario2": {"median_us": 1.0}},
            "scenario_realtime": {
                "scenario1": {"realtime_factor": 1.0},
                "scenario2": {"realtime_factor": 1.0},
            },
        },
        "bench_qp": {
            "qp_tick": {"scenario2": {"cascade": {"median_us": 2.0}, "cascade_over_paper": 2.0}}
        },
    }
    for name, result in results.items():
        module = getattr(bench_main, name)

        def run(quick: bool = False, result: dict = result) -> dict:
            calls.append(quick)
            return result

        monkeypatch.setattr(module, "run", run)
        monkeypatch.setattr(module, "table", lambda result: [])
    return calls


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def test_quick_benchmarks_leave_the_committed_results_alone(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    calls = _fake_suites(monkeypatch)
    before = _snapshot(bench_main.RESULTS)
    bench_main.main(["--quick"])
    assert calls == [True] * 5
    assert _snapshot(bench_main.RESULTS) == before, "--quick overwrote benchmarks/results/"
    where = capsys.readouterr().out.strip().splitlines()[-1]
    folder = Path(where.removeprefix("results written to "))
    assert folder != bench_main.RESULTS and folder.is_dir()
    assert json.loads((folder / "summary.json").read_text())["quick"] is True


def test_an_empty_bench_out_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_suites(monkeypatch)
    with pytest.raises(SystemExit) as caught:
        bench_main.main(["--quick", "--out", ""])
    assert caught.value.code == 2


@pytest.mark.parametrize(
    "arguments",
    [
        ["run", "scenario1", "--quiet"],
        ["compare", "scenario1", "--quiet"],
        ["urdf"],
        ["sweep", "spec.toml", "--serial"],
        ["tune", "spec.toml", "--serial"],
    ],
)
def test_an_empty_out_is_refused(arguments: list[str]) -> None:
    result = runner.invoke(app, [*arguments, "--out", ""])
    assert result.exit_code == 2 and "--out" in result.output, result.output
