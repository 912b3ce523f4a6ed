"""Criteria for hyperparameters: the marginal likelihood (with its gradient) and GCV.

Both are computed from :class:`~ffid.structure.RegressionData` (the triangular
factor ``R`` of ``[Phi y]``) and a kernel factor ``L`` (``D = L L^T``, rank
``r``), so their cost does not grow with the number of samples and is
``O(n_theta^2 r)`` for a rank-``r`` kernel.

With ``s = sigma^2`` and ``Sigma = Phi D Phi^T + s I_N`` the log marginal
likelihood is ``log N(y; 0, Sigma)``. One QR factorisation

``[[R_phi L, R_phi^{-T} Phi^T y], [sqrt(s) I_r, 0]] = Q [[Rb, qb], [0, rho]]``

gives everything (``Rb^T Rb = P = L^T Phi^T Phi L + s I_r``):

* ``log det Sigma = (N - r) log s + 2 sum log |diag Rb|`` (determinant lemma);
* ``y^T Sigma^{-1} y = (rss_LS + rho^2) / s`` (Woodbury);
* the ReLS estimate ``theta = L Rb^{-1} qb`` (paper eq. 4-5, factored form of
  NOTES item 6) and its posterior covariance ``s (L Rb^{-1})(L Rb^{-1})^T``.

The gradient by a kernel hyperparameter ``h`` is
``1/2 (m^T D_h m - tr(M D_h))`` with ``m = Phi^T Sigma^{-1} y = Phi^T e / s``
(``e`` the ReLS residual) and ``M = Phi^T Sigma^{-1} Phi``; by the noise
variance it is ``1/2 (||e||^2 / s^2 - (N - r) / s - tr(P^{-1}))``
(Rasmussen & Williams 2006, eq. 5.9, in compressed form).

GCV is ``N ||e||^2 / (N - df)^2`` with ``df = tr(hat matrix) = r - s tr(P^{-1})``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ffid._validation import as_positive_float
from ffid.kernels import Kernel
from ffid.structure import RegressionData

__all__ = ["log_marginal_likelihood", "gcv", "FactoredSolve", "factored_solve", "kernel_gradient", "factor_gradient", "noise_gradient"]


@dataclass(frozen=True)
class FactoredSolve:
    """The QR of the factored ReLS problem for one (kernel factor, noise variance)."""

    data: RegressionData
    factor: NDArray[np.float64]
    noise_variance: float
    rb: NDArray[np.float64]
    beta: NDArray[np.float64]
    rho2: float

    @property
    def rank(self) -> int:
        return self.factor.shape[1]

    @property
    def coef(self) -> NDArray[np.float64]:
        return self.factor @ self.beta

    def residual_in_column_space(self) -> NDArray[np.float64]:
        """``Q^T y - R_phi theta``; ``||e||^2 = rss_LS + ||this||^2``."""
        return self.data.r_proj - self.data.R_phi @ self.coef

    @property
    def rss(self) -> float:
        """``||y - Phi theta||^2`` of the ReLS estimate."""
        d = self.residual_in_column_space()
        return float(self.data.rss_ls + d @ d)

    def rb_inv(self) -> NDArray[np.float64]:
        return scipy.linalg.solve_triangular(self.rb, np.eye(self.rank), check_finite=False)

    def covariance(self) -> NDArray[np.float64]:
        """Posterior covariance ``s (L Rb^{-1})(L Rb^{-1})^T`` (Remark 2)."""
        if self.rank == 0:
            n = self.factor.shape[0]
            return np.zeros((n, n))
        w = scipy.linalg.solve_triangular(self.rb, self.factor.T, trans="T", check_finite=False)
        return self.noise_variance * (w.T @ w)

    @property
    def log_ml(self) -> float:
        s = self.noise_variance
        n_rows = self.data.n_samples
        logdet = (n_rows - self.rank) * np.log(s) + 2.0 * np.sum(np.log(np.abs(np.diag(self.rb))))
        quad = (self.data.rss_ls + self.rho2) / s
        return float(-0.5 * (quad + logdet + n_rows * np.log(2 * np.pi)))

    def trace_p_inv(self) -> float:
        """``tr(P^{-1}) = ||Rb^{-1}||_F^2``."""
        if self.rank == 0:
            return 0.0
        return float(np.sum(self.rb_inv() ** 2))

    def dof(self) -> float:
        """Degrees of freedom ``tr(Phi (Phi^T Phi + s D^+)^{-1} Phi^T) = r - s tr(P^{-1})``."""
        return self.rank - self.noise_variance * self.trace_p_inv()

    def m_vector(self) -> NDArray[np.float64]:
        """``m = Phi^T Sigma^{-1} y = Phi^T e / s`` with ``e`` the ReLS residual."""
        return self.data.R_phi.T @ self.residual_in_column_space() / self.noise_variance

    def m_times_factor(self) -> NDArray[np.float64]:
        """``M L`` with ``M = Phi^T Sigma^{-1} Phi``, in ``O(n_theta^2 r)`` (no ``M`` formed).

        ``M L = R^T (A - Q1 (Q1^T A)) / s`` with ``A = R_phi L`` and ``Q1 = A Rb^{-1}``.
        """
        r = self.data.R_phi
        a = r @ self.factor
        if self.rank == 0:
            return r.T @ a / self.noise_variance
        q1 = scipy.linalg.solve_triangular(self.rb, a.T, trans="T", check_finite=False).T
        return r.T @ (a - q1 @ (q1.T @ a)) / self.noise_variance

    def gradient_terms(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``m = Phi^T Sigma^{-1} y`` and ``M = Phi^T Sigma^{-1} Phi`` (module docstring)."""
        s = self.noise_variance
        r = self.data.R_phi
        m = self.m_vector()
        if self.rank == 0:
            return m, self.data.gram / s
        q1 = scipy.linalg.solve_triangular(self.rb, (r @ self.factor).T, trans="T", check_finite=False).T
        rq = r.T @ q1
        big = (self.data.gram - rq @ rq.T) / s
        return m, big


def factored_solve(data: RegressionData, factor: NDArray[np.float64], noise_variance: float) -> FactoredSolve:
    """One QR of ``[[R_phi L, Q^T y], [sqrt(s) I, 0]]`` (module docstring)."""
    n, rank = factor.shape
    s = float(noise_variance)
    if rank == 0:
        return FactoredSolve(data, factor, s, np.zeros((0, 0)), np.zeros(0), float(data.r_proj @ data.r_proj))
    aug = np.zeros((n + rank, rank + 1))
    aug[:n, :rank] = data.R_phi @ factor
    aug[:n, rank] = data.r_proj
    aug[n:, :rank] = np.sqrt(s) * np.eye(rank)
    r_aug = scipy.linalg.qr(aug, mode="r", overwrite_a=True, check_finite=False)[0]
    rb = r_aug[:rank, :rank]
    qb = r_aug[:rank, rank]
    rho2 = float(r_aug[rank, rank] ** 2) if r_aug.shape[0] > rank else 0.0
    beta = scipy.linalg.solve_triangular(rb, qb, check_finite=False)
    return FactoredSolve(data, factor, s, rb, beta, rho2)


def log_marginal_likelihood(
    data: RegressionData,
    kernel: Kernel,
    noise_variance: float,
    *,
    gradient: bool = False,
) -> float | tuple[float, dict[str, float]]:
    """``log N(y; 0, Phi D Phi^T + sigma^2 I_N)`` from compressed data.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel
    noise_variance : float
    gradient : bool
        Also return the derivatives by every scalar hyperparameter of the
        kernel (natural units, names as in ``kernel.hyperparameters``) and by
        ``"noise_variance"``. Pole hyperparameters are not included (see
        :mod:`ffid.tuning`, which differentiates them through the basis).

    Returns
    -------
    float, or (float, dict)
    """
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel; got {type(kernel).__name__}")
    s = as_positive_float(noise_variance, "noise_variance")
    sol = factored_solve(data, kernel.factor(data.window), s)
    if not gradient:
        return sol.log_ml
    grads = kernel_gradient(sol, kernel.matrix_gradient(data.window))
    grads["noise_variance"] = noise_gradient(sol)
    return sol.log_ml, grads


def kernel_gradient(sol: FactoredSolve, d_matrices: dict[str, NDArray[np.float64]]) -> dict[str, float]:
    """``d log p / d h = 1/2 (m^T D_h m - tr(M D_h))`` for each ``D_h`` given."""
    m, big = sol.gradient_terms()
    return {name: float(0.5 * (m @ dd @ m - np.sum(big * dd))) for name, dd in d_matrices.items()}


def factor_gradient(sol: FactoredSolve, d_factors: dict[str, NDArray[np.float64]]) -> dict[str, float]:
    """Gradient for derivatives of the factor: ``D_h = L_h L^T + L L_h^T``.

    ``d log p / d h = (L_h^T m) . (L^T m) - sum((M L) * L_h)``, ``O(n_theta r)``
    per hyperparameter once ``M L`` is formed.
    """
    m = sol.m_vector()
    lm = sol.factor.T @ m
    ml = sol.m_times_factor()
    return {name: float((dl.T @ m) @ lm - np.sum(ml * dl)) for name, dl in d_factors.items()}


def noise_gradient(sol: FactoredSolve) -> float:
    """``d log p / d s = 1/2 (||e||^2 / s^2 - (N - r) / s - tr(P^{-1}))``."""
    s = sol.noise_variance
    return float(0.5 * (sol.rss / s**2 - (sol.data.n_samples - sol.rank) / s - sol.trace_p_inv()))


def gcv(data: RegressionData, kernel: Kernel, noise_variance: float) -> float:
    """Generalised cross-validation ``N ||y - Phi theta||^2 / (N - df)^2`` (smaller is better)."""
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel; got {type(kernel).__name__}")
    s = as_positive_float(noise_variance, "noise_variance")
    sol = factored_solve(data, kernel.factor(data.window), s)
    return gcv_value(sol)


def gcv_value(sol: FactoredSolve) -> float:
    n_rows = sol.data.n_samples
    denom = (n_rows - sol.dof()) ** 2
    return float(n_rows * sol.rss / denom) if denom > 0 else float(np.inf)
