"""The noise-variance option of every estimator, resolved in one place.

``noise_variance`` is a positive number (given), ``"estimate"`` (the unbiased
least-squares residual estimate ``rss_LS / (N - n_theta)``, the field's
default) or ``"tune"`` (tuned with the kernel by marginal likelihood, started
from the least-squares estimate where there is one).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

from ffid.estimation.least_squares import ls_residual, rank_deficient
from ffid.regression.compression import RegressionData
from ffid.util.validation import NumericalWarning, ValidationError, as_choice, as_positive_float

__all__ = ["NoiseVariance", "resolve_noise_variance", "estimated_noise_variance"]


@dataclass(frozen=True)
class NoiseVariance:
    """A resolved noise-variance option.

    Attributes
    ----------
    value : float
        The noise variance (the start value when it is tuned).
    method : {"given", "ls-residuals", "tuned"}
        Where it comes from (``FIRResult.noise_variance_method``).
    """

    value: float
    method: str

    @property
    def tuned(self) -> bool:
        return self.method == "tuned"


def estimated_noise_variance(data: RegressionData) -> float:
    """Unbiased noise variance from least-squares residuals, ``rss / (N - n_theta)``."""
    n = data.window.n_theta
    dof = data.n_samples - n
    if dof <= 0:
        raise ValidationError(
            "noise_variance='estimate' needs more regression rows than coefficients "
            f"(N > n_theta={n}); got N={data.n_samples}. Give noise_variance as a number"
        )
    if rank_deficient(data.R_phi):
        warnings.warn(
            "the regressor Phi is rank deficient to working precision; the least-squares "
            "residual used to estimate the noise variance is the minimum-norm one",
            NumericalWarning,
            stacklevel=4,
        )
    value = ls_residual(data) / dof
    if not value > 0:
        raise ValidationError(
            "noise_variance='estimate' found zero least-squares residual (noise-free data?); "
            "give noise_variance as a positive number"
        )
    return value


def resolve_noise_variance(data: RegressionData, option: Any, *, criterion: str | None = None) -> NoiseVariance:
    """Resolve `option` for an estimate at fixed hyperparameters (`criterion` None) or for
    tuning by ``"ml"`` or ``"gcv"``.

    ``"tune"`` needs ``criterion="ml"``: GCV depends only on the ratio of kernel
    scale and noise variance, and a fit at fixed hyperparameters tunes nothing.
    """
    if not isinstance(option, str):
        return NoiseVariance(as_positive_float(option, "noise_variance"), "given")
    how = as_choice(option, "noise_variance", ("estimate", "tune"))
    if how == "estimate":
        return NoiseVariance(estimated_noise_variance(data), "ls-residuals")
    if criterion is None:
        raise ValidationError("noise_variance='tune' needs tune='ml'; got tune=None")
    if criterion == "gcv":
        raise ValidationError(
            "noise_variance='tune' is for tune='ml'; GCV depends only on the ratio of kernel "
            "scale and noise variance, so give noise_variance as a number or 'estimate'"
        )
    if not data.yty > 0:
        raise ValidationError(
            "noise_variance='tune' needs a y that is not identically zero on the regression "
            "rows; got an all-zero y (give noise_variance as a number)"
        )
    if data.n_samples > data.window.n_theta and data.rss_ls > 0:
        start = data.rss_ls / (data.n_samples - data.window.n_theta)
    else:
        start = max(data.yty / max(data.n_samples, 1), 1e-300)
    return NoiseVariance(start, "tuned")
