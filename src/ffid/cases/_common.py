"""Helpers shared by the case studies."""

from __future__ import annotations

import warnings
from typing import Callable

from ffid.estimation.results import FIRResult
from ffid.regression import RegressionData
from ffid.estimation.tuning import BoundaryWarning

#: An estimator of a case study: regression data -> FIRResult.
Estimator = Callable[[RegressionData], FIRResult]


def quiet(fn: Estimator) -> Estimator:
    """Run `fn` with boundary warnings silenced; the studies count them from ``result.tuning``."""

    def run(data: RegressionData) -> FIRResult:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BoundaryWarning)
            return fn(data)

    return run
