"""Studies built on the sweep and tune engines (``hrsm study``): what the impedance buys.

Bottom to top (no module imports one above it): :mod:`hrsm.study.conditions` defines the
conditions (the target moved, a faster wrap, the object's mass); :mod:`hrsm.study.plan` the
study's data types (what it runs, the arms' overrides, a cell of results, the tuning's
outcome); :mod:`hrsm.study.tuning` tunes the impedance with ``hrsm tune`` on the training
conditions and :mod:`hrsm.study.report` writes the tables, figures and per-claim verdicts;
:mod:`hrsm.study.impedance` runs the arms (position only, hybrid, hybrid + impedance with the
paper's and with tuned gains) over conditions and sensor-noise seeds through
:func:`hrsm.sweep.run_sweep` and writes the report (issue 19).
"""

from hrsm.study.conditions import Condition, planned_contact_normal, study_conditions
from hrsm.study.impedance import report_impedance_study, run_impedance_study
from hrsm.study.plan import (
    ARMS,
    STUDY_METRICS,
    ImpedanceStudy,
    StudyCell,
    StudyResult,
    interval95,
    mean_metrics,
    summarise,
)

__all__ = [
    "ARMS",
    "STUDY_METRICS",
    "Condition",
    "ImpedanceStudy",
    "StudyCell",
    "StudyResult",
    "interval95",
    "mean_metrics",
    "planned_contact_normal",
    "report_impedance_study",
    "run_impedance_study",
    "study_conditions",
    "summarise",
]
