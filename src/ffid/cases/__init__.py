"""The paper's case studies, each a module: simulation, Monte Carlo study, figures, files.

* :mod:`ffid.cases.case1` -- section VI-A, identification of a non-causal
  fourth-order inverse system.
* :mod:`ffid.cases.case2` -- section VI-B, feedforward for a printer-like
  motion system (:mod:`ffid.cases.printer`, a documented stand-in for the
  paper's industrial printer; ``docs/printer.md``).
* :mod:`ffid.cases.twoaxis` -- a coupled two-axis stand-in with a non-minimum-phase
  transmission zero, its exact inverse and MIMO identification data (``docs/twoaxis.md``).
"""

from ffid.cases.case1 import (
    CASE1_KERNEL_POLES,
    Case1Setup,
    Case1Study,
    case1_inverse_system,
    case1_kernel,
    fit_percent,
    run_case1,
    write_case1,
)
from ffid.cases.case2 import Case2Setup, Case2Study, run_case2, write_case2
from ffid.cases.printer import PrinterParameters, printer_loop
from ffid.cases.twoaxis import TwoAxisExperiment, TwoAxisParameters, twoaxis_experiment, twoaxis_loop

__all__ = [
    "CASE1_KERNEL_POLES",
    "Case1Setup",
    "Case1Study",
    "case1_inverse_system",
    "case1_kernel",
    "fit_percent",
    "run_case1",
    "write_case1",
    "Case2Setup",
    "Case2Study",
    "run_case2",
    "write_case2",
    "PrinterParameters",
    "printer_loop",
    "TwoAxisParameters",
    "TwoAxisExperiment",
    "twoaxis_experiment",
    "twoaxis_loop",
]
