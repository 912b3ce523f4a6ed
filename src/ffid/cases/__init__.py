"""The paper's case studies, each a module: simulation, Monte Carlo study, figures, files.

* :mod:`ffid.cases.case1` -- section VI-A, identification of a non-causal
  fourth-order inverse system.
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

__all__ = [
    "CASE1_KERNEL_POLES",
    "Case1Setup",
    "Case1Study",
    "case1_inverse_system",
    "case1_kernel",
    "fit_percent",
    "run_case1",
    "write_case1",
]
