"""Least squares from the compressed data (paper eq. 3), by the orthogonal factor.

Never the normal equations (paper note 11 of ``docs/paper-notes.md``): the
triangular factor ``R_phi`` of :class:`~ffid.regression.RegressionData` gives
``R_phi theta = Q^T y`` directly.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ffid.regression.compression import RegressionData
from ffid.util.validation import NumericalWarning, ValidationError

__all__ = ["rank_deficient", "ls_solution", "ls_residual"]


def rank_deficient(r: NDArray[np.float64]) -> bool:
    """Whether the square triangular factor `r` has a diagonal entry at working-precision zero."""
    diag = np.abs(np.diag(r))
    return bool(diag.size and diag.min() <= diag.size * np.finfo(float).eps * diag.max())


def ls_solution(data: RegressionData) -> NDArray[np.float64]:
    """Least squares from the triangular factor: ``R_phi theta = Q^T y`` (eq. 3)."""
    r = data.R_phi
    n = r.shape[0]
    if data.n_samples < n:
        raise ValidationError(
            f"least squares needs at least n_theta={n} regression rows; got {data.n_samples} "
            "(use a kernel, or a longer record)"
        )
    if rank_deficient(r):
        warnings.warn(
            "the regressor Phi is rank deficient to working precision; least squares returns "
            "the minimum-norm solution (SVD) instead of the unique one",
            NumericalWarning,
            stacklevel=3,
        )
        return scipy.linalg.lstsq(r, data.r_proj, cond=None, check_finite=False)[0]
    return scipy.linalg.solve_triangular(r, data.r_proj, check_finite=False)


def ls_residual(data: RegressionData) -> float:
    """``min ||y - Phi theta||^2``, also for a rank-deficient regressor.

    ``rss_LS = R[-1, -1]^2`` (:attr:`RegressionData.rss_ls`) when ``Phi`` has
    full column rank. When it has not, the unpivoted QR leaves round-off
    directions in ``R_phi`` that absorb part of ``y``, so ``R[-1, -1]^2`` is
    below the minimum; then the residual of the minimum-norm solution is added,
    ``R[-1, -1]^2 + ||Q^T y - R_phi theta_mn||^2`` (``theta_mn`` by SVD, round-off
    directions treated as zero).
    """
    if not rank_deficient(data.R_phi):
        return data.rss_ls
    theta = scipy.linalg.lstsq(data.R_phi, data.r_proj, cond=None, check_finite=False)[0]
    inside = data.r_proj - data.R_phi @ theta
    return float(data.rss_ls + inside @ inside)
