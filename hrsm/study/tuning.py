"""The tuned arm of the impedance study: ``hrsm tune`` on the training conditions.

The tuning spec (written to ``<out>/tune/spec.toml``, so ``hrsm tune`` reruns it alone):

* scenario: the impedance arm's (the paper controller with eq. 34 and the bounded approach);
  cases: the study's training conditions (:mod:`hrsm.study.conditions`) among those it runs.
* space: the impedance gains of eq. (23), M_H,d and B_H,d (one diagonal value each for the
  impedance joints), on log ranges around the paper's (:data:`SPACE`).
* objective: the paper's two impedance claims, the force link's unfiltered peak and the
  contact transitions on the impedance links, each normalised by the baseline, which is
  the same scenario with the impedance off (arm b): an objective below 2 beats arm (b).
* constraints: every run completes, penetration below 5 mm, and the force link still holds
  F_d at the end (its mean over the run's last 2 s within the paper's tolerance: 10 ± 1 N in
  scenario 1, 5 N ± 15 % in scenario 2, whose 10 s study runs end in the 5 N phase), so the
  tuner cannot buy a low peak by not pushing.

Choices the issue leaves open, made here: TPE (Optuna's default, seed 1) in batches of two
(the machine's two cores); the sensing stays the paper's (the force link's sensor): with
the skin reading (``impedance.sensing = "segment"``) and softer gains the runs diverge
(1 kg m², 200 N m s: 19 mm penetration at 0.6 s, truss 2 cm closer), so it is not searched.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import tomli_w

from hrsm.errors import InvalidParameterError
from hrsm.study.plan import ImpedanceStudy, Tuning, arm_scenario, write_plan_file

__all__ = [
    "FORCE_WINDOW",
    "SPACE",
    "read_tuning",
    "tune_impedance",
    "tuning_spec",
]

#: The tuned keys and their ranges (the paper: M 100 / 400, B 2000 / 5000).
SPACE: dict[str, dict[str, Any]] = {
    "controller.segments[0].impedance.inertia": {"low": 1.0, "high": 2000.0, "log": True},
    "controller.segments[0].impedance.damping": {"low": 10.0, "high": 50000.0, "log": True},
}

#: The settled force and its tolerance, per scenario: (metric, low, high) [N]. The force
#: link's mean over the run's last 2 s (not the paper's last-5-s window: with the target 2 cm
#: away the link first touches at 8.25 s, so a 7-12 s window reads 7.5 N for every gain).
FORCE_WINDOW = {
    "scenario1": ("force_link_final_mean_N", 9.0, 11.0),
    "scenario2": ("force_link_final_mean_N", 4.25, 5.75),
}


def tuning_spec(study: ImpedanceStudy, scenario_file: Path) -> dict[str, Any]:
    """The ``hrsm tune`` spec of the study (module docstring)."""
    training = [c.case() for c in study.chosen_conditions() if c.training]
    metric, low, high = FORCE_WINDOW[study.scenario]
    return {
        "scenario": str(scenario_file.resolve()),
        "duration": study.duration,
        "trials": study.trials,
        "batch": 2,
        "seed": 1,
        "sampler": "tpe",
        "seeds": list(study.tuning_seeds),
        "aggregate": "mean",
        "space": SPACE,
        "objective": dict(study.tuning_objective),
        "constraints": {
            "max_penetration_m": {"max": 0.005},
            metric: {"min": low, "max": high},
            "status": "completed",
        },
        "baseline": {"controller.impedance": False},
        "cases": training,
    }


def tune_impedance(
    out: Path, study: ImpedanceStudy, *, executor: Any = None, progress: bool = True
) -> Tuning:
    """Tune the impedance gains on the training conditions (resumes ``out``).

    Args:
        out: The tuning folder (``hrsm tune``'s: study.journal, trials.csv, best.toml).
        study: The study (its scenario, training conditions, duration, trials, seeds).
        executor: As :func:`hrsm.tune.run_study`'s.
        progress: Progress bar.
    """
    from hrsm.tune import load_tune_spec, run_study

    out.mkdir(parents=True, exist_ok=True)
    base = out / "scenario.toml"
    journal = out / "study.journal"
    write_plan_file(base, tomli_w.dumps(arm_scenario(study, "impedance", {})), journal)
    spec_path = write_plan_file(out / "spec.toml", tomli_w.dumps(tuning_spec(study, base)), journal)
    spec = load_tune_spec(spec_path)
    result = run_study(spec, out, executor=executor, progress=progress)
    return _tuning(study, result, spec_path)


def _tuning(study: ImpedanceStudy, result: Any, spec_path: Path) -> Tuning:
    """The tuned gains of a tuning result: its best feasible trial's, else the paper's."""
    if result.best is None:
        data = arm_scenario(study, "impedance", {})
        paper = data["controller"]["segments"][0]["impedance"]
        params = {
            "controller.segments[0].impedance.inertia": paper["inertia"],
            "controller.segments[0].impedance.damping": paper["damping"],
        }
        return Tuning(params, result, spec_path, feasible=False)
    return Tuning({key: result.best[key] for key in SPACE}, result, spec_path, feasible=True)


@contextlib.contextmanager
def _no_runs() -> Iterator[Any]:
    raise InvalidParameterError(
        "--out", "the study's tune/ folder", "a finished tuning (rerun the study to finish it)"
    )
    yield  # pragma: no cover - never reached


def read_tuning(out: Path, study: ImpedanceStudy) -> Tuning:
    """The finished tuning of ``study`` in ``out`` (spec.toml, journal), running no trial.

    Raises:
        InvalidParameterError: ``out`` holds no spec.toml, or trials are left to run.
    """
    from hrsm.tune import load_tune_spec, run_study

    spec_path = out / "spec.toml"
    if not spec_path.is_file():
        raise InvalidParameterError("--out", str(out), "a tuning folder holding spec.toml")
    spec = load_tune_spec(spec_path)
    return _tuning(study, run_study(spec, out, executor=_no_runs, progress=False), spec_path)


def tuned_scenario_text(scenario: str, params: Mapping[str, Any], study_note: str) -> str:
    """The shipped ``scenario`` file with the tuned values written in, comments kept.

    Only the tuned keys change (each on its own line, its comment kept), plus ``name``,
    ``description`` and a header comment naming the study; the result is checked to be
    exactly the shipped data with ``params`` applied.

    Args:
        scenario: ``"scenario1"`` or ``"scenario2"``.
        params: Tuned key -> value, keys of :data:`SPACE`.
        study_note: The header comment's text (which study, which trial).

    Raises:
        InvalidParameterError: a key is not a tuned key, or the edit does not give the data.
    """
    import re
    import tomllib

    from hrsm.scenarios.loader import packaged_scenario_path
    from hrsm.sweep import apply_overrides

    unknown = [key for key in params if key not in SPACE]
    if unknown:
        raise InvalidParameterError("params", unknown, f"keys of {list(SPACE)}")
    text = packaged_scenario_path(scenario).read_text(encoding="utf-8")
    lines = text.splitlines()
    header = lines.index("[controller.segments.impedance]")  # the first segment's
    for key, value in params.items():
        name = key.rsplit(".", 1)[-1]
        for index in range(header + 1, len(lines)):
            match = re.match(rf"^({name}\s*=\s*)(\S+)(.*)$", lines[index])
            if match:
                lines[index] = (
                    f"{match[1]}{float(value)!r}  # tuned by the impedance study "
                    f"(Paper: {match[2]})"
                )
                break
            if lines[index].startswith("["):
                raise InvalidParameterError("params", key, f"a key set in {scenario}.toml")
    name = f"{scenario}_tuned"
    lines = [f"# {line}" if line else "#" for line in study_note.splitlines()] + [""] + lines
    body = "\n".join(lines) + "\n"
    body = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', body, count=1)
    body = re.sub(
        r'(?m)^description = "(.*)"$',
        lambda m: f'description = "{m[1]}; impedance gains tuned by the impedance study"',
        body,
        count=1,
    )
    expected = apply_overrides(tomllib.loads(text), params, scenario)
    got = tomllib.loads(body)
    for key in ("name", "description"):
        expected.pop(key), got.pop(key)
    if got != expected:
        raise InvalidParameterError("params", dict(params), f"values {scenario}.toml can hold")
    return body
