"""ffid: identification for feedforward.

Kernel-regularised estimation of non-causal FIR inverse models from measured
data (Blanken, van den Meijdenberg & Oomen, "Kernel-Based Regression of
Non-Causal Systems for Inverse Model Feedforward Estimation").

The public API:

* :func:`fit_fir`, :class:`KernelFIR`, :class:`FIRResult` -- estimation;
* :mod:`ffid.kernels` -- :class:`~ffid.kernels.OBF` (the paper's kernel),
  :class:`~ffid.kernels.TC`, :class:`~ffid.kernels.DC`, :class:`~ffid.kernels.SS`,
  :class:`~ffid.kernels.TwoSided`;
* :mod:`ffid.polefit` -- OBF poles and order from data
  (:func:`find_obf_kernel`, :func:`frf_estimate`; ``fit_fir(..., kernel="obf-auto")``);
* :mod:`ffid.structure` -- :class:`LagWindow`, :class:`RegressionData`, :func:`regressor`;
* :mod:`ffid.basis` -- real orthonormal basis functions;
* :mod:`ffid.systems` -- discretisation, frequency and two-sided impulse responses;
* :mod:`ffid.feedforward`, :mod:`ffid.inversion`, :mod:`ffid.loop` -- applying
  a non-causal filter, model-based inverses (exact stable inversion, ZPETC),
  closed-loop simulation;
* :mod:`ffid.cases` -- the paper's case studies.
"""

from ffid._validation import ValidationError
from ffid._version import __version__
from ffid.estimation import FIRResult, KernelFIR, NumericalWarning, estimate, fit_fir
from ffid.evidence import gcv, log_marginal_likelihood
from ffid.feedforward import FeedforwardSignal, apply_fir
from ffid.inversion import stable_inverse, zpetc
from ffid.kernels import DC, OBF, SS, TC, Kernel, Ridge, Sum, TwoSided
from ffid.loop import ClosedLoopNoiseWarning, closed_loop, simulate
from ffid.modelfile import SavedModel, load_model, save_model
from ffid.polefit import PoleSearch, find_obf_kernel, frf_estimate
from ffid.structure import LagWindow, RegressionData, regressor

__all__ = [
    "__version__",
    "ValidationError",
    "NumericalWarning",
    "fit_fir",
    "estimate",
    "log_marginal_likelihood",
    "gcv",
    "find_obf_kernel",
    "frf_estimate",
    "PoleSearch",
    "FIRResult",
    "SavedModel",
    "load_model",
    "save_model",
    "KernelFIR",
    "Kernel",
    "OBF",
    "TC",
    "DC",
    "SS",
    "Ridge",
    "TwoSided",
    "Sum",
    "apply_fir",
    "FeedforwardSignal",
    "stable_inverse",
    "zpetc",
    "closed_loop",
    "simulate",
    "ClosedLoopNoiseWarning",
    "LagWindow",
    "RegressionData",
    "regressor",
]
