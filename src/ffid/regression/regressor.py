"""The regression matrix Phi of paper eq. (2), and its stacked form ``[Phi y]``.

``Phi[i, j] = u(t_i - k_j)`` with ``k_j = window.lags[j]``, on the rows
``t_i`` of the edge convention (``docs/conventions.md``, paper note 9). With
``edges="periodic"`` the record is one period (or whole periods) of a periodic signal and
``u(t - k)`` is taken modulo the record length (a circular regressor).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.regression.window import EDGES, Edges, LagWindow, n_rows, row_times
from ffid.util.validation import as_choice, as_signal, require_memory

__all__ = ["regressor", "regression_block", "channel_block"]


def _padded(u: NDArray[np.float64], window: LagWindow, edges: str) -> NDArray[np.float64]:
    """``u(s)`` on ``s = -n_c .. N-1+n_ac`` (padded index ``s + n_c``): zero outside the record,
    or, for ``edges="periodic"``, ``u(s mod N)``."""
    if edges == "periodic":
        return u[np.arange(-window.n_c, u.size + window.n_ac) % u.size]
    return np.concatenate([np.zeros(window.n_c), u, np.zeros(window.n_ac)])


def regressor(u: ArrayLike, window: LagWindow, *, edges: Edges = "zero") -> NDArray[np.float64]:
    """The regression matrix Phi of paper eq. (2) for one record.

    ``Phi[i, j] = u(t_i - k_j)`` with ``k_j = window.lags[j]``.

    Parameters
    ----------
    u : array_like, shape (N,)
        Input signal of the model (for the inverse model of the paper, the
        measured output of the closed loop).
    window : LagWindow
        The lag window.
    edges : {"zero", "valid", "periodic"}
        ``"zero"``: samples outside the record are zero and all ``N`` rows
        ``t = 0, ..., N-1`` are kept. ``"valid"``: only the rows
        ``t = n_c, ..., N-1-n_ac`` that need no sample outside the record
        (``N - n_ac - n_c`` rows). See paper note 9. ``"periodic"``: the
        record holds whole periods, ``u(t - k)`` is ``u((t - k) mod N)`` and
        all ``N`` rows are kept (needs ``N >= n_theta``).

    Returns
    -------
    ndarray, shape (n_rows, n_theta)
    """
    edges = as_choice(edges, "edges", EDGES)  # type: ignore[assignment]
    u = as_signal(u, "u", min_length=window.min_length(edges))
    n = u.size
    require_memory((n_rows(n, window, edges), window.n_theta),
                   f"the lag window (n_ac={window.n_ac}, n_c={window.n_c}) with {n} samples", "the regressor Phi")
    padded = _padded(u, window, edges)
    # Row t holds u(t + n_ac), ..., u(t - n_c); padded index of u(s) is s + n_c.
    view = np.lib.stride_tricks.sliding_window_view(padded, window.n_theta)[:n, ::-1]
    rows = row_times(n, window, edges)
    return np.ascontiguousarray(view[rows])


def regression_block(u: NDArray[np.float64], y: NDArray[np.float64], window: LagWindow,
                     edges: str) -> NDArray[np.float64]:
    """``[Phi y]`` of one record, in Fortran order (as :func:`regressor`, for the QR)."""
    rows = row_times(u.size, window, edges)  # type: ignore[arg-type]
    require_memory((rows.size, window.n_theta + 1),
                   f"the lag window (n_ac={window.n_ac}, n_c={window.n_c}) with {u.size} samples",
                   "the regressor [Phi y] (compression='qr')")
    block = np.empty((rows.size, window.n_theta + 1), order="F")
    padded = _padded(u, window, edges)
    # column j (lag k_j) holds u(t - k_j) = padded[t + n_c - k_j]
    for j, k in enumerate(window.lags):
        start = window.n_c - int(k)
        block[:, j] = padded[start + rows[0]: start + rows[0] + rows.size]
    block[:, -1] = y[rows]
    return block


def channel_block(u: NDArray[np.float64], y: NDArray[np.float64], window: LagWindow,
                  edges: str) -> NDArray[np.float64]:
    """``[Phi_1 ... Phi_m Y]`` of one record with inputs ``u`` (N, m) and outputs ``y`` (N, p),
    in Fortran order: input ``j``'s regressor in columns ``j n_theta .. (j + 1) n_theta - 1``,
    then the ``p`` outputs."""
    rows = row_times(u.shape[0], window, edges)  # type: ignore[arg-type]
    n, m, p = window.n_theta, u.shape[1], y.shape[1]
    require_memory((rows.size, m * n + p),
                   f"the lag window (n_ac={window.n_ac}, n_c={window.n_c}) with {u.shape[0]} samples and {m} inputs",
                   "the regressor [Phi Y] (compression='qr')")
    block = np.empty((rows.size, m * n + p), order="F")
    for j in range(m):
        padded = _padded(u[:, j], window, edges)
        for col, k in enumerate(window.lags):
            start = window.n_c - int(k)
            block[:, j * n + col] = padded[start + rows[0]: start + rows[0] + rows.size]
    block[:, m * n:] = y[rows]
    return block
