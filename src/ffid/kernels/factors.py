"""Factor forms of a kernel matrix: what a kernel tells the solvers about ``D = L L^T``.

Every estimator works with a factor ``L`` of the kernel matrix, never with
``D`` itself (paper eq. 4-5 in factored form, paper note 6). A kernel states
the form of its factor on a window with :meth:`ffid.kernels.Kernel.factor_form`,
and :func:`ffid.estimation.solvers.choose_route` picks the solve route from the
form, in one place:

* :class:`LowRank` -- ``L`` formed (``n_theta x r``), optionally with
  ``D = scale * B B^T`` and ``B`` fixed: OBF, Ridge, sums, SS and two-sided
  mixtures without a closed form;
* :class:`Diagonalised` -- ``D = F diag(w) F^T`` with ``F`` independent of the
  hyperparameters, ``dw/dh``, and the same ``D`` as an :class:`UpperTriangular`:
  TC, one- and two-sided;
* :class:`UpperTriangular` -- ``L`` upper triangular in the lag order, given by
  its generators and never formed: DC, TC/DC mixtures;
* :class:`Dense` -- only ``D``; ``L`` from the kernel's ``factor`` (an
  eigendecomposition by default): the default of :class:`~ffid.kernels.Kernel`,
  for kernels that state nothing else.
"""

from __future__ import annotations

import functools
import warnings
from typing import Callable, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ffid.util.blas import blas_threads
from ffid.util.validation import NumericalWarning, ValidationError

__all__ = [
    "FACTOR_RTOL",
    "UpperBlock",
    "FactorForm",
    "LowRank",
    "Dense",
    "UpperTriangular",
    "Diagonalised",
    "eig_factor",
]

#: Relative eigenvalue threshold below which a kernel direction is dropped from its factor.
FACTOR_RTOL = 1e-12
#: Relative size of a negative eigenvalue beyond round-off: such a "kernel" is not PSD.
NOT_PSD_RTOL = 1e-8

#: One block of an :class:`UpperTriangular` factor: ``(lo, hi, pre, rho, post)``.
UpperBlock = tuple[int, int, Optional[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]


def eig_factor(d: NDArray[np.float64]) -> NDArray[np.float64]:
    """``L`` with ``L L^T = D`` from an eigendecomposition, directions below ``FACTOR_RTOL`` dropped.

    Dropping eigen-directions with eigenvalue below ``FACTOR_RTOL`` times the
    largest (they carry no prior variance to double precision) makes
    numerically singular kernels safe.
    """
    if d.size == 0:
        return np.zeros((d.shape[0], 0))
    if not np.all(np.isfinite(d)):
        raise ValidationError("the kernel matrix must be finite; got NaN or inf entries")
    with blas_threads("factor"):
        w, v = np.linalg.eigh(d)
    if w[0] < -NOT_PSD_RTOL * max(abs(w[0]), abs(w[-1])):
        warnings.warn(
            f"the kernel matrix is not positive semi-definite (eigenvalue {w[0]:.3g} against a "
            f"largest {w[-1]:.3g}); its negative directions are dropped from the factor",
            NumericalWarning,
            stacklevel=3,
        )
    keep = w > FACTOR_RTOL * max(w[-1], 0.0)
    return v[:, keep] * np.sqrt(w[keep])


class FactorForm:
    """Base of the factor forms; :meth:`matrix` forms ``L`` (``n_theta x rank``)."""

    def matrix(self) -> NDArray[np.float64]:  # pragma: no cover - every form overrides it
        raise NotImplementedError


class LowRank(FactorForm):
    """``D = L L^T`` with the factor `factor` formed.

    Parameters
    ----------
    factor : ndarray, shape (n_theta, r)
    scale_of : str, optional
        Name of a hyperparameter ``lambda`` with ``D = lambda B B^T`` and ``B``
        independent of every hyperparameter (OBF with its poles, Ridge): when
        it is the only free one, ML tuning needs one SVD of ``R_phi B``.
    unit : ndarray, optional
        ``B`` (with `scale_of`).
    """

    def __init__(self, factor: NDArray[np.float64], *, scale_of: str | None = None,
                 unit: NDArray[np.float64] | None = None) -> None:
        if (scale_of is None) != (unit is None):
            raise ValueError("scale_of and unit go together")
        self.factor = factor
        self.scale_of = scale_of
        self.unit = unit

    def matrix(self) -> NDArray[np.float64]:
        return self.factor


class Dense(FactorForm):
    """Only the kernel matrix is known; the factor is formed from it on request.

    Parameters
    ----------
    make_matrix : callable
        Forms ``D``.
    make_factor : callable, optional
        Forms ``L`` (the kernel's own :meth:`~ffid.kernels.Kernel.factor`);
        default :func:`eig_factor` of ``D``.
    """

    def __init__(self, make_matrix: Callable[[], NDArray[np.float64]],
                 make_factor: Callable[[], NDArray[np.float64]] | None = None) -> None:
        self._make_matrix = make_matrix
        self._make_factor = make_factor

    @functools.cached_property
    def d(self) -> NDArray[np.float64]:
        return self._make_matrix()

    @functools.cached_property
    def factor(self) -> NDArray[np.float64]:
        return eig_factor(self.d) if self._make_factor is None else self._make_factor()

    def matrix(self) -> NDArray[np.float64]:
        return self.factor


class UpperTriangular(FactorForm):
    """An upper-triangular factor in the lag order, given by its generators, never formed.

    ``D`` is block-diagonal over blocks ``(lo, hi, pre, rho, post)`` (the
    coefficients ``lo, ..., hi - 1``), and within a block
    ``L[i, l] = pre_i (rho_{i+1} ... rho_l) post_l`` for ``i <= l`` (zero below
    the diagonal; ``pre`` None means ones; ``rho[0]`` is unused). So ``a L`` is
    ``T_t = rho_t T_{t-1} + pre_t a_t``, ``(a L)_t = post_t T_t`` over the
    columns, and ``L x`` is ``Z_t = post_t x_t + rho_{t+1} Z_{t+1}``,
    ``(L x)_t = pre_t Z_t``: first-order recursions with ``|rho| <= 1``, so no
    growth of rounding errors, ``O(n_theta)`` per vector
    (:func:`ffid.estimation.solvers.upper_solve`).
    """

    def __init__(self, blocks: list[UpperBlock]) -> None:
        self.blocks = blocks
        self.n = int(blocks[-1][1]) if blocks else 0

    def right_multiply(self, a: NDArray[np.float64]) -> None:
        """``a <- a L`` in place (`a` Fortran-ordered, so that columns are contiguous)."""
        for lo, hi, pre, rho, post in self.blocks:
            blk = a[:, lo:hi]
            if pre is not None:
                blk *= pre
            if np.all(rho[1:] == 1.0):
                np.cumsum(blk, axis=1, out=blk)
            else:
                for t in range(1, hi - lo):
                    if rho[t] != 0.0:
                        blk[:, t] += rho[t] * blk[:, t - 1]
            blk *= post

    def left_multiply(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``L x`` for a vector or a matrix `x` (rows by coefficient)."""
        out = np.array(x, dtype=float, copy=True)
        for lo, hi, pre, rho, post in self.blocks:
            blk = out[lo:hi]
            shape = (-1,) + (1,) * (blk.ndim - 1)
            blk *= post.reshape(shape)
            if np.all(rho[1:] == 1.0):
                blk[:] = np.cumsum(blk[::-1], axis=0)[::-1]
            else:
                for t in range(hi - lo - 2, -1, -1):
                    if rho[t + 1] != 0.0:
                        blk[t] += rho[t + 1] * blk[t + 1]
            if pre is not None:
                blk *= pre.reshape(shape)
        return out

    def matrix(self) -> NDArray[np.float64]:
        return self.left_multiply(np.eye(self.n))

    @classmethod
    def all_ones(cls, f: NDArray[np.float64], rows: NDArray[np.intp] | None = None,
                 *, block: int = 512) -> "UpperTriangular | None":
        """`f` (its rows in the order `rows`, by default as they are) as a factor if it is
        block-diagonal with upper-triangular all-ones blocks (generators ``pre = 1``,
        ``rho = 1``, ``post = 1``); else None. Checked `block` rows at a time, so that no
        permuted copy of `f` is formed."""
        n = f.shape[0]
        rows = np.arange(n) if rows is None else np.asarray(rows)
        spans, start = [], 0
        for k in range(1, n + 1):
            if k == n or f[rows[k - 1], k] == 0.0:
                spans.append((start, k))
                start = k
        # f[i, j] must be 1 where i <= j in the same span and 0 elsewhere (boolean blocks, no float copies)
        span = np.repeat(np.arange(len(spans)), [b - a for a, b in spans])
        idx = np.arange(n)
        for i0 in range(0, n, block):
            i1 = min(i0 + block, n)
            fb = f[rows[i0:i1]]
            expected = (span[i0:i1, None] == span[None, :]) & (idx[i0:i1, None] <= idx[None, :])
            if not (np.array_equal(fb == 1.0, expected) and np.all((fb == 0.0) | expected)):
                return None
        return cls.ones_blocks(spans)

    @classmethod
    def ones_blocks(cls, spans: Sequence[tuple[int, int]]) -> "UpperTriangular":
        """The factor of upper-triangular all-ones blocks on the column `spans` (generators
        ``pre = 1``, ``rho = 1``, ``post = 1``)."""
        return cls([(a, b, None, np.ones(b - a), np.ones(b - a)) for a, b in spans])


class Diagonalised(FactorForm):
    """``D = F diag(w) F^T`` with ``F`` independent of the hyperparameters (TC kernels).

    Parameters
    ----------
    weights : ndarray, shape (n_theta,)
        ``w >= 0``.
    gradients : dict of str to ndarray
        ``dw/dh`` for each scalar hyperparameter ``h``.
    make_f : callable
        Forms ``F`` (``n_theta x n_theta``) on request: a tuner arranges the
        data for ``F`` once and then needs only ``w`` (``O(n_theta)``).
    upper : UpperTriangular or None
        The same ``D`` by an upper-triangular factor in the lag order (the
        route for fits at fixed hyperparameters), where the kernel has one.
    ones : (ndarray of int, tuple of (int, int)) or None
        ``(rows, spans)`` where ``F[rows]`` is block-diagonal with all-ones upper
        triangles on the column spans ``spans`` (TC kernels): the tuners then arrange
        the data without forming ``F`` (an ``n_theta x n_theta`` array).
    """

    def __init__(self, weights: NDArray[np.float64], gradients: dict[str, NDArray[np.float64]],
                 make_f: Callable[[], NDArray[np.float64]], upper: UpperTriangular | None = None,
                 ones: tuple[NDArray[np.intp], tuple[tuple[int, int], ...]] | None = None) -> None:
        self.weights = weights
        self.gradients = gradients
        self._make_f = make_f
        self.upper = upper
        self.ones = ones

    @functools.cached_property
    def f(self) -> NDArray[np.float64]:
        return self._make_f()

    def matrix(self) -> NDArray[np.float64]:
        return self.f * np.sqrt(self.weights)
