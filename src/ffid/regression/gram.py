"""Exact regression statistics of a non-causal FIR model without forming Phi.

For one record, with ``Phi[t, j] = u(t - k_j)`` on the lags ``k_j = -n_ac, ..., n_c``
(``docs/conventions.md``) and the rows ``t = t0, ..., t1 - 1`` of the edge
convention (``"zero"``: ``t0 = 0, t1 = N``, samples outside the record are zero;
``"valid"``: ``t0 = n_c, t1 = N - n_ac``; paper note 9), this module computes

* ``G = Phi^T Phi``, ``c = Phi^T y`` and ``y^T y`` over those rows,

in ``O(N log N + n_theta^2)`` time and ``O(N + n_theta^2)`` memory, without the
``n_rows x n_theta`` regressor (32 GB at ``N = 10^6``, ``n_theta = 4001``).

Notes
-----
Write ``U(s)`` for ``u(s)`` inside the record and 0 outside. Then

.. math:: G_{ij} = \\sum_{t=t_0}^{t_1-1} U(t - k_i)\\, U(t - k_j).

Shifting both lags by one shifts the row range by one, so

.. math:: G_{i+1,j+1} - G_{ij} = b_i b_j - e_i e_j,
          \\quad b_i = U(t_0 - 1 - k_i),\\; e_i = U(t_1 - 1 - k_i),

two boundary products (a rank-2 update). ``G`` is therefore the Toeplitz
matrix of its first row plus the diagonal cumulative sums of ``b b^T - e e^T``;
each row follows from the one above in ``O(n_theta)``. The first row,

.. math:: G_{0j} = \\sum_{s=A}^{B} u(s)\\, U(s - j),
          \\quad A = \\max(t_0 + n_{ac}, 0),\\; B = \\min(t_1 - 1 + n_{ac}, N - 1),

is one cross-correlation of a segment of ``u`` with ``u`` and
``c_j = \\sum_t y(t) U(t + n_{ac} - j)`` one cross-correlation of the used
part of ``y`` with ``u``; both are computed with real FFTs of a fast length
(``scipy.fft.next_fast_len``) that is long enough for no circular aliasing.
The result is exact up to floating-point rounding of the FFT, which is about
``eps * log(N) * ||u||^2`` in absolute terms (so ``G`` agrees with the dense
``Phi^T Phi`` to about 1e-13 relative to its largest entry). The recursion
keeps ``G`` exactly symmetric.

For ``edges="periodic"`` (the record holds whole periods; ``U(s) = u(s mod N)``) there are
no edge terms: with the circular autocorrelation ``r(m) = sum_s u(s) u((s + m) mod N)``,

.. math:: G_{ij} = r(k_i - k_j), \\qquad c_j = \\sum_t y(t)\\, u((t - k_j) \\bmod N),

so ``G`` is the symmetric Toeplitz matrix of ``r(0), ..., r(n_theta - 1)`` (``r(-m) = r(m)``)
and ``c`` one circular cross-correlation, both by real FFTs of length ``N`` (no padding:
the circular correlation is the exact one). The result is exact up to the rounding of the FFT.

Several records (experiments) stack their rows, so their statistics add.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.fft
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ffid.regression.records import ChannelRecords, Records
from ffid.regression.window import Edges, LagWindow
from ffid.util.progress import Progress

__all__ = ["regression_statistics", "records_statistics", "channel_statistics", "segment_statistics"]


def _correlate(fa: NDArray[np.complex128], na: int, fb: NDArray[np.complex128], nb: int,
               nfft: int, lags: NDArray[np.int64]) -> NDArray[np.float64]:
    """``x(m) = sum_p a(p) b(p + m)`` at the integer lags `m`, zero where there is no overlap.

    `fa`, `fb` are ``rfft(a, nfft)``, ``rfft(b, nfft)`` of signals of lengths `na`, `nb`,
    with ``nfft >= na + nb - 1`` so the circular correlation has no aliasing.
    """
    out = np.zeros(lags.size)
    if na == 0 or nb == 0:
        return out
    corr = scipy.fft.irfft(np.conj(fa) * fb, nfft)
    inside = (lags > -na) & (lags < nb)
    out[inside] = corr[lags[inside] % nfft]
    return out


def _one_periodic_record(u: NDArray[np.float64], y: NDArray[np.float64],
                         window: LagWindow) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int]:
    """Circular statistics of one record (``edges="periodic"``, module docstring)."""
    n = u.size
    fu = scipy.fft.rfft(u)
    r = scipy.fft.irfft(np.conj(fu) * fu, n)             # r(m) = sum_s u(s) u(s + m mod n)
    x = scipy.fft.irfft(np.conj(scipy.fft.rfft(y)) * fu, n)  # x(m) = sum_t y(t) u(t + m mod n)
    g = scipy.linalg.toeplitz(r[: window.n_theta])       # G[i, j] = r(i - j); exactly symmetric
    c = x[(-window.lags) % n]                            # c_j = x(-k_j)
    return g, np.ascontiguousarray(c), float(y @ y), n


def _one_record(u: NDArray[np.float64], y: NDArray[np.float64], window: LagWindow,
                edges: str) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int]:
    if edges == "periodic":
        return _one_periodic_record(u, y, window)
    n = u.size
    n_ac, n_theta = window.n_ac, window.n_theta
    t0, t1 = (0, n) if edges == "zero" else (window.n_c, n - n_ac)
    n_rows = t1 - t0
    j = np.arange(n_theta, dtype=np.int64)

    # First row G[0, j] = sum_{s=A}^{B} u(s) U(s - j) = sum_p u(p) w(p - A + j), w = u[A:B+1].
    a_lo, a_hi = max(t0 + n_ac, 0), min(t1 - 1 + n_ac, n - 1)
    w = u[a_lo : a_hi + 1] if a_hi >= a_lo else u[:0]
    yw = y[t0:t1]
    nfft = scipy.fft.next_fast_len(n + max(w.size, yw.size) - 1, real=True)
    fu = scipy.fft.rfft(u, nfft)
    first = _correlate(fu, n, scipy.fft.rfft(w, nfft), w.size, nfft, j - a_lo)
    # c[j] = sum_{t=t0}^{t1-1} y(t) U(t + n_ac - j) = sum_p yw(p) u(p + t0 + n_ac - j).
    c = _correlate(scipy.fft.rfft(yw, nfft), yw.size, fu, n, nfft, t0 + n_ac - j)

    # Boundary samples b_i = U(t0 - 1 - k_i), e_i = U(t1 - 1 - k_i), i = 0..n_theta-2.
    b, e = _boundary(u, t0 - 1, n_ac, j), _boundary(u, t1 - 1, n_ac, j)
    # the same operations in the same order for (i, j) and (j, i): G stays exactly symmetric
    return _recursion(first, first, b, b, e, e), c, float(yw @ yw), n_rows


def _boundary(u: NDArray[np.float64], start: int, n_ac: int, j: NDArray[np.int64]) -> NDArray[np.float64]:
    """``U(start - k_i)`` for ``i = 0..n_theta-2`` (zero outside the record)."""
    idx = start + n_ac - j[:-1]
    vals = np.zeros(idx.size)
    ok = (idx >= 0) & (idx < u.size)
    vals[ok] = u[idx[ok]]
    return vals


def _recursion(row: NDArray[np.float64], col: NDArray[np.float64], ba: NDArray[np.float64],
               bb: NDArray[np.float64], ea: NDArray[np.float64], eb: NDArray[np.float64]) -> NDArray[np.float64]:
    """``G`` from its first row and column by ``G[i+1, j+1] = G[i, j] + ba_i bb_j - ea_i eb_j``."""
    n_theta = row.size
    g = np.empty((n_theta, n_theta))
    g[0] = row
    g[:, 0] = col
    for i in range(n_theta - 1):
        np.add(g[i, :-1], ba[i] * bb, out=g[i + 1, 1:])
        g[i + 1, 1:] -= ea[i] * eb
    return g


def segment_statistics(
    u: NDArray[np.float64], y: NDArray[np.float64], window: LagWindow
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int]:
    """The statistics of the ``"valid"`` rows of one segment (validated float64 arrays of equal
    length, at least ``n_theta``): the rows ``t = n_c, ..., len - 1 - n_ac``, whose lags all
    fall inside the segment. A longer record's statistics are the sum over segments that
    overlap by ``n_theta - 1`` samples (:mod:`ffid.regression.chunks`)."""
    return _one_record(u, y, window, "valid")


def regression_statistics(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    window: LagWindow,
    *,
    edges: Edges = "zero",
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int]:
    """``Phi^T Phi``, ``Phi^T y``, ``y^T y`` and the number of rows, without forming Phi.

    Parameters
    ----------
    u, y : array_like or list of array_like
        Input and output of one record, or lists of records (experiments) of
        equal lengths pairwise; the statistics of several records are summed.
    window : LagWindow
        Lags ``-n_ac, ..., n_c`` (``docs/conventions.md``).
    edges : {"zero", "valid", "periodic"}
        ``"zero"``: all ``N`` rows, zeros outside the record. ``"valid"``: rows
        ``t = n_c, ..., N-1-n_ac`` (paper note 9). ``"periodic"``: all ``N``
        rows of the circular regressor (the record holds whole periods).

    Returns
    -------
    G : ndarray, shape (n_theta, n_theta)
        ``Phi^T Phi`` (exactly symmetric).
    c : ndarray, shape (n_theta,)
        ``Phi^T y``.
    yty : float
        ``y^T y`` over the regression rows.
    n_rows : int
        Number of regression rows, all records.

    Notes
    -----
    One FFT cross-correlation for the first row of ``G`` and one for ``c``,
    then a rank-2 recursion along the diagonals for the edge terms (module
    docstring). Time ``O(N log N + n_theta^2)``, memory ``O(N + n_theta^2)``.

    Examples
    --------
    >>> import numpy as np
    >>> from ffid.regression import LagWindow, regressor
    >>> rng = np.random.default_rng(0)
    >>> u, y = rng.standard_normal(50), rng.standard_normal(50)
    >>> w = LagWindow(2, 3)
    >>> G, c, yty, n = regression_statistics(u, y, w)
    >>> phi = regressor(u, w)
    >>> bool(np.allclose(G, phi.T @ phi) and np.allclose(c, phi.T @ y)), n
    (True, 50)
    """
    records = Records.from_signals(u, y)
    edges = records.check_window(window, edges)  # type: ignore[assignment]
    return records_statistics(records, window, edges)


def records_statistics(
    records: Records, window: LagWindow, edges: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int]:
    """:func:`regression_statistics` of records already validated (and checked against the window)."""
    n_theta = window.n_theta
    g = np.zeros((n_theta, n_theta))
    c = np.zeros(n_theta)
    yty, n_rows = 0.0, 0
    # progress lines only when the records take long (many long experiments)
    with Progress("Gram statistics", total=records.n_records, unit="records", delay=2.0) as progress:
        for ui, yi in records:
            gi, ci, yi2, ni = _one_record(ui, yi, window, edges)
            if records.n_records == 1:
                g = gi
            else:
                g += gi
            c += ci
            yty += yi2
            n_rows += ni
            progress.advance()
    return g, c, yty, n_rows


def _cross_record(ua: NDArray[np.float64], ub: NDArray[np.float64], ys: NDArray[np.float64],
                  window: LagWindow, edges: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Phi(ua)^T Phi(ub)`` and ``Phi(ua)^T ys`` (``ys`` (N, p)) of one record, without Phi.

    As :func:`_one_record` for two inputs: the first row and the first column of the
    (not symmetric) block by FFT cross-correlations, the rest by the rank-2 recursion
    ``G[i+1, j+1] = G[i, j] + ba_i bb_j - ea_i eb_j`` (module docstring)."""
    n = ua.size
    n_ac, n_theta = window.n_ac, window.n_theta
    j = np.arange(n_theta, dtype=np.int64)
    if edges == "periodic":
        fa, fb = scipy.fft.rfft(ua), scipy.fft.rfft(ub)
        r = scipy.fft.irfft(np.conj(fa) * fb, n)        # r(m) = sum_s ua(s) ub(s + m mod n)
        g = scipy.linalg.toeplitz(r[j % n], r[(-j) % n])  # G[i, l] = r(i - l)
        c = np.stack([scipy.fft.irfft(np.conj(scipy.fft.rfft(y)) * fa, n)[(-window.lags) % n]
                      for y in ys.T], axis=1)
        return g, c
    t0, t1 = (0, n) if edges == "zero" else (window.n_c, n - n_ac)
    a_lo, a_hi = max(t0 + n_ac, 0), min(t1 - 1 + n_ac, n - 1)
    wa = ua[a_lo: a_hi + 1] if a_hi >= a_lo else ua[:0]
    wb = ub[a_lo: a_hi + 1] if a_hi >= a_lo else ub[:0]
    yw = ys[t0:t1]
    nfft = scipy.fft.next_fast_len(n + max(wa.size, yw.shape[0]) - 1, real=True)
    fa, fb = scipy.fft.rfft(ua, nfft), scipy.fft.rfft(ub, nfft)
    # G[0, l] = sum_p wa(p) ub(p + A - l); G[i, 0] = sum_p wb(p) ua(p + A - i)
    row = _correlate(scipy.fft.rfft(wa, nfft), wa.size, fb, n, nfft, a_lo - j)
    col = _correlate(scipy.fft.rfft(wb, nfft), wb.size, fa, n, nfft, a_lo - j)
    c = np.stack([_correlate(scipy.fft.rfft(y, nfft), y.size, fa, n, nfft, t0 + n_ac - j) for y in yw.T], axis=1)

    ba, ea = _boundary(ua, t0 - 1, n_ac, j), _boundary(ua, t1 - 1, n_ac, j)
    bb, eb = _boundary(ub, t0 - 1, n_ac, j), _boundary(ub, t1 - 1, n_ac, j)
    return _recursion(row, col, ba, bb, ea, eb), c


def channel_statistics(
    records: ChannelRecords, window: LagWindow, edges: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """``Phi^T Phi``, ``Phi^T Y``, ``Y^T Y`` and the number of rows for several inputs and
    outputs, without forming Phi.

    ``Phi = [Phi(u_1) ... Phi(u_m)]``; the records are already validated and checked against
    the window.

    Returns ``G`` (m n_theta, m n_theta), exactly symmetric; ``C`` (m n_theta, p);
    ``Y^T Y`` (p, p) over the regression rows; the number of rows of all records. Each pair of
    inputs costs one :func:`regression_statistics`-like pass (FFT cross-correlations and the
    rank-2 recursion), ``O(m^2 (N log N + n_theta^2))`` in all, memory ``O(N + (m n_theta)^2)``.
    """
    n, m, p = window.n_theta, records.n_inputs, records.n_outputs
    g = np.zeros((m * n, m * n))
    c = np.zeros((m * n, p))
    yty = np.zeros((p, p))
    n_rows = 0
    with Progress("Gram statistics", total=records.n_records * m * (m + 1) // 2, unit="input pairs",
                  delay=2.0) as progress:
        for u, y in records:
            if edges == "periodic":
                rows = np.arange(u.shape[0])
            else:
                t0, t1 = (0, u.shape[0]) if edges == "zero" else (window.n_c, u.shape[0] - window.n_ac)
                rows = np.arange(t0, t1)
            yr = y[rows]
            yty += yr.T @ yr
            n_rows += rows.size
            for a in range(m):
                for b in range(a, m):
                    gab, cab = _cross_record(u[:, a], u[:, b], y, window, edges)
                    g[a * n:(a + 1) * n, b * n:(b + 1) * n] += gab
                    if b != a:
                        g[b * n:(b + 1) * n, a * n:(a + 1) * n] += gab.T
                    else:
                        c[a * n:(a + 1) * n] += cab
                    progress.advance()
    g = (g + g.T) / 2  # the diagonal blocks' recursion is symmetric to rounding; make it exact
    return g, c, yty, n_rows
