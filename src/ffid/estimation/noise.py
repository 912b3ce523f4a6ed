"""The noise-variance option of every estimator, resolved in one place.

``noise_variance`` is a positive number (given), ``"estimate"`` (the unbiased
least-squares residual estimate ``rss_LS / (N - n_theta)``), ``"tune"`` (tuned
with the kernel by marginal likelihood, started from the least-squares estimate
where there is one) or ``"auto"`` (the default of the estimators: ``"estimate"``
when the regression has enough spare rows, :func:`enough_spare_rows`, and
``"tune"`` when it has not and the kernel is tuned by marginal likelihood).

With few spare rows ``N - n_theta`` the least-squares residual estimate is
unreliable: it has the relative standard deviation ``sqrt(2 / (N - n_theta))``
for white noise, and any dynamics outside the window or coloured noise is
fitted by the ``n_theta`` coefficients rather than left in the residual (on
the CD-player arm, 262 rows and 251 coefficients, it was eight times the
value tuned by marginal likelihood). ``"estimate"`` then warns
(:class:`SpareRowsWarning`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

from ffid.estimation.least_squares import ls_residual, rank_deficient
from ffid.regression.compression import RegressionData
from ffid.util.validation import NumericalWarning, ValidationError, as_choice, as_positive_float

__all__ = [
    "NOISE_OPTIONS",
    "MIN_SPARE_ROWS",
    "NoiseVariance",
    "SpareRowsWarning",
    "enough_spare_rows",
    "estimated_noise_variance",
    "resolve_noise_variance",
]

#: The string values of ``noise_variance``.
NOISE_OPTIONS = ("estimate", "tune", "auto")
#: Fewest spare rows ``N - n_theta`` for which the least-squares estimate is used without a
#: warning (and by ``"auto"``); also at least ``n_theta / 2`` (:func:`enough_spare_rows`).
MIN_SPARE_ROWS = 20


class SpareRowsWarning(NumericalWarning):
    """``noise_variance="estimate"`` on a regression with few spare rows ``N - n_theta``."""


def enough_spare_rows(data: RegressionData) -> bool:
    """Whether the least-squares noise-variance estimate has enough spare rows to be used:
    ``N - n_theta >= max(MIN_SPARE_ROWS, n_theta / 2)``.

    ``MIN_SPARE_ROWS = 20`` keeps the relative standard deviation of the estimate for white
    noise, ``sqrt(2 / (N - n_theta))``, below about 32 %; ``n_theta / 2`` keeps the fraction of
    the rows that the least-squares fit absorbs, ``n_theta / N``, below two thirds (see
    ``docs/tuning.md`` for the measurements).
    """
    n = data.n_params
    dof = data.n_samples - n
    return dof >= max(MIN_SPARE_ROWS, 0.5 * n)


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


def estimated_noise_variance(data: RegressionData, *, warn: bool = True) -> float:
    """Unbiased noise variance from least-squares residuals, ``rss / (N - n_theta)``.

    With `warn`, a :class:`SpareRowsWarning` when :func:`enough_spare_rows` is false.
    """
    n = data.n_params
    dof = data.n_samples - n
    if dof <= 0:
        raise ValidationError(
            "noise_variance='estimate' needs more regression rows than coefficients "
            f"(N > n_theta={n}); got N={data.n_samples}. Give noise_variance as a number, or tune it "
            "(Python: noise_variance=\"tune\" with tune=\"ml\"; CLI: --noise-variance tune --tune ml)"
        )
    if warn and not enough_spare_rows(data):
        warnings.warn(
            f"noise_variance='estimate' has only {dof} spare regression rows (N={data.n_samples}, "
            f"n_theta={n}; fewer than max({MIN_SPARE_ROWS}, n_theta/2)): the least-squares residual "
            "estimate of the noise variance is unreliable. Tune it with the kernel instead (Python: "
            "noise_variance=\"tune\" with tune=\"ml\"; CLI: --noise-variance tune --tune ml), or leave "
            "the default noise_variance=\"auto\" (CLI: --noise-variance auto)",
            SpareRowsWarning,
            stacklevel=4,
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
    tuning by ``"ml"``, ``"gcv"`` or ``"cv"``.

    ``"tune"`` needs ``criterion="ml"``: GCV and cross-validation depend only on the
    ratio of kernel scale and noise variance, and a fit at fixed hyperparameters tunes
    nothing. ``"auto"`` is ``"estimate"`` when :func:`enough_spare_rows`, else ``"tune"``
    with ``criterion="ml"``; else it is the least-squares estimate (an error where there
    are no spare rows), with the warning of ``"estimate"`` for a fit at fixed
    hyperparameters and without it for GCV and CV (their estimates do not depend on the
    noise variance, only their posterior covariance does).
    """
    if not isinstance(option, str):
        return NoiseVariance(as_positive_float(option, "noise_variance"), "given")
    how = as_choice(option, "noise_variance", NOISE_OPTIONS)
    if how == "auto":
        if not enough_spare_rows(data) and criterion == "ml":
            how = "tune"
        else:  # a fit at fixed hyperparameters depends on the value: it warns as "estimate" does
            return NoiseVariance(estimated_noise_variance(data, warn=criterion is None), "ls-residuals")
    if how == "estimate":
        return NoiseVariance(estimated_noise_variance(data), "ls-residuals")
    if criterion is None:
        raise ValidationError("noise_variance='tune' needs tune='ml' (CLI: --noise-variance tune --tune ml); "
                              "got tune=None")
    if criterion in ("gcv", "cv"):
        raise ValidationError(
            f"noise_variance='tune' is for tune='ml'; got tune={criterion!r}: GCV and cross-validation "
            "depend only on the ratio of kernel scale and noise variance, so give noise_variance as a "
            "number, 'estimate' or 'auto' (CLI: --noise-variance VALUE|estimate|auto)"
        )
    if not data.yty > 0:
        raise ValidationError(
            "noise_variance='tune' needs a y that is not identically zero on the regression "
            "rows; got an all-zero y (give noise_variance as a number)"
        )
    if data.n_samples > data.n_params and data.rss_ls > 0:
        start = data.rss_ls / (data.n_samples - data.n_params)
    else:
        start = max(data.yty / max(data.n_samples, 1), 1e-300)
    return NoiseVariance(start, "tuned")
