"""Claims on run metrics, checked generically: a metric path, a quantity, a test and a bound.

A scenario file lists its claims as data (``[[claims]]``, see ``hrsm/scenarios/schema.py``);
:func:`evaluate_claims` checks them on the ``metrics.json`` of the runs of a comparison, keyed
by arm (``"no_impedance"``/``"impedance"`` for ``hrsm compare``, ``"paper"``/``"qp"`` for
``hrsm compare --controllers``). The quantity tested against the bound:

    value            the metric of one arm (several metrics: each must pass)
    error            |metric − reference|, reference another metric of the same arm
    relative_error   |metric − reference| / |reference|
    ratio            metric(arms[0]) / metric(arms[1])
    difference       metric(arms[0]) − metric(arms[1])

A metric path reads into ``metrics.json``: ``"max_penetration_m"``, ``"force_phases[-1].mean_N"``.
A claim whose metric is absent or None is not assessed (met None, evidence "n/a"); a one-arm
claim is checked on each of its arms in the comparison, a two-arm claim when both are there.
"""

from __future__ import annotations

import math
import operator
import re
import string
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from hrsm.errors import InvalidParameterError

__all__ = [
    "QUANTITIES",
    "TESTS",
    "Claim",
    "ClaimResult",
    "evaluate_claims",
    "evidence_fields",
    "metric_value",
    "parse_metric_path",
]

#: The comparisons of a claim, by their symbol.
TESTS: dict[str, Callable[[Any, Any], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
}

#: The quantities a claim bounds: one arm's, then two arms'.
QUANTITIES = ("value", "error", "relative_error", "ratio", "difference")
_TWO_ARMS = ("ratio", "difference")

_PART = re.compile(r"([A-Za-z_]\w*)((?:\[-?\d+\])*)")
_INDEX = re.compile(r"\[(-?\d+)\]")


def parse_metric_path(path: str) -> tuple[str | int, ...]:
    """``"force_phases[-1].mean_N"`` -> ``("force_phases", -1, "mean_N")``.

    Raises:
        InvalidParameterError: not a dotted path of names with optional ``[index]`` parts.
    """
    parts: list[str | int] = []
    for piece in str(path).split("."):
        match = _PART.fullmatch(piece)
        if match is None:
            raise InvalidParameterError(
                "metric", path, "a metrics.json path such as 'force_phases[-1].mean_N'"
            )
        parts.append(match.group(1))
        parts.extend(int(index) for index in _INDEX.findall(match.group(2)))
    return tuple(parts)


def metric_value(metrics: Mapping[str, Any], path: str) -> float | None:
    """The number at ``path`` in a metrics dict (as stored), or None.

    None also for an absent key, an index out of range, and a value that is not a number (a
    list, a dict, a string).
    """
    node: Any = metrics
    for part in parse_metric_path(path):
        if isinstance(part, int):
            if not isinstance(node, Sequence) or isinstance(node, str):
                return None
            if not -len(node) <= part < len(node):
                return None
            node = node[part]
        else:
            if not isinstance(node, Mapping) or part not in node:
                return None
            node = node[part]
    if isinstance(node, int | float):
        return node
    return None


@dataclass(frozen=True)
class Claim:
    """One claim on the metrics of a comparison's runs.

    Attributes:
        label: What is claimed, in words (the row of comparison.md).
        metrics: Metric paths (:func:`parse_metric_path`); several only for ``"value"``,
            where each must pass.
        test: ``"<"``, ``"<="``, ``">"``, ``">="`` or ``"=="`` (quantity test bound).
        bound: The bound, in the quantity's unit (SI; ratios and relative errors are plain).
        quantity: One of :data:`QUANTITIES` (module docstring).
        arms: The runs: the arms a one-arm claim is checked on, or (numerator, subtrahend
            first) the two arms of ``"ratio"`` / ``"difference"``.
        reference: The metric path of ``"error"`` / ``"relative_error"`` (same arm).
        evidence: A :meth:`str.format` template of the measured evidence; its fields:
            ``value`` (and each metric named by a plain name), ``reference``, ``error`` for
            one arm; the arms' names, ``ratio``, ``difference`` for two.
        scale: Factor applied to the evidence's measured values (1e3: m -> mm); the test
            always uses SI.
        figure: The paper's figure (or section) the claim comes from, or None (a bound of
            this project).
    """

    label: str
    metrics: tuple[str, ...]
    test: str
    bound: float
    quantity: str = "value"
    arms: tuple[str, ...] = ()
    reference: str | None = None
    evidence: str = "{value:.4g}"
    scale: float = 1.0
    figure: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "metrics", tuple(self.metrics))
        object.__setattr__(self, "arms", tuple(self.arms))
        if self.test not in TESTS:
            raise InvalidParameterError("test", self.test, f"one of {sorted(TESTS)}")
        if self.quantity not in QUANTITIES:
            raise InvalidParameterError("quantity", self.quantity, f"one of {QUANTITIES}")
        if not self.metrics or (len(self.metrics) > 1 and self.quantity != "value"):
            raise InvalidParameterError(
                "metric", self.metrics, "one metric path (several only for quantity 'value')"
            )
        for path in (*self.metrics, *(() if self.reference is None else (self.reference,))):
            parse_metric_path(path)
        two = self.quantity in _TWO_ARMS
        if (two and len(self.arms) != 2) or not self.arms or len(set(self.arms)) != len(self.arms):
            raise InvalidParameterError(
                "arms", self.arms, "two different arms" if two else "at least one arm, distinct"
            )
        if (self.reference is None) == (self.quantity in ("error", "relative_error")):
            raise InvalidParameterError(
                "reference", self.reference, "a metric path for 'error'/'relative_error' only"
            )
        if not math.isfinite(self.bound):
            raise InvalidParameterError("bound", self.bound, "a finite number")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise InvalidParameterError("scale", self.scale, "a finite number > 0")
        allowed = evidence_fields(self.quantity, self.metrics, self.arms)
        try:
            _template_fields(self.evidence)
            self.evidence.format(**dict.fromkeys(allowed, 1))  # ints take every number format
        except (ValueError, KeyError, IndexError) as error:
            raise InvalidParameterError(
                "evidence", self.evidence, f"a format template of {list(allowed)} ({error!s})"
            ) from None


class ClaimResult(NamedTuple):
    """A checked claim: the row of comparison.md.

    Attributes:
        claim: The claim's label.
        met: True, False, or None (not assessed: a metric is absent).
        evidence: The measured evidence, or "n/a".
        figure: The paper's figure it comes from, or None.
    """

    claim: str
    met: bool | None
    evidence: str
    figure: str | None = None


def evidence_fields(quantity: str, metrics: Sequence[str], arms: Sequence[str]) -> tuple[str, ...]:
    """The names a claim's evidence template may use (:class:`Claim`)."""
    if quantity in _TWO_ARMS:
        return (*arms, "ratio", "difference")
    if quantity == "value":
        names = tuple(path for path in metrics if path.isidentifier())
        return ("value", *(name for name in names if name != "value"))
    return ("value", "reference", "error")


def _template_fields(template: str) -> set[str]:
    fields = set()
    for _, name, _, _ in string.Formatter().parse(template):
        if name is not None:
            if not name.isidentifier():
                raise ValueError(f"field {name!r} is not a plain name")
            fields.add(name)
    return fields


def _scaled(value: float | None, scale: float) -> float | None:
    return value if value is None or scale == 1.0 else value * scale


def _one_arm(claim: Claim, metrics: Mapping[str, Any]) -> tuple[list[Any], dict[str, Any]]:
    """(quantities to test, evidence fields) of a one-arm claim on one run."""
    values = [metric_value(metrics, path) for path in claim.metrics]
    value = values[0]
    if claim.quantity == "value":
        fields = {"value": _scaled(value, claim.scale)}
        for path, number in zip(claim.metrics, values, strict=True):
            if path.isidentifier():
                fields[path] = _scaled(number, claim.scale)
        return values, fields
    reference = None if claim.reference is None else metric_value(metrics, claim.reference)
    error = None
    if value is not None and reference is not None:
        error = abs(value - reference)
        if claim.quantity == "relative_error":
            error = None if reference == 0 else error / abs(reference)
    scale = 1.0 if claim.quantity == "relative_error" else claim.scale
    fields = {
        "value": _scaled(value, claim.scale),
        "reference": _scaled(reference, claim.scale),
        "error": _scaled(error, scale),
    }
    return [error], fields


def _two_arms(
    claim: Claim, first: Mapping[str, Any], second: Mapping[str, Any]
) -> tuple[list[Any], dict[str, Any]]:
    """(quantities to test, evidence fields) of a ratio or difference between two runs."""
    a = metric_value(first, claim.metrics[0])
    b = metric_value(second, claim.metrics[0])
    ratio = None if a is None or b in (None, 0) else a / b
    difference = None if a is None or b is None else a - b
    fields = {
        claim.arms[0]: _scaled(a, claim.scale),
        claim.arms[1]: _scaled(b, claim.scale),
        "ratio": ratio,
        "difference": _scaled(difference, claim.scale),
    }
    return [ratio if claim.quantity == "ratio" else difference], fields


def _result(claim: Claim, label: str, quantities: list[Any], fields: dict[str, Any]) -> ClaimResult:
    test = TESTS[claim.test]
    met = (
        None
        if any(q is None for q in quantities)
        else all(test(q, claim.bound) for q in quantities)
    )
    used = _template_fields(claim.evidence)
    if any(fields.get(name) is None for name in used):
        evidence = "n/a"
    else:
        evidence = claim.evidence.format(**fields)
    return ClaimResult(label, None if met is None else bool(met), evidence, claim.figure)


def evaluate_claims(
    claims: Sequence[Claim], runs: Mapping[str, Mapping[str, Any]]
) -> list[ClaimResult]:
    """Check claims on the metrics of a comparison's runs.

    Args:
        claims: The claims, in order (a scenario file's ``[[claims]]``).
        runs: ``metrics.json`` of each run, by arm (e.g. ``{"no_impedance": ..., "impedance":
            ...}``).

    Returns:
        One result per claim and arm it applies to, in the claims' order: a one-arm claim on
        each of its arms in ``runs`` (its label suffixed with the arm when there are several),
        a two-arm claim when both arms are in ``runs``; claims on other arms are left out.
    """
    results = []
    for claim in claims:
        if claim.quantity in _TWO_ARMS:
            if all(arm in runs for arm in claim.arms):
                quantities, fields = _two_arms(claim, runs[claim.arms[0]], runs[claim.arms[1]])
                results.append(_result(claim, claim.label, quantities, fields))
            continue
        present = [arm for arm in claim.arms if arm in runs]
        for arm in present:
            label = claim.label if len(present) == 1 else f"{claim.label} ({arm})"
            quantities, fields = _one_arm(claim, runs[arm])
            results.append(_result(claim, label, quantities, fields))
    return results
