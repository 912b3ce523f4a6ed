"""Regression data compressed to N-independent form: the triangular factor of ``[Phi y]``.

Data flow: records (:class:`~ffid.regression.records.Records`) ->
:class:`RegressionData` (an upper-triangular ``R`` with
``R^T R = [Phi y]^T [Phi y]``, all records stacked), from which every
estimator and the marginal likelihood are computed without going back to the
N samples. Two compressions: Householder QR of the formed regressor
(:func:`~ffid.regression.regressor.regression_block`), or the FFT statistics
of :mod:`ffid.regression.gram` and a Cholesky factor (long records).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from dataclasses import dataclass, field
from typing import Any, Iterable, Literal, Sequence

import numpy as np
import scipy.linalg
import scipy.linalg.blas
from numpy.typing import ArrayLike, NDArray

from ffid.regression.gram import channel_statistics, records_statistics
from ffid.regression.records import ChannelRecords, Records
from ffid.regression.regressor import channel_block, regression_block
from ffid.regression.window import EDGES, Edges, LagWindow, n_rows
from ffid.util.blas import blas_threads
from ffid.util.inplace import copy_upper, is_upper, mirror, one_norm
from ffid.util.validation import NumericalWarning, ValidationError, as_choice, as_nonneg_int, renamed_keyword

__all__ = ["ChannelData", "RegressionData", "COMPRESSIONS", "QR_MEMORY_BUDGET", "GRAM_MAX_CONDITION"]

Compression = Literal["auto", "qr", "gram"]
#: The values of the ``compression`` argument of :meth:`RegressionData.from_records`.
COMPRESSIONS: tuple[str, ...] = ("auto", "qr", "gram")

#: ``compression="auto"`` uses QR when the stacked regressor ``[Phi y]`` takes at most this
#: many bytes (``n_rows * (n_theta + 1) * 8``), and the Gram path otherwise.
QR_MEMORY_BUDGET: int = 256 * 2**20
#: Largest condition number of ``Phi^T Phi`` accepted from the Gram path: beyond it, least
#: squares from the normal equations has lost (almost) all digits (paper note 11).
GRAM_MAX_CONDITION: float = 1e12


def triangular_factor(blocks: Iterable[NDArray[np.float64]], width: int) -> NDArray[np.float64]:
    """Square upper-triangular R with R^T R = sum of B^T B over the blocks (QR, no Gram).

    On the BLAS threads of the ``qr`` policy (:func:`ffid.util.blas.blas_threads`, one by default): with two, LAPACK's blocked
    Householder QR sums in another order and ``R`` differs in its last digits (2.6e-16
    relative, 3000 x 1002), which the tuners' decisions can amplify (issue 18); and it is
    not slower (measured, 2 cores, 3000 x 1002: 0.15-0.16 s on one thread, 0.15-0.18 s on
    two when idle, and 0.7-6 s on two against 0.15 s on one under a competing load).
    """
    with blas_threads("qr"):
        return _triangular_factor_here(blocks, width)


def _triangular_factor_here(blocks: Iterable[NDArray[np.float64]], width: int) -> NDArray[np.float64]:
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


def _qr_factor(records: Records, window: LagWindow, edges: str) -> NDArray[np.float64]:
    """``R`` by Householder QR of the formed regressors, one record at a time."""
    blocks = (regression_block(ui, yi, window, edges) for ui, yi in records)
    return triangular_factor(blocks, window.n_theta + 1)


def _gram_factor(g: NDArray[np.float64], c: NDArray[np.float64], yty: float,
                 jitter: float) -> tuple[NDArray[np.float64], str | None]:
    """Upper ``R`` with ``R^T R = [[G + jitter I, c], [c^T, yty]]``, and what went wrong (or None).

    `g` (``G``, symmetric) is the work array of the Cholesky factorisation, so that no copy
    of it is made (``n_theta^2`` new memory, ffid.util.inplace): LAPACK factors one of its
    triangles in place; where that fails, that triangle is restored from the other (and the
    diagonal from a copy), so `g` is as it was; after a success `g` is overwritten.
    """
    n = g.shape[0]
    # the matrix in Fortran order without a copy: G is symmetric, so its transpose is G too
    a = g if g.flags.f_contiguous else (g.T if g.flags.c_contiguous else np.asfortranarray(g))
    diag = np.diag(a).copy()
    if jitter:
        a[np.diag_indices(n)] += jitter
    anorm = one_norm(a)
    chol, info = scipy.linalg.lapack.dpotrf(a, lower=0, clean=0, overwrite_a=1)
    problem = None
    if info != 0:
        problem = "not numerically positive definite (Cholesky failed)"
    else:
        rcond, info = scipy.linalg.lapack.dpocon(chol, anorm, uplo="U")
        if info != 0 or not rcond * GRAM_MAX_CONDITION >= 1.0:
            cond = np.inf if rcond <= 0 else 1.0 / rcond
            problem = f"too badly conditioned (estimated cond_1 = {cond:.2g} > {GRAM_MAX_CONDITION:.0g})"
    if problem is not None:
        if chol is a:  # restore G: its upper triangle from the untouched lower one
            mirror(a, "lower")
            a[np.diag_indices(n)] = diag
        return np.zeros((0, 0)), problem
    r = np.empty((n + 1, n + 1))  # C order, as the QR path gives it
    copy_upper(r, chol)  # the factor's triangle; LAPACK left G's values below it
    proj = scipy.linalg.solve_triangular(chol, c, trans="T", check_finite=False)
    r[:n, n] = proj
    r[n, :n] = 0.0
    r[n, n] = np.sqrt(max(yty - float(proj @ proj), 0.0))
    return r, None


def _jittered_factor(g: NDArray[np.float64], c: NDArray[np.float64], yty: float) -> tuple[NDArray[np.float64], float]:
    """:func:`_gram_factor` with the smallest ``jitter = 10^m eps max(diag G)`` that makes it succeed."""
    base = np.finfo(float).eps * max(float(np.max(np.diag(g))), np.finfo(float).tiny)
    # Terminates: once jitter exceeds about 1e-12 * max eigenvalue, G + jitter I has
    # cond <= 1e12; that is at most ~5 decades above eps * max(diag G).
    for m in range(32):
        jitter = base * 10.0**m
        r, again = _gram_factor(g, c, yty, jitter)
        if again is None:
            break
    return r, jitter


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
    edges : {"zero", "valid", "periodic"}
    n_samples : int
        Number of regression rows, all records.
    n_records : int
    R : ndarray, shape (n_theta + 1, n_theta + 1)
        Upper-triangular factor.
    compression : {"qr", "gram"}
        How ``R`` was obtained: Householder QR of the formed regressor, or a
        Cholesky factor of the Gram matrix computed without forming it
        (:func:`ffid.regression.gram.regression_statistics`). (Formerly
        ``method``, which still works with a ``DeprecationWarning``.)
    jitter : float
        Diagonal jitter ``delta`` added to ``Phi^T Phi`` before its Cholesky
        factorisation (0 unless the Gram path had to regularise):
        ``R_phi^T R_phi = Phi^T Phi + delta I``, i.e. every estimate from this
        data carries an extra ridge penalty ``delta ||theta||^2``.
    n_inputs : int
        Number of inputs ``m``: ``Phi = [Phi(u_1) ... Phi(u_m)]`` (one output of a
        :class:`ChannelData`, :meth:`ChannelData.output`), ``R`` of size
        ``m n_theta + 1``; 1 for a single input.
    """

    window: LagWindow
    edges: str
    n_samples: int
    n_records: int
    R: NDArray[np.float64] = field(repr=False)
    compression: str = "qr"
    jitter: float = 0.0
    n_inputs: int = 1

    @property
    def n_params(self) -> int:
        """Number of coefficients, ``n_inputs * window.n_theta`` (the size of ``R_phi``)."""
        return int(self.R.shape[0] - 1)

    @property
    def method(self) -> str:
        """Deprecated name of :attr:`compression`."""
        warnings.warn("RegressionData.method is deprecated; use RegressionData.compression",
                      DeprecationWarning, stacklevel=2)
        return self.compression

    @classmethod
    def from_signals(
        cls,
        u: ArrayLike | Sequence[ArrayLike],
        y: ArrayLike | Sequence[ArrayLike],
        window: LagWindow,
        *,
        edges: Edges = "zero",
        compression: Compression = "auto",
        **deprecated: Any,
    ) -> "RegressionData":
        """Build the regression data of ``y = F(q) u + v`` from one or several records.

        Parameters
        ----------
        u, y : array_like or list of array_like
            Input and output of each record; a list means several experiments,
            stacked into one regression.
        window : LagWindow
        edges : {"zero", "valid", "periodic"}
            See :func:`regressor`; ``"periodic"``: each record holds whole periods and its
            regressor is circular (both compressions are exact for it).
        compression : {"auto", "qr", "gram"}
            (Formerly ``method``, which still works with a DeprecationWarning.) ``"qr"``: form each record's regressor and compress it by
            Householder QR (accurate however badly conditioned ``Phi`` is;
            memory ``O(N n_theta)``). ``"gram"``: compute ``Phi^T Phi``,
            ``Phi^T y`` and ``y^T y`` by FFT without forming ``Phi``
            (:func:`ffid.regression.gram.regression_statistics`; memory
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
        squares its condition number (paper note 11), so the factor is only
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
        compression = renamed_keyword(deprecated, "method", "compression", compression,
                                      "auto", where="RegressionData.from_signals")
        return cls.from_records(Records.from_signals(u, y), window, edges=edges, compression=compression)

    @classmethod
    def from_records(
        cls,
        records: Records,
        window: LagWindow,
        *,
        edges: Edges = "zero",
        compression: Compression = "auto",
    ) -> "RegressionData":
        """As :meth:`from_signals`, from records validated by
        :meth:`~ffid.regression.records.Records.from_signals` (not checked again)."""
        if not isinstance(records, Records):
            raise TypeError(f"records must be a ffid.regression.Records; got {type(records).__name__}")
        edges = records.check_window(window, edges)  # type: ignore[assignment]
        compression = as_choice(compression, "compression", COMPRESSIONS)  # type: ignore[assignment]
        width = window.n_theta + 1
        rows = sum(n_rows(ui.size, window, edges) for ui in records.u)
        fits = rows * width * 8 <= QR_MEMORY_BUDGET
        common = dict(window=window, edges=edges, n_samples=rows, n_records=records.n_records)
        if compression == "qr" or (compression == "auto" and fits):
            return cls(R=_qr_factor(records, window, edges), compression="qr", **common)  # type: ignore[arg-type]
        with blas_threads("gram"):
            g, c, yty, _ = records_statistics(records, window, edges)
        r, problem = _gram_factor(g, c, yty, 0.0)
        if problem is None:
            return cls(R=r, compression="gram", **common)  # type: ignore[arg-type]
        if fits:
            warnings.warn(
                f"the Gram matrix Phi^T Phi is {problem}; least squares from it would lose its "
                "digits (paper note 11), so the regression data are computed by QR of the formed "
                "regressor instead",
                NumericalWarning,
                stacklevel=3,
            )
            return cls(R=_qr_factor(records, window, edges), compression="qr", **common)  # type: ignore[arg-type]
        del r
        r, jitter = _jittered_factor(g, c, yty)
        warnings.warn(
            f"the Gram matrix Phi^T Phi is {problem} and the regressor is too large for QR "
            f"({rows * width * 8 / 2**20:.0f} MiB > {QR_MEMORY_BUDGET / 2**20:.0f} MiB); added "
            f"jitter={jitter:.3g} to its diagonal (a ridge penalty jitter * ||theta||^2 on every "
            "estimate; recorded as RegressionData.jitter)",
            NumericalWarning,
            stacklevel=3,
        )
        return cls(R=r, compression="gram", jitter=jitter, **common)  # type: ignore[arg-type]

    @classmethod
    def from_statistics(
        cls,
        gram: ArrayLike,
        cross: ArrayLike,
        yty: float,
        n_rows: int,
        window: LagWindow,
        *,
        edges: Edges = "zero",
        n_records: int = 1,
    ) -> "RegressionData":
        """Regression data from Gram statistics ``Phi^T Phi``, ``Phi^T y``, ``y^T y`` and the
        number of rows, as :func:`ffid.regression.gram.regression_statistics` and
        :func:`ffid.regression.chunks.chunked_statistics` give them (records longer than
        memory, ``docs/long-records.md``): the Cholesky factor of the Gram path
        (``compression="gram"``), with the jitter of :meth:`from_signals` (Notes, case 2)
        where ``Phi^T Phi`` is too badly conditioned; there are no signals for a QR fallback.

        Warns
        -----
        NumericalWarning
            When jitter is added.
        """
        if not isinstance(window, LagWindow):
            raise TypeError(f"window must be a ffid.regression.LagWindow; got {type(window).__name__}")
        edges = as_choice(edges, "edges", EDGES)  # type: ignore[assignment]
        n = window.n_theta
        g = np.array(gram, dtype=float)
        c = np.array(cross, dtype=float)
        if g.shape != (n, n) or c.shape != (n,):
            raise ValidationError(f"gram and cross must have shapes ({n}, {n}) and ({n},) for this window; "
                                  f"got {g.shape} and {c.shape}")
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(c)) and np.isfinite(yty) and yty >= 0):
            raise ValidationError("gram, cross and yty must be finite (and yty >= 0)")
        if not np.array_equal(g, g.T):
            raise ValidationError("gram must be symmetric")
        n_rows = as_nonneg_int(n_rows, "n_rows")
        n_records = as_nonneg_int(n_records, "n_records")
        if n_rows < 1 or n_records < 1:
            raise ValidationError(f"n_rows and n_records must be >= 1; got {n_rows} and {n_records}")
        common = dict(window=window, edges=edges, n_samples=n_rows, n_records=n_records)
        r, problem = _gram_factor(g, c, float(yty), 0.0)
        if problem is None:
            return cls(R=r, compression="gram", **common)  # type: ignore[arg-type]
        r, jitter = _jittered_factor(g, c, float(yty))
        warnings.warn(
            f"the Gram matrix Phi^T Phi is {problem}; added jitter={jitter:.3g} to its diagonal (a ridge "
            "penalty jitter * ||theta||^2 on every estimate; recorded as RegressionData.jitter)",
            NumericalWarning,
            stacklevel=2,
        )
        return cls(R=r, compression="gram", jitter=jitter, **common)  # type: ignore[arg-type]

    @property
    def R_phi(self) -> NDArray[np.float64]:
        """Triangular factor of Phi: ``R_phi^T R_phi = Phi^T Phi``."""
        return self.R[:-1, :-1]

    @property
    def r_proj(self) -> NDArray[np.float64]:
        """``Q^T y`` restricted to the column space: ``R_phi^T r_proj = Phi^T y``."""
        return self.R[:-1, -1]

    @functools.cached_property
    def _triangular(self) -> bool:
        # the triangular product reads R through its transpose, in place: R in C order, zero
        # below the diagonal (checked once per data, a block of columns at a time)
        r = self.R
        return bool(r.ndim == 2 and r.dtype == np.float64 and r.flags.c_contiguous and is_upper(r))

    def r_phi_product(self, b: NDArray[np.float64], *, transpose: bool = False) -> NDArray[np.float64]:
        """``R_phi @ b`` (or ``R_phi^T @ b`` with `transpose`) for a matrix `b` with
        ``n_params`` rows: BLAS ``trmm`` on the triangle, half the flops of a general product
        and no copy of ``R_phi`` (measured at 1001 x 10: 0.5-0.65 ms against 1.4-1.9 ms).
        ``R = [[R_phi, r], [0, rho]]`` is read whole, as its transpose in Fortran order, with
        `b` extended by a row of zeros."""
        n = self.R.shape[0] - 1
        if b.ndim != 2 or b.shape[0] != n or not self._triangular:
            return (self.R_phi.T if transpose else self.R_phi) @ b
        ext = np.zeros((n + 1, b.shape[1]), order="F")
        ext[:n] = b
        # R.T is lower triangular in Fortran order: op = its transpose (R) or itself (R^T)
        out = scipy.linalg.blas.dtrmm(1.0, self.R.T, ext, lower=1, trans_a=0 if transpose else 1, overwrite_b=1)
        return out[:n]

    @property
    def rss_ls(self) -> float:
        """``R[-1, -1]^2``: the residual sum of squares of least squares, ``min ||y - Phi theta||^2``,
        when ``Phi`` has full column rank (the part of ``y`` outside the span of ``R``'s columns;
        for a rank-deficient ``Phi`` see :func:`ffid.estimation.least_squares.ls_residual`)."""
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


def _trailing_factor(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Upper-triangular ``T`` with ``T^T T = s`` for a symmetric PSD `s` (Cholesky, or, when it
    is singular to rounding, the triangular factor of ``sqrt(max(w, 0)) V^T`` by QR)."""
    try:
        return scipy.linalg.cholesky(s, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh((s + s.T) / 2)
        return np.triu(scipy.linalg.qr(np.sqrt(np.maximum(w, 0.0))[:, None] * v.T, mode="r")[0])


@dataclass(frozen=True)
class ChannelData:
    """Regression data of a system with ``m`` inputs and ``p`` outputs, compressed.

    Holds the upper-triangular factor ``R`` of ``[Phi Y]``, ``Phi = [Phi(u_1) ... Phi(u_m)]``
    (input ``j``'s lags in columns ``j n_theta, ..., (j + 1) n_theta - 1``) and ``Y`` the ``p``
    outputs, all records stacked: ``R^T R = [Phi Y]^T [Phi Y]``. Output ``i`` alone is the
    single-output :class:`RegressionData` of :meth:`output` (the same ``R_phi``), so that every
    single-output estimator applies to each output row unchanged; a combination ``Y v`` of
    the outputs is :meth:`combination` (used to decorrelate the noise across outputs).

    Build with :meth:`from_records`.
    """

    window: LagWindow
    edges: str
    n_samples: int
    n_records: int
    n_inputs: int
    n_outputs: int
    R: NDArray[np.float64] = field(repr=False)
    compression: str = "qr"
    jitter: float = 0.0

    @classmethod
    def from_records(cls, records: ChannelRecords, window: LagWindow, *, edges: Edges = "zero",
                     compression: Compression = "auto") -> "ChannelData":
        """Compress validated records (:class:`~ffid.regression.records.ChannelRecords`).

        ``compression`` as for :meth:`RegressionData.from_signals`: ``"qr"`` forms each
        record's ``[Phi Y]`` and compresses it by Householder QR; ``"gram"`` computes
        ``Phi^T Phi`` (every pair of inputs), ``Phi^T Y`` and ``Y^T Y`` by FFT without forming
        ``Phi`` (:func:`ffid.regression.gram.channel_statistics`) and takes a Cholesky factor,
        refused (with QR instead, and a ``NumericalWarning``) when ``cond_1(Phi^T Phi)`` exceeds
        :data:`GRAM_MAX_CONDITION` and QR fits in memory; ``"auto"``: QR when ``[Phi Y]`` fits
        in :data:`QR_MEMORY_BUDGET`.
        """
        if not isinstance(records, ChannelRecords):
            raise TypeError(f"records must be a ffid.regression.records.ChannelRecords; got {type(records).__name__}")
        edges = records.check_window(window, edges)  # type: ignore[assignment]
        compression = as_choice(compression, "compression", COMPRESSIONS)  # type: ignore[assignment]
        m, p = records.n_inputs, records.n_outputs
        width = m * window.n_theta + p
        rows = sum(n_rows(ui.shape[0], window, edges) for ui in records.u)
        fits = rows * width * 8 <= QR_MEMORY_BUDGET
        common = dict(window=window, edges=edges, n_samples=rows, n_records=records.n_records,
                      n_inputs=m, n_outputs=p)

        def by_qr() -> "ChannelData":
            blocks = (channel_block(ui, yi, window, edges) for ui, yi in records)
            return cls(R=triangular_factor(blocks, width), compression="qr", **common)  # type: ignore[arg-type]

        if compression == "qr" or (compression == "auto" and fits):
            return by_qr()
        with blas_threads("gram"):
            g, c, yty, _ = channel_statistics(records, window, edges)
        r1, problem = _gram_factor(g, c[:, 0], float(yty[0, 0]), 0.0)
        jitter = 0.0
        if problem is not None:
            if fits:
                warnings.warn(
                    f"the Gram matrix Phi^T Phi is {problem}; least squares from it would lose its digits "
                    "(paper note 11), so the regression data are computed by QR of the formed regressor instead",
                    NumericalWarning, stacklevel=3)
                return by_qr()
            base = np.finfo(float).eps * max(float(np.max(np.diag(g))), np.finfo(float).tiny)
            for k in range(32):
                jitter = base * 10.0**k
                r1, again = _gram_factor(g, c[:, 0], float(yty[0, 0]), jitter)
                if again is None:
                    break
            warnings.warn(
                f"the Gram matrix Phi^T Phi is {problem} and the regressor is too large for QR; added "
                f"jitter={jitter:.3g} to its diagonal (a ridge penalty on every estimate; ChannelData.jitter)",
                NumericalWarning, stacklevel=3)
        n = m * window.n_theta
        chol = r1[:n, :n]
        proj = scipy.linalg.solve_triangular(chol, c, trans="T", check_finite=False)
        r = np.zeros((width, width))
        r[:n, :n] = chol
        r[:n, n:] = proj
        r[n:, n:] = _trailing_factor(yty - proj.T @ proj)
        return cls(R=r, compression="gram", jitter=jitter, **common)  # type: ignore[arg-type]

    @property
    def n_params(self) -> int:
        """Coefficients per output, ``n_inputs * window.n_theta``."""
        return self.n_inputs * self.window.n_theta

    @property
    def R_phi(self) -> NDArray[np.float64]:
        return self.R[: self.n_params, : self.n_params]

    def combination(self, v: ArrayLike) -> RegressionData:
        """The single-output regression data of the output ``Y v`` (`v` of length ``p``)."""
        v = np.asarray(v, dtype=float)
        n = self.n_params
        col = self.R[:, n:] @ v
        r = np.zeros((n + 1, n + 1))
        r[:n, :n] = self.R_phi
        r[:n, n] = col[:n]
        r[n, n] = float(np.linalg.norm(col[n:]))
        return RegressionData(window=self.window, edges=self.edges, n_samples=self.n_samples,
                              n_records=self.n_records, R=r, compression=self.compression,
                              jitter=self.jitter, n_inputs=self.n_inputs)

    def rotated(self, v: ArrayLike) -> "ChannelData":
        """The data of the outputs ``Y V`` (`v` orthogonal, ``p x p``): the same ``R_phi``, the output
        columns of ``R`` times `v`, re-triangularised."""
        v = np.asarray(v, dtype=float)
        n, p = self.n_params, self.n_outputs
        if v.shape != (p, p):
            raise ValueError(f"v must be {p} x {p}; got {v.shape}")
        r = np.array(self.R)
        r[:n, n:] = self.R[:n, n:] @ v
        r[n:, n:] = np.triu(scipy.linalg.qr(self.R[n:, n:] @ v, mode="r")[0])
        return dataclasses.replace(self, R=r)

    def output(self, i: int) -> RegressionData:
        """The single-output regression data of output `i` (``y_i`` on all ``m`` inputs)."""
        if not 0 <= int(i) < self.n_outputs:
            raise IndexError(f"output index must be in 0..{self.n_outputs - 1}; got {i}")
        return self.combination(np.eye(self.n_outputs)[int(i)])

    @property
    def residual_cross_products(self) -> NDArray[np.float64]:
        """``E^T E`` of the least-squares residuals of all outputs (``p x p``), when ``Phi`` has
        full column rank: the trailing block of ``R``."""
        t = self.R[self.n_params:, self.n_params:]
        return t.T @ t
