"""The Optuna sampler of a trial: chosen by the spec, seeded by the trial's number.

Reproducibility: trial ``k`` is asked with a fresh sampler seeded with
``SeedSequence([seed, k])`` (:func:`hrsm.sweep.spec.derived_seed`). Optuna's samplers keep
no state besides their random generator (TPE and GP refit on the study's trials at every
ask), so a trial's parameters depend only on the spec, its number and the trials told before
its batch: the same whatever the executor, and the same when a study is stopped and resumed
(an uninterrupted study and one resumed at a batch boundary ask the same trials; trials left
running by a killed study are rerun with the parameters they were asked with). The samplers
keep Optuna's defaults otherwise (TPE: 10 random start-up trials, multivariate and constant
liar in Optuna 5; GP: 10 start-up trials).
"""

from __future__ import annotations

from typing import Any

from hrsm.sweep.spec import derived_seed
from hrsm.tune.spec import TuneSpec

__all__ = ["make_sampler", "trial_seed"]


def trial_seed(spec: TuneSpec, number: int) -> int:
    """Seed of the sampler that asks trial ``number``."""
    return derived_seed(spec.seed, number)


def make_sampler(spec: TuneSpec, number: int) -> Any:
    """The sampler that asks trial ``number`` (TPESampler, GPSampler or RandomSampler).

    Constraints reach TPE and GP through the trials themselves (``Trial.set_constraint``,
    Optuna 5); RandomSampler does not learn and ignores them.
    """
    import optuna

    seed = trial_seed(spec, number)
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if spec.sampler == "gp":
        return optuna.samplers.GPSampler(seed=seed)
    return optuna.samplers.RandomSampler(seed=seed)
