"""Analysis of run logs: the scenario metrics (and, with the scenarios, figures and reports)."""

from hrsm.analysis.metrics import (
    ForcePhase,
    MetricsSpec,
    compute_metrics,
    contact_transitions,
    moving_average,
    pair_distances,
)

__all__ = [
    "ForcePhase",
    "MetricsSpec",
    "compute_metrics",
    "contact_transitions",
    "moving_average",
    "pair_distances",
]
