"""Estimating a non-causal FIR model: least squares and kernel-regularised least squares.

Everything here works from :class:`~ffid.regression.RegressionData`, the
triangular factor ``R`` of ``[Phi y]``, so no formula touches the N samples:

* least squares (paper eq. 3) by the orthogonal factorisation, never the normal
  equations (paper note 11; :mod:`ffid.estimation.least_squares`);
* ReLS (paper eq. 4-5) in the factored form ``D = L L^T``, ``theta = L beta``
  (paper note 6), which is exact for singular (low-rank) kernels
  (:mod:`ffid.estimation.solvers`);
* the posterior covariance of ``theta`` (Remark 2) and the log marginal
  likelihood of the data under the prior ``theta ~ N(0, D)``.

:func:`fit_fir` is the entry point from signals (it validates them once),
:func:`estimate` the one from regression data, :class:`KernelFIR` the same
estimator in the scikit-learn style. See ``docs/conventions.md`` for lags,
shapes and edges.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any, Callable, Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.estimation.channel_poles import find_shared_obf
from ffid.estimation.frf import FRFEstimate, welch_frf
from ffid.estimation.least_squares import ls_solution
from ffid.estimation.mimo import NOISE_COVARIANCES, MIMOResult, rows_to_coef
from ffid.estimation.noise import resolve_noise_variance
from ffid.estimation.polesearch import find_obf_kernel
from ffid.estimation.results import FIRResult, PoleSearch, TuningResult
from ffid.estimation.selection import AUTO, DEFAULT_CANDIDATES, select_kernel
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import CRITERIA, tune_kernel
from ffid.estimation.uncertainty import (HyperparameterUncertainty, PriorCheck, hyperparameter_uncertainty,
                                         least_squares_covariance, prior_check)
from ffid.estimation.validation import score
from ffid.kernels.base import Kernel
from ffid.kernels.blocks import block_kernel
from ffid.kernels.obf import OBF
from ffid.periodic import PeriodAverage, detect_period, period_average
from ffid.regression.compression import ChannelData, RegressionData
from ffid.regression.folds import Folds
from ffid.regression.records import ChannelRecords, Records
from ffid.regression.window import LagWindow
from ffid.util.validation import (ValidationError, as_choice, as_nonneg_int, readonly, renamed_keyword,
                                  require_excitation)

__all__ = [
    "AUTO",
    "AUTO_OBF",
    "KernelFIR",
    "NotFittedError",
    "estimate",
    "estimate_channels",
    "fit_fir",
]

#: The kernel name that asks for an OBF kernel whose poles are found from the data
#: (:func:`ffid.estimation.polesearch.find_obf_kernel`).
AUTO_OBF = "obf-auto"
POLE_ROUTES = ("impulse", "frf")
#: The ``noise_variance`` option of :func:`fit_fir` that takes it from the period-to-period variation.
PERIODS = "periods"


class NotFittedError(ValueError, AttributeError, RuntimeError):
    """A :class:`KernelFIR` was used before :meth:`KernelFIR.fit`: a ``ValueError`` and an
    ``AttributeError``, as scikit-learn's exception of that name, and a ``RuntimeError``, as
    earlier releases raised."""


def _check_kernel(kernel: Any) -> Kernel | str | None:
    if kernel is None or isinstance(kernel, Kernel):
        return kernel
    if isinstance(kernel, str):
        if kernel in (AUTO_OBF, AUTO):
            return kernel
        raise ValidationError(
            f"kernel must be a ffid.kernels.Kernel, None, {AUTO_OBF!r} or {AUTO!r}; got {kernel!r}")
    raise TypeError(
        f"kernel must be a ffid.kernels.Kernel, None, {AUTO_OBF!r} or {AUTO!r}; got {type(kernel).__name__}")


def estimate(
    data: RegressionData,
    *,
    kernel: Kernel | Literal["obf-auto", "auto"] | None = None,
    noise_variance: float | Literal["auto", "estimate", "tune"] = "auto",
    tune: Literal["ml", "gcv", "cv"] | None = None,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    frf: FRFEstimate | None = None,
    folds: Folds | None = None,
    candidates: Sequence[str] | str | None = None,
) -> FIRResult:
    """Estimate the coefficients from regression data.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel, "obf-auto", "auto" or None
        None gives least squares (eq. 3); a kernel gives ReLS (eq. 4-5), the
        posterior mean under ``theta ~ N(0, D)``. ``"obf-auto"``: the OBF
        kernel with poles and order found from the data and tuned by marginal
        likelihood (:func:`ffid.estimation.polesearch.find_obf_kernel`; implies ``tune="ml"``).
        ``"auto"``: the prior among `candidates` with the smallest
        cross-validated prediction error on `folds`
        (:func:`ffid.estimation.selection.select_kernel`; each candidate is
        tuned by its own criterion, so `tune` does not apply); the result's
        ``selection`` holds the table.
    noise_variance : float, "auto", "estimate" or "tune"
        ``sigma^2`` of eq. (4). ``"estimate"``: ``rss_LS / (N - n_theta)``
        from the least-squares residuals (warns with few spare rows). ``"tune"``:
        tuned jointly with the kernel (``tune="ml"`` only). ``"auto"`` (default):
        ``"estimate"`` when ``N - n_theta >= max(20, n_theta / 2)``, else ``"tune"``
        with ``tune="ml"`` (:func:`ffid.estimation.noise.resolve_noise_variance`).
    tune : {"ml", "gcv", "cv"} or None
        Tune the kernel's free hyperparameters first, by marginal likelihood
        (empirical Bayes), GCV or cross-validation over `folds`
        (:func:`ffid.estimation.tuning.tune_kernel`).
    n_restarts : int
        Extra random starts for tuning.
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    frf : FRFEstimate, optional
        With ``kernel="obf-auto"``: find the poles from this frequency
        response (:func:`ffid.estimation.frf.frf_estimate`) instead of a pilot
        impulse response.
    folds : Folds, optional
        With ``tune="cv"`` or ``kernel="auto"`` (needed there): the folds of the rows of `data`
        (:meth:`ffid.regression.folds.Folds.from_records`; ``folds.data`` is `data`).
    candidates : sequence of str or comma-separated str
        With ``kernel="auto"``: the candidate names
        (:data:`ffid.estimation.selection.CANDIDATES`; None: all,
        :data:`ffid.estimation.selection.DEFAULT_CANDIDATES`).

    Returns
    -------
    FIRResult
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    kernel = _check_kernel(kernel)
    n_restarts = as_nonneg_int(n_restarts, "n_restarts")
    if n_restarts and tune is None and kernel not in (AUTO_OBF, AUTO):
        raise ValidationError(
            f"n_restarts applies to tune='ml' or 'gcv' (or kernel={AUTO_OBF!r} or {AUTO!r}); got n_restarts={n_restarts} "
            "with tune=None"
        )
    if isinstance(kernel, OBF):
        _check_obf_on_window(kernel, data.window)
    if isinstance(kernel, Kernel) and getattr(kernel, "n_blocks", 1) != data.n_inputs:
        raise ValidationError(
            f"kernel must have one block per input: the data have {data.n_inputs} input(s) and {kernel.name} "
            f"has {getattr(kernel, 'n_blocks', 1)} (ffid.kernels.block_kernel(kernel, {data.n_inputs}) makes one)")
    require_excitation(data.R_phi, "u")
    common = dict(
        lags=readonly(data.window.lags),
        n_samples=data.n_samples,
        n_records=data.n_records,
        edges=data.edges,
    )
    if kernel == AUTO:
        if tune is not None or frf is not None:
            raise ValidationError(
                f"kernel={AUTO!r} tunes each candidate by its own criterion; got "
                + (f"tune={tune!r}" if tune is not None else "frf") + " (leave it out)")
        if folds is None:
            raise ValidationError(
                f"kernel={AUTO!r} needs folds (a ffid.regression.folds.Folds of the same rows); got folds=None "
                "(fit_fir builds them from the signals)")
        return _estimate_auto(data, common, folds=folds, candidates=candidates, noise_variance=noise_variance,
                              n_restarts=n_restarts, rng=rng)
    if candidates is not None:
        raise ValidationError(f"candidates applies to kernel={AUTO!r}; got kernel={kernel!r}")
    if kernel == AUTO_OBF:
        if folds is not None:
            raise ValidationError(f"folds applies to tune='cv' or kernel={AUTO!r}; got kernel={AUTO_OBF!r}")
        return _estimate_auto_obf(data, common, noise_variance=noise_variance, tune=tune,
                                  n_restarts=n_restarts, rng=rng, frf=frf)
    if frf is not None:
        raise ValidationError(f"frf applies to kernel={AUTO_OBF!r}; got kernel={kernel!r}")
    assert not isinstance(kernel, str)
    if tune is not None:
        tune = as_choice(tune, "tune", CRITERIA)  # type: ignore[assignment]
        if kernel is None:
            raise ValidationError(f"tune={tune!r} needs a kernel; got kernel=None (least squares has no hyperparameters)")
        tuning = tune_kernel(data, kernel, criterion=tune, noise_variance=noise_variance,  # type: ignore[arg-type]
                             n_restarts=n_restarts, rng=rng, folds=folds)
        return _tuned_result(data, common, tuning)
    if folds is not None:
        raise ValidationError(f"folds applies to tune='cv' or kernel={AUTO!r}; got tune=None")
    nv = resolve_noise_variance(data, noise_variance)
    _require_finite(nv.value, "the noise variance estimate (least-squares residuals)")
    if kernel is None:
        return _ls_result(data, common, nv.value, nv.method)
    sol = kernel_solve(data, kernel, nv.value)
    return FIRResult(coef=readonly(sol.coef), cov_source=sol.covariance_function(), noise_variance=nv.value,
                     noise_variance_method=nv.method, kernel=kernel,
                     log_marginal_likelihood=sol.log_ml, check_source=_checker(data, kernel, nv.value),
                     **common)  # type: ignore[arg-type]


def _ls_result(data: RegressionData, common: dict[str, Any], noise_variance: float, method: str,
               selection: Any = None) -> FIRResult:
    """Least squares (eq. 3), with its covariance ``s (Phi^T Phi)^{-1}`` formed on request."""
    coef = ls_solution(data)
    _require_finite(coef, "the least-squares estimate")
    return FIRResult(coef=readonly(coef), noise_variance=noise_variance, noise_variance_method=method,
                     kernel=None, log_marginal_likelihood=None, selection=selection,
                     cov_source=lambda: least_squares_covariance(data, noise_variance),
                     **common)  # type: ignore[arg-type]


def _checker(data: RegressionData, kernel: Kernel, noise_variance: float) -> Callable[[float], PriorCheck]:
    """``check(level)``: the prior check of a fit (it keeps the compressed data)."""
    return lambda level: prior_check(data, kernel, noise_variance, level=level)


def _require_finite(value: Any, what: str) -> None:
    """Refuse a derived quantity that overflowed (data of extreme magnitude), instead of returning it."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = arr.ravel()[np.flatnonzero(~np.isfinite(arr.ravel()))[0]]
        raise ValidationError(
            f"{what} must be finite; got {bad} (the data's magnitude overflows double precision; rescale u and y)"
        )


def _check_obf_on_window(kernel: OBF, window: LagWindow) -> None:
    """Refuse an OBF kernel that is zero on the lag window; warn of poles at infinity outside it.

    On ``-n_ac..n_c`` causal poles (``|p| < 1``) span the lags ``k >= 1``, anti-causal
    poles the lags ``k <= 0`` and the ``n_inf`` poles at infinity the lags
    ``0, -1, ..., -(n_inf - 1)`` (:func:`ffid.kernels.basis.orthonormal_basis`).
    """
    mod = np.abs(np.asarray(kernel.poles, dtype=complex))
    anticausal = bool(np.any(mod > 1)) or kernel.n_inf > 0
    causal = bool(np.any(mod < 1)) and window.n_c > 0
    if not (anticausal or causal):
        raise ValidationError(
            f"kernel must not be zero on the lag window: an OBF kernel with only causal poles and "
            f"n_inf=0 spans the lags k >= 1, and n_c=0 has none (the estimate would be all zero); "
            f"got poles {list(kernel.poles)}, n_inf=0, n_c=0 (give n_c >= 1, anti-causal poles or n_inf >= 1)"
        )
    if kernel.n_inf > window.n_ac + 1:
        # Not an error: the prior is still the right one on the window, only of lower rank.
        warnings.warn(
            f"the OBF kernel has n_inf={kernel.n_inf} poles at infinity, more than n_ac + 1 = {window.n_ac + 1}: "
            f"they span the lags {1 - kernel.n_inf}..0 and the window ends at lag {-window.n_ac}, so "
            f"{kernel.n_inf - window.n_ac - 1} of them are zero on it (give n_ac >= n_inf - 1 = {kernel.n_inf - 1} "
            "for the preview they describe)",
            UserWarning,
            stacklevel=3,
        )


def _estimate_auto_obf(data: RegressionData, common: dict[str, Any], *, noise_variance: Any, tune: Any,
                       n_restarts: int, rng: Any, frf: Any) -> FIRResult:
    """ReLS with the OBF kernel found from the data (``kernel="obf-auto"``)."""
    if tune is not None and tune != "ml":
        raise ValidationError(f"kernel={AUTO_OBF!r} is tuned by marginal likelihood; got tune={tune!r} (give 'ml' or None)")
    search = find_obf_kernel(data, frf=frf, noise_variance=noise_variance, n_restarts=n_restarts, rng=rng)
    return _tuned_result(data, common, search.best.tuning, pole_search=search)


def _tuned_result(data: RegressionData, common: dict[str, Any], tuning: TuningResult,
                  pole_search: PoleSearch | None = None, selection: Any = None) -> FIRResult:
    """ReLS at the tuned kernel and noise variance, with the tuning (and pole search) on the result."""
    sol = kernel_solve(data, tuning.kernel, tuning.noise_variance)

    def hyperparameters() -> HyperparameterUncertainty:
        return hyperparameter_uncertainty(data, tuning.kernel, tuning.noise_variance,
                                          tune_noise=tuning.noise_variance_method == "tuned",
                                          hold=tuning.at_bounds)

    return FIRResult(coef=readonly(sol.coef), cov_source=sol.covariance_function(), noise_variance=tuning.noise_variance,
                     noise_variance_method=tuning.noise_variance_method, kernel=tuning.kernel,
                     log_marginal_likelihood=sol.log_ml, tuning=tuning, pole_search=pole_search,
                     selection=selection, hyperparameter_source=hyperparameters,
                     check_source=_checker(data, tuning.kernel, tuning.noise_variance),
                     **common)  # type: ignore[arg-type]


def _estimate_auto(data: RegressionData, common: dict[str, Any], *, folds: Folds, candidates: Any,
                   noise_variance: Any, n_restarts: int, rng: Any) -> FIRResult:
    """The prior chosen by cross-validation (``kernel="auto"``), refitted on all rows."""
    chosen = select_kernel(data, folds, candidates=DEFAULT_CANDIDATES if candidates is None else candidates,
                           noise_variance=noise_variance, n_restarts=n_restarts, rng=rng)
    if chosen.tuning is not None:
        for w in chosen.warnings:  # the chosen candidate's warnings concern the returned model
            warnings.warn(w.message, w.category, stacklevel=4)
        return _tuned_result(data, common, chosen.tuning, pole_search=chosen.pole_search,
                             selection=chosen.selection)
    return _ls_result(data, common, chosen.noise_variance, chosen.noise_variance_method,
                      selection=chosen.selection)


def fit_fir(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    *,
    n_ac: int,
    n_c: int,
    kernel: Kernel | Literal["obf-auto", "auto"] | None = None,
    noise_variance: float | Literal["auto", "estimate", "tune", "periods"] = "auto",
    edges: Literal["zero", "valid", "periodic"] = "zero",
    tune: Literal["ml", "gcv", "cv"] | None = None,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    compression: Literal["auto", "qr", "gram"] = "auto",
    pole_route: Literal["impulse", "frf"] = "impulse",
    period: int | Literal["auto"] | None = None,
    candidates: Sequence[str] | str | None = None,
    cv_folds: int | None = None,
    cv_split: Literal["auto", "blocked", "records"] = "auto",
    noise_covariance: Literal["diagonal", "full"] | ArrayLike = "diagonal",
    per_pair: bool = False,
    **deprecated: Any,
) -> Any:
    """Estimate a non-causal FIR model ``y = F(q) u + v`` on lags ``-n_ac..n_c``.

    For the inverse model of the paper, `u` is the measured closed-loop output
    and `y` the reference: ``r = F(q) y_meas + v``.

    Parameters
    ----------
    u, y : array_like or list of array_like
        One record, or a list of records (experiments) of equal lengths pairwise. 1-D
        signals: one input and one output (a :class:`FIRResult`). Signals of shape ``(N, m)``
        and ``(N, p)``: ``m`` inputs and ``p`` outputs, ``y_i = sum_j F_ij(q) u_j + v_i``, a
        :class:`~ffid.estimation.mimo.MIMOResult` (``docs/mimo.md``).
    n_ac, n_c : int
        Anti-causal (preview) and strictly causal lags.
    kernel : Kernel, "obf-auto", "auto" or None
        None: least squares (eq. 3). A kernel: ReLS (eq. 4-5). ``"obf-auto"``:
        ReLS with the OBF kernel whose poles and order are found from the data
        (:func:`ffid.estimation.polesearch.find_obf_kernel`, tuned by marginal likelihood);
        the result's ``pole_search`` records the route, poles and order.
        ``"auto"``: the prior among `candidates` with the smallest
        cross-validated prediction error, refitted on all rows
        (:func:`ffid.estimation.selection.select_kernel`, ``docs/selection.md``);
        the result's ``selection`` holds the table.
    noise_variance : float, "auto", "estimate", "tune" or "periods"
        ``sigma^2``; ``"estimate"`` uses the least-squares residuals;
        ``"tune"`` tunes it with the kernel (``tune="ml"``); ``"auto"`` (default)
        is ``"estimate"`` with enough spare rows (``N - n_theta >= max(20,
        n_theta / 2)``) and ``"tune"`` with ``tune="ml"`` otherwise (see
        :func:`estimate`); ``"periods"``
        (with `period`): the sample variance of ``y`` across periods divided
        by the number of periods, the noise variance of the averaged period
        (:func:`ffid.periodic.period_average`; independent of the model).
    edges : {"zero", "valid", "periodic"}
        Samples outside a record are zero, or the rows that need them are
        dropped (paper note 9), or each record holds whole periods and its
        regressor is circular (``docs/conventions.md``, Edges).
    tune : {"ml", "gcv", "cv"} or None
        Tune the kernel's free hyperparameters by marginal likelihood, GCV or
        cross-validation (see :func:`ffid.estimation.tuning.tune_kernel`); the result's
        ``kernel`` is the tuned one and ``tuning`` records every start.
    n_restarts : int
        Extra random starts for tuning.
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    compression : {"auto", "qr", "gram"}
        How the regression data are compressed (``docs/conventions.md``):
        QR of the formed regressor, or the FFT Gram statistics without forming
        it (long records); ``"auto"`` picks by memory. (Formerly ``method``,
        which still works with a DeprecationWarning.)
    pole_route : {"impulse", "frf"}
        With ``kernel="obf-auto"``: extract the poles from a pilot two-sided
        TC estimate (``"impulse"``) or from a Welch frequency response of
        `u` and `y` (``"frf"``, :func:`ffid.estimation.frf.frf_estimate`).
    period : int, "auto" or None
        With ``edges="periodic"``: each record holds several whole periods of
        this many samples (``"auto"``: found in `u` by
        :func:`ffid.periodic.detect_period`); the records are averaged over
        their periods and the model is fitted on the averaged period (whose
        noise variance is ``sigma^2 / M`` for ``M`` periods). Every record
        must hold the same number of periods. The result's ``period`` and
        ``n_periods`` record it.
    candidates : sequence of str or comma-separated str
        With ``kernel="auto"``: the candidate priors
        (:data:`ffid.estimation.selection.CANDIDATES`; None: all,
        :data:`ffid.estimation.selection.DEFAULT_CANDIDATES`).
    cv_folds : int, optional
        With ``tune="cv"`` or ``kernel="auto"``: the number of blocked folds (default 5; each
        fold a contiguous block of the rows of every record).
    cv_split : {"auto", "blocked", "records"}
        With ``tune="cv"`` or ``kernel="auto"``: blocked folds, or leave one record out;
        ``"auto"`` leaves one record out when there are several records and `cv_folds` is
        not given (:class:`ffid.regression.folds.Folds`). The folds are compressed by QR,
        whatever `compression` says.
    noise_covariance : {"diagonal", "full"} or array_like (p, p)
        Several outputs only. ``"diagonal"``: each output row has its own noise variance
        (`noise_variance`), rows independent. ``"full"``: the covariance across outputs from
        the least-squares residuals, ``E^T E / (N - m n_theta)``; a matrix: that covariance.
        With a full covariance the outputs are rotated to its eigenvectors and each rotated
        row is estimated with its eigenvalue as noise variance (``docs/mimo.md``).
    per_pair : bool
        Several inputs only: a kernel given once is put on every filter of a row with its
        hyperparameters shared by the row's pairs (False, :class:`ffid.kernels.Repeated`) or
        per pair (True, :class:`ffid.kernels.BlockDiagonal`); tuning is per output row.

    Returns
    -------
    FIRResult or MIMOResult

    Examples
    --------
    >>> import numpy as np, ffid
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(500)
    >>> y = np.roll(u, -1) + 0.5 * u        # y(t) = u(t + 1) + 0.5 u(t): one preview tap
    >>> y[-1] = 0.5 * u[-1]
    >>> res = ffid.fit_fir(u, y, n_ac=2, n_c=2, noise_variance=1e-6)
    >>> np.round(res.coef, 6) + 0.0
    array([0. , 1. , 0.5, 0. , 0. ])
    """
    compression = renamed_keyword(deprecated, "method", "compression", compression, "auto", where="fit_fir")
    window = LagWindow(n_ac, n_c)
    if _has_channels(u) or _has_channels(y):
        unsupported = dict(pole_route=(pole_route, "impulse"), period=(period, None), candidates=(candidates, None),
                           cv_folds=(cv_folds, None), cv_split=(cv_split, "auto"))
        for name, (value, default) in unsupported.items():
            if value != default:
                raise ValidationError(f"{name} applies to one input and one output (1-D u and y); got {name}={value!r} "
                                      "with signals of several columns")
        data = ChannelData.from_records(ChannelRecords.from_signals(u, y), window, edges=edges,
                                        compression=compression)
        return estimate_channels(data, kernel=kernel, noise_variance=noise_variance,
                                 noise_covariance=noise_covariance, per_pair=per_pair, tune=tune,
                                 n_restarts=n_restarts, rng=rng)
    if not (isinstance(noise_covariance, str) and noise_covariance == "diagonal"):
        raise ValidationError("noise_covariance applies to several outputs (y of shape (N, p)); got it with 1-D y")
    if per_pair:
        raise ValidationError("per_pair applies to several inputs (u of shape (N, m)); got per_pair=True with 1-D u")
    route = as_choice(pole_route, "pole_route", POLE_ROUTES)
    if route != "impulse" and kernel != AUTO_OBF:
        raise ValidationError(f"pole_route applies to kernel={AUTO_OBF!r}; got kernel={kernel!r}")
    auto = isinstance(kernel, str) and kernel == AUTO
    if not auto and candidates is not None:
        raise ValidationError(f"candidates applies to kernel={AUTO!r}; got kernel={kernel!r}")
    records = Records.from_signals(u, y)
    averaged = None
    if period is not None:
        averaged = _average_periods(records, period, edges)
        if averaged.period < window.n_theta:
            raise ValidationError(
                f"period must be at least n_ac + n_c + 1 = {window.n_theta} samples (a period at least as long as "
                f"the lag window); got period={averaged.period}"
            )
        records = Records.from_signals(list(averaged.u), list(averaged.y))
    from_periods = isinstance(noise_variance, str) and noise_variance == PERIODS
    if from_periods:
        noise_variance = _noise_of_average(averaged)
    folds = _cv_folds(records, window, edges, "cv" if auto else tune, cv_folds, cv_split)
    if folds is not None:  # one pass over the rows: the data are the folds' factors together
        data = folds.data
    else:
        data = RegressionData.from_records(records, window, edges=edges, compression=compression)
    frf = welch_frf(records) if route == "frf" else None
    extra: dict[str, Any] = dict(candidates=candidates) if auto else {}
    result = estimate(data, kernel=kernel, noise_variance=noise_variance, tune=tune,
                      n_restarts=n_restarts, rng=rng, frf=frf, folds=folds, **extra)
    if averaged is None:
        return result
    return _with_periods(result, averaged, from_periods=from_periods)


def _has_channels(x: Any) -> bool:
    """Whether `x` is a record of shape (N, c) or a list of them (several channels)."""
    x = getattr(x, "values", x) if type(x).__name__ == "DataFrame" and getattr(x, "shape", (0, 1))[1] != 1 else x
    if isinstance(x, (list, tuple)) and x and all(np.ndim(r) >= 1 for r in x):
        return any(np.ndim(getattr(r, "values", r)) >= 2 and type(r).__name__ != "Series" for r in x)
    return isinstance(x, np.ndarray) and x.ndim >= 2


def estimate_channels(
    data: ChannelData,
    *,
    kernel: Kernel | None = None,
    noise_variance: float | Literal["auto", "estimate", "tune"] = "auto",
    noise_covariance: Literal["diagonal", "full"] | ArrayLike = "diagonal",
    per_pair: bool = False,
    tune: Literal["ml", "gcv", "cv"] | None = None,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
) -> MIMOResult:
    """Estimate a matrix of non-causal FIR filters from regression data of several inputs and
    outputs (:class:`~ffid.regression.compression.ChannelData`), one output row at a time.

    Each row is :func:`estimate` on :meth:`ChannelData.output` (or on a rotated output, with a
    full `noise_covariance`) with the prior ``block_kernel(kernel, m, per_pair=per_pair)``;
    the options are those of :func:`fit_fir`. With ``noise_covariance="full"`` or a matrix,
    `noise_variance` must stay ``"auto"`` (each rotated row's variance is an eigenvalue).
    """
    if not isinstance(data, ChannelData):
        raise TypeError(f"data must be a ffid.regression.ChannelData; got {type(data).__name__}")
    if isinstance(kernel, str) and kernel != AUTO_OBF:
        raise ValidationError(
            f"kernel={kernel!r} applies to one input and one output today; with several columns give a "
            f"ffid.kernels.Kernel (e.g. ffid.TC()), {AUTO_OBF!r} (poles shared by every entry) or None")
    if isinstance(kernel, str) and tune not in (None, "ml"):
        raise ValidationError(f"kernel={AUTO_OBF!r} is tuned by marginal likelihood; got tune={tune!r} (give 'ml' or None)")
    if kernel is not None and not isinstance(kernel, (Kernel, str)):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel or None; got {type(kernel).__name__}")
    if not isinstance(per_pair, (bool, np.bool_)):
        raise ValidationError(f"per_pair must be True or False; got {per_pair!r}")
    m, p = data.n_inputs, data.n_outputs
    sigma, method = _noise_covariance(data, noise_covariance, noise_variance)
    if kernel == AUTO_OBF:
        return _estimate_shared_obf(data, sigma, method, per_pair=bool(per_pair), noise_variance=noise_variance)
    prior = None if kernel is None else block_kernel(kernel, m, per_pair=bool(per_pair))  # type: ignore[arg-type]
    if sigma is None:
        rotation = np.eye(p)
        rows = [estimate(data.output(i), kernel=prior, noise_variance=noise_variance, tune=tune,
                         n_restarts=n_restarts, rng=rng) for i in range(p)]
    else:
        lam, rotation = np.linalg.eigh(sigma)
        rows = [estimate(data.combination(rotation[:, k]), kernel=prior, noise_variance=float(lam[k]), tune=tune,
                         n_restarts=n_restarts, rng=rng) for k in range(p)]
    return _channel_result(data, rows, rotation, sigma, method)


def _channel_result(data: ChannelData, rows: Sequence[FIRResult], rotation: NDArray[np.float64], sigma: Any,
                    method: str, pole_search: Any = None) -> MIMOResult:
    """The :class:`MIMOResult` of the rows' estimates (rotated back by `rotation`); with
    `sigma` None, the diagonal noise covariance of the rows' variances."""
    if sigma is None:
        sigma = np.diag([r.noise_variance for r in rows])
    coef = rows_to_coef([r.coef for r in rows], rotation, data.n_inputs)
    return MIMOResult(lags=readonly(data.window.lags), coef=readonly(coef), noise_covariance=readonly(sigma),
                      noise_covariance_method=method, rows=tuple(rows), rotation=readonly(rotation),
                      n_samples=data.n_samples, n_records=data.n_records, edges=data.edges, pole_search=pole_search)


def _estimate_shared_obf(data: ChannelData, sigma: Any, method: str, *, per_pair: bool,
                         noise_variance: Any) -> MIMOResult:
    """``kernel="obf-auto"`` with several channels: OBF poles shared by every entry
    (:func:`ffid.estimation.channel_poles.find_shared_obf`), rows at their tuned scales."""
    p = data.n_outputs
    if sigma is None:
        rotation, rotated, variances = np.eye(p), data, noise_variance
    else:
        lam, rotation = np.linalg.eigh(sigma)
        rotated, variances = data.rotated(rotation), [float(x) for x in lam]
    search = find_shared_obf(rotated, per_pair=per_pair, noise_variance=variances)
    common = dict(lags=readonly(data.window.lags), n_samples=data.n_samples, n_records=data.n_records,
                  edges=data.edges)
    rows = [_tuned_result(rotated.output(k), common, tuning) for k, tuning in enumerate(search.rows)]
    return _channel_result(data, rows, rotation, sigma, method, pole_search=search)


def _noise_covariance(data: ChannelData, noise_covariance: Any, noise_variance: Any) -> tuple[Any, str]:
    """``(Sigma, method)`` for a full noise covariance, ``(None, "diagonal")`` for independent rows."""
    if isinstance(noise_covariance, str):
        choice = as_choice(noise_covariance, "noise_covariance", NOISE_COVARIANCES)
        if choice == "diagonal":
            return None, "diagonal"
        spare = data.n_samples - data.n_params
        if spare < max(20, data.n_params // 2):
            raise ValidationError(
                f"noise_covariance='full' estimates the covariance from the least-squares residuals and needs "
                f"N - m n_theta >= max(20, m n_theta / 2) spare rows; got {spare} (N={data.n_samples}, "
                f"m n_theta={data.n_params}); give it as a matrix, or use 'diagonal'")
        sigma = data.residual_cross_products / spare
        method = "full-ls-residuals"
    else:
        sigma = np.asarray(noise_covariance, dtype=float)
        p = data.n_outputs
        if sigma.shape != (p, p) or not np.all(np.isfinite(sigma)):
            raise ValidationError(f"noise_covariance must be a finite ({p}, {p}) matrix; got shape {sigma.shape}")
        if not np.allclose(sigma, sigma.T, rtol=1e-10, atol=0.0):
            raise ValidationError("noise_covariance must be symmetric")
        method = "full-given"
    if not (isinstance(noise_variance, str) and noise_variance == "auto"):
        raise ValidationError(
            f"noise_variance applies to noise_covariance='diagonal'; got noise_variance={noise_variance!r} with a full "
            "noise covariance (each rotated output's noise variance is its eigenvalue)")
    if np.linalg.eigvalsh(sigma)[0] <= 0:
        raise ValidationError("noise_covariance must be positive definite; got a matrix with an eigenvalue <= 0")
    return readonly(sigma), method


def _average_periods(records: Records, period: Any, edges: str) -> PeriodAverage:
    """The records averaged over their periods (``fit_fir(..., period=)``)."""
    if edges != "periodic":
        raise ValidationError(f"period applies to edges='periodic' (records of whole periods); got edges={edges!r}")
    if isinstance(period, str):
        if period != "auto":
            raise ValidationError(f"period must be a positive integer, 'auto' or None; got {period!r}")
        found = [detect_period(ui) for ui in records.u]
        for i, f in enumerate(found):
            if f is None:
                label = "" if records.n_records == 1 else f"[{i}]"
                raise ValidationError(
                    f"period='auto' found no period in u{label} (ffid.periodic.detect_period: no lag up to half "
                    "the record where u repeats); give period as a number of samples"
                )
        periods = sorted({f.period for f in found if f is not None})
        if len(periods) > 1:
            raise ValidationError(f"period='auto' found different periods in the records of u: {periods}; give period")
        period = periods[0]
    averaged = period_average(list(records.u), list(records.y), period)
    if len(set(averaged.n_periods)) > 1:
        raise ValidationError(
            f"the records must hold the same number of periods of {averaged.period} samples (the averaged "
            f"periods then have the same noise variance); got {list(averaged.n_periods)}"
        )
    return averaged


def _noise_of_average(averaged: PeriodAverage | None) -> float:
    if averaged is None:
        raise ValidationError("noise_variance='periods' needs period= (records of several whole periods); got period=None")
    value = averaged.noise_variance_of_mean
    if value is None:
        raise ValidationError(
            f"noise_variance='periods' needs at least 2 periods in each record; got 1 period of {averaged.period} samples"
        )
    power = max(float(np.mean(np.square(y))) for y in averaged.y)
    if not value > (16 * np.finfo(float).eps) ** 2 * power:  # zero up to the rounding of the average
        raise ValidationError(
            "noise_variance='periods' found no variation of y between the periods (noise-free data?); "
            "give noise_variance as a positive number"
        )
    return value


def _with_periods(result: FIRResult, averaged: PeriodAverage, *, from_periods: bool) -> FIRResult:
    """`result` with the period it was averaged over (and the noise variance's origin)."""
    changes: dict[str, Any] = dict(period=averaged.period, n_periods=averaged.n_periods[0])
    if from_periods:
        changes["noise_variance_method"] = PERIODS
        if result.tuning is not None:
            changes["tuning"] = dataclasses.replace(result.tuning, noise_variance_method=PERIODS)
    return dataclasses.replace(result, **changes)


def _cv_folds(records: Records, window: LagWindow, edges: Any, tune: Any, cv_folds: Any,
              cv_split: Any) -> Folds | None:
    """The cross-validation folds for ``tune="cv"`` (and ``kernel="auto"``, which passes "cv"); None
    otherwise (refusing fold options there)."""
    if tune != "cv":
        if cv_folds is not None or cv_split != "auto":
            raise ValidationError(
                f"cv_folds and cv_split apply to tune='cv' or kernel='auto'; got tune={tune!r} with cv_folds={cv_folds!r}, "
                f"cv_split={cv_split!r}"
            )
        return None
    if cv_folds is not None and (isinstance(cv_folds, bool) or not isinstance(cv_folds, (int, np.integer))
                                 or cv_folds < 2):
        raise ValidationError(f"cv_folds must be an integer >= 2; got {cv_folds!r}")
    return Folds.from_records(records, window, edges=edges, split=cv_split, n_folds=cv_folds)


class KernelFIR:
    """Non-causal FIR estimator in the scikit-learn style.

    ``__init__`` only stores the options; :meth:`fit` validates them, fits and
    returns ``self``. Learned attributes end in ``_``. :meth:`get_params` with
    ``deep=True`` also gives the kernel's hyperparameters as ``kernel__<name>``
    and :meth:`set_params` takes them, so that
    :class:`sklearn.model_selection.GridSearchCV` can search over them and
    :func:`sklearn.base.clone` copies the estimator (kernels are immutable
    and shared).

    Parameters
    ----------
    n_ac, n_c : int
    kernel : Kernel, "obf-auto", "auto" or None
    noise_variance : float, "auto", "estimate", "tune" or "periods"
    edges : {"zero", "valid", "periodic"}
    tune : {"ml", "gcv", "cv"} or None
    n_restarts : int
    rng : numpy.random.Generator, int or None
    compression : {"auto", "qr", "gram"}
    pole_route : {"impulse", "frf"}
    period : int, "auto" or None
        As in :func:`fit_fir` (average over periods, ``edges="periodic"``).
    candidates : sequence of str, optional
        With ``kernel="auto"`` (see :func:`fit_fir`).
    cv_folds : int or None
    cv_split : {"auto", "blocked", "records"}

    Attributes
    ----------
    result_ : FIRResult
    coef_, lags_, noise_variance_, kernel_ : as in :class:`FIRResult`
    cov_ : ndarray or None
        ``result_.cov``, formed on first access (a fit does not form it).
    """

    _param_names = ("n_ac", "n_c", "kernel", "noise_variance", "edges", "tune", "n_restarts", "rng", "compression",
                    "pole_route", "period", "candidates", "cv_folds", "cv_split")

    def __init__(
        self,
        *,
        n_ac: int,
        n_c: int,
        kernel: Kernel | Literal["obf-auto", "auto"] | None = None,
        noise_variance: float | Literal["auto", "estimate", "tune", "periods"] = "auto",
        edges: Literal["zero", "valid", "periodic"] = "zero",
        tune: Literal["ml", "gcv", "cv"] | None = None,
        n_restarts: int = 0,
        rng: np.random.Generator | int | None = None,
        compression: Literal["auto", "qr", "gram"] = "auto",
        pole_route: Literal["impulse", "frf"] = "impulse",
        period: int | Literal["auto"] | None = None,
        candidates: Sequence[str] | str | None = None,
        cv_folds: int | None = None,
        cv_split: Literal["auto", "blocked", "records"] = "auto",
        **deprecated: Any,
    ) -> None:
        self.n_ac = n_ac
        self.n_c = n_c
        self.kernel = kernel
        self.noise_variance = noise_variance
        self.edges = edges
        self.tune = tune
        self.n_restarts = n_restarts
        self.rng = rng
        self.compression = renamed_keyword(deprecated, "method", "compression", compression, "auto",
                                           where="KernelFIR")
        self.pole_route = pole_route
        self.period = period
        self.candidates = candidates
        self.cv_folds = cv_folds
        self.cv_split = cv_split

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor arguments by name; with `deep`, also ``kernel__<name>`` for each
        hyperparameter of a kernel."""
        out = {name: getattr(self, name) for name in self._param_names}
        if deep and isinstance(self.kernel, Kernel):
            for key, value in self.kernel.get_params().items():
                out[f"kernel__{key}"] = value
        return out

    def set_params(self, **params: Any) -> "KernelFIR":
        """Set constructor arguments, and kernel hyperparameters as ``kernel__<name>``
        (the kernel is replaced by a copy with those values, :meth:`Kernel.with_params`)."""
        nested = {k[len("kernel__"):]: v for k, v in params.items() if k.startswith("kernel__")}
        for key, value in params.items():
            if key.startswith("kernel__"):
                continue
            if key not in self._param_names:
                raise ValidationError(
                    f"unknown parameter {key!r} for KernelFIR; expected one of {list(self._param_names)}"
                )
            setattr(self, key, value)
        if nested:
            if not isinstance(self.kernel, Kernel):
                raise ValidationError(
                    f"kernel__{next(iter(nested))} needs a Kernel; got kernel={self.kernel!r}"
                )
            self.kernel = self.kernel.with_params(**nested)
        return self

    def fit(self, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike]) -> "KernelFIR":
        """Fit :func:`fit_fir` with the stored options; returns ``self``."""
        self.result_ = fit_fir(u, y, **self.get_params(deep=False))
        self.coef_ = self.result_.coef
        self.lags_ = self.result_.lags
        self.noise_variance_ = self.result_.noise_variance
        self.kernel_ = self.result_.kernel
        return self

    @property
    def cov_(self) -> NDArray[np.float64] | None:
        return self._fitted().cov

    def _fitted(self) -> FIRResult:
        if not hasattr(self, "result_"):
            raise NotFittedError("this KernelFIR is not fitted yet; call fit(u, y) first")
        return self.result_

    def predict(self, u: ArrayLike) -> NDArray[np.float64]:
        """``F(q) u`` on the regression rows of `u` (the fit's edge convention)."""
        return self._fitted().predict(u)

    def score(self, u: ArrayLike, y: ArrayLike) -> float:
        """The coefficient of determination ``R^2 = 1 - ||y - y_hat||^2 / ||y - mean(y)||^2``
        of :meth:`predict` on held-out data (scikit-learn's score for regressors; higher is
        better, 1 is perfect). The system-identification fit in percent is
        ``100 (1 - sqrt(1 - R^2))`` (:func:`ffid.signals.fit_percent`).

        `y` is compared on the regression rows of the fit's edge convention
        (all samples for ``edges="zero"``).
        """
        result = score(self._fitted(), u, y)
        if result.r2 is None:
            raise ValidationError("score needs a y that is not constant on the regression rows")
        return result.r2

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        return self._fitted().frequency_response(w, fs=fs)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self._param_names)
        return f"KernelFIR({args})"

    def __sklearn_tags__(self) -> Any:
        """What scikit-learn needs to know (called only by scikit-learn, which is then installed):
        a regressor whose input is one signal (1-D) or a list of them, not a feature matrix."""
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        return Tags(estimator_type="regressor", target_tags=TargetTags(required=True, one_d_labels=True),
                    regressor_tags=RegressorTags(), input_tags=InputTags(one_d_array=True, two_d_array=False))

