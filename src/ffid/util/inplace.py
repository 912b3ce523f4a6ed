"""Square-matrix chores a block of columns at a time: no temporary of the matrix's size.

At ``n_theta = 4001`` a matrix is 128 MB. A whole-matrix temporary (``np.abs(a)``,
``np.triu(a, 1).T``) is new memory each time, which on this project's virtual machine
cost about 2 s per 128 MB (:mod:`ffid.util.workspace`); these helpers touch blocks of
at most ``block`` columns instead.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["one_norm", "mirror", "copy_upper", "is_upper"]


def one_norm(a: NDArray[np.float64], block: int = 256) -> float:
    """``||a||_1``, the largest column sum of absolute values (0 for an empty matrix)."""
    best = 0.0
    for j in range(0, a.shape[1], block):
        best = max(best, float(np.max(np.sum(np.abs(a[:, j:j + block]), axis=0))))
    return best


def mirror(a: NDArray[np.float64], source: str = "upper", block: int = 512) -> None:
    """Make the square `a` symmetric in place: its strict lower triangle from its strict upper
    one (`source` ``"upper"``), or the other way round (``"lower"``); the diagonal is kept."""
    if source not in ("upper", "lower"):
        raise ValueError(f"source must be 'upper' or 'lower'; got {source!r}")
    n = a.shape[0]
    for j0 in range(0, n, block):
        j1 = min(j0 + block, n)
        if source == "upper":
            a[j1:, j0:j1] = a[j0:j1, j1:].T
        else:
            a[j0:j1, j1:] = a[j1:, j0:j1].T
        d = a[j0:j1, j0:j1]
        lo = np.tril_indices(j1 - j0, -1)
        if source == "upper":
            d[lo] = d.T[lo]
        else:
            d.T[lo] = d[lo]


def copy_upper(dst: NDArray[np.float64], src: NDArray[np.float64], block: int = 512) -> None:
    """``dst[:n, :n] = triu(src)`` for the square `src` (``n x n``), in place: the strict lower
    triangle of that block of `dst` is set to zero, the rest of `dst` is left as it is."""
    n = src.shape[0]
    for j0 in range(0, n, block):
        j1 = min(j0 + block, n)
        dst[:j1, j0:j1] = src[:j1, j0:j1]
        dst[j1:n, j0:j1] = 0.0
        d = dst[j0:j1, j0:j1]
        d[np.tril_indices(j1 - j0, -1)] = 0.0


def is_upper(a: NDArray[np.float64], block: int = 512) -> bool:
    """Whether the square `a` is zero below its diagonal."""
    n = a.shape[0]
    for j0 in range(0, n, block):
        j1 = min(j0 + block, n)
        if np.any(a[j1:, j0:j1]) or np.any(np.tril(a[j0:j1, j0:j1], -1)):
            return False
    return True
