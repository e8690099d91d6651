"""Run the benchmark suite and write ``benchmarks/results/``.

Usage: ``python -m benchmarks [--quick] [--out DIR]``. Figures are medians of >= 5 repeats
after a warm-up; compare them as ratios measured in the same run (the machine is shared).
Only a full run writes the committed ``benchmarks/results/`` by default; ``--quick`` (a smoke
test) writes into ``--out`` or a fresh temporary folder, and says where.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from benchmarks import (
    bench_accuracy,
    bench_contact,
    bench_control,
    bench_dynamics,
    bench_qp,
    bench_simulation,
)
from benchmarks.timing import machine_info
from hrsm.sim.log import atomic_write

RESULTS = Path(__file__).resolve().parent / "results"


def _write_atomic(path: Path, text: str) -> None:
    atomic_write(path, lambda stream: stream.write(text.encode("utf-8")), ".tmp")


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path would write into the current folder")
    return Path(text)


def results_folder(quick: bool, out: Path | None) -> Path:
    """``out`` if given; else the committed results (full run) or a fresh temporary folder."""
    if out is not None:
        return out
    if quick:
        return Path(tempfile.mkdtemp(prefix="hrsm-bench-quick-"))
    return RESULTS


def _loop_over_mujoco(simulation: dict[str, Any], control: dict[str, Any]) -> float | None:
    """Wall time of scenario 1's closed loop per simulated second over MuJoCo's RK4 stepping.

    MuJoCo's: ``mj_step`` (RK4, the wrap's 5 contacts, dt = 0.5 ms) times the 2000 steps of a
    simulated second; ours: 1 / the real-time factor of ``hrsm run scenario1`` (20 s, paper
    controller, logging and checks). None without MuJoCo or that run (``--quick``).
    """
    step = simulation.get("mujoco_step", {}).get("median_us")
    factor = control["scenario_realtime"].get("scenario1", {}).get("realtime_factor")
    if step is None or not factor:
        return None
    return (1.0 / factor) / (step * 1e-6 * 2000.0)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run every suite; return the summary."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes (smoke)")
    parser.add_argument(
        "--out",
        type=_folder,
        default=None,
        help="results folder (default: benchmarks/results/; --quick: a temporary folder)",
    )
    args = parser.parse_args(argv)
    args.out = results_folder(args.quick, args.out)
    machine = machine_info()
    dynamics = bench_dynamics.run(quick=args.quick)
    contact = bench_contact.run(quick=args.quick)
    simulation = bench_simulation.run(quick=args.quick)
    control = bench_control.run(quick=args.quick)
    qp = bench_qp.run(quick=args.quick)
    accuracy = bench_accuracy.run(quick=args.quick)
    for name, result in (
        ("dynamics", dynamics),
        ("contact", contact),
        ("simulation", simulation),
        ("control", control),
        ("qp", qp),
        ("accuracy", accuracy),
    ):
        _write_atomic(
            args.out / f"{name}.json",
            json.dumps({"machine": machine, "quick": args.quick, **result}, indent=2),
        )
    bench_accuracy.plot(accuracy, args.out / "accuracy.png")
    summary = {
        "physics_step_us": simulation["physics_step_us"],
        "physics_step_over_cpp_floor": simulation["physics_step_over_cpp_floor"],
        "physics_step_over_mujoco": simulation.get("physics_step_over_mujoco"),
        "physics_step_over_mujoco_implicitfast": simulation.get(
            "physics_step_over_mujoco_implicitfast"
        ),
        "contact_scaling_exponent": contact["scaling_exponent"]["contact_model_evaluate"],
        "dynamics_scaling_exponent": dynamics["scaling_exponent"]["aba"],
        "pinocchio_over_kane_speedup": dynamics["n24"]["aba"]["speedup"],
        "paper_tick_us": control["paper_tick"]["scenario2"]["median_us"],
        "paper_tick_us_s1": control["paper_tick"].get("scenario1", {}).get("median_us"),
        "paper_tick_us_s2": control["paper_tick"].get("scenario2", {}).get("median_us"),
        "qp_cascade_tick_us": qp["qp_tick"]["scenario2"]["cascade"]["median_us"],
        "qp_over_paper_tick": qp["qp_tick"]["scenario2"]["cascade_over_paper"],
        "scenario1_realtime_factor": control["scenario_realtime"]["scenario1"]["realtime_factor"],
        "scenario2_realtime_factor": control["scenario_realtime"]["scenario2"]["realtime_factor"],
        "scenario1_loop_over_mujoco_rk4": _loop_over_mujoco(simulation, control),
        "realtime_factor_at_equal_accuracy": accuracy["realtime_factor_at_equal_accuracy"],
    }
    _write_atomic(
        args.out / "summary.json",
        json.dumps({"machine": machine, "quick": args.quick, **summary}, indent=2),
    )
    lines = [
        "# Benchmark results",
        "",
        f"Machine: {machine['cpu']}, {machine['cores']} cores, Python {machine['python']}; "
        + ", ".join(f"{k} {v}" for k, v in machine["packages"].items() if v),
        f"Mode: {'quick (smoke test)' if args.quick else 'full'}.",
        "",
        "## Dynamics",
        "",
        *bench_dynamics.table(dynamics),
        "",
        "## Contact",
        "",
        *bench_contact.table(contact),
        "",
        "## Simulation",
        "",
        *bench_simulation.table(simulation),
        "",
        "## Control",
        "",
        *bench_control.table(control),
        "",
        "## QP",
        "",
        *bench_qp.table(qp),
        "",
        "## Real-time factor at equal contact accuracy",
        "",
        *bench_accuracy.table(accuracy),
        "",
        "![error vs wall time](accuracy.png)",
        "",
        "Profiles and before/after comparisons measured by hand: "
        "[measured-by-hand.md](measured-by-hand.md).",
        "",
    ]
    _write_atomic(args.out / "README.md", "\n".join(lines))
    print("\n".join(lines))
    print(f"results written to {args.out}")
    return summary


if __name__ == "__main__":
    main()
