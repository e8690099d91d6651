"""Studies built on the sweep engine (``hrsm study``): what the impedance buys (issue 19).

:mod:`hrsm.study.impedance` runs the three arms of the paper controller (position only,
hybrid without impedance, hybrid with impedance) over target offsets and sensor-noise seeds
through :func:`hrsm.sweep.run_sweep` and writes one markdown table of means and 95 %
intervals per cell.
"""

from hrsm.study.impedance import (
    ARMS,
    STUDY_METRICS,
    ImpedanceStudy,
    StudyCell,
    interval95,
    run_impedance_study,
    summarise,
)

__all__ = [
    "ARMS",
    "STUDY_METRICS",
    "ImpedanceStudy",
    "StudyCell",
    "interval95",
    "run_impedance_study",
    "summarise",
]
