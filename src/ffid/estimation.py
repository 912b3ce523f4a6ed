"""Least squares and kernel-regularised least squares for non-causal FIR models.

Everything here works from :class:`~ffid.structure.RegressionData`, the
triangular factor ``R`` of ``[Phi y]``, so no formula touches the N samples:

* least squares (paper eq. 3) by the orthogonal factorisation, never the normal
  equations (NOTES item 11);
* ReLS (paper eq. 4-5) in the factored form ``D = L L^T``, ``theta = L beta``
  (NOTES item 6), which is exact for singular (low-rank) kernels;
* the posterior covariance of ``theta`` (Remark 2) and the log marginal
  likelihood of the data under the prior ``theta ~ N(0, D)``.

See ``docs/conventions.md`` for lags, shapes and edges.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, Sequence

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ffid._validation import (
    NumericalWarning,
    ValidationError,
    as_choice,
    as_positive_float,
    as_real_array,
    require_excitation,
)
from ffid.solvers import kernel_solve
from ffid.kernels import Kernel
from ffid.structure import EDGES, LagWindow, RegressionData, regressor

if TYPE_CHECKING:
    from ffid.polefit import FRFEstimate, PoleSearch
    from ffid.tuning import TuningResult

__all__ = [
    "AUTO_OBF",
    "FIRResult",
    "KernelFIR",
    "NumericalWarning",
    "estimate",
    "fit_fir",
]


# ------------------------------------------------------------------ internals


def _rank_deficient(r: NDArray[np.float64]) -> bool:
    """Whether the square triangular factor `r` has a diagonal entry at working-precision zero."""
    diag = np.abs(np.diag(r))
    return bool(diag.size and diag.min() <= diag.size * np.finfo(float).eps * diag.max())


def _ls_solution(data: RegressionData) -> NDArray[np.float64]:
    """Least squares from the triangular factor: ``R_phi theta = Q^T y`` (eq. 3)."""
    r = data.R_phi
    n = r.shape[0]
    if data.n_samples < n:
        raise ValidationError(
            f"least squares needs at least n_theta={n} regression rows; got {data.n_samples} "
            "(use a kernel, or a longer record)"
        )
    if _rank_deficient(r):
        warnings.warn(
            "the regressor Phi is rank deficient to working precision; least squares returns "
            "the minimum-norm solution (SVD) instead of the unique one",
            NumericalWarning,
            stacklevel=3,
        )
        return scipy.linalg.lstsq(r, data.r_proj, cond=None, check_finite=False)[0]
    return scipy.linalg.solve_triangular(r, data.r_proj, check_finite=False)


def _estimated_noise_variance(data: RegressionData) -> float:
    """Unbiased noise variance from least-squares residuals, ``rss / (N - n_theta)``."""
    n = data.window.n_theta
    dof = data.n_samples - n
    if dof <= 0:
        raise ValidationError(
            "noise_variance='estimate' needs more regression rows than coefficients "
            f"(N > n_theta={n}); got N={data.n_samples}. Give noise_variance as a number"
        )
    if _rank_deficient(data.R_phi):
        warnings.warn(
            "the regressor Phi is rank deficient to working precision; the least-squares "
            "residual used to estimate the noise variance is the minimum-norm one",
            NumericalWarning,
            stacklevel=3,
        )
    value = data.rss_ls / dof
    if not value > 0:
        raise ValidationError(
            "noise_variance='estimate' found zero least-squares residual (noise-free data?); "
            "give noise_variance as a positive number"
        )
    return value


def _resolve_noise_variance(data: RegressionData, noise_variance: Any) -> tuple[float, str]:
    if isinstance(noise_variance, str):
        as_choice(noise_variance, "noise_variance", ("estimate",))
        return _estimated_noise_variance(data), "ls-residuals"
    return as_positive_float(noise_variance, "noise_variance"), "given"


#: The kernel name that asks for an OBF kernel whose poles are found from the data
#: (:func:`ffid.polefit.find_obf_kernel`).
AUTO_OBF = "obf-auto"
POLE_ROUTES = ("impulse", "frf")


def _check_kernel(kernel: Any) -> Kernel | str | None:
    if kernel is None or isinstance(kernel, Kernel):
        return kernel
    if isinstance(kernel, str):
        if kernel == AUTO_OBF:
            return kernel
        raise ValidationError(f"kernel must be a ffid.kernels.Kernel, None or {AUTO_OBF!r}; got {kernel!r}")
    raise TypeError(f"kernel must be a ffid.kernels.Kernel, None or {AUTO_OBF!r}; got {type(kernel).__name__}")


def _frozen(a: NDArray[Any] | None) -> NDArray[Any] | None:
    if a is None:
        return None
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


class _OnRequest:
    """Data descriptor for :attr:`FIRResult.cov`: holds an array, None, or a function of no
    arguments that gives the array, which is then called on first access and its (read-only)
    result kept. A ReLS fit thus costs no ``O(n_theta^3)`` inverse unless the covariance is
    used; the function holds only the triangular factor it needs (about the size of the
    covariance itself)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = "_" + name

    def __get__(self, obj: Any, objtype: Any = None) -> Any:
        if obj is None:
            raise AttributeError(self.slot[1:])  # a dataclass field without default
        value = obj.__dict__[self.slot]
        if callable(value):
            value = _frozen(value())
            obj.__dict__[self.slot] = value
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self.slot] = value


# -------------------------------------------------------------------- public


@dataclass(frozen=True)
class FIRResult:
    """An estimated non-causal FIR model ``y = F(q) u + v``.

    Attributes
    ----------
    lags : ndarray of int, shape (n_theta,)
        ``-n_ac, ..., n_c``.
    coef : ndarray, shape (n_theta,)
        Estimated coefficients ``theta_k`` in lag order.
    cov : ndarray, shape (n_theta, n_theta) or None
        Posterior covariance of ``theta`` (ReLS); None for least squares.
        Computed on first access (an ``O(n_theta^3)`` inverse that a fit
        need not pay when only the estimate is used), then kept.
    noise_variance : float
        The noise variance used (given or estimated).
    noise_variance_method : {"given", "ls-residuals"}
    kernel : Kernel or None
        The kernel used; None for least squares.
    log_marginal_likelihood : float or None
        ``log p(y | kernel, noise_variance)`` for ReLS; None for least squares.
    n_samples : int
        Number of regression rows (all records).
    n_records : int
    edges : {"zero", "valid"}
    tuning : TuningResult or None
        How the hyperparameters were tuned (``tune="ml"`` or ``"gcv"``).
    pole_search : PoleSearch or None
        For ``kernel="obf-auto"``: the route, the poles found, the order
        chosen and every candidate with its likelihood.
    """

    lags: NDArray[np.int64]
    coef: NDArray[np.float64]
    cov: NDArray[np.float64] | None = _OnRequest()  # type: ignore[assignment]
    noise_variance: float
    noise_variance_method: str
    kernel: Kernel | None
    log_marginal_likelihood: float | None
    n_samples: int
    n_records: int
    edges: str
    tuning: "TuningResult | None" = None
    pole_search: "PoleSearch | None" = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cov"] = self.cov  # pickles hold the covariance, not the function that forms it
        return state

    @property
    def window(self) -> LagWindow:
        return LagWindow(int(-self.lags[0]), int(self.lags[-1]))

    @property
    def n_ac(self) -> int:
        return int(-self.lags[0])

    @property
    def n_c(self) -> int:
        return int(self.lags[-1])

    @property
    def method(self) -> Literal["ls", "rels"]:
        return "ls" if self.kernel is None else "rels"

    @property
    def std(self) -> NDArray[np.float64] | None:
        """Posterior standard deviation of each coefficient (None for least squares)."""
        if self.cov is None:
            return None
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    def predict(self, u: ArrayLike, *, edges: str | None = None) -> NDArray[np.float64]:
        """``F(q) u`` on the regression rows of `u` (``Phi(u) @ coef``).

        Parameters
        ----------
        u : array_like, shape (N,)
        edges : {"zero", "valid"}, optional
            Defaults to the edge convention of the fit.
        """
        e = self.edges if edges is None else as_choice(edges, "edges", EDGES)
        return regressor(u, self.window, edges=e) @ self.coef  # type: ignore[arg-type]

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        """``F(e^{i w}) = sum_k theta_k e^{-i w k}``.

        Parameters
        ----------
        w : array_like
            Frequencies in rad/sample, or in Hz when `fs` is given.
        fs : float, optional
            Sampling frequency in Hz.
        """
        w = as_real_array(w, "w")
        if fs is not None:
            w = 2 * np.pi * w / as_positive_float(fs, "fs")
        return np.exp(-1j * np.multiply.outer(w, self.lags)) @ self.coef

    def feedforward(self, r: ArrayLike, *, clip: bool = False) -> Any:
        """The feedforward signal ``F(q) r`` with its pre-actuation.

        See :func:`ffid.feedforward.apply_fir`: the signal lives on the extended
        axis ``t = -n_ac .. N-1+n_c`` (``clip=True`` keeps ``0 .. N-1``).
        """
        from ffid.feedforward import apply_fir

        return apply_fir(self, r, clip=clip)

    def save(self, path: Any, *, dt: float | None = None, command: str | None = None,
             include_cov: bool = False, inputs: Sequence[Any] = ()) -> Any:
        """Write a model file (``docs/model-file.md``); see :func:`ffid.modelfile.save_model`."""
        from ffid.modelfile import save_model

        return save_model(self, path, dt=dt, command=command, include_cov=include_cov, inputs=inputs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (coefficients, standard deviations, kernel, likelihood)."""
        std = self.std
        return {
            "lags": self.lags.tolist(),
            "coef": self.coef.tolist(),
            "std": None if std is None else std.tolist(),
            "noise_variance": self.noise_variance,
            "noise_variance_method": self.noise_variance_method,
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "log_marginal_likelihood": self.log_marginal_likelihood,
            "n_samples": self.n_samples,
            "n_records": self.n_records,
            "edges": self.edges,
            "tuning": None if self.tuning is None else self.tuning.to_dict(),
            "pole_search": None if self.pole_search is None else self.pole_search.to_dict(),
        }


def estimate(
    data: RegressionData,
    *,
    kernel: Kernel | Literal["obf-auto"] | None = None,
    noise_variance: float | Literal["estimate", "tune"] = "estimate",
    tune: Literal["ml", "gcv"] | None = None,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    frf: "FRFEstimate | None" = None,
) -> FIRResult:
    """Estimate the coefficients from regression data.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel, "obf-auto" or None
        None gives least squares (eq. 3); a kernel gives ReLS (eq. 4-5), the
        posterior mean under ``theta ~ N(0, D)``. ``"obf-auto"``: the OBF
        kernel with poles and order found from the data and tuned by marginal
        likelihood (:func:`ffid.polefit.find_obf_kernel`; implies ``tune="ml"``).
    noise_variance : float, "estimate" or "tune"
        ``sigma^2`` of eq. (4). ``"estimate"``: ``rss_LS / (N - n_theta)``
        from the least-squares residuals (the field's default). ``"tune"``:
        tuned jointly with the kernel (``tune="ml"`` only).
    tune : {"ml", "gcv"} or None
        Tune the kernel's free hyperparameters first, by marginal likelihood
        (empirical Bayes) or GCV (:func:`ffid.tuning.tune_kernel`).
    n_restarts : int
        Extra random starts for tuning.
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    frf : FRFEstimate, optional
        With ``kernel="obf-auto"``: find the poles from this frequency
        response (:func:`ffid.polefit.frf_estimate`) instead of a pilot
        impulse response.

    Returns
    -------
    FIRResult
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    kernel = _check_kernel(kernel)
    require_excitation(data.R_phi, "u")
    common = dict(
        lags=_frozen(data.window.lags),
        n_samples=data.n_samples,
        n_records=data.n_records,
        edges=data.edges,
    )
    if kernel == AUTO_OBF:
        return _estimate_auto_obf(data, common, noise_variance=noise_variance, tune=tune,
                                  n_restarts=n_restarts, rng=rng, frf=frf)
    if frf is not None:
        raise ValidationError(f"frf applies to kernel={AUTO_OBF!r}; got kernel={kernel!r}")
    assert not isinstance(kernel, str)
    if tune is not None:
        from ffid.tuning import tune_kernel

        tune = as_choice(tune, "tune", ("ml", "gcv"))  # type: ignore[assignment]
        if kernel is None:
            raise ValidationError(f"tune={tune!r} needs a kernel; got kernel=None (least squares has no hyperparameters)")
        tuning = tune_kernel(data, kernel, method=tune, noise_variance=noise_variance,  # type: ignore[arg-type]
                             n_restarts=n_restarts, rng=rng)
        return _tuned_result(data, common, tuning)
    if noise_variance == "tune":
        raise ValidationError("noise_variance='tune' needs tune='ml'; got tune=None")
    s, how = _resolve_noise_variance(data, noise_variance)
    if kernel is None:
        coef = _ls_solution(data)
        return FIRResult(coef=_frozen(coef), cov=None, noise_variance=s, noise_variance_method=how,
                         kernel=None, log_marginal_likelihood=None, **common)  # type: ignore[arg-type]
    sol = kernel_solve(data, kernel, s)
    return FIRResult(coef=_frozen(sol.coef), cov=sol.covariance_function(), noise_variance=s,
                     noise_variance_method=how, kernel=kernel,
                     log_marginal_likelihood=sol.log_ml, **common)  # type: ignore[arg-type]


def _estimate_auto_obf(data: RegressionData, common: dict[str, Any], *, noise_variance: Any, tune: Any,
                       n_restarts: int, rng: Any, frf: Any) -> FIRResult:
    """ReLS with the OBF kernel found from the data (``kernel="obf-auto"``)."""
    from ffid.polefit import find_obf_kernel

    if tune is not None and tune != "ml":
        raise ValidationError(f"kernel={AUTO_OBF!r} is tuned by marginal likelihood; got tune={tune!r} (give 'ml' or None)")
    search = find_obf_kernel(data, frf=frf, noise_variance=noise_variance, n_restarts=n_restarts, rng=rng)
    return _tuned_result(data, common, search.best.tuning, pole_search=search)


def _tuned_result(data: RegressionData, common: dict[str, Any], tuning: "TuningResult",
                  pole_search: "PoleSearch | None" = None) -> FIRResult:
    """ReLS at the tuned kernel and noise variance, with the tuning (and pole search) on the result."""
    sol = kernel_solve(data, tuning.kernel, tuning.noise_variance)
    return FIRResult(coef=_frozen(sol.coef), cov=sol.covariance_function(), noise_variance=tuning.noise_variance,
                     noise_variance_method=tuning.noise_variance_method, kernel=tuning.kernel,
                     log_marginal_likelihood=sol.log_ml, tuning=tuning, pole_search=pole_search,
                     **common)  # type: ignore[arg-type]


def fit_fir(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    *,
    n_ac: int,
    n_c: int,
    kernel: Kernel | Literal["obf-auto"] | None = None,
    noise_variance: float | Literal["estimate", "tune"] = "estimate",
    edges: Literal["zero", "valid"] = "zero",
    tune: Literal["ml", "gcv"] | None = None,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    method: Literal["auto", "qr", "gram"] = "auto",
    pole_route: Literal["impulse", "frf"] = "impulse",
) -> FIRResult:
    """Estimate a non-causal FIR model ``y = F(q) u + v`` on lags ``-n_ac..n_c``.

    For the inverse model of the paper, `u` is the measured closed-loop output
    and `y` the reference: ``r = F(q) y_meas + v``.

    Parameters
    ----------
    u, y : array_like or list of array_like
        One record, or a list of records (experiments) of equal lengths pairwise.
    n_ac, n_c : int
        Anti-causal (preview) and strictly causal lags.
    kernel : Kernel, "obf-auto" or None
        None: least squares (eq. 3). A kernel: ReLS (eq. 4-5). ``"obf-auto"``:
        ReLS with the OBF kernel whose poles and order are found from the data
        (:func:`ffid.polefit.find_obf_kernel`, tuned by marginal likelihood);
        the result's ``pole_search`` records the route, poles and order.
    noise_variance : float, "estimate" or "tune"
        ``sigma^2``; ``"estimate"`` uses the least-squares residuals;
        ``"tune"`` tunes it with the kernel (``tune="ml"``).
    edges : {"zero", "valid"}
        Samples outside a record are zero, or the rows that need them are
        dropped (NOTES item 9).
    tune : {"ml", "gcv"} or None
        Tune the kernel's free hyperparameters by marginal likelihood or GCV
        (see :func:`ffid.tuning.tune_kernel`); the result's ``kernel`` is the
        tuned one and ``tuning`` records every start.
    n_restarts : int
        Extra random starts for tuning.
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    method : {"auto", "qr", "gram"}
        How the regression data are compressed (``docs/conventions.md``):
        QR of the formed regressor, or the FFT Gram statistics without forming
        it (long records); ``"auto"`` picks by memory.
    pole_route : {"impulse", "frf"}
        With ``kernel="obf-auto"``: extract the poles from a pilot two-sided
        TC estimate (``"impulse"``) or from a Welch frequency response of
        `u` and `y` (``"frf"``, :func:`ffid.polefit.frf_estimate`).

    Returns
    -------
    FIRResult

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
    window = LagWindow(n_ac, n_c)
    route = as_choice(pole_route, "pole_route", POLE_ROUTES)
    if route != "impulse" and kernel != AUTO_OBF:
        raise ValidationError(f"pole_route applies to kernel={AUTO_OBF!r}; got kernel={kernel!r}")
    data = RegressionData.from_signals(u, y, window, edges=edges, method=method)
    frf = None
    if route == "frf":
        from ffid.polefit import frf_estimate

        frf = frf_estimate(u, y)
    return estimate(data, kernel=kernel, noise_variance=noise_variance, tune=tune,
                    n_restarts=n_restarts, rng=rng, frf=frf)


class KernelFIR:
    """Non-causal FIR estimator in the scikit-learn style.

    ``__init__`` only stores the options; :meth:`fit` validates them, fits and
    returns ``self``. Learned attributes end in ``_``.

    Parameters
    ----------
    n_ac, n_c : int
    kernel : Kernel, "obf-auto" or None
    noise_variance : float, "estimate" or "tune"
    edges : {"zero", "valid"}
    tune : {"ml", "gcv"} or None
    n_restarts : int
    rng : numpy.random.Generator, int or None
    method : {"auto", "qr", "gram"}
    pole_route : {"impulse", "frf"}

    Attributes
    ----------
    result_ : FIRResult
    coef_, lags_, cov_, noise_variance_, kernel_ : as in :class:`FIRResult`
    """

    _param_names = ("n_ac", "n_c", "kernel", "noise_variance", "edges", "tune", "n_restarts", "rng", "method",
                    "pole_route")

    def __init__(
        self,
        *,
        n_ac: int,
        n_c: int,
        kernel: Kernel | Literal["obf-auto"] | None = None,
        noise_variance: float | Literal["estimate", "tune"] = "estimate",
        edges: Literal["zero", "valid"] = "zero",
        tune: Literal["ml", "gcv"] | None = None,
        n_restarts: int = 0,
        rng: np.random.Generator | int | None = None,
        method: Literal["auto", "qr", "gram"] = "auto",
        pole_route: Literal["impulse", "frf"] = "impulse",
    ) -> None:
        self.n_ac = n_ac
        self.n_c = n_c
        self.kernel = kernel
        self.noise_variance = noise_variance
        self.edges = edges
        self.tune = tune
        self.n_restarts = n_restarts
        self.rng = rng
        self.method = method
        self.pole_route = pole_route

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self._param_names}

    def set_params(self, **params: Any) -> "KernelFIR":
        for key, value in params.items():
            if key not in self._param_names:
                raise ValidationError(
                    f"unknown parameter {key!r} for KernelFIR; expected one of {list(self._param_names)}"
                )
            setattr(self, key, value)
        return self

    def fit(self, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike]) -> "KernelFIR":
        self.result_ = fit_fir(u, y, **self.get_params())
        self.coef_ = self.result_.coef
        self.lags_ = self.result_.lags
        self.cov_ = self.result_.cov
        self.noise_variance_ = self.result_.noise_variance
        self.kernel_ = self.result_.kernel
        return self

    def _fitted(self) -> FIRResult:
        if not hasattr(self, "result_"):
            raise RuntimeError("this KernelFIR is not fitted yet; call fit(u, y) first")
        return self.result_

    def predict(self, u: ArrayLike) -> NDArray[np.float64]:
        return self._fitted().predict(u)

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        return self._fitted().frequency_response(w, fs=fs)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self._param_names)
        return f"KernelFIR({args})"
