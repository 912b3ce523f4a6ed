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
import warnings
from dataclasses import dataclass, field
from typing import Iterable, Literal, Sequence

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ffid._validation import ValidationError, as_choice, as_nonneg_int, as_signal

__all__ = ["LagWindow", "RegressionData", "regressor", "as_records"]

Edges = Literal["zero", "valid"]
EDGES: tuple[str, ...] = ("zero", "valid")
Method = Literal["auto", "qr", "gram"]
METHODS: tuple[str, ...] = ("auto", "qr", "gram")

#: ``method="auto"`` uses QR when the stacked regressor ``[Phi y]`` takes at most this
#: many bytes (``n_rows * (n_theta + 1) * 8``), and the Gram path otherwise.
QR_MEMORY_BUDGET: int = 256 * 2**20
#: Largest condition number of ``Phi^T Phi`` accepted from the Gram path: beyond it, least
#: squares from the normal equations has lost (almost) all digits (NOTES item 11).
GRAM_MAX_CONDITION: float = 1e12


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


def _triangular_factor(blocks: Iterable[NDArray[np.float64]], width: int) -> NDArray[np.float64]:
    """Square upper-triangular R with R^T R = sum of B^T B over the blocks (QR, no Gram)."""
    r = np.zeros((0, width))
    for block in blocks:
        if r.shape[0] == 0 and block.flags.f_contiguous:
            stacked = block
        else:
            # Fortran order, so that LAPACK factors it in place (no copy of the tall block)
            stacked = np.empty((r.shape[0] + block.shape[0], width), order="F")
            stacked[: r.shape[0]] = r
            stacked[r.shape[0]:] = block
        del block
        r = scipy.linalg.qr(stacked, mode="r", overwrite_a=True, check_finite=False)[0]
        del stacked
        r = r[: min(r.shape[0], width)]
    if r.shape[0] < width:
        r = np.vstack([r, np.zeros((width - r.shape[0], width))])
    return np.triu(r)


def _n_rows(n: int, window: LagWindow, edges: str) -> int:
    return n if edges == "zero" else n - window.n_ac - window.n_c


def _regression_block(u: NDArray[np.float64], y: NDArray[np.float64], window: LagWindow,
                      edges: str) -> NDArray[np.float64]:
    """``[Phi y]`` of one record, in Fortran order (as :func:`regressor`, for the QR)."""
    rows = row_times(u.size, window, edges)  # type: ignore[arg-type]
    block = np.empty((rows.size, window.n_theta + 1), order="F")
    padded = np.concatenate([np.zeros(window.n_c), u, np.zeros(window.n_ac)])
    # column j (lag k_j) holds u(t - k_j) = padded[t + n_c - k_j]
    for j, k in enumerate(window.lags):
        start = window.n_c - int(k)
        block[:, j] = padded[start + rows[0]: start + rows[0] + rows.size]
    block[:, -1] = y[rows]
    return block


def _qr_factor(us: Sequence[NDArray[np.float64]], ys: Sequence[NDArray[np.float64]],
               window: LagWindow, edges: str) -> NDArray[np.float64]:
    """``R`` by Householder QR of the formed regressors, one record at a time."""
    blocks = (_regression_block(ui, yi, window, edges) for ui, yi in zip(us, ys))
    return _triangular_factor(blocks, window.n_theta + 1)


def _gram_factor(g: NDArray[np.float64], c: NDArray[np.float64], yty: float,
                 jitter: float) -> tuple[NDArray[np.float64], str | None]:
    """Upper ``R`` with ``R^T R = [[G + jitter I, c], [c^T, yty]]``, and what went wrong (or None)."""
    n = g.shape[0]
    a = g.copy()
    if jitter:
        a[np.diag_indices(n)] += jitter
    anorm = float(np.max(np.sum(np.abs(a), axis=0))) if n else 0.0
    chol, info = scipy.linalg.lapack.dpotrf(a, lower=0, clean=1, overwrite_a=1)
    del a
    if info != 0:
        return np.zeros((0, 0)), "not numerically positive definite (Cholesky failed)"
    rcond, info = scipy.linalg.lapack.dpocon(chol, anorm, uplo="U")
    if info != 0 or not rcond * GRAM_MAX_CONDITION >= 1.0:
        cond = np.inf if rcond <= 0 else 1.0 / rcond
        return np.zeros((0, 0)), (
            f"too badly conditioned (estimated cond_1 = {cond:.2g} > {GRAM_MAX_CONDITION:.0g})"
        )
    r = np.zeros((n + 1, n + 1))
    r[:n, :n] = chol
    proj = scipy.linalg.solve_triangular(chol, c, trans="T", check_finite=False)
    r[:n, n] = proj
    r[n, n] = np.sqrt(max(yty - float(proj @ proj), 0.0))
    return r, None


@dataclass(frozen=True)
class RegressionData:
    """Regression data of one or several records, compressed to N-independent form.

    Holds the upper-triangular factor ``R`` of ``[Phi y]`` (all records
    stacked), so that ``R^T R = [Phi y]^T [Phi y]`` (plus ``jitter`` on the
    diagonal of the ``Phi^T Phi`` block, see below). Least squares,
    kernel-regularised least squares and the marginal likelihood all follow
    from ``R`` and the number of rows; the raw signals are not kept.

    Use :meth:`from_signals` to build one.

    Attributes
    ----------
    window : LagWindow
    edges : {"zero", "valid"}
    n_samples : int
        Number of regression rows, all records.
    n_records : int
    R : ndarray, shape (n_theta + 1, n_theta + 1)
        Upper-triangular factor.
    method : {"qr", "gram"}
        How ``R`` was obtained: Householder QR of the formed regressor, or a
        Cholesky factor of the Gram matrix computed without forming it
        (:func:`ffid.gram.regression_statistics`).
    jitter : float
        Diagonal jitter ``delta`` added to ``Phi^T Phi`` before its Cholesky
        factorisation (0 unless the Gram path had to regularise):
        ``R_phi^T R_phi = Phi^T Phi + delta I``, i.e. every estimate from this
        data carries an extra ridge penalty ``delta ||theta||^2``.
    """

    window: LagWindow
    edges: str
    n_samples: int
    n_records: int
    R: NDArray[np.float64] = field(repr=False)
    method: str = "qr"
    jitter: float = 0.0

    @classmethod
    def from_signals(
        cls,
        u: ArrayLike | Sequence[ArrayLike],
        y: ArrayLike | Sequence[ArrayLike],
        window: LagWindow,
        *,
        edges: Edges = "zero",
        method: Method = "auto",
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
        method : {"auto", "qr", "gram"}
            ``"qr"``: form each record's regressor and compress it by
            Householder QR (accurate however badly conditioned ``Phi`` is;
            memory ``O(N n_theta)``). ``"gram"``: compute ``Phi^T Phi``,
            ``Phi^T y`` and ``y^T y`` by FFT without forming ``Phi``
            (:func:`ffid.gram.regression_statistics`; memory
            ``O(N + n_theta^2)``) and take a Cholesky factor. ``"auto"``
            (default): ``"qr"`` when the stacked ``[Phi y]`` needs at most
            :data:`QR_MEMORY_BUDGET` bytes (256 MiB), ``"gram"`` otherwise.

        Warns
        -----
        NumericalWarning
            When the Gram path falls back (see Notes).

        Notes
        -----
        The Gram path factors ``G = Phi^T Phi = R_phi^T R_phi`` (Cholesky),
        then ``r_proj = R_phi^{-T} Phi^T y`` and
        ``R[-1, -1] = sqrt(max(y^T y - ||r_proj||^2, 0))``, so that
        ``R^T R = [[G, c], [c^T, y^T y]]`` as with QR. Squaring the regressor
        squares its condition number (NOTES item 11), so the factor is only
        accepted when the Cholesky succeeds and the LAPACK estimate of
        ``cond_1(G)`` is at most :data:`GRAM_MAX_CONDITION` (1e12). Otherwise:

        1. if the stacked regressor fits in :data:`QR_MEMORY_BUDGET`, the QR
           path is used instead, with a ``NumericalWarning``;
        2. else the smallest ``delta = 10^m * eps * max(diag G)``,
           ``m = 0, 1, 2, ...``, for which ``G + delta I`` factors with
           ``cond_1 <= 1e12`` is used, with a ``NumericalWarning`` that gives
           ``delta``, and recorded in :attr:`jitter`. The data then describe
           a ridge-regularised problem: least squares becomes ridge with
           penalty ``delta``, and kernel estimates carry that extra penalty.
        """
        edges = as_choice(edges, "edges", EDGES)  # type: ignore[assignment]
        method = as_choice(method, "method", METHODS)  # type: ignore[assignment]
        us = as_records(u, "u")
        ys = as_records(y, "y")
        from ffid.gram import _check_records  # local: ffid.gram imports this module

        _check_records(us, ys, window, edges)
        width = window.n_theta + 1
        n_rows = sum(_n_rows(ui.size, window, edges) for ui in us)
        fits = n_rows * width * 8 <= QR_MEMORY_BUDGET
        common = dict(window=window, edges=edges, n_samples=n_rows, n_records=len(us))
        if method == "qr" or (method == "auto" and fits):
            return cls(R=_qr_factor(us, ys, window, edges), method="qr", **common)  # type: ignore[arg-type]
        from ffid.gram import regression_statistics

        g, c, yty, _ = regression_statistics(us, ys, window, edges=edges)
        r, problem = _gram_factor(g, c, yty, 0.0)
        if problem is None:
            return cls(R=r, method="gram", **common)  # type: ignore[arg-type]
        from ffid.estimation import NumericalWarning  # local: estimation imports this module

        if fits:
            warnings.warn(
                f"the Gram matrix Phi^T Phi is {problem}; least squares from it would lose its "
                "digits (NOTES item 11), so the regression data are computed by QR of the formed "
                "regressor instead",
                NumericalWarning,
                stacklevel=2,
            )
            return cls(R=_qr_factor(us, ys, window, edges), method="qr", **common)  # type: ignore[arg-type]
        del r
        base = np.finfo(float).eps * max(float(np.max(np.diag(g))), np.finfo(float).tiny)
        # Terminates: once jitter exceeds about 1e-12 * max eigenvalue, G + jitter I has
        # cond <= 1e12; that is at most ~5 decades above eps * max(diag G).
        for m in range(32):
            jitter = base * 10.0**m
            r, again = _gram_factor(g, c, yty, jitter)
            if again is None:
                break
        warnings.warn(
            f"the Gram matrix Phi^T Phi is {problem} and the regressor is too large for QR "
            f"({n_rows * width * 8 / 2**20:.0f} MiB > {QR_MEMORY_BUDGET / 2**20:.0f} MiB); added "
            f"jitter={jitter:.3g} to its diagonal (a ridge penalty jitter * ||theta||^2 on every "
            "estimate; recorded as RegressionData.jitter)",
            NumericalWarning,
            stacklevel=2,
        )
        return cls(R=r, method="gram", jitter=jitter, **common)  # type: ignore[arg-type]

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
