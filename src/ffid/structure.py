"""Model structure and regression data for non-causal FIR models.

The model is paper eq. (2),

.. math:: F(q, \\theta) = \\sum_{k=-n_{ac}}^{n_c} \\theta_k q^{-k},

so that ``y(t) = sum_k theta_k u(t - k) + v(t)``; see ``docs/conventions.md``
for the lag order, the sign of lags and the edge conventions.

Data flow: signals -> :func:`regressor` (the matrix Phi of eq. 2) ->
:class:`RegressionData` (a triangular factor of ``[Phi y]``, from which every
estimator and the marginal likelihood are computed without going back to the
N samples).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ffid._validation import ValidationError, as_choice, as_nonneg_int, as_signal

__all__ = ["LagWindow", "RegressionData", "regressor", "as_records"]

Edges = Literal["zero", "valid"]
EDGES: tuple[str, ...] = ("zero", "valid")


@dataclass(frozen=True)
class LagWindow:
    """The lag window ``k = -n_ac, ..., n_c`` of a non-causal FIR model.

    Parameters
    ----------
    n_ac : int
        Number of anti-causal (preview) lags, ``k = -n_ac, ..., -1``.
    n_c : int
        Number of strictly causal lags, ``k = 1, ..., n_c``.

    Notes
    -----
    The direct term ``k = 0`` is always part of the window, so
    ``n_theta = n_ac + n_c + 1``. Coefficient vectors are ordered by
    increasing lag.
    """

    n_ac: int
    n_c: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_ac", as_nonneg_int(self.n_ac, "n_ac"))
        object.__setattr__(self, "n_c", as_nonneg_int(self.n_c, "n_c"))

    @property
    def n_theta(self) -> int:
        """Number of coefficients, ``n_ac + n_c + 1``."""
        return self.n_ac + self.n_c + 1

    @property
    def lags(self) -> NDArray[np.int64]:
        """The lags ``-n_ac, ..., n_c`` in coefficient order."""
        return np.arange(-self.n_ac, self.n_c + 1, dtype=np.int64)

    @property
    def causal(self) -> NDArray[np.bool_]:
        """Mask of the strictly causal lags ``k >= 1``."""
        return self.lags >= 1

    @property
    def anticausal(self) -> NDArray[np.bool_]:
        """Mask of the lags ``k <= 0`` (preview lags and the direct term)."""
        return self.lags <= 0

    def min_length(self, edges: Edges) -> int:
        """Shortest record that gives at least one regression row."""
        return 1 if edges == "zero" else self.n_ac + self.n_c + 1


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
    edges : {"zero", "valid"}
        ``"zero"``: samples outside the record are zero and all ``N`` rows
        ``t = 0, ..., N-1`` are kept. ``"valid"``: only the rows
        ``t = n_c, ..., N-1-n_ac`` that need no sample outside the record
        (``N - n_ac - n_c`` rows). See NOTES item 9.

    Returns
    -------
    ndarray, shape (n_rows, n_theta)
    """
    edges = as_choice(edges, "edges", EDGES)  # type: ignore[assignment]
    u = as_signal(u, "u", min_length=window.min_length(edges))
    n = u.size
    padded = np.concatenate([np.zeros(window.n_c), u, np.zeros(window.n_ac)])
    # Row t holds u(t + n_ac), ..., u(t - n_c); padded index of u(s) is s + n_c.
    view = np.lib.stride_tricks.sliding_window_view(padded, window.n_theta)[:n, ::-1]
    rows = row_times(n, window, edges)
    return np.ascontiguousarray(view[rows])


def row_times(n: int, window: LagWindow, edges: Edges) -> NDArray[np.int64]:
    """Sample times of the regression rows of a record of length `n`."""
    if edges == "zero":
        return np.arange(n, dtype=np.int64)
    return np.arange(window.n_c, n - window.n_ac, dtype=np.int64)


def as_records(x: ArrayLike | Sequence[ArrayLike], name: str) -> list[NDArray[np.float64]]:
    """Interpret `x` as one record (a 1-D array) or several (a list of 1-D arrays)."""
    if isinstance(x, (list, tuple)) and len(x) > 0 and all(np.ndim(r) >= 1 for r in x):
        return [as_signal(r, f"{name}[{i}]") for i, r in enumerate(x)]
    return [as_signal(x, name)]


def _triangular_factor(blocks: Sequence[NDArray[np.float64]], width: int) -> NDArray[np.float64]:
    """Square upper-triangular R with R^T R = sum of B^T B over the blocks (QR, no Gram)."""
    r = np.zeros((0, width))
    for block in blocks:
        stacked = np.vstack([r, block])
        r = scipy.linalg.qr(stacked, mode="r", overwrite_a=True, check_finite=False)[0]
        r = r[: min(r.shape[0], width)]
    if r.shape[0] < width:
        r = np.vstack([r, np.zeros((width - r.shape[0], width))])
    return np.triu(r)


@dataclass(frozen=True)
class RegressionData:
    """Regression data of one or several records, compressed to N-independent form.

    Holds the upper-triangular factor ``R`` of ``[Phi y]`` (all records
    stacked), obtained by Householder QR, so that ``R^T R = [Phi y]^T [Phi y]``.
    Least squares, kernel-regularised least squares and the marginal
    likelihood all follow from ``R`` and the number of rows; the raw signals
    are not kept.

    Use :meth:`from_signals` to build one.
    """

    window: LagWindow
    edges: str
    n_samples: int
    n_records: int
    R: NDArray[np.float64] = field(repr=False)

    @classmethod
    def from_signals(
        cls,
        u: ArrayLike | Sequence[ArrayLike],
        y: ArrayLike | Sequence[ArrayLike],
        window: LagWindow,
        *,
        edges: Edges = "zero",
    ) -> "RegressionData":
        """Build the regression data of ``y = F(q) u + v`` from one or several records.

        Parameters
        ----------
        u, y : array_like or list of array_like
            Input and output of each record; a list means several experiments,
            stacked into one regression.
        window : LagWindow
        edges : {"zero", "valid"}
            See :func:`regressor`.
        """
        edges = as_choice(edges, "edges", EDGES)  # type: ignore[assignment]
        us = as_records(u, "u")
        ys = as_records(y, "y")
        if len(us) != len(ys):
            raise ValidationError(
                f"u and y must hold the same number of records; got {len(us)} and {len(ys)}"
            )
        minimum = window.min_length(edges)
        blocks = []
        n_rows = 0
        for i, (ui, yi) in enumerate(zip(us, ys)):
            label = "" if len(us) == 1 else f"[{i}]"
            if ui.size != yi.size:
                raise ValidationError(
                    f"u{label} and y{label} must have equal lengths; got {ui.size} and {yi.size}"
                )
            if ui.size < minimum:
                raise ValidationError(
                    f"u{label} must have at least {minimum} samples for edges={edges!r} with "
                    f"n_ac={window.n_ac}, n_c={window.n_c}; got {ui.size}"
                )
            phi = regressor(ui, window, edges=edges)
            target = yi[row_times(ui.size, window, edges)]
            blocks.append(np.column_stack([phi, target]))
            n_rows += phi.shape[0]
        r = _triangular_factor(blocks, window.n_theta + 1)
        return cls(window=window, edges=edges, n_samples=n_rows, n_records=len(us), R=r)

    @property
    def R_phi(self) -> NDArray[np.float64]:
        """Triangular factor of Phi: ``R_phi^T R_phi = Phi^T Phi``."""
        return self.R[:-1, :-1]

    @property
    def r_proj(self) -> NDArray[np.float64]:
        """``Q^T y`` restricted to the column space: ``R_phi^T r_proj = Phi^T y``."""
        return self.R[:-1, -1]

    @property
    def rss_ls(self) -> float:
        """Residual sum of squares of least squares, ``min ||y - Phi theta||^2``."""
        return float(self.R[-1, -1] ** 2)

    @property
    def yty(self) -> float:
        """``y^T y``."""
        return float(self.R[:, -1] @ self.R[:, -1])

    @functools.cached_property
    def gram(self) -> NDArray[np.float64]:
        """``Phi^T Phi`` (formed once, on request; estimators use the factor)."""
        g = self.R_phi.T @ self.R_phi
        g.setflags(write=False)
        return g

    @property
    def cross(self) -> NDArray[np.float64]:
        """``Phi^T y``."""
        return self.R_phi.T @ self.r_proj
