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

__all__ = ["rank_deficient", "ls_solution"]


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
