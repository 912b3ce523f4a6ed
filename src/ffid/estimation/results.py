"""Results of estimation: the estimate, how its hyperparameters were tuned, the pole search.

Immutable records that model files, plots, reports and loops depend on,
instead of the estimators that make them:

* :class:`FIRResult` -- an estimated non-causal FIR model with its posterior
  covariance (formed on first access) and marginal likelihood;
* :class:`TuningResult`, :class:`StartRecord` -- empirical-Bayes / GCV tuning;
* :class:`PoleCandidate`, :class:`PoleSearch` -- OBF poles and order from data;
* :class:`StructureCandidate`, :class:`StructureSelection` -- OBF pole multiplicities.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.estimation.validation import (ResidualAnalysis, Score, WindowCheck, residual_analysis, score,
                                        window_check)
from ffid.frequency_band import FrequencyBand, frequency_band
from ffid.kernels.base import Kernel
from ffid.kernels.obf import OBF
from ffid.regression.regressor import regressor
from ffid.regression.window import EDGES, NonCausalFIR
from ffid.signals import apply_fir
from ffid.util.blas import blas_threads
from ffid.util.validation import ValidationError, as_choice, pole_pairs, readonly

#: What the covariance of a result holds (:attr:`FIRResult.band_method`).
BAND_METHODS: tuple[str, ...] = ("posterior", "posterior+hyperparameters", "least-squares")

__all__ = [
    "BAND_METHODS",
    "FIRResult",
    "StartRecord",
    "TuningResult",
    "PoleCandidate",
    "PoleSearch",
    "StructureCandidate",
    "StructureSelection",
]


@dataclass(frozen=True)
class FIRResult(NonCausalFIR):
    """An estimated non-causal FIR model ``y = F(q) u + v``.

    Attributes
    ----------
    lags : ndarray of int, shape (n_theta,)
        ``-n_ac, ..., n_c``.
    coef : ndarray, shape (n_theta,)
        Estimated coefficients ``theta_k`` in lag order.
    cov : ndarray, shape (n_theta, n_theta) or None
        Covariance of ``theta`` that the bands use (:attr:`band_method`): for ReLS at
        hyperparameters given by the user, the posterior given them (Remark 2); for tuned
        hyperparameters (``tune=``, ``"obf-auto"``, ``"auto"``), that plus their own
        uncertainty (:attr:`hyperparameter_uncertainty`,
        :mod:`ffid.estimation.uncertainty`); for least squares ``s (Phi^T Phi)^{-1}``
        (None when ``Phi`` is rank deficient). Computed on first access (an
        ``O(n_theta^3)`` step that a fit need not pay when only the estimate is used),
        then kept, read-only.
    noise_variance : float
        The noise variance used (given or estimated).
    noise_variance_method : {"given", "ls-residuals", "tuned", "periods"}
        ``"periods"``: from the period-to-period variation of ``y``
        (``fit_fir(..., period=P, noise_variance="periods")``).
    kernel : Kernel or None
        The kernel used; None for least squares.
    log_marginal_likelihood : float or None
        ``log p(y | kernel, noise_variance)`` for ReLS; None for least squares.
    n_samples : int
        Number of regression rows (all records).
    n_records : int
    edges : {"zero", "valid", "periodic"}
    tuning : TuningResult or None
        How the hyperparameters were tuned (``tune="ml"`` or ``"gcv"``).
    pole_search : PoleSearch or None
        For ``kernel="obf-auto"``: the route, the poles found, the order
        chosen and every candidate with its likelihood.
    selection : KernelSelection or None
        For ``kernel="auto"``: every candidate prior with its cross-validation
        score, and which was chosen (:mod:`ffid.estimation.selection`).
    cov_source : ndarray, callable or None
        What :attr:`cov_conditional` comes from: the covariance itself, or a function of
        no arguments that forms it (holding only what it needs, about the size of the
        covariance).
    hyperparameter_source : HyperparameterUncertainty, callable or None
        What :attr:`hyperparameter_uncertainty` comes from (tuned fits).
    check_source : callable or None
        ``check_source(level)`` gives the :class:`~ffid.estimation.uncertainty.PriorCheck`
        of the fit (it holds the compressed data); None where the data are not held.
    period : int or None
        The period in samples when the records were averaged over their periods
        (``fit_fir(..., edges="periodic", period=...)``); then ``n_samples`` counts
        the rows of the averaged periods.
    n_periods : int or None
        Whole periods averaged in each record.
    band_method : {"posterior", "posterior+hyperparameters", "least-squares"} or None
        What :attr:`cov` holds: the posterior given the hyperparameters, that with the tuned
        hyperparameters' uncertainty, the least-squares covariance, or None (no
        covariance). Derived from the other fields unless given (a model file records it).
    """

    noise_variance: float
    noise_variance_method: str
    kernel: Kernel | None
    log_marginal_likelihood: float | None
    n_samples: int
    n_records: int
    edges: str
    tuning: "TuningResult | None" = None
    pole_search: "PoleSearch | None" = None
    selection: Any = None
    cov_source: Any = field(default=None, repr=False, compare=False)
    period: int | None = None
    n_periods: int | None = None
    hyperparameter_source: Any = field(default=None, repr=False, compare=False)
    check_source: Any = field(default=None, repr=False, compare=False)
    band_method: str | None = None

    def __post_init__(self) -> None:
        if self.band_method is None and self.cov_source is not None:
            method = ("least-squares" if self.kernel is None else
                      "posterior" if self.hyperparameter_source is None else "posterior+hyperparameters")
            object.__setattr__(self, "band_method", method)
        elif self.band_method is not None and self.band_method not in BAND_METHODS:
            raise ValidationError(f"band_method must be one of {BAND_METHODS} or None; got {self.band_method!r}")

    @functools.cached_property
    def cov_conditional(self) -> NDArray[np.float64] | None:
        """Covariance of ``theta`` given the kernel and noise variance (the posterior of
        Remark 2; least squares: ``s (Phi^T Phi)^{-1}``), formed on first access."""
        source = self.cov_source
        with blas_threads("covariance"):
            return readonly(source() if callable(source) else source)

    @functools.cached_property
    def hyperparameter_uncertainty(self) -> Any:
        """The tuned hyperparameters' uncertainty and its share of :attr:`cov`
        (:class:`~ffid.estimation.uncertainty.HyperparameterUncertainty`); None for
        hyperparameters given by the user and for least squares."""
        source = self.hyperparameter_source
        return source() if callable(source) else source

    @functools.cached_property
    def cov(self) -> NDArray[np.float64] | None:
        """The covariance of ``theta`` the bands use (class docstring), formed on first access."""
        base = self.cov_conditional
        hp = self.hyperparameter_uncertainty
        if base is None or hp is None or not hp.labels:
            return base
        return readonly(base + hp.term)

    def prior_check(self, *, level: float = 0.01, warn: bool = True) -> Any:
        """Whether the data the model was fitted on contradict its prior
        (:func:`ffid.estimation.uncertainty.prior_check`); a
        :class:`~ffid.estimation.uncertainty.PriorWarning` when they do and `warn`.

        None for least squares (a flat prior has nothing to contradict). Raises a
        ValidationError for a result that does not hold its data (read from a model
        file): call :func:`ffid.estimation.uncertainty.prior_check` on the data then.
        """
        if self.kernel is None:
            return None
        if self.check_source is None:
            raise ValidationError(
                "this result does not hold the data it was fitted on (a model read from a file?); "
                "use ffid.estimation.uncertainty.prior_check(data, result.kernel, result.noise_variance)"
            )
        kept = self.__dict__.setdefault("_prior_checks", {})  # one check per level (the CLI and the report share it)
        if level not in kept:
            kept[level] = self.check_source(level)
        check = kept[level]
        return check.warn(stacklevel=3) if warn else check

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        # pickles hold the covariances, not the functions that form them (nor the data)
        state["cov_source"] = state["cov_conditional"] = self.cov_conditional
        state["hyperparameter_source"] = state["hyperparameter_uncertainty"] = self.hyperparameter_uncertainty
        state["cov"] = self.cov
        state["check_source"] = None
        state.pop("_prior_checks", None)
        return state

    @property
    def estimator(self) -> Literal["ls", "rels"]:
        """``"ls"`` (least squares, eq. 3) or ``"rels"`` (kernel-regularised, eq. 4-5)."""
        return "ls" if self.kernel is None else "rels"

    @property
    def method(self) -> Literal["ls", "rels"]:
        """Deprecated name of :attr:`estimator`."""
        warnings.warn("FIRResult.method is deprecated; use FIRResult.estimator", DeprecationWarning, stacklevel=2)
        return self.estimator

    @property
    def std(self) -> NDArray[np.float64] | None:
        """Standard deviation of each coefficient from :attr:`cov` (None without one)."""
        if self.cov is None:
            return None
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    def predict(self, u: ArrayLike, *, edges: str | None = None) -> NDArray[np.float64]:
        """``F(q) u`` on the regression rows of `u` (``Phi(u) @ coef``).

        Parameters
        ----------
        u : array_like, shape (N,)
        edges : {"zero", "valid", "periodic"}, optional
            Defaults to the edge convention of the fit; ``"periodic"`` gives the
            steady-state output of a `u` that holds whole periods.
        """
        e = self.edges if edges is None else as_choice(edges, "edges", EDGES)
        return regressor(u, self.window, edges=e) @ self.coef  # type: ignore[arg-type]

    def score(self, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike], *,
              edges: str | None = None) -> Score:
        """Fit %, R^2 and RMSE of :meth:`predict` against `y` on (held-out) records
        (:func:`ffid.estimation.validation.score`)."""
        return score(self, u, y, edges=edges)

    def residual_analysis(self, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike], *,
                          max_lag: int = 25, level: float = 0.01, edges: str | None = None) -> ResidualAnalysis:
        """Whiteness of the residuals and their independence of `u`
        (:func:`ffid.estimation.validation.residual_analysis`)."""
        return residual_analysis(self, u, y, max_lag=max_lag, level=level, edges=edges)

    def window_check(self, *, fraction: float = 0.1, n_std: float = 2.0, threshold: float = 0.01) -> WindowCheck:
        """Energy of the estimate in the outer lags of each side of the window
        (:func:`ffid.estimation.validation.window_check`)."""
        return window_check(self, fraction=fraction, n_std=n_std, threshold=threshold)

    def feedforward(self, r: ArrayLike, *, clip: bool = False) -> Any:
        """The feedforward signal ``F(q) r`` with its pre-actuation.

        See :func:`ffid.signals.apply_fir`: the signal lives on the extended
        axis ``t = -n_ac .. N-1+n_c`` (``clip=True`` keeps ``0 .. N-1``).
        """
        return apply_fir(self, r, clip=clip)

    def plot(self, *, dt: float | None = None, title: str | None = None) -> Any:
        """The impulse response with its 2-sigma band over the Bode diagram with its band.

        Returns the :class:`matplotlib.figure.Figure` (:func:`ffid.report.summary_figure`,
        the figure of ``ffid fit --plot``); `dt` in s puts time and Hz on the axes.
        """
        from ffid.report import summary_figure

        return summary_figure(self, dt=dt, title=title)

    def frequency_band(self, w: ArrayLike, *, band: float = 1.96, fs: float | None = None) -> FrequencyBand:
        """The ``band``-sigma credible region of ``F(e^{iw})`` in magnitude and phase.

        See :func:`ffid.frequency_band.frequency_band`; `w` in rad/sample, or in Hz with
        `fs`. A least-squares fit has no covariance, hence no band (ValidationError).
        """
        return frequency_band(self.lags, self.coef, self.cov, w, band=band, fs=fs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (coefficients, standard deviations, kernel, likelihood)."""
        std = self.std
        return {
            "lags": self.lags.tolist(),
            "coef": self.coef.tolist(),
            "std": None if std is None else std.tolist(),
            "band_method": self.band_method,
            "hyperparameter_uncertainty": (None if self.hyperparameter_uncertainty is None
                                           else self.hyperparameter_uncertainty.to_dict()),
            "noise_variance": self.noise_variance,
            "noise_variance_method": self.noise_variance_method,
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "log_marginal_likelihood": self.log_marginal_likelihood,
            "n_samples": self.n_samples,
            "n_records": self.n_records,
            "edges": self.edges,
            "tuning": None if self.tuning is None else self.tuning.to_dict(),
            "pole_search": None if self.pole_search is None else self.pole_search.to_dict(),
            "period": self.period,
            "n_periods": self.n_periods,
            **({} if self.selection is None else {"selection": self.selection.to_dict()}),
        }


@dataclass(frozen=True)
class StartRecord:
    """One optimiser start: where it began and ended, and how.

    ``converged`` is true only when the end is a stationary point: its projected gradient
    in the optimiser's coordinates (``projected_gradient``; for GCV and CV of the log
    criterion: analytic for GCV, by central differences for CV) is below the tuner's tolerance
    (:mod:`ffid.estimation.tuning`). ``origin`` says where the start came from:
    ``"given"`` (the kernel as given), ``"pilot"`` (its scale and decay read from a pilot
    estimate, :mod:`ffid.estimation.pilot`), ``"random"`` (a restart) or ``"ray"`` (the best
    point along the common scale of the kernel and the noise variance through the best
    optimum found, a data-driven restart).
    """

    start: dict[str, Any]
    end: dict[str, Any]
    value: float
    converged: bool
    message: str
    n_evaluations: int
    origin: str = "given"
    projected_gradient: float = float("nan")


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune_kernel`.

    Attributes
    ----------
    criterion : {"ml", "gcv", "cv"}
        What was optimised (formerly ``method``, which still works with a
        ``DeprecationWarning``).
    kernel : Kernel
        The kernel at the best optimum.
    noise_variance : float
    noise_variance_method : {"given", "ls-residuals", "tuned"}
    value : float
        Log marginal likelihood (``"ml"``), GCV (``"gcv"``) or cross-validation
        (``"cv"``, mean squared validation error) at the optimum.
    start_value : float
        The same criterion at the starting kernel.
    starts : tuple of StartRecord
        One record per start; start 0 is the given kernel.
    at_bounds : tuple of str
        Coordinates of the optimum that sit on a bound.
    """

    criterion: str
    kernel: Kernel
    noise_variance: float
    noise_variance_method: str
    value: float
    start_value: float
    starts: tuple[StartRecord, ...]
    at_bounds: tuple[str, ...]

    #: Index in :attr:`starts` of the start that gave the optimum (None: no record).
    best_start: int | None = None

    @property
    def converged(self) -> bool:
        """Whether the start that gave the optimum ended on a stationary point (true when
        nothing was tuned)."""
        if not self.starts:
            return True
        return bool(self.starts[self.best_start or 0].converged)

    @property
    def method(self) -> str:
        """Deprecated name of :attr:`criterion`."""
        warnings.warn("TuningResult.method is deprecated; use TuningResult.criterion",
                      DeprecationWarning, stacklevel=2)
        return self.criterion

    def to_dict(self, *, brief: bool = False) -> dict[str, Any]:
        """JSON-ready record. ``brief=True`` (model files, summaries) gives the criterion, its
        value at the start and the optimum, the number of starts and the coordinates on a
        bound, without the kernel and the starts."""
        if brief:
            return {
                "criterion": self.criterion,
                "value": float(self.value),
                "start_value": float(self.start_value),
                "n_starts": len(self.starts),
                "at_bounds": list(self.at_bounds),
                "noise_variance_method": self.noise_variance_method,
            }
        return {
            "criterion": self.criterion,
            "kernel": self.kernel.to_dict(),
            "noise_variance": self.noise_variance,
            "noise_variance_method": self.noise_variance_method,
            "value": self.value,
            "start_value": self.start_value,
            "at_bounds": list(self.at_bounds),
            "converged": self.converged,
            "starts": [
                {"start": _jsonable(r.start), "end": _jsonable(r.end), "value": r.value,
                 "converged": r.converged, "message": r.message, "n_evaluations": r.n_evaluations,
                 "origin": r.origin,
                 "projected_gradient": r.projected_gradient if np.isfinite(r.projected_gradient) else None}
                for r in self.starts
            ],
        }


def _jsonable(values: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in values.items():
        if isinstance(v, tuple):
            out[k] = pole_pairs(v)
        else:
            out[k] = float(v)
    return out


@dataclass(frozen=True)
class PoleCandidate:
    """One candidate order: its extracted poles, the tuned kernel and its log marginal likelihood.

    ``order`` is ``(n_causal, n_anticausal)`` for the impulse route and
    ``(n_poles,)`` for the FRF route. ``n_hyperparameters`` counts the tuned
    real hyperparameters (scale, one per real pole, two per pair, the noise
    variance if tuned) and ``n_samples`` the regression rows, for :attr:`bic`.
    """

    order: tuple[int, ...]
    n_inf: int
    initial_poles: tuple[complex, ...]
    kernel: OBF
    noise_variance: float
    log_marginal_likelihood: float
    n_hyperparameters: int
    n_samples: int
    tuning: "TuningResult" = field(repr=False)

    @property
    def bic(self) -> float:
        """``log ML - (k / 2) log N``, ``k`` the number of tuned hyperparameters (higher is better)."""
        return self.log_marginal_likelihood - 0.5 * self.n_hyperparameters * np.log(self.n_samples)

    def score(self, criterion: str) -> float:
        return self.log_marginal_likelihood if criterion == "ml" else self.bic

    @property
    def at_bounds(self) -> tuple[str, ...]:
        return self.tuning.at_bounds

    def to_dict(self) -> dict[str, Any]:
        return {
            "order": list(self.order),
            "n_inf": self.n_inf,
            "initial_poles": pole_pairs(self.initial_poles),
            "poles": pole_pairs(self.kernel.poles),
            "scale": self.kernel.scale,
            "log_marginal_likelihood": self.log_marginal_likelihood,
            "n_hyperparameters": self.n_hyperparameters,
            "bic": self.bic,
            "at_bounds": list(self.at_bounds),
        }


@dataclass(frozen=True)
class PoleSearch:
    """Outcome of :func:`find_obf_kernel`.

    Attributes
    ----------
    route : {"impulse", "frf"}
    candidates : tuple of PoleCandidate
        Every order evaluated, best (highest log marginal likelihood) first.
    start : tuple of int
        The order the search started from (``order + (n_inf,)``).
    hankel_singular_values : dict or None
        Impulse route: the normalised Hankel singular values of each side of the pilot.
    pilot : dict
        What the poles were extracted from (pilot kernel and its likelihood, or the FRF settings).
    screened : tuple of PoleCandidate
        With screening (:func:`~ffid.estimation.polesearch.find_obf_kernel`, ``screen``): every
        order the search visited, at its extracted poles with only the scale tuned, best
        first; ``candidates`` then holds the orders tuned fully. Empty without screening.
    """

    route: str
    criterion: str
    candidates: tuple[PoleCandidate, ...]
    start: tuple[int, ...]
    pilot: dict[str, Any] = field(default_factory=dict)
    hankel_singular_values: dict[str, list[float]] | None = None
    screened: tuple[PoleCandidate, ...] = ()

    @property
    def best(self) -> PoleCandidate:
        return self.candidates[0]

    @property
    def kernel(self) -> OBF:
        """The chosen kernel, poles and scale tuned."""
        return self.best.kernel

    @property
    def noise_variance(self) -> float:
        return self.best.noise_variance

    def __str__(self) -> str:
        """One line for logs and reports."""
        side = ("causal, anti-causal poles" if self.route == "impulse" else "poles")
        order = ", ".join(str(v) for v in self.best.order)
        return (f"{self.route} route: {side} {order}, n_inf {self.best.n_inf}, chosen by {self.criterion} "
                f"among {len(self.candidates)} candidate orders")

    def to_dict(self, *, brief: bool = False) -> dict[str, Any]:
        """JSON-ready record: route, criterion, order chosen, poles and every candidate.

        ``brief=True`` (the model file's form) leaves out the start, the pilot and the
        Hankel singular values, and gives each candidate only its order and scores.
        """
        out: dict[str, Any] = {
            "route": self.route,
            "criterion": self.criterion,
            "order": list(self.best.order),
            "n_inf": self.best.n_inf,
        }
        if brief:
            out["poles"] = pole_pairs(self.kernel.poles)
            out["candidates"] = [{"order": list(c.order), "n_inf": c.n_inf,
                                  "log_marginal_likelihood": c.log_marginal_likelihood, "bic": c.bic}
                                 for c in self.candidates]
            return out
        out.update({
            "start": list(self.start),
            "poles": pole_pairs(self.kernel.poles),
            "pilot": self.pilot,
            "hankel_singular_values": self.hankel_singular_values,
            "candidates": [c.to_dict() for c in self.candidates],
        })
        if self.screened:
            out["screened"] = [c.to_dict() for c in self.screened]
        return out

    def summary(self) -> dict[str, Any]:
        """Deprecated: ``to_dict(brief=True)``."""
        warnings.warn("PoleSearch.summary() is deprecated; use PoleSearch.to_dict(brief=True)",
                      DeprecationWarning, stacklevel=2)
        return self.to_dict(brief=True)

    def describe(self) -> str:
        """Deprecated: ``str(search)``."""
        warnings.warn("PoleSearch.describe() is deprecated; use str(search)", DeprecationWarning, stacklevel=2)
        return str(self)


@dataclass(frozen=True)
class StructureCandidate:
    """One candidate structure of an OBF kernel, tuned, and its log marginal likelihood."""

    multiplicities: tuple[int, ...]
    n_inf: int
    kernel: Kernel
    noise_variance: float
    log_marginal_likelihood: float
    at_bounds: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "multiplicities": list(self.multiplicities),
            "n_inf": self.n_inf,
            "log_marginal_likelihood": self.log_marginal_likelihood,
            "at_bounds": list(self.at_bounds),
            "kernel": self.kernel.to_dict(),
        }


@dataclass(frozen=True)
class StructureSelection:
    """Outcome of :func:`select_obf_structure`: every candidate, best first."""

    candidates: tuple[StructureCandidate, ...]

    @property
    def best(self) -> StructureCandidate:
        return self.candidates[0]

    def to_dict(self) -> dict[str, Any]:
        return {"candidates": [c.to_dict() for c in self.candidates]}
