"""Analysis of run logs: the scenario metrics (and, with the scenarios, figures and reports)."""

from hrsm.analysis.figures import make_comparison_figures, make_figures, tip_tracking
from hrsm.analysis.metrics import (
    ForcePhase,
    MetricsSpec,
    compute_metrics,
    contact_transitions,
    moving_average,
    pair_distances,
)
from hrsm.analysis.report import write_comparison, write_report

__all__ = [
    "ForcePhase",
    "MetricsSpec",
    "compute_metrics",
    "contact_transitions",
    "make_comparison_figures",
    "make_figures",
    "moving_average",
    "pair_distances",
    "tip_tracking",
    "write_comparison",
    "write_report",
]
