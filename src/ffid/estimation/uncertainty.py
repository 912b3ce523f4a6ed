"""Uncertainty of an estimate: the tuned hyperparameters' share, and a check of the prior.

The posterior covariance of ReLS (paper Remark 2) is that of ``theta`` *given* the kernel
and the noise variance. When those were tuned on the same data, their own uncertainty is
left out, and for a low-rank kernel (OBF) that is most of it: the posterior of a rank-``r``
prior has rank ``r``, so it claims certainty about every direction the basis leaves out,
while the estimated poles decide which directions those are. On the paper's Case I
(``docs/uncertainty.md``) the band of ``kernel="obf-auto"`` covered a third of the true
taps for that reason; the error outside the basis' span was as large as the error in it.

:func:`hyperparameter_uncertainty` adds that share by the law of total covariance over the
tuner's coordinates ``x`` (:func:`ffid.estimation.tuning.ml_coordinates`), with ``x``
Gaussian around its optimum by a Laplace approximation (flat prior in ``x``,
``Sigma_x = H^{-1}``, ``H = -d^2 log p(y | x) / dx^2`` at the optimum):

.. math:: \\operatorname{Cov}(\\theta) \\approx
          E_x[\\operatorname{Cov}(\\theta \\mid x)]
          + E_x[(\\hat\\theta(x) - \\hat\\theta(\\hat x))(\\hat\\theta(x) - \\hat\\theta(\\hat x))^T],

both expectations over ``2 p`` symmetric sigma points (and the optimum), ``p`` the number
of coordinates. Both terms matter: for a low-rank kernel the second (the estimate moving
with its poles) restores the directions the basis leaves out; for a TC kernel the first
(the posterior variance of the tail grows fast with the decay) restores the tail, where the
estimate hardly moves but its band does. The deviations are taken about the estimate as
reported, so a mean shift under the spread of ``x`` counts too.

``H`` is the exact Hessian of the tuner's route where it has one (TC kernels with the noise
variance fixed), else central differences of the analytic gradient. Coordinates on (or
within a step of) their bounds are held at their values: there the optimum is not interior
and the Gaussian does not apply. Where ``H`` is not positive definite (a saddle along a
direction, e.g. two copies of a repeated pole moving apart) its eigenvalues are taken by
magnitude, and every direction's standard deviation is capped at ``max_std`` coordinate
units; the record says how many directions were so treated. Cost: ``2 p + 1`` solves with
their covariances (``2 p`` more for the first-order Jacobian kept in the record).

:func:`prior_check` asks whether the data contradict the prior, in the directions the band
is most sensitive to (``docs/uncertainty.md``):

* the *fit* of the data to the prior predictive: ``y^T Sigma^{-1} y`` with ``Sigma = Phi D
  Phi^T + s I`` is chi-square with ``N`` degrees of freedom when the prior and the noise
  variance are right (too large: the prior and the noise together explain less of ``y``
  than it holds);
* *score tests for missing prior variance*: for an added ``c R`` (identity, and two-sided
  TC matrices whose envelopes fall to 1 % over a tenth, a third and all of each side of the
  window), the derivative of ``log p(y)`` at ``c = 0`` is ``(m^T R m - tr(M R)) / 2`` with
  ``m = Phi^T Sigma^{-1} y`` and ``M = Phi^T Sigma^{-1} Phi``; ``m^T R m`` is a weighted sum
  of chi-square variables under the prior, whose upper tail is taken by the Satterthwaite
  approximation (a scaled chi-square with the same mean and variance).

The verdict is at level ``level`` with a Bonferroni correction over the tests. The tests
have power only where the data can see the misfit: a misfit below the noise in every
direction is not detected, and then a fixed kernel's band stays that prior's posterior,
which may not cover (``docs/uncertainty.md``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.linalg
import scipy.stats
from numpy.typing import NDArray

from ffid.estimation.least_squares import rank_deficient
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import ml_coordinates
from ffid.kernels.base import Kernel
from ffid.regression.compression import RegressionData
from ffid.regression.window import LagWindow
from ffid.util.blas import blas_threads
from ffid.util.validation import ValidationError, as_positive_float

__all__ = [
    "HyperparameterUncertainty",
    "PriorCheck",
    "PriorWarning",
    "hyperparameter_uncertainty",
    "least_squares_covariance",
    "prior_check",
]

#: Step of the central differences in the tuner's coordinates.
STEP = 1e-4
#: Default cap on the standard deviation of a direction of the hyperparameter coordinates.
MAX_STD = 1.0


class PriorWarning(UserWarning):
    """The data contradict the prior: its credible bands are not to be trusted
    (:func:`ffid.estimation.uncertainty.prior_check`)."""


@dataclass(frozen=True)
class HyperparameterUncertainty:
    """The Laplace approximation of the tuned hyperparameters' uncertainty, and its share of
    the coefficients' covariance.

    Attributes
    ----------
    labels : tuple of str
        The coordinates included (the tuner's, :func:`ffid.estimation.tuning.ml_coordinates`).
    held : tuple of str
        Coordinates held at their values (on or next to a bound).
    covariance : ndarray, shape (p, p)
        Covariance of the included coordinates (``H^{-1}`` with the treatment of the
        module docstring).
    jacobian : ndarray, shape (n_theta, p)
        ``d theta_hat / dx``.
    curvature : ndarray, shape (p,)
        Eigenvalues of ``H = -d^2 log p(y) / dx^2`` (ascending).
    n_treated : int
        Directions whose eigenvalue was not positive or whose standard deviation was capped.
    term : ndarray, shape (n_theta, n_theta)
        The hyperparameters' share of the covariance of ``theta``:
        ``sum_i w_i [Cov(theta | x_i) + d_i d_i^T] - Cov(theta | x_hat)`` over the sigma
        points ``x_i`` (module docstring), ``d_i = theta_hat(x_i) - theta_hat(x_hat)``.
    """

    labels: tuple[str, ...]
    held: tuple[str, ...]
    covariance: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    curvature: NDArray[np.float64]
    n_treated: int
    term: NDArray[np.float64] = dataclasses.field(repr=False)

    @property
    def definite(self) -> bool:
        """Whether ``H`` is positive definite (the optimum is a strict local maximum)."""
        return bool(self.curvature.size == 0 or self.curvature[0] > 0)

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard deviations of the included coordinates."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def linear_term(self) -> NDArray[np.float64]:
        """``J Sigma_x J^T``: the first-order share of the spread of the estimate (the limit of
        :attr:`term`'s second part for small ``Sigma_x``), for comparison."""
        return self.jacobian @ self.covariance @ self.jacobian.T

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "laplace",
            "labels": list(self.labels),
            "held": list(self.held),
            "std": self.std.tolist(),
            "curvature": self.curvature.tolist(),
            "definite": self.definite,
            "n_treated": self.n_treated,
        }


def hyperparameter_uncertainty(
    data: RegressionData,
    kernel: Kernel,
    noise_variance: float,
    *,
    tune_noise: bool = False,
    hold: Sequence[str] = (),
    step: float = STEP,
    max_std: float = MAX_STD,
) -> HyperparameterUncertainty:
    """The Laplace approximation of the uncertainty of `kernel`'s free hyperparameters.

    Parameters
    ----------
    data : RegressionData
        The data the hyperparameters were tuned on.
    kernel : Kernel
        The tuned kernel; its free (not fixed) hyperparameters are the coordinates.
    noise_variance : float
        The noise variance of the fit.
    tune_noise : bool
        Include ``log noise_variance`` as a coordinate (it was tuned).
    hold : sequence of str
        Coordinate labels to hold (``TuningResult.at_bounds``).
    step : float
        Central-difference step in the coordinates.
    max_std : float
        Cap on the standard deviation of any direction of the coordinates.

    Returns
    -------
    HyperparameterUncertainty
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    step = as_positive_float(step, "step")
    max_std = as_positive_float(max_std, "max_std")
    with blas_threads("hessian"):
        x, labels, lower, upper, kernel_at, gradient, exact = ml_coordinates(data, kernel, noise_variance,
                                                                             tune_noise=tune_noise)
        free = [i for i, label in enumerate(labels)
                if label not in hold and min(x[i] - lower[i], upper[i] - x[i]) > 2 * step]
        n_theta = data.n_params
        hess = np.zeros((len(free), len(free)))
        jac = np.zeros((n_theta, len(free)))
        if exact is not None and free:
            hess = -exact(x)[np.ix_(free, free)]
        for j, i in enumerate(free):
            e = np.zeros(x.size)
            e[i] = step
            grads, coefs = [], []
            for sign in (1.0, -1.0):
                k, s = kernel_at(x + sign * e)
                if exact is None:
                    grads.append(gradient(x + sign * e)[free])
                coefs.append(kernel_solve(data, k, s).coef)
            if exact is None:
                hess[:, j] = -(grads[0] - grads[1]) / (2 * step)
            jac[:, j] = (coefs[0] - coefs[1]) / (2 * step)
    hess = 0.5 * (hess + hess.T)
    if not np.all(np.isfinite(hess)) or not np.all(np.isfinite(jac)):
        raise ValidationError("the marginal likelihood's curvature at the tuned hyperparameters is not finite; "
                              "the band leaves their uncertainty out")
    curv, vecs = np.linalg.eigh(hess) if free else (np.zeros(0), np.zeros((0, 0)))
    floor = 1.0 / max_std**2
    eff = np.maximum(np.abs(curv), floor)
    cov = (vecs / eff) @ vecs.T if free else np.zeros((0, 0))
    with blas_threads("hessian"):
        term = _sigma_point_term(data, x, free, lower, upper, kernel_at, vecs / np.sqrt(eff))
    return HyperparameterUncertainty(
        labels=tuple(labels[i] for i in free),
        held=tuple(label for i, label in enumerate(labels) if i not in free),
        covariance=cov,
        jacobian=jac,
        curvature=curv,
        n_treated=int(np.sum((curv <= 0) | (np.abs(curv) < floor))),
        term=term,
    )


def _sigma_point_term(data: RegressionData, x: NDArray[np.float64], free: list[int], lower: NDArray[np.float64],
                      upper: NDArray[np.float64], kernel_at: Any, axes: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_i w_i [Cov(theta | x_i) + d_i d_i^T] - Cov(theta | x_hat)`` over the symmetric
    sigma points ``x_hat +- sqrt(p + kappa) a_j`` (`axes` ``a_j``: the principal standard
    deviations), ``kappa = max(0, 3 - p)``, weights ``kappa / (p + kappa)`` at the centre and
    ``1 / (2 (p + kappa))`` elsewhere: the mean and covariance of ``x`` are matched, and for one
    or two coordinates its fourth moment too; every weight is non-negative, so the sum is a
    covariance. Points are clipped to the coordinates' bounds."""
    centre = kernel_solve(data, *kernel_at(x))
    c0 = centre.covariance()
    p = len(free)
    if p == 0:
        return np.zeros_like(c0)
    kappa = max(0.0, 3.0 - p)
    spread = math.sqrt(p + kappa)
    w_side = 1.0 / (2.0 * (p + kappa))
    total = (kappa / (p + kappa)) * c0
    for j in range(p):
        for sign in (1.0, -1.0):
            xj = x.copy()
            xj[free] += sign * spread * axes[:, j]
            xj = np.clip(xj, lower, upper)
            sol = kernel_solve(data, *kernel_at(xj))
            d = sol.coef - centre.coef
            total += w_side * (sol.covariance() + np.outer(d, d))
    return total - c0


def least_squares_covariance(data: RegressionData, noise_variance: float) -> NDArray[np.float64] | None:
    """``s (Phi^T Phi)^{-1} = s R_phi^{-1} R_phi^{-T}``: the covariance of the least-squares
    estimate (the posterior under a flat prior); None when ``Phi`` is rank deficient (the
    estimate is then not determined in some directions, so no finite covariance holds)."""
    r = data.R_phi
    if rank_deficient(r):
        return None
    inv = scipy.linalg.solve_triangular(r, np.eye(r.shape[0]), check_finite=False)
    return float(noise_variance) * (inv @ inv.T)


# ------------------------------------------------------------------ prior check


@dataclass(frozen=True)
class PriorCheck:
    """Whether the data contradict the prior (:func:`prior_check`).

    Attributes
    ----------
    level : float
        Significance level of the verdict (Bonferroni over all tests).
    fit_statistic : float
        ``y^T Sigma^{-1} y`` (chi-square with ``n_samples`` degrees of freedom under the prior).
    n_samples : int
    fit_pvalue : float
        Upper-tail probability of `fit_statistic`.
    alternatives : tuple of str
        The added prior variances tested (``"ridge"``, ``"tc(<side>, 1% at <lags>)"``).
    score_pvalues : tuple of float
        Upper-tail probability of each score statistic.
    score_z : tuple of float
        Each score statistic standardised, ``U / sd(U)`` (positive: the data ask for more
        prior variance of that shape).
    """

    level: float
    fit_statistic: float
    n_samples: int
    fit_pvalue: float
    alternatives: tuple[str, ...]
    score_pvalues: tuple[float, ...]
    score_z: tuple[float, ...]

    @property
    def n_tests(self) -> int:
        return 1 + len(self.alternatives)

    @property
    def findings(self) -> tuple[str, ...]:
        """One sentence for each test that rejects at ``level / n_tests``."""
        cut = self.level / self.n_tests
        out = []
        if self.fit_pvalue < cut:
            out.append(f"the data fit the prior predictive worse than chance allows (y' Sigma^-1 y = "
                       f"{self.fit_statistic:.1f} on {self.n_samples} rows, p = {self.fit_pvalue:.2g})")
        for name, p, z in zip(self.alternatives, self.score_pvalues, self.score_z):
            if p < cut:
                out.append(f"the data ask for prior variance the kernel does not have ({name}: z = {z:.1f}, "
                           f"p = {p:.2g})")
        return tuple(out)

    @property
    def consistent(self) -> bool:
        """True when no test rejects: the data do not contradict the prior (which does not
        prove it right: the tests see only misfits above the noise)."""
        return not self.findings

    def message(self) -> str:
        if self.consistent:
            return (f"the data do not contradict the prior at level {self.level:g} ({self.n_tests} tests, "
                    "Bonferroni)")
        return ("the data contradict the prior, so its bands are not to be trusted: "
                + "; ".join(self.findings)
                + " (tune the kernel, use kernel='auto', or add a full-rank term such as Ridge or TC)")

    def warn(self, stacklevel: int = 2) -> "PriorCheck":
        """Issue a :class:`PriorWarning` when the data contradict the prior; return self."""
        if not self.consistent:
            warnings.warn(self.message(), PriorWarning, stacklevel=stacklevel)
        return self

    def to_dict(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "consistent": self.consistent,
            "fit_statistic": self.fit_statistic,
            "n_samples": self.n_samples,
            "fit_pvalue": self.fit_pvalue,
            "alternatives": list(self.alternatives),
            "score_pvalues": list(self.score_pvalues),
            "score_z": list(self.score_z),
            "findings": list(self.findings),
        }


def _alternatives(window: LagWindow) -> list[tuple[str, NDArray[np.float64]]]:
    """The added prior variances of the score tests: the identity, and on each side of the
    window a TC matrix ``lambda^max(i, j)`` (``i, j`` counted from lag 0 outwards) whose
    envelope falls to 1 % over a tenth, a third and all of that side."""
    lags = window.lags
    out = [("ridge", np.eye(lags.size))]
    for side, on in (("causal", lags >= 1), ("anticausal", lags <= 0)):
        n = int(np.sum(on))
        if n < 2:
            continue
        dist = np.where(on, np.abs(lags), 0)
        idx = np.flatnonzero(on)
        for frac in (0.1, 1 / 3, 1.0):
            reach = max(1.0, frac * n)
            decay = 0.01 ** (1.0 / reach)
            mat = np.zeros((lags.size, lags.size))
            d = dist[idx]
            mat[np.ix_(idx, idx)] = decay ** np.maximum.outer(d, d)
            out.append((f"tc({side}, 1% at {int(round(reach))} lags)", mat))
    return out


def prior_check(data: RegressionData, kernel: Kernel, noise_variance: float, *,
                level: float = 0.01) -> PriorCheck:
    """Test the prior ``theta ~ N(0, D)`` and the noise variance against the data.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel
    noise_variance : float
    level : float
        Significance level in (0, 1), shared by all tests (Bonferroni).

    Returns
    -------
    PriorCheck

    Notes
    -----
    Costs about ``n_theta^3`` per alternative (the products ``M R``); module docstring.
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    level = as_positive_float(level, "level")
    if not level < 1:
        raise ValidationError(f"level must be in (0, 1); got {level!r}")
    with blas_threads("solve"):
        sol = kernel_solve(data, kernel, noise_variance)
        n = data.n_samples
        fit = float((data.rss_ls + sol.rho2) / sol.noise_variance)
        fit_p = float(scipy.stats.chi2.sf(fit, n))
        m, big = sol.gradient_terms()
        names, pvals, zs = [], [], []
        for name, r in _alternatives(data.window):
            if data.n_inputs > 1:  # the same added variance on every input's filter of the row
                r = scipy.linalg.block_diag(*[r] * data.n_inputs)
            a = big @ r
            t1 = float(np.trace(a))
            t2 = float(np.sum(a * a.T))
            q = float(m @ r @ m)
            if t1 <= 0 or t2 <= 0:
                continue
            # Satterthwaite: q ~ c chi2(nu) with c nu = t1, 2 c^2 nu = 2 t2
            c, nu = t2 / t1, t1 * t1 / t2
            names.append(name)
            pvals.append(float(scipy.stats.chi2.sf(q / c, nu)))
            zs.append((q - t1) / math.sqrt(2.0 * t2))
    return PriorCheck(level=level, fit_statistic=fit, n_samples=n, fit_pvalue=fit_p,
                      alternatives=tuple(names), score_pvalues=tuple(pvals), score_z=tuple(zs))
