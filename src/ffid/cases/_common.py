"""Helpers shared by the case studies."""

from __future__ import annotations

import warnings
from typing import Callable

from ffid.estimation.results import FIRResult
from ffid.regression import RegressionData
from ffid.estimation.tuning import BoundaryWarning, ConvergenceWarning

#: An estimator of a case study: regression data -> FIRResult.
Estimator = Callable[[RegressionData], FIRResult]


def quiet(fn: Estimator) -> Estimator:
    """Run `fn` with boundary and convergence warnings silenced: Monte Carlo runs would repeat
    them; the studies count bounds from ``result.tuning`` (which also records, per start,
    whether it converged)."""

    def run(data: RegressionData) -> FIRResult:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BoundaryWarning)
            warnings.simplefilter("ignore", ConvergenceWarning)
            return fn(data)

    return run
