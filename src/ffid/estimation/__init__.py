"""Estimation: from regression data and a kernel to an estimate, its covariance and its tuning.

* :mod:`~ffid.estimation.results` -- :class:`FIRResult` and the records of tuning and
  pole search (what files, plots and loops depend on);
* :mod:`~ffid.estimation.least_squares`, :mod:`~ffid.estimation.noise` -- least squares
  (eq. 3) and the noise-variance option;
* :mod:`~ffid.estimation.solvers` -- the factored ReLS solve (eq. 4-5) and the one
  dispatcher that picks its route from the kernel's factor form;
* :mod:`~ffid.estimation.evidence` -- marginal likelihood with its gradient, GCV,
  cross-validation;
* :mod:`~ffid.estimation.tuning` -- empirical Bayes / GCV / CV tuning of hyperparameters;
* :mod:`~ffid.estimation.realization`, :mod:`~ffid.estimation.frf`,
  :mod:`~ffid.estimation.polesearch` -- OBF poles and order from data;
* :mod:`~ffid.estimation.selection` -- the prior chosen by cross-validated prediction
  error (``kernel="auto"``);
* :mod:`~ffid.estimation.fit` -- :func:`fit_fir`, :func:`estimate`, :func:`estimate_channels`, :class:`KernelFIR`;
* :mod:`~ffid.estimation.mimo` -- :class:`MIMOResult`, a matrix of filters (several inputs and outputs);
* :mod:`~ffid.estimation.uncertainty` -- the tuned hyperparameters' share of the
  covariance (Laplace), the least-squares covariance, and a check of the prior;
* :mod:`~ffid.estimation.validation` -- scores on held-out data, comparisons, residual
  analysis, the window check.

May import :mod:`ffid.util`, :mod:`ffid.systems`, :mod:`ffid.signals`,
:mod:`ffid.regression` and :mod:`ffid.kernels`.
"""

from ffid.estimation.evidence import cross_validation, gcv, log_marginal_likelihood
from ffid.estimation.fit import AUTO, AUTO_OBF, KernelFIR, estimate, estimate_channels, fit_fir
from ffid.estimation.mimo import NOISE_COVARIANCES, MIMOResult, NonCausalEntry, coefficient_fit
from ffid.estimation.frf import FRFEstimate, fit_rational_frf, frf_estimate
from ffid.estimation.polesearch import find_obf_kernel, select_obf_structure
from ffid.estimation.realization import HankelRealisation, era_poles, hankel_singular_values, impulse_response_poles
from ffid.estimation.results import (
    FIRResult,
    PoleCandidate,
    PoleSearch,
    StartRecord,
    StructureCandidate,
    StructureSelection,
    TuningResult,
)
from ffid.estimation.noise import SpareRowsWarning
from ffid.estimation.selection import CANDIDATES, CandidateScore, KernelSelection, select_kernel
from ffid.estimation.tuning import BoundaryWarning, ConvergenceWarning, tune_kernel
from ffid.estimation.uncertainty import (HyperparameterUncertainty, PriorCheck, PriorWarning,
                                         hyperparameter_uncertainty, prior_check)
from ffid.estimation.validation import (Comparison, ResidualAnalysis, Score, WindowCheck, WindowWarning, compare,
                                        residual_analysis, score, window_check)
from ffid.util.validation import NumericalWarning

__all__ = [
    "MIMOResult",
    "NonCausalEntry",
    "NOISE_COVARIANCES",
    "coefficient_fit",
    "estimate_channels",
    "HyperparameterUncertainty",
    "PriorCheck",
    "PriorWarning",
    "hyperparameter_uncertainty",
    "prior_check",
    "AUTO",
    "AUTO_OBF",
    "CANDIDATES",
    "CandidateScore",
    "KernelSelection",
    "select_kernel",
    "FIRResult",
    "KernelFIR",
    "NumericalWarning",
    "BoundaryWarning",
    "ConvergenceWarning",
    "SpareRowsWarning",
    "estimate",
    "fit_fir",
    "log_marginal_likelihood",
    "gcv",
    "cross_validation",
    "tune_kernel",
    "TuningResult",
    "StartRecord",
    "find_obf_kernel",
    "select_obf_structure",
    "PoleSearch",
    "PoleCandidate",
    "StructureCandidate",
    "StructureSelection",
    "FRFEstimate",
    "frf_estimate",
    "fit_rational_frf",
    "era_poles",
    "HankelRealisation",
    "hankel_singular_values",
    "impulse_response_poles",
    "Score",
    "score",
    "Comparison",
    "compare",
    "ResidualAnalysis",
    "residual_analysis",
    "WindowCheck",
    "WindowWarning",
    "window_check",
]
