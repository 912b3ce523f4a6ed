"""Scratch arrays reused across evaluations of one problem, once nothing else refers to them.

The tuning of a long window evaluates the marginal likelihood a few times; each
evaluation fills ``n_theta x n_theta`` matrices (the matrix to factor, the triangular
inverse of the gradient, the full inverse of the Hessian). Allocated afresh, each is
new memory that the operating system must hand over page by page. Measured on this
project's 2-core virtual machine: writing a new 4001 x 4001 array (128 MB) took 2.0 s
when its memory had not been touched for a while, against 0.02-0.04 s for one whose
memory the process held (``benchmarks/long_records.py`` prints the effect on a tuning).
A :class:`Workspace` keeps such arrays and hands one out again only when no other
reference to it (nor a view of it) is left, so a result that keeps a factor keeps it
intact.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Workspace"]


class Workspace:
    """A pool of scratch arrays of float64, by shape and memory order.

    Parameters
    ----------
    keep : int, default 4
        At most this many arrays are kept; beyond it an array is allocated and not kept.

    Notes
    -----
    An array is free when the pool holds the only reference to it: a caller that keeps
    it (or a view of it, which refers to it) keeps it out of the pool, so handing it out
    again can never overwrite what someone still reads. The test uses CPython's
    reference counts; elsewhere every request allocates.

    Examples
    --------
    >>> from ffid.util.workspace import Workspace
    >>> work = Workspace()
    >>> a = work.empty((3, 3))
    >>> work.empty((3, 3)) is a    # `a` is referred to: another array
    False
    >>> first = id(a)
    >>> del a                      # nothing refers to it now: handed out again
    >>> id(work.empty((3, 3))) == first
    True
    """

    def __init__(self, keep: int = 4) -> None:
        if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
            raise ValueError(f"keep must be a non-negative integer; got {keep!r}")
        self.keep = keep
        self._arrays: list[NDArray[np.float64]] = []

    def __len__(self) -> int:
        return len(self._arrays)

    def empty(self, shape: tuple[int, ...], order: str = "F") -> NDArray[np.float64]:
        """An uninitialised array of `shape` and `order` (``"F"`` or ``"C"``): a kept one that
        nothing else refers to, or a new one (kept while fewer than `keep` are)."""
        shape = tuple(int(d) for d in shape)
        flag = "F_CONTIGUOUS" if order == "F" else "C_CONTIGUOUS"
        counts = getattr(sys, "getrefcount", None)
        if counts is not None:
            for i in range(len(self._arrays)):
                # the list's reference and getrefcount's argument: nobody else holds it
                if counts(self._arrays[i]) == 2 and self._arrays[i].shape == shape and self._arrays[i].flags[flag]:
                    return self._arrays[i]
        out = np.empty(shape, order=order)  # type: ignore[call-overload]
        if counts is not None and len(self._arrays) < self.keep:
            self._arrays.append(out)
        return out

    def zeros(self, shape: tuple[int, ...], order: str = "F") -> NDArray[np.float64]:
        """:meth:`empty`, filled with zeros."""
        out = self.empty(shape, order)
        out.fill(0.0)
        return out

    def copy(self, a: NDArray[Any], order: str = "F") -> NDArray[np.float64]:
        """A copy of `a` (float64) in an array of the pool."""
        out = self.empty(a.shape, order)
        np.copyto(out, a)
        return out

    def clear(self) -> None:
        """Let go of every kept array (the ones still referred to live on with their owners)."""
        self._arrays.clear()
