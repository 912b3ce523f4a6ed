"""Criteria for hyperparameters: the marginal likelihood (with its gradient) and GCV.

Both are computed from :class:`~ffid.regression.RegressionData` (the triangular
factor ``R`` of ``[Phi y]``) and a kernel factor ``L`` (``D = L L^T``, rank
``r``), so their cost does not grow with the number of samples and is
``O(n_theta^2 r)`` for a rank-``r`` kernel.

With ``s = sigma^2`` and ``Sigma = Phi D Phi^T + s I_N`` the log marginal
likelihood is ``log N(y; 0, Sigma)``. The QR of the factored problem
(:mod:`ffid.estimation.solvers`)

``[[R_phi L, R_phi^{-T} Phi^T y], [sqrt(s) I_r, 0]] = Q [[Rb, qb], [0, rho]]``

(``Rb^T Rb = P = L^T Phi^T Phi L + s I_r``) gives

* ``log det Sigma = (N - r) log s + 2 sum log |diag Rb|`` (determinant lemma);
* ``y^T Sigma^{-1} y = (rss_LS + rho^2) / s`` (Woodbury).

The gradient by a kernel hyperparameter ``h`` is
``1/2 (m^T D_h m - tr(M D_h))`` with ``m = Phi^T Sigma^{-1} y = Phi^T e / s``
(``e`` the ReLS residual) and ``M = Phi^T Sigma^{-1} Phi``; by the noise
variance it is ``1/2 (||e||^2 / s^2 - (N - r) / s - tr(P^{-1}))``
(Rasmussen & Williams 2006, eq. 5.9, in compressed form).

GCV is ``N ||e||^2 / (N - df)^2`` with ``df = tr(hat matrix) = r - s tr(P^{-1})``.
Its gradient (:func:`gcv_gradient`) is formed from the kernel matrix: with
``M = R_phi D R_phi^T + s I``, ``alpha = M^{-1} Q^T y`` (so that the residual in the column
space is ``s alpha``), ``||e||^2 = s^2 ||alpha||^2 + rss_LS`` and ``df = n - s tr(M^{-1})``,

* ``d ||e||^2 = -2 s^2 (R_phi^T M^{-1} alpha)^T D_h (R_phi^T alpha)``;
* ``d df = s <R_phi^T M^{-2} R_phi, D_h>_F``;
* ``d log GCV = d ||e||^2 / ||e||^2 + 2 d df / (N - df)``.

Cross-validation (:func:`cross_validation`) is computed from the folds of the rows
(:class:`ffid.regression.folds.Folds`), each compressed to its own triangular factor
``R_k``: ``CV = sum_k ||R_k [theta_{-k}; -1]||^2 / N``, ``theta_{-k}`` the ReLS
estimate on the other folds, so its cost is that of ``K`` solves, whatever ``N``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.linalg.lapack
from numpy.typing import NDArray

from ffid.estimation.solvers import FactoredSolve, kernel_solve
from ffid.kernels.base import Kernel
from ffid.regression.compression import RegressionData
from ffid.regression.folds import Folds
from ffid.util.inplace import mirror
from ffid.util.validation import as_positive_float

__all__ = [
    "log_marginal_likelihood",
    "gcv",
    "gcv_value",
    "gcv_gradient",
    "cross_validation",
    "cv_value",
    "kernel_gradient",
    "factor_gradient",
    "noise_gradient",
]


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
        :mod:`ffid.estimation.tuning`, which differentiates them through the basis).

    Returns
    -------
    float, or (float, dict)
    """
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel; got {type(kernel).__name__}")
    s = as_positive_float(noise_variance, "noise_variance")
    sol = kernel_solve(data, kernel, s)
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

    ``d log p / d h = (L_h^T m) . (L^T m) - tr(L_h^T M L)``. With ``A = R_phi L``, the
    residual ``e'`` in the column space and ``Q1 = A Rb^{-1}``: ``L^T m = A^T e' / s``,
    ``L_h^T m = (R_phi L_h)^T e' / s`` and ``tr(L_h^T M L) = sum((R_phi L_h) * G)`` with
    ``G = (A - Q1 (Q1^T A)) / s``, so that

    ``d log p / d h = sum(L_h * W)``, ``W = R_phi^T (e' (L^T m)^T / s - G)``:

    one product with ``R_phi^T`` (``O(n_theta^2 r)`` flops) for all derivatives together,
    then ``O(n_theta r)`` per derivative.
    """
    names = list(d_factors)
    if not names:
        return {}
    s = sol.noise_variance
    a = sol.r_factor()
    rank = sol.rank
    e = sol.residual_in_column_space()
    lm = a.T @ e / s
    if rank:
        q1 = scipy.linalg.solve_triangular(sol.rb, a.T, trans="T", check_finite=False).T
        g = (a - q1 @ (q1.T @ a)) / s
    else:
        g = a / s
    w = sol.data.r_phi_product(np.outer(e / s, lm) - g, transpose=True)
    return {h: float(np.sum(d_factors[h] * w)) for h in names}


def noise_gradient(sol: FactoredSolve) -> float:
    """``d log p / d s = 1/2 (||e||^2 / s^2 - (N - r) / s - tr(P^{-1}))``."""
    s = sol.noise_variance
    return float(0.5 * (sol.rss / s**2 - (sol.data.n_samples - sol.rank) / s - sol.trace_p_inv()))


def gcv(data: RegressionData, kernel: Kernel, noise_variance: float) -> float:
    """Generalised cross-validation ``N ||y - Phi theta||^2 / (N - df)^2`` (smaller is better)."""
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel; got {type(kernel).__name__}")
    s = as_positive_float(noise_variance, "noise_variance")
    sol = kernel_solve(data, kernel, s)
    return gcv_value(sol)


def gcv_value(sol: FactoredSolve) -> float:
    n_rows = sol.data.n_samples
    denom = (n_rows - sol.dof()) ** 2
    return float(n_rows * sol.rss / denom) if denom > 0 else float(np.inf)


def gcv_gradient(data: RegressionData, matrix: NDArray[np.float64], noise_variance: float,
                 d_matrices: dict[str, NDArray[np.float64]]) -> tuple[float, dict[str, float]]:
    """GCV and the derivatives of ``log GCV`` by the hyperparameters whose ``D_h`` are given.

    Parameters
    ----------
    data : RegressionData
    matrix : ndarray, shape (n_theta, n_theta)
        The kernel matrix ``D`` (symmetric positive semi-definite; it may be singular).
    noise_variance : float
    d_matrices : dict of str to ndarray
        ``dD/dh`` for every hyperparameter ``h`` wanted.

    Returns
    -------
    value : float
        GCV, as :func:`gcv_value` computes it up to rounding (``inf`` where ``df >= N``).
    gradient : dict of str to float
        ``d log GCV / dh`` (zeros where GCV is not finite).

    Notes
    -----
    The formulas are in the module docstring. One Cholesky factor ``C`` of ``M``
    (``C^T C = M``), ``W = M^{-1} R_phi`` and ``W^T W = R_phi^T M^{-2} R_phi``: about
    ``6 n_theta^3`` flops, then ``O(n_theta^2)`` per hyperparameter.
    """
    s = as_positive_float(noise_variance, "noise_variance")
    r = data.R_phi
    n = r.shape[0]
    n_rows = data.n_samples
    zeros = {name: 0.0 for name in d_matrices}
    rd = scipy.linalg.blas.dtrmm(1.0, r, np.asarray(matrix, dtype=float))  # R_phi D (R_phi upper)
    m = scipy.linalg.blas.dtrmm(1.0, r, rd, side=1, trans_a=1)  # (R_phi D) R_phi^T
    m = 0.5 * (m + m.T)
    m[np.diag_indices(n)] += s
    try:
        c = scipy.linalg.cholesky(m, lower=False, check_finite=False)
    except np.linalg.LinAlgError:  # pragma: no cover - M >= s I in exact arithmetic
        return float(np.inf), zeros
    del m
    alpha = scipy.linalg.cho_solve((c, False), data.r_proj, check_finite=False)
    c_inv = _checked_trtri(c)
    df = n - s * float(np.sum(c_inv * c_inv))
    rss = float(s * s * (alpha @ alpha) + data.rss_ls)
    den = n_rows - df
    if not den > 0:
        return float(np.inf), zeros
    value = float(n_rows * rss / den**2)
    if not d_matrices:
        return value, {}
    # M^{-1} R_phi = C^{-1} (C^{-T} R_phi): two triangular products
    w = scipy.linalg.blas.dtrmm(1.0, c_inv, scipy.linalg.blas.dtrmm(1.0, c_inv, r, trans_a=1))
    del c_inv
    big = scipy.linalg.blas.dsyrk(1.0, w, trans=1)  # R_phi^T M^{-2} R_phi, upper triangle
    mirror(big, "upper")
    u = w.T @ alpha  # R_phi^T M^{-1} alpha
    v = r.T @ alpha  # R_phi^T alpha
    out = {}
    for name, dd in d_matrices.items():
        d_rss = -2.0 * s * s * float(u @ dd @ v)
        d_df = s * float(np.sum(big * dd))
        out[name] = d_rss / rss + 2.0 * d_df / den if rss > 0 else 2.0 * d_df / den
    return value, out


def _checked_trtri(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """``C^{-1}`` of an upper-triangular ``C`` (LAPACK ``trtri``)."""
    inv, info = scipy.linalg.lapack.dtrtri(c, lower=0)
    if info != 0:  # pragma: no cover - the Cholesky factor of M >= s I is non-singular
        raise np.linalg.LinAlgError(f"dtrtri failed with info={info}")
    return np.triu(inv)


def cross_validation(folds: Folds, kernel: Kernel, noise_variance: float) -> float:
    """Cross-validation ``sum_k ||y_k - Phi_k theta_{-k}||^2 / N`` (smaller is better).

    ``theta_{-k}`` is the ReLS estimate with `kernel` and `noise_variance` on every fold
    but ``k`` (:meth:`ffid.regression.folds.Folds.training`), scored on fold ``k``; ``N`` is
    the number of regression rows of all folds. Like GCV it depends on the kernel and the
    noise variance only through their ratio.

    Parameters
    ----------
    folds : Folds
    kernel : Kernel
    noise_variance : float

    Returns
    -------
    float
    """
    if not isinstance(folds, Folds):
        raise TypeError(f"folds must be a ffid.regression.Folds; got {type(folds).__name__}")
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel; got {type(kernel).__name__}")
    s = as_positive_float(noise_variance, "noise_variance")
    trainings = [folds.training(k) for k in range(folds.n_folds)]
    return cv_value(trainings, folds.factors, kernel, s, folds.n_samples)


def cv_value(trainings: list[RegressionData], validations: tuple[NDArray[np.float64], ...] | list[NDArray[np.float64]],
             kernel: Kernel, noise_variance: float, n_rows: int) -> float:
    """``sum_k ||V_k [theta_k; -1]||^2 / n_rows`` with ``theta_k`` the ReLS estimate on
    ``trainings[k]`` and ``V_k = validations[k]`` the triangular factor of the held-out
    ``[Phi_k y_k]``: the value of :func:`cross_validation`, from prepared folds."""
    total = 0.0
    for train, held_out in zip(trainings, validations):
        theta = kernel_solve(train, kernel, noise_variance).coef
        e = held_out[:, :-1] @ theta - held_out[:, -1]
        total += float(e @ e)
    return total / n_rows if n_rows > 0 else float(np.inf)
