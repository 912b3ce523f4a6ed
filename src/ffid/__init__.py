"""ffid: identification for feedforward.

Kernel-regularised estimation of non-causal FIR inverse models from measured
data (Blanken, van den Meijdenberg & Oomen, "Kernel-Based Regression of
Non-Causal Systems for Inverse Model Feedforward Estimation";
``docs/paper-notes.md``).

The packages are the layers of the architecture, data flowing one way
(``docs/architecture.md``):

* :mod:`ffid.util` -- validation, BLAS threads;
* :mod:`ffid.systems`, :mod:`ffid.signals`, :mod:`ffid.periodic` -- LTI systems; applying a
  non-causal FIR to a signal, fit measures; periods of periodic excitation;
  :mod:`ffid.frequency_band` -- credible bands of a frequency response;
* :mod:`ffid.regression` -- :class:`LagWindow`, :class:`RegressionData`, :func:`regressor`;
* :mod:`ffid.kernels` -- :class:`OBF` (the paper's kernel), :class:`TC`,
  :class:`DC`, :class:`SS`, :class:`Ridge`, :class:`TwoSided`, their factor forms;
* :mod:`ffid.estimation` -- :func:`fit_fir`, :class:`KernelFIR`,
  :class:`FIRResult`, tuning, OBF poles and order from data, the prior chosen by
  cross-validation (``kernel="auto"``);
* :mod:`ffid.feedforward` -- applying a filter, exact stable inversion, ZPETC,
  closed-loop simulation;
* :mod:`ffid.io` -- data files and model files; :mod:`ffid.plotting`,
  :mod:`ffid.report` -- figures and reports;
* :mod:`ffid.cases` -- the paper's case studies; :mod:`ffid.cli` -- the command.
"""

from ffid import _compat
from ffid._version import __version__
from ffid.estimation import (
    Comparison,
    ConvergenceWarning,
    FIRResult,
    KernelFIR,
    MIMOResult,
    KernelSelection,
    PoleSearch,
    SpareRowsWarning,
    WindowWarning,
    coefficient_fit,
    compare,
    cross_validation,
    estimate,
    find_obf_kernel,
    fit_fir,
    frf_estimate,
    gcv,
    log_marginal_likelihood,
)
from ffid.feedforward import (ClosedLoopNoiseWarning, closed_loop, mimo_closed_loop, mimo_stable_inverse, simulate,
                              stable_inverse, zpetc)
from ffid.io import SavedModel, load_model, save_model
from ffid.kernels import DC, OBF, SS, TC, BlockDiagonal, Kernel, Repeated, Ridge, Sum, TwoSided
from ffid.frequency_band import FrequencyBand, frequency_band
from ffid.periodic import detect_period, period_average
from ffid.regression import LagWindow, RegressionData, regressor
from ffid.signals import FeedforwardSignal, apply_fir
from ffid.systems import MIMOSystem, mimo_system
from ffid.util.validation import NumericalWarning, ValidationError

_compat.install()

__all__ = [
    "__version__",
    "ValidationError",
    "NumericalWarning",
    "ConvergenceWarning",
    "SpareRowsWarning",
    "fit_fir",
    "estimate",
    "log_marginal_likelihood",
    "gcv",
    "cross_validation",
    "find_obf_kernel",
    "frf_estimate",
    "FrequencyBand",
    "frequency_band",
    "PoleSearch",
    "KernelSelection",
    "FIRResult",
    "MIMOResult",
    "coefficient_fit",
    "compare",
    "Comparison",
    "WindowWarning",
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
    "Repeated",
    "BlockDiagonal",
    "apply_fir",
    "FeedforwardSignal",
    "stable_inverse",
    "zpetc",
    "closed_loop",
    "simulate",
    "MIMOSystem",
    "mimo_system",
    "mimo_stable_inverse",
    "mimo_closed_loop",
    "ClosedLoopNoiseWarning",
    "LagWindow",
    "RegressionData",
    "regressor",
    "detect_period",
    "period_average",
]


def __getattr__(name: str) -> object:
    """``ffid.structure`` and the other old module paths of :mod:`ffid._compat`, on first use."""
    if f"ffid.{name}" in _compat.MOVED:
        import importlib

        return importlib.import_module(f"ffid.{name}")
    raise AttributeError(f"module 'ffid' has no attribute {name!r}")
