"""hrsm sweep on Dask: a LocalCluster, retries, a dying worker, and a scheduler of its own.

Every Dask process listens on 127.0.0.1, is started here and stopped in ``finally``. The
numbers of a point depend only on its definition: serial, LocalCluster and external-scheduler
runs give the same metrics and logs, bit for bit.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from distributed import Client

from hrsm.sweep import DaskExecutor, SweepResult, local_cluster, open_executor, run_sweep
from hrsm.sweep.aggregate import TIMING_COLUMNS

SPEC = """\
scenario = "scenario1"
duration = 0.1
[grid]
"controller.impedance" = [true, false]
[random]
n = 2
seed = 3
"obstacles[0].center[0]" = { dist = "uniform", low = -0.32, high = -0.28 }
"""
BIN = Path(sys.executable).parent
IGNORED = {*TIMING_COLUMNS, "worker"}


@pytest.fixture(scope="module")
def spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "study.toml"
    path.write_text(SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def serial(spec: Path, tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    out = tmp_path_factory.mktemp("serial") / "out"
    return run_sweep(spec, out, executor="serial", artifacts="log", progress=False)


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _assert_same_numbers(rows: list[dict[str, Any]], reference: list[dict[str, Any]]) -> None:
    assert len(rows) == len(reference)
    for row, expected in zip(rows, reference, strict=True):
        assert list(row) == list(expected)
        for key, value in expected.items():
            if key not in IGNORED:
                assert row[key] == value, (row["point"], key, row[key], value)


def _assert_same_logs(out: Path, reference: Path, points: list[str]) -> None:
    for point in points:
        with (
            np.load(out / "points" / point / "log.npz") as a,
            np.load(reference / "points" / point / "log.npz") as b,
        ):
            assert sorted(a.files) == sorted(b.files)
            for name in b.files:
                assert np.array_equal(a[name], b[name], equal_nan=True), (point, name)
    # the logs hold the seeded sensor noise: two points with different seeds differ
    with (
        np.load(out / "points" / points[0] / "log.npz") as a,
        np.load(out / "points" / points[1] / "log.npz") as b,
    ):
        assert not np.array_equal(a["sensor_forces"], b["sensor_forces"])


def test_local_cluster_equals_serial_bit_for_bit(
    client: Client, spec: Path, serial: SweepResult, tmp_path: Path
) -> None:
    assert serial.exit_code == 0
    seeds = {row["seed"] for row in serial.rows}
    assert len(seeds) == 4  # derived seeds differ per point
    result = run_sweep(
        spec, tmp_path, executor=DaskExecutor(client), artifacts="log", progress=False
    )
    assert result.exit_code == 0
    assert {row["worker"] for row in result.rows} <= {"0", "1"}
    _assert_same_numbers(result.rows, serial.rows)
    _assert_same_logs(tmp_path, serial.out, [row["point"] for row in serial.rows])


def test_local_workers_run_one_blas_thread(client: Client) -> None:
    def threads() -> tuple[str | None, ...]:
        return tuple(os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"))

    assert set(client.run(threads).values()) == {("1", "1")}
    assert all(w["nthreads"] == 1 for w in client.scheduler_info()["workers"].values())


def test_dask_scheduler_address_is_used_when_no_option_is_given(
    client: Client, monkeypatch: pytest.MonkeyPatch
) -> None:
    address = client.scheduler.address
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    with open_executor() as executor:
        assert isinstance(executor, DaskExecutor)
        assert executor.description == f"Dask scheduler {address}"
    with open_executor(serial=True) as executor:
        assert executor.description == "serial"


def test_a_failed_first_attempt_is_retried(client: Client, tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    spec = {"scenario": "scenario1", "duration": 0.05, "seeds": [1, 2]}
    faults = {"0001": ("raise-once", str(marker)), "0000": ("raise", "")}
    result = run_sweep(
        spec, tmp_path / "o", executor=DaskExecutor(client), progress=False, faults=faults
    )
    assert marker.exists()
    assert [row["status"] for row in result.rows] == ["failed", "completed"]
    assert "RuntimeError: test fault in point 0000" in result.rows[0]["failure"]
    info = json.loads((tmp_path / "o" / "points" / "0001" / "point.json").read_text())
    assert info["attempts"] == 2
    failed = json.loads((tmp_path / "o" / "points" / "0000" / "point.json").read_text())
    assert failed["attempts"] == 2


def test_a_point_that_kills_its_worker_fails_while_the_others_finish(
    client: Client, tmp_path: Path
) -> None:
    spec = {"scenario": "scenario1", "duration": 0.05, "seeds": [1, 2, 3]}
    result = run_sweep(
        spec,
        tmp_path,
        executor=DaskExecutor(client),
        progress=False,
        faults={"0001": ("exit", "")},
    )
    assert [row["status"] for row in result.rows] == ["completed", "failed", "completed"]
    assert "died" in result.rows[1]["failure"].lower()
    assert result.exit_code == 3
    assert not (tmp_path / "points" / "0001" / "metrics.json").exists()
    info = json.loads((tmp_path / "points" / "0001" / "point.json").read_text())
    assert info["attempts"] == 2, info  # started twice: the first time and one retry


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)


def test_an_external_scheduler_and_worker_give_the_serial_numbers(
    spec: Path, serial: SweepResult, tmp_path: Path
) -> None:
    scheduler_file = tmp_path / "s.json"
    logs = (tmp_path / "scheduler.log").open("wb"), (tmp_path / "worker.log").open("wb")
    processes: list[subprocess.Popen[bytes]] = []
    try:
        processes.append(
            subprocess.Popen(
                [
                    *(BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0"),
                    *("--scheduler-file", str(scheduler_file), "--no-dashboard"),
                ],
                stdout=logs[0],
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        )
        for _ in range(240):  # bounded: 2 minutes
            if scheduler_file.is_file() and scheduler_file.stat().st_size > 0:
                break
            assert processes[0].poll() is None, "the scheduler exited"
            time.sleep(0.5)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        processes.append(
            subprocess.Popen(
                [
                    *(BIN / "dask", "worker", "--scheduler-file", str(scheduler_file)),
                    *("--nworkers", "1", "--nthreads", "1", "--host", "127.0.0.1"),
                    *("--name", "W", "--no-dashboard"),
                ],
                stdout=logs[1],
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        )
        with Client(scheduler_file=str(scheduler_file), timeout=60) as probe:
            probe.wait_for_workers(1, timeout=120)
        out = tmp_path / "out"
        run = subprocess.run(
            [
                *(BIN / "hrsm", "sweep", str(spec), "--out", str(out)),
                *("--scheduler-file", str(scheduler_file), "--artifacts", "log", "--quiet"),
            ],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert run.returncode == 0, run.stdout + run.stderr
        assert "4 completed, 0 diverged, 0 failed" in run.stdout
    finally:
        for process in reversed(processes):
            _stop(process)
        for log in logs:
            log.close()
    with (out / "results.csv").open(newline="") as stream:
        table = list(csv.DictReader(stream))
    with (serial.out / "results.csv").open(newline="") as stream:
        reference = list(csv.DictReader(stream))
    assert [row["worker"] for row in table] == ["W"] * 4
    _assert_same_numbers(table, reference)
    _assert_same_logs(out, serial.out, [row["point"] for row in reference])
