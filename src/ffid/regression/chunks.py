"""Gram statistics of records longer than memory: from blocks, memory-mapped arrays or dask arrays.

The statistics ``Phi^T Phi``, ``Phi^T y``, ``y^T y`` of a record are sums over its rows,
and a row ``t`` uses the samples ``u(t - n_c), ..., u(t + n_ac)``. So the rows can be
split into segments of consecutive rows, each computed from its samples alone, and the
statistics added: a segment of ``rows`` rows reads ``rows + n_theta - 1`` samples, and
consecutive segments overlap by the lag window, ``n_theta - 1`` samples. Each segment is
the ``"valid"`` statistics of its samples
(:func:`ffid.regression.gram.segment_statistics`, exact FFT correlations); for
``edges="zero"`` the record is first padded with ``n_c`` zeros before and ``n_ac`` after
(whose ``"valid"`` rows are then exactly the ``"zero"`` rows of the record). Memory:
``O(rows + n_theta^2)`` whatever the length of the record.

* :func:`chunked_statistics`: records as arrays that need not fit in memory, a
  ``numpy.memmap`` (``np.load(path, mmap_mode="r")``, whose pages are released from the
  process after each segment, so that its resident memory stays bounded) or a
  ``dask.array`` (one task per segment on the cluster, summed by a tree reduction);
  also plain arrays and lists of records.
* :func:`block_statistics`: one record as an iterator of consecutive ``(u_block, y_block)``
  pairs of any lengths (a file read piece by piece, a data acquisition).
* :func:`chunked_regression_data`: :class:`~ffid.regression.compression.RegressionData`
  from them (``RegressionData.from_statistics``).

``edges="periodic"`` needs the end of the record at its start and is not supported here.
"""

from __future__ import annotations

import mmap
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.regression.compression import RegressionData
from ffid.regression.gram import segment_statistics
from ffid.regression.window import EDGES, LagWindow
from ffid.util.validation import ValidationError, as_choice, as_signal, require_memory

__all__ = ["CHUNK_ROWS", "block_statistics", "chunked_statistics", "chunked_regression_data"]

#: Default number of rows per segment (at least ``16 n_theta``): 2^20 rows read 8 MiB of
#: each signal, and their FFTs cost much more than the ``O(n_theta^2)`` recursion of a segment.
CHUNK_ROWS: int = 2**20

Statistics = tuple[NDArray[np.float64], NDArray[np.float64], float, int]


class _Sum:
    """Running sum of statistics ``(G, c, y^T y, rows)``."""

    def __init__(self, n_theta: int) -> None:
        self.g = np.zeros((n_theta, n_theta))
        self.c = np.zeros(n_theta)
        self.yty = 0.0
        self.rows = 0

    def add(self, stats: Statistics) -> None:
        g, c, yty, rows = stats
        self.g += g
        self.c += c
        self.yty += yty
        self.rows += rows

    def result(self) -> Statistics:
        if not (np.all(np.isfinite(self.g)) and np.isfinite(self.yty)):
            raise ValidationError("the statistics of the record overflow double precision; rescale u and y")
        return self.g, self.c, float(self.yty), int(self.rows)


def _add(a: Statistics, b: Statistics) -> Statistics:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]


def _checked(window: Any, edges: Any, chunk_rows: Any) -> tuple[str, int]:
    if not isinstance(window, LagWindow):
        raise TypeError(f"window must be a ffid.regression.LagWindow; got {type(window).__name__}")
    edges = as_choice(edges, "edges", EDGES)
    if edges == "periodic":
        raise ValidationError(
            "edges='periodic' is not supported for chunked records (a circular regressor needs the end of the "
            "record at its start); use edges='zero' or 'valid', or regression_statistics on a record in memory"
        )
    require_memory((window.n_theta + 1, window.n_theta + 1),
                   f"the lag window (n_ac={window.n_ac}, n_c={window.n_c})", "the Gram matrix Phi^T Phi")
    if chunk_rows is None:
        return edges, max(CHUNK_ROWS, 16 * window.n_theta)
    if isinstance(chunk_rows, (bool, np.bool_)) or not isinstance(chunk_rows, (int, np.integer)) or chunk_rows < 1:
        raise ValidationError(f"chunk_rows must be an integer >= 1; got {chunk_rows!r}")
    return edges, int(chunk_rows)


def _too_short(label: str, n: int, window: LagWindow, edges: str) -> ValidationError:
    return ValidationError(
        f"u{label} must have at least {window.min_length(edges)} samples for edges={edges!r} with "  # type: ignore[arg-type]
        f"n_ac={window.n_ac}, n_c={window.n_c}; got {n}"
    )


def _stream(pairs: Iterable[Any], window: LagWindow, edges: str, rows: int, label: str) -> Statistics:
    """The statistics of one record given as consecutive ``(u_block, y_block)`` pairs."""
    n_ac, n_c = window.n_ac, window.n_c
    halo = n_ac + n_c
    seg = rows + halo
    total = _Sum(window.n_theta)
    held_u: list[NDArray[np.float64]] = []
    held_y: list[NDArray[np.float64]] = []
    held = 0
    if edges == "zero":
        held_u.append(np.zeros(n_c))
        held_y.append(np.zeros(n_c))
        held = n_c

    def flush(final: bool) -> None:
        nonlocal held_u, held_y, held
        u = np.concatenate(held_u) if len(held_u) > 1 else held_u[0]
        y = np.concatenate(held_y) if len(held_y) > 1 else held_y[0]
        start = 0
        while held - start >= seg or (final and held - start > halo):
            stop = min(start + seg, held)
            total.add(segment_statistics(u[start:stop], y[start:stop], window))
            start = stop - halo
        held_u, held_y = [u[start:]], [y[start:]]
        held -= start

    samples = 0
    for i, pair in enumerate(pairs):
        try:
            ub, yb = pair
        except (TypeError, ValueError):
            raise ValidationError(
                f"blocks{label} must yield (u_block, y_block) pairs; block {i} is a {type(pair).__name__}"
            ) from None
        ub = as_signal(ub, f"u{label} block {i}", min_length=0)
        yb = as_signal(yb, f"y{label} block {i}", min_length=0)
        if ub.size != yb.size:
            raise ValidationError(
                f"u{label} block {i} and y{label} block {i} must have equal lengths; got {ub.size} and {yb.size}"
            )
        samples += ub.size
        held_u.append(ub)
        held_y.append(yb)
        held += ub.size
        if held >= seg:
            flush(False)
    if samples < window.min_length(edges):  # type: ignore[arg-type]
        raise _too_short(label, samples, window, edges)
    if edges == "zero":
        held_u.append(np.zeros(n_ac))
        held_y.append(np.zeros(n_ac))
        held += n_ac
    flush(True)
    return total.result()


def _mapping(x: Any) -> mmap.mmap | None:
    """The ``mmap`` under a memory-mapped array (``np.memmap``, ``np.load(mmap_mode=...)``), or None."""
    base = x
    while base is not None and not isinstance(base, mmap.mmap):
        base = getattr(base, "base", None)
    return base


def _release(x: NDArray[Any], mapped: mmap.mmap | None, start: int, stop: int) -> None:
    """Drop the pages of ``x[start:stop]`` from this process (they are read again from the file
    if touched again), so that a pass over a memory-mapped record keeps its resident memory
    bounded. A no-op where the array is not mapped or the platform has no ``MADV_DONTNEED``."""
    if mapped is None or not hasattr(mmap, "MADV_DONTNEED") or stop <= start:
        return
    try:
        origin = np.frombuffer(mapped, dtype=np.uint8).__array_interface__["data"][0]
    except (TypeError, ValueError):  # pragma: no cover - a closed or unusual mapping
        return
    step = x.strides[0]
    lo = x.__array_interface__["data"][0] + min(start * step, (stop - 1) * step) - origin
    hi = x.__array_interface__["data"][0] + max(start * step, (stop - 1) * step) + x.itemsize - origin
    page = mmap.PAGESIZE
    lo = max(lo // page * page, 0)
    hi = min(hi, len(mapped))
    if hi > lo:
        try:
            mapped.madvise(mmap.MADV_DONTNEED, lo, hi - lo)
        except (OSError, ValueError):  # pragma: no cover - advice only
            pass


def _array_blocks(u: Any, y: Any, rows: int) -> Iterator[tuple[NDArray[Any], NDArray[Any]]]:
    """Consecutive blocks of two arrays, the pages of each released once the next is asked for."""
    maps = (_mapping(u), _mapping(y))
    n = u.shape[0]
    for a in range(0, n, rows):
        b = min(a + rows, n)
        yield u[a:b], y[a:b]
        _release(u, maps[0], a, b)
        _release(y, maps[1], a, b)


def _is_dask(x: Any) -> bool:
    return type(x).__module__.split(".")[0] == "dask"


def _padded_segment(u: Any, y: Any, before: int, after: int, window: LagWindow, label: str) -> Statistics:
    """One segment of a dask record (a task): validated, padded with zeros, its statistics."""
    u = as_signal(np.asarray(u), f"u{label}", min_length=0)
    y = as_signal(np.asarray(y), f"y{label}", min_length=0)
    if before or after:
        u = np.concatenate([np.zeros(before), u, np.zeros(after)])
        y = np.concatenate([np.zeros(before), y, np.zeros(after)])
    return segment_statistics(u, y, window)


def _dask_statistics(u: Any, y: Any, window: LagWindow, edges: str, rows: int, label: str) -> Statistics:
    """One task per segment on the dask scheduler (or cluster) in use, summed pairwise."""
    import dask

    n = u.shape[0]
    halo = window.n_theta - 1
    lo_pad, hi_pad = (window.n_c, window.n_ac) if edges == "zero" else (0, 0)
    n_rows = n + lo_pad + hi_pad - halo
    parts = []
    for r0 in range(0, n_rows, rows):
        s, e = r0 - lo_pad, min(r0 + rows, n_rows) + halo - lo_pad  # record coordinates
        a, b = max(s, 0), min(e, n)
        parts.append(dask.delayed(_padded_segment)(u[a:b], y[a:b], a - s, e - b, window, label))
    while len(parts) > 1:
        parts = [dask.delayed(_add)(parts[i], parts[i + 1]) if i + 1 < len(parts) else parts[i]
                 for i in range(0, len(parts), 2)]
    g, c, yty, count = dask.compute(parts[0])[0]
    total = _Sum(window.n_theta)
    total.add((g, c, yty, count))
    return total.result()


def _one_record(u: Any, y: Any, window: LagWindow, edges: str, rows: int, label: str) -> Statistics:
    for name, x in (("u", u), ("y", y)):
        if isinstance(x, (str, bytes)) or not hasattr(x, "shape") or not hasattr(x, "__getitem__"):
            x_type = type(x).__name__
            raise TypeError(
                f"{name}{label} must be an array (numpy, numpy.memmap or dask.array); got {x_type} "
                "(for an iterator of blocks use ffid.regression.chunks.block_statistics)"
            )
        if len(x.shape) != 1:
            raise ValidationError(f"{name}{label} must be 1-D; got an array of shape {tuple(x.shape)}")
        if not isinstance(x.shape[0], (int, np.integer)) or np.isnan(x.shape[0]):
            raise ValidationError(f"{name}{label} must have a known length (dask: compute its chunk sizes)")
    if u.shape[0] != y.shape[0]:
        raise ValidationError(f"u{label} and y{label} must have equal lengths; got {u.shape[0]} and {y.shape[0]}")
    if u.shape[0] < window.min_length(edges):  # type: ignore[arg-type]
        raise _too_short(label, u.shape[0], window, edges)
    if _is_dask(u) or _is_dask(y):
        import dask.array

        return _dask_statistics(dask.array.asarray(u), dask.array.asarray(y), window, edges, rows, label)
    return _stream(_array_blocks(u, y, rows), window, edges, rows, label)


def _records(x: Any) -> list[Any]:
    if isinstance(x, (list, tuple)):
        if not x:
            raise ValidationError("u and y must hold at least one record; got an empty list")
        return list(x)
    return [x]


def chunked_statistics(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    window: LagWindow,
    *,
    edges: str = "zero",
    chunk_rows: int | None = None,
) -> Statistics:
    """``Phi^T Phi``, ``Phi^T y``, ``y^T y`` and the number of rows of records that need not fit
    in memory, segment by segment (module docstring).

    Parameters
    ----------
    u, y : array or list of arrays
        One record, or lists of records (experiments; their statistics add). Each a 1-D
        numpy array, a ``numpy.memmap`` (e.g. ``np.load("u.npy", mmap_mode="r")``) or a
        ``dask.array.Array`` (computed segment by segment on the scheduler in use, e.g. a
        ``dask.distributed`` cluster).
    window : LagWindow
    edges : {"zero", "valid"}
        As :func:`ffid.regression.gram.regression_statistics`.
    chunk_rows : int, optional
        Rows per segment (default ``max(CHUNK_ROWS, 16 n_theta)``); memory is
        ``O(chunk_rows + n_theta^2)``.

    Returns
    -------
    G, c, yty, n_rows
        As :func:`ffid.regression.gram.regression_statistics` (equal to it up to the
        rounding of the FFTs).

    Examples
    --------
    >>> import numpy as np
    >>> from ffid.regression import LagWindow, regression_statistics
    >>> rng = np.random.default_rng(0)
    >>> u, y = rng.standard_normal(500), rng.standard_normal(500)
    >>> w = LagWindow(3, 4)
    >>> G, c, yty, n = chunked_statistics(u, y, w, chunk_rows=64)
    >>> G0, c0, yty0, n0 = regression_statistics(u, y, w)
    >>> bool(np.allclose(G, G0) and np.allclose(c, c0) and np.isclose(yty, yty0)), n == n0
    (True, True)
    """
    edges, rows = _checked(window, edges, chunk_rows)
    us, ys = _records(u), _records(y)
    if len(us) != len(ys):
        raise ValidationError(f"u and y must hold the same number of records; got {len(us)} and {len(ys)}")
    total = _Sum(window.n_theta)
    for i, (ui, yi) in enumerate(zip(us, ys)):
        total.add(_one_record(ui, yi, window, edges, rows, "" if len(us) == 1 else f"[{i}]"))
    return total.result()


def block_statistics(
    blocks: Iterable[tuple[ArrayLike, ArrayLike]],
    window: LagWindow,
    *,
    edges: str = "zero",
    chunk_rows: int | None = None,
) -> Statistics:
    """As :func:`chunked_statistics`, for one record given as an iterable of consecutive
    ``(u_block, y_block)`` pairs of 1-D arrays (any lengths, equal within a pair; empty
    blocks are allowed). The blocks are read once, in order; several records: call once per
    record and add the results."""
    edges, rows = _checked(window, edges, chunk_rows)
    if isinstance(blocks, (str, bytes)) or not hasattr(blocks, "__iter__"):
        raise TypeError(f"blocks must be an iterable of (u_block, y_block) pairs; got {type(blocks).__name__}")
    return _stream(iter(blocks), window, edges, rows, "")


def chunked_regression_data(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    window: LagWindow,
    *,
    edges: str = "zero",
    chunk_rows: int | None = None,
) -> RegressionData:
    """:class:`~ffid.regression.compression.RegressionData` of records that need not fit in
    memory: :func:`chunked_statistics`, then ``RegressionData.from_statistics`` (the
    Cholesky factor of the Gram path)."""
    g, c, yty, n_rows = chunked_statistics(u, y, window, edges=edges, chunk_rows=chunk_rows)
    n_records = len(u) if isinstance(u, (list, tuple)) else 1
    return RegressionData.from_statistics(g, c, yty, n_rows, window, edges=edges,  # type: ignore[arg-type]
                                          n_records=n_records)
