"""The factored ReLS solve: one QR for a kernel factor and a noise variance, by one of its routes.

Everything that :mod:`ffid.estimation.evidence` (the marginal likelihood, its
gradient, GCV) and :mod:`ffid.estimation.fit` (the estimate and its covariance)
need for one kernel ``D = L L^T`` and noise variance ``s`` follows from one QR
of the compressed data (:class:`~ffid.regression.RegressionData`, the
triangular factor ``R`` of ``[Phi y]``):

``[[R_phi L, R_phi^{-T} Phi^T y], [sqrt(s) I_r, 0]] = Q [[Rb, qb], [0, rho]]``

with ``Rb^T Rb = P = L^T Phi^T Phi L + s I_r``; the ReLS estimate is
``theta = L Rb^{-1} qb`` (paper eq. 4-5, factored form of paper note 6) and its
posterior covariance ``s (L Rb^{-1})(L Rb^{-1})^T``. The cost does not grow
with the number of samples, and is ``O(n_theta^2 r)`` for a rank-``r`` factor.

Routes (:func:`choose_route` picks one from the kernel's factor form,
:meth:`ffid.kernels.Kernel.factor_form`, for fits and for tuning alike):

* :func:`factored_solve`: any formed factor, a dense QR (low-rank OBF kernels:
  ``O(n_theta r^2)`` after one product with ``R_phi``).
* :class:`TriangularData`, for kernels ``D = F diag(w) F^T`` with ``F`` fixed
  (TC kernels, :class:`~ffid.kernels.factors.Diagonalised`): with the
  coefficients reordered once so that ``F`` and ``R_phi`` are both upper
  triangular, the stacked matrix is a triangle on a diagonal and its QR
  (LAPACK ``tpqrt``) costs ``2/3 n^3`` instead of ``10/3 n^3`` flops, with the
  same backward stability; gradient and Hessian by the weights follow. The
  route for tuning.
* :func:`upper_solve`, for kernels with an upper-triangular factor in the
  lag order (:class:`~ffid.kernels.factors.UpperTriangular`: TC, DC), so the
  same QR needs no reordering of the data. The route for fits, and for DC tuning.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.linalg.lapack
from numpy.typing import NDArray

from ffid.kernels.base import Kernel
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperTriangular
from ffid.regression.compression import RegressionData
from ffid.util.blas import blas_threads
from ffid.util.inplace import mirror, one_norm
from ffid.util.workspace import Workspace

__all__ = [
    "Route",
    "choose_route",
    "solve",
    "FactoredSolve",
    "factored_solve",
    "kernel_solve",
    "TriangularData",
    "TRIANGULAR_ROUTES",
    "CHOLESKY_MIN_N",
    "CHOLESKY_MAX_CONDITION",
    "TriangularSolve",
    "upper_solve",
    "UpperSolve",
]


class FactoredSolve:
    """The QR of the factored ReLS problem for one (kernel factor, noise variance).

    Attributes: ``data``, ``factor`` (``L``, ``n_theta x r``), ``noise_variance``,
    ``rb`` and ``beta`` (``theta = L beta``), ``rho2``; :meth:`r_factor` gives
    ``R_phi L``.
    """

    def __init__(self, data: RegressionData, factor: NDArray[np.float64] | None, noise_variance: float,
                 rb: NDArray[np.float64], beta: NDArray[np.float64], rho2: float,
                 product: NDArray[np.float64] | None = None) -> None:
        self.data = data
        if factor is not None:  # subclasses with a structured factor form it on request
            self.factor = factor
        self.noise_variance = noise_variance
        self.rb = rb
        self.beta = beta
        self.rho2 = rho2
        self._r_factor = product

    def r_factor(self) -> NDArray[np.float64]:
        """``R_phi L``: kept from the QR where it was formed, else formed now."""
        if self._r_factor is None:
            self._r_factor = self.data.r_phi_product(self.factor)
        return self._r_factor

    @property
    def rank(self) -> int:
        return int(self.factor.shape[1])

    @property
    def coef(self) -> NDArray[np.float64]:
        return self.factor @ self.beta

    def residual_in_column_space(self) -> NDArray[np.float64]:
        """``Q^T y - R_phi theta``; ``||e||^2 = rss_LS + ||this||^2``."""
        if self._r_factor is not None:  # R_phi theta = (R_phi L) beta, O(n_theta r)
            return self.data.r_proj - self._r_factor @ self.beta
        return self.data.r_proj - self.data.R_phi @ self.coef

    @property
    def rss(self) -> float:
        """``||y - Phi theta||^2`` of the ReLS estimate."""
        d = self.residual_in_column_space()
        return float(self.data.rss_ls + d @ d)

    def rb_inv(self) -> NDArray[np.float64]:
        return scipy.linalg.solve_triangular(self.rb, np.eye(self.rank), check_finite=False)

    def covariance(self) -> NDArray[np.float64]:
        """Posterior covariance ``s (L Rb^{-1})(L Rb^{-1})^T`` (Remark 2), on the ``covariance``
        policy's BLAS threads (as :attr:`FIRResult.cov <ffid.estimation.FIRResult.cov>`)."""
        with blas_threads("covariance"):
            return self.covariance_function()()

    def covariance_function(self) -> Callable[[], NDArray[np.float64]]:
        """A function of no arguments that gives :meth:`covariance`, holding only what it
        needs (``rb`` and ``L``, not the data), for results that form it on request."""
        rb, factor, s = self.rb, self.factor, self.noise_variance

        def covariance() -> NDArray[np.float64]:
            if factor.shape[1] == 0:
                return np.zeros((factor.shape[0], factor.shape[0]))
            w = scipy.linalg.solve_triangular(rb, factor.T, trans="T", check_finite=False)
            return s * (w.T @ w)

        return covariance

    @property
    def log_ml(self) -> float:
        s = self.noise_variance
        n_rows = self.data.n_samples
        logdet = (n_rows - self.rank) * np.log(s) + 2.0 * np.sum(np.log(np.abs(np.diag(self.rb))))
        quad = (self.data.rss_ls + self.rho2) / s
        return float(-0.5 * (quad + logdet + n_rows * np.log(2 * np.pi)))

    def trace_p_inv(self) -> float:
        """``tr(P^{-1}) = ||Rb^{-1}||_F^2``."""
        if self.rank == 0:
            return 0.0
        return float(np.sum(self.rb_inv() ** 2))

    def dof(self) -> float:
        """Degrees of freedom ``tr(Phi (Phi^T Phi + s D^+)^{-1} Phi^T) = r - s tr(P^{-1})``."""
        return self.rank - self.noise_variance * self.trace_p_inv()

    def m_vector(self) -> NDArray[np.float64]:
        """``m = Phi^T Sigma^{-1} y = Phi^T e / s`` with ``e`` the ReLS residual."""
        return self.data.R_phi.T @ self.residual_in_column_space() / self.noise_variance

    def m_times_factor(self) -> NDArray[np.float64]:
        """``M L`` with ``M = Phi^T Sigma^{-1} Phi``, in ``O(n_theta^2 r)`` (no ``M`` formed).

        ``M L = R^T (A - Q1 (Q1^T A)) / s`` with ``A = R_phi L`` and ``Q1 = A Rb^{-1}``.
        """
        r = self.data.R_phi
        a = self.r_factor()
        if self.rank == 0:
            return r.T @ a / self.noise_variance
        q1 = scipy.linalg.solve_triangular(self.rb, a.T, trans="T", check_finite=False).T
        return r.T @ (a - q1 @ (q1.T @ a)) / self.noise_variance

    def gradient_terms(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``m = Phi^T Sigma^{-1} y`` and ``M = Phi^T Sigma^{-1} Phi`` (:mod:`ffid.estimation.evidence`)."""
        s = self.noise_variance
        r = self.data.R_phi
        m = self.m_vector()
        if self.rank == 0:
            return m, self.data.gram / s
        q1 = scipy.linalg.solve_triangular(self.rb, self.r_factor().T, trans="T", check_finite=False).T
        rq = r.T @ q1
        big = (self.data.gram - rq @ rq.T) / s
        return m, big


def factored_solve(data: RegressionData, factor: NDArray[np.float64], noise_variance: float) -> FactoredSolve:
    """One QR of ``[[R_phi L, Q^T y], [sqrt(s) I, 0]]`` (module docstring)."""
    n, rank = factor.shape
    s = float(noise_variance)
    if rank == 0:
        return FactoredSolve(data, factor, s, np.zeros((0, 0)), np.zeros(0), float(data.r_proj @ data.r_proj))
    aug = np.zeros((n + rank, rank + 1))
    product = data.r_phi_product(factor)
    aug[:n, :rank] = product
    aug[:n, rank] = data.r_proj
    aug[n:, :rank] = np.sqrt(s) * np.eye(rank)
    r_aug = scipy.linalg.qr(aug, mode="r", overwrite_a=True, check_finite=False)[0]
    rb = r_aug[:rank, :rank]
    qb = r_aug[:rank, rank]
    rho2 = float(r_aug[rank, rank] ** 2) if r_aug.shape[0] > rank else 0.0
    beta = scipy.linalg.solve_triangular(rb, qb, check_finite=False)
    return FactoredSolve(data, factor, s, rb, beta, rho2, product=product)


Route = Literal["upper", "triangular", "low-rank", "low-rank-scale", "dense"]


def choose_route(form: FactorForm, *, criterion: str | None = None, free: Iterable[str] = ()) -> Route:
    """The solve route for a kernel's factor form: the one place where it is chosen.

    Parameters
    ----------
    form : FactorForm
        ``kernel.factor_form(window)``.
    criterion : {"ml", "gcv"} or None
        None for a fit at fixed hyperparameters; the tuning criterion otherwise.
    free : iterable of str
        Names of the free (tuned) hyperparameters, ``"noise_variance"`` included
        when it is tuned.

    Returns
    -------
    {"upper", "triangular", "low-rank", "low-rank-scale", "dense"}
        ``"upper"``: :func:`upper_solve` (one ``dtpqrt`` of ``R_phi L``, no
        rearrangement). ``"triangular"``: :class:`TriangularData` (``F`` fixed,
        the weights vary: ML tuning of TC kernels by Newton, with gradient and
        Hessian by the weights). ``"low-rank"`` and ``"dense"``:
        :func:`factored_solve` on the formed factor. ``"low-rank-scale"``:
        ML tuning of a ``lambda B B^T`` kernel by its scale alone, one SVD of
        ``R_phi B`` for all evaluations (:mod:`ffid.estimation.tuning`).
    """
    if criterion == "ml":
        if isinstance(form, Diagonalised):
            return "triangular"
        if isinstance(form, LowRank) and form.scale_of is not None \
                and set(free) <= {form.scale_of, "noise_variance"}:
            return "low-rank-scale"
    if isinstance(form, Diagonalised):
        return "upper" if form.upper is not None else "triangular"
    if isinstance(form, UpperTriangular):
        return "upper"
    if isinstance(form, LowRank):
        return "low-rank"
    return "dense"


def solve(data: RegressionData, form: FactorForm, noise_variance: float) -> "FactoredSolve":
    """The factored solve for a kernel's factor form, by the route :func:`choose_route` gives
    for a fit. All routes are the same QR up to an orthogonal change of the factor (module
    docstring), so they give the same estimate, covariance and likelihood up to rounding."""
    route = choose_route(form)
    if route == "upper":
        upper = form.upper if isinstance(form, Diagonalised) else form
        return upper_solve(data, upper, noise_variance)  # type: ignore[arg-type]
    if route == "triangular":
        assert isinstance(form, Diagonalised)
        return TriangularData(data, form).solve(form.weights, noise_variance)
    return factored_solve(data, form.matrix(), noise_variance)


def kernel_solve(data: RegressionData, kernel: Kernel, noise_variance: float) -> "FactoredSolve":
    """:func:`solve` for `kernel` on the data's window, on the ``solve`` policy's BLAS threads."""
    with blas_threads("solve"):
        return solve(data, kernel.factor_form(data.window), noise_variance)


# ----------------------------------------------- triangular route for D = F diag(w) F^T


def _checked(name: str, out: tuple[Any, ...]) -> Any:
    """The first output of a LAPACK wrapper, after checking its ``info``."""
    if out[-1] != 0:  # pragma: no cover - argument errors; rb has a diagonal bounded by sqrt(s)
        raise RuntimeError(f"{name} failed with info={out[-1]}")
    return out[0]


def _diagonal_on_triangle_qr(s: float, lower: NDArray[np.float64],
                             top: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """``(Rb, beta, rho^2)`` of the QR ``[[sqrt(s) I, 0], [A, r]] = Q [[Rb, qb], [0, rho]]``,
    ``beta = Rb^{-1} qb``, for ``lower = [A r]`` (``n x (n+1)``, Fortran order, ``A`` upper
    triangular; overwritten). One LAPACK ``dtpqrt``; its block size (32 up to ``n = 2500``,
    else 64) was the fastest measured on this project's 2-core machine. `top`, an
    ``(n+1) x (n+1)`` array of zeros in Fortran order, holds the triangle (``Rb`` is a view
    of it); by default a new one."""
    n = lower.shape[0]
    if top is None:
        top = np.zeros((n + 1, n + 1), order="F")
    top[np.arange(n), np.arange(n)] = np.sqrt(s)
    nb = min(32 if n <= 2500 else 64, n + 1)
    r_aug = _checked("dtpqrt", scipy.linalg.lapack.dtpqrt(n, nb, top, lower, overwrite_a=1, overwrite_b=1))
    rho2 = float(r_aug[n, n] ** 2)
    # beta from the whole (contiguous) triangle, so that no copy of Rb is made:
    # with rho replaced by 1, [[Rb, qb], [0, 1]] [beta; 0] = [qb; 0] gives Rb beta = qb.
    r_aug[n, n] = 1.0
    rhs = np.zeros(n + 1)
    rhs[:n] = r_aug[:n, n]
    beta = scipy.linalg.solve_triangular(r_aug, rhs, check_finite=False)[:n]
    # upper triangle; below it the zeros of `top` (LAPACK reads only the triangle)
    return r_aug[:n, :n], beta, rho2


def _p_inverse(rb: NDArray[np.float64]) -> NDArray[np.float64]:
    """``P^{-1} = Rb^{-1} Rb^{-T}``, the full symmetric matrix (LAPACK ``potri``)."""
    p_inv = _checked("dpotri", scipy.linalg.lapack.dpotri(rb, lower=0))
    mirror(p_inv, "upper")  # its strict lower part was the zero lower part of rb
    return p_inv


#: ``TriangularData(route="auto")`` solves by the Cholesky of the Gram form from this many
#: coefficients on (below it the QR, as before; the set-up of the Gram form pays only for
#: large problems).
CHOLESKY_MIN_N: int = 2000
#: Largest LAPACK estimate of ``cond_1(P)`` for which the Cholesky route is taken; beyond
#: it an evaluation falls back to the exact QR route.
CHOLESKY_MAX_CONDITION: float = 1e8
#: The values of ``TriangularData(route=...)``.
TRIANGULAR_ROUTES: tuple[str, ...] = ("auto", "qr", "cholesky")


class TriangularData:
    """Regression data arranged for kernels ``D = F diag(w) F^T`` with ``F`` fixed.

    Formed once per (data, ``F``); then :meth:`solve` gives the factored solve
    for any weights ``w >= 0`` and noise variance ``s`` with one QR of a
    triangle on a diagonal. ``F`` is an array, or a kernel's
    :class:`~ffid.kernels.factors.Diagonalised` form: where the form gives the
    row order and all-ones blocks of ``F`` (``form.ones``, TC kernels), ``F``
    itself is not formed (:attr:`f` forms it on request).

    Notes
    -----
    The rows of ``F`` are permuted (``perm``, the coefficient order) so that
    ``F' = F[perm]`` is upper triangular (for TC kernels: the anti-causal block
    in increasing kernel index ``m = 1 - k``, i.e. reversed). The first ``q``
    rows of ``[R_phi[:, perm], Q^T y]``, where ``q`` is one past the last moved
    coefficient, are brought back to triangular form by one Householder QR (rows
    below ``q`` are already triangular, since ``R_phi`` is), giving ``R'`` and
    ``r'`` with ``R'^T R' = (Phi P)^T (Phi P)`` and the same residual. Then
    ``B = R' F'`` is upper triangular (for all-ones blocks, column cumulative
    sums), and for ``A = B diag(sqrt w)`` the QR

    ``[[sqrt(s) I, 0], [A, r']] = Q [[Rb, qb], [0, rho]]``

    (LAPACK ``dtpqrt``, the lower block being upper trapezoidal) is the QR of
    :func:`factored_solve` with the factor ``L = P^T F' diag(sqrt w)`` (rank
    ``n_theta``; columns with ``w_k = 0`` contribute ``sqrt(s)`` to ``diag Rb``
    and nothing else, so the likelihood is the same as with them dropped).
    """

    def __init__(self, data: RegressionData, f: NDArray[np.float64] | Diagonalised, *, route: str = "auto") -> None:
        if route not in TRIANGULAR_ROUTES:
            raise ValueError(f"route must be one of {TRIANGULAR_ROUTES}; got {route!r}")
        n = data.n_params
        ones: UpperTriangular | None = None
        if isinstance(f, Diagonalised) and f.ones is not None and f.weights.shape == (n,):
            # the row order and all-ones blocks from the form: F is formed only on request
            rows, spans = f.ones
            perm = np.asarray(rows, dtype=np.intp)
            ones = UpperTriangular.ones_blocks(spans)
            self._f: NDArray[np.float64] | None = None
            self._form: Diagonalised | None = f
        else:
            if isinstance(f, Diagonalised):
                f = f.f
            if f.shape != (n, n):
                raise ValueError(f"F must be {n} x {n} for this window; got {f.shape}")
            nonzero = f != 0.0
            first = np.argmax(nonzero, axis=1)
            perm = np.argsort(first, kind="stable")
            # upper triangular after the permutation: every non-zero row i starts at column >= i
            # (O(n) from `first`, instead of forming the lower triangle of an n x n matrix)
            if np.any(nonzero.any(axis=1)[perm] & (first[perm] < np.arange(n))):
                raise ValueError("F has no row order in which it is upper triangular")
            del nonzero
            self._f, self._form = f, None
        moved = np.nonzero(perm != np.arange(n))[0]
        q = int(moved.max()) + 1 if moved.size else 0
        # Fortran order throughout: the QR works in place and solve() scales contiguous columns.
        # The columns of R_phi in the order perm, gathered as contiguous rows of its transpose.
        # (a block of rows of R_phi^T at a time: no n x n temporaries, which on this project's
        # virtual machine cost 2 s per 128 MB of new memory, ffid.util.workspace)
        rp = np.empty((n, n + 1), order="F")
        rows = rp[:, :n].T
        for i0 in range(0, n, 512):
            rows[i0:i0 + 512] = data.R_phi.T[perm[i0:i0 + 512]]
        rp[:, n] = data.r_proj
        if self._f is not None:
            ones = UpperTriangular.all_ones(self._f, perm)
        #: Per-evaluation route: "qr" (dtpqrt, always), "cholesky" (Gram form first) or
        #: "auto" (the Gram form from CHOLESKY_MIN_N coefficients on).
        self.route = route if route != "auto" else ("cholesky" if n >= CHOLESKY_MIN_N else "qr")
        # The Cholesky route needs only B^T B and B^T r', which the re-triangularisation (an
        # orthogonal transformation of the first q rows of [B r']) does not change: for
        # all-ones blocks it is deferred to the first evaluation by the QR (if any).
        defer = bool(q) and ones is not None and self.route == "cholesky"
        if q and not defer:
            head = np.asfortranarray(rp[:q])
            head = scipy.linalg.qr(head, mode="r", overwrite_a=True, check_finite=False)[0]
            rp[:q] = np.triu(head)
        self._pending = q if defer else 0
        self.data = data
        self.perm = perm
        self.inverse_perm = np.empty_like(perm)
        self.inverse_perm[perm] = np.arange(n)
        if ones is not None:
            self._rp = rp
            self.b = rp[:, :n]
            self.r_proj = rp[:, n]
            ones.right_multiply(self.b)  # column cumulative sums
            self._fp = None
        else:
            fp = self.f[perm]
            self.r_proj = rp[:, n].copy()
            self.b = np.asfortranarray(np.triu(rp[:, :n] @ fp))
            self._fp = fp
        self._ones = ones
        self._gram_form: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        # the n x n matrices of each evaluation (to factor, inverted for the derivatives) in
        # memory the process holds already (ffid.util.workspace: new memory cost 2 s per 128 MB)
        self.workspace = Workspace(keep=6)
        #: Evaluations by route: how many took the Cholesky of the Gram form, how many the QR.
        self.counts = {"cholesky": 0, "qr": 0}

    @property
    def f(self) -> NDArray[np.float64]:
        """``F`` in the lag order (``L = P^T F' diag(sqrt w) = F diag(sqrt w)``), formed on request
        where the arrangement came from the form's block structure."""
        if self._f is None:
            assert self._form is not None
            self._f = self._form.f
        return self._f

    @property
    def n(self) -> int:
        return self.b.shape[0]

    def gram_form(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(B^T B, B^T r')``, formed once (``n^3`` flops, one BLAS ``syrk`` on the upper
        triangle, then mirrored; measured at ``n = 4001``, one thread, under load: 2.8 s, against
        8.1 s for ``b.T @ b`` on this Fortran-ordered view)."""
        if self._gram_form is None:
            m = np.asfortranarray(scipy.linalg.blas.dsyrk(1.0, self.b, trans=1, lower=0))
            mirror(m, "upper")
            self._gram_form = (m, self.b.T @ self.r_proj)
        return self._gram_form

    def solve(self, w: NDArray[np.float64], s: float) -> "TriangularSolve":
        """The factored solve for weights `w` (in the original coefficient order of ``F``'s
        columns) and `s`: by the Cholesky of the Gram form where :attr:`route` is
        ``"cholesky"`` and its measured condition allows (:meth:`cholesky_solve`), else
        by the QR of a triangle on a diagonal (:meth:`qr_solve`)."""
        if self.route == "cholesky":
            sol = self.cholesky_solve(w, s)
            if sol is not None:
                self.counts["cholesky"] += 1
                return sol
        self.counts["qr"] += 1
        return self.qr_solve(w, s)

    def cholesky_solve(self, w: NDArray[np.float64], s: float) -> "TriangularSolve | None":
        """The solve from the Cholesky factor of ``P = U B^T B U + s I`` (``U = diag(sqrt w)``),
        or None where LAPACK's estimate of ``cond_1(P)`` exceeds :data:`CHOLESKY_MAX_CONDITION`.

        ``Rb^T Rb = P`` is the same triangle as the QR's (up to the signs of its rows), in
        ``n^3 / 3`` flops (LAPACK ``potrf``) instead of ``2/3 n^3``; forming ``P`` squares
        the condition of the stacked matrix, so the estimate decides (``pocon``, ``O(n^2)``).
        Then ``Rb^T qb = U B^T r'``, ``beta = Rb^{-1} qb``, and the residual
        ``rho^2 = ||r' - A beta||^2 + s ||beta||^2`` directly (no cancellation).
        """
        m, c = self.gram_form()
        n = self.n
        u = np.sqrt(w)
        p = self.workspace.empty((n, n))
        np.multiply(m, u[:, None], out=p)
        p *= u[None, :]
        p[np.diag_indices(n)] += s
        anorm = one_norm(p)
        chol, info = scipy.linalg.lapack.dpotrf(p, lower=0, clean=1, overwrite_a=1)
        if info != 0:
            return None
        rcond, info = scipy.linalg.lapack.dpocon(chol, anorm, uplo="U")
        if info != 0 or not rcond * CHOLESKY_MAX_CONDITION >= 1.0:
            return None
        qb = scipy.linalg.solve_triangular(chol, u * c, trans="T", check_finite=False)
        beta = scipy.linalg.solve_triangular(chol, qb, check_finite=False)
        e = self.r_proj - self.b @ (u * beta)
        rho2 = float(e @ e + s * (beta @ beta))
        return TriangularSolve(self.data, float(s), chol, beta, rho2, self, u)

    def _triangular(self) -> None:
        """Bring ``[B r']`` to upper-triangular form where that was deferred (see ``__init__``)."""
        q = self._pending
        if q:
            head = np.asfortranarray(self._rp[:q])
            head = scipy.linalg.qr(head, mode="r", overwrite_a=True, check_finite=False)[0]
            self._rp[:q] = np.triu(head)
            self._pending = 0

    def qr_solve(self, w: NDArray[np.float64], s: float) -> "TriangularSolve":
        """The QR for weights `w` (in the original coefficient order of ``F``'s columns) and `s`."""
        self._triangular()
        n = self.n
        u = np.sqrt(w)
        # Fortran order, so that LAPACK works in place (no copies of the two n x n blocks)
        lower = self.workspace.empty((n, n + 1))
        np.multiply(self.b, u, out=lower[:, :n])
        lower[:, n] = self.r_proj
        rb, beta, rho2 = _diagonal_on_triangle_qr(s, lower, self.workspace.zeros((n + 1, n + 1)))
        return TriangularSolve(self.data, float(s), rb, beta, rho2, self, u)

    def times_f(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``F' x`` (``x`` a vector or a matrix, rows in ``F'``'s column order)."""
        return _times_f(x, self._ones, self._fp)


def _times_f(x: NDArray[np.float64], ones: UpperTriangular | None, fp: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """``F' x``: by the all-ones factor's recursions (reverse cumulative sums), else by `fp`."""
    return ones.left_multiply(x) if ones is not None else fp @ x  # type: ignore[operator]


class TriangularSolve(FactoredSolve):
    """One (weights, noise variance) of :class:`TriangularData`: a :class:`FactoredSolve`
    with the factor ``L = P^T F' diag(sqrt w)`` (rank ``n_theta``), plus fast routes.

    The factor (an ``n_theta x n_theta`` matrix) is formed only on request; the
    estimate and the covariance use the structure of ``F'`` instead.
    """

    def __init__(self, data: RegressionData, noise_variance: float, rb: NDArray[np.float64],
                 beta: NDArray[np.float64], rho2: float, tri: TriangularData, u: NDArray[np.float64]) -> None:
        super().__init__(data, None, noise_variance, rb, beta, rho2)
        self.tri = tri
        self.u = u

    @functools.cached_property
    def factor(self) -> NDArray[np.float64]:  # type: ignore[override]
        return self.tri.f * self.u

    @property
    def rank(self) -> int:
        return self.tri.n

    @property
    def coef(self) -> NDArray[np.float64]:
        """``theta = P^T F' (u * beta)``, ``O(n_theta)`` for all-ones blocks."""
        return self.tri.times_f(self.u * self.beta)[self.tri.inverse_perm]

    def covariance_function(self) -> Callable[[], NDArray[np.float64]]:
        """Posterior covariance ``s L P^{-1} L^T`` in the lag order (Remark 2), on request
        (the function holds ``rb``, the weights and the block structure, not the data)."""
        rb, u, s = self.rb, self.u, self.noise_variance
        ones, fp, inv = self.tri._ones, self.tri._fp, self.tri.inverse_perm

        def covariance() -> NDArray[np.float64]:
            p_inv = _p_inverse(rb)
            x = _times_f(s * (u[:, None] * p_inv * u[None, :]), ones, fp)
            x = _times_f(x.T, ones, fp)
            return x[np.ix_(inv, inv)]

        return covariance

    def _data_term(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``e' = r' - A beta`` (residual in the column space) and ``f = B^T e' / s``."""
        e = self.tri.r_proj - self.tri.b @ (self.u * self.beta)
        return e, self.tri.b.T @ e / self.noise_variance

    def inverse_factor(self) -> NDArray[np.float64]:
        """``Rb^{-1}`` (upper triangular; LAPACK ``trtri``, ``n^3 / 3`` flops), in an array of the
        arrangement's workspace: the gradient needs its row norms, the Hessian ``Rb^{-1} Rb^{-T}``
        (pass it to both, :meth:`weight_gradient` and then :meth:`weight_hessian`, to invert once)."""
        work = self.tri.workspace.copy(self.rb)
        return _checked("dtrtri", scipy.linalg.lapack.dtrtri(work, lower=0, overwrite_c=1))

    def weight_gradient(self, dw: dict[str, NDArray[np.float64]], w: NDArray[np.float64],
                        *, noise: bool = False,
                        rb_inv: NDArray[np.float64] | None = None) -> tuple[dict[str, float], float | None]:
        """``d log p / d h`` for ``dw = dw/dh`` (weights in ``F``'s column order), and by ``s``.

        ``d log p / d w_k = 1/2 (f_k^2 - X_kk)`` with ``f = F^T Phi^T Sigma^{-1} y``
        ``= B^T e' / s`` (``e' = r' - A beta``) and ``X = F^T Phi^T Sigma^{-1} Phi F``,
        for which ``U X U = I - s P^{-1}`` (push-through identity), so that only
        ``diag(P^{-1})`` (row norms of ``Rb^{-1}``) is needed:
        ``dw_k X_kk = (dw_k / w_k)(1 - s P^{-1}_kk)`` (0 where ``w_k = 0``).
        By ``s``: ``1/2 (||e||^2 / s^2 - (N - n) / s - tr(P^{-1}))``.
        `rb_inv` is :meth:`inverse_factor` where the caller has it (it is only read).
        """
        s = self.noise_variance
        e, f = self._data_term()
        inv = self.inverse_factor() if rb_inv is None else rb_inv
        d = np.einsum("ij,ij->i", inv, inv)
        del inv
        one_minus = 1.0 - s * d
        f2 = f * f
        pos = w > 0
        out = {}
        for name, dwh in dw.items():
            ell = np.zeros_like(w)
            np.divide(dwh, w, out=ell, where=pos)
            out[name] = float(0.5 * (dwh @ f2 - ell @ one_minus))
        g_s = None
        if noise:
            rss = self.tri.data.rss_ls + float(e @ e)
            # s * d log p / d s first: no s**2, which underflows for tiny s
            g_s = float(0.5 * (rss / s - (self.tri.data.n_samples - self.tri.n) - s * np.sum(d))) / s
        return out, g_s

    def weight_hessian(self, jac: NDArray[np.float64], jac2: NDArray[np.float64], w: NDArray[np.float64],
                       *, rb_inv: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Gradient and Hessian of ``log p`` by coordinates ``x`` with ``w = w(x)``.

        `jac` is ``dw/dx`` (``p x n``), `jac2` is ``d^2 w / dx_i dx_j`` (``p x p x n``).
        With ``f``, ``X`` as in :meth:`weight_gradient`, differentiating
        ``d log p / d w_k = 1/2 (f_k^2 - X_kk)`` once more
        (``df_k / dw_l = -X_kl f_l``, ``dX_kk / dw_l = -X_kl^2``) gives

        ``d^2 log p / dw_k dw_l = -f_k f_l X_kl + 1/2 X_kl^2``,

        and, with ``U X U = Y = I - s P^{-1}`` (full ``P^{-1}``, LAPACK ``potri``)
        and ``l_i = jac_i / w`` (0 where ``w = 0``), the Hessian by ``x`` is
        ``-(l_i u f)^T Y (l_j u f) + 1/2 l_i^T (Y o Y) l_j + sum_k jac2_ijk d log p / d w_k``.

        With `rb_inv` (:meth:`inverse_factor`, overwritten) ``P^{-1}`` is its product with its
        transpose (LAPACK ``lauum``, ``n^3 / 3``), else ``potri`` of ``Rb`` (``2 n^3 / 3``).
        """
        s = self.noise_variance
        _, f = self._data_term()
        # Upper triangle of P^{-1}; its strict lower part is the zero lower part of rb.
        if rb_inv is None:
            t = _checked("dpotri", scipy.linalg.lapack.dpotri(self.tri.workspace.copy(self.rb), lower=0, overwrite_c=1))
        else:
            t = _checked("dlauum", scipy.linalg.lapack.dlauum(rb_inv, lower=0, overwrite_c=1))
        diag_t = np.diag(t).copy()
        diag_y = 1.0 - s * diag_t
        pos = w > 0
        ell = np.zeros_like(jac)
        np.divide(jac, w, out=ell, where=pos[None, :])
        ell2 = np.zeros_like(jac2)
        np.divide(jac2, w, out=ell2, where=pos[None, None, :])
        f2 = f * f
        grad = 0.5 * (jac @ f2 - ell @ diag_y)
        # Y = I - s (T + T^T - diag T) with T = t, without forming the symmetric n x n matrices:
        luf = ell * (self.u * f)[None, :]
        ltl = (luf @ t) @ luf.T
        quad = luf @ luf.T - s * (ltl + ltl.T - (luf * diag_t) @ luf.T)
        t *= t  # T o T: off the diagonal Y_kl^2 = s^2 T_kl^2; on it (1 - s T_kk)^2
        lql = (ell @ t) @ ell.T
        square = s * s * (lql + lql.T - 2.0 * (ell * diag_t**2) @ ell.T) + (ell * diag_y**2) @ ell.T
        hess = -quad + 0.5 * square + 0.5 * (jac2 @ f2 - ell2 @ diag_y)
        return grad, 0.5 * (hess + hess.T)


# ------------------------------------------ upper-triangular route for TC and DC kernels


def upper_solve(data: RegressionData, factor: UpperTriangular, noise_variance: float) -> "UpperSolve":
    """The factored solve for a kernel given by an upper-triangular factor in the lag order.

    `factor` is the kernel's :class:`~ffid.kernels.factors.UpperTriangular` form.
    ``A = R_phi L`` is then upper triangular and is formed in ``O(n_theta^2)``
    by its recursions, and the QR of ``[[sqrt(s) I, 0], [A, Q^T y]]`` is
    one LAPACK ``dtpqrt`` (``2/3 n^3`` flops, backward stable), with no
    rearrangement of the data. This is the route for fits at fixed
    hyperparameters and for DC tuning; :class:`TriangularData` keeps ``F``
    fixed for TC tuning, where the gradient and Hessian are by the weights.
    """
    s = float(noise_variance)
    lf = factor
    n = lf.n
    lower = np.empty((n, n + 1), order="F")
    lower[:, :n] = data.R_phi
    lower[:, n] = data.r_proj
    lf.right_multiply(lower[:, :n])
    with blas_threads("solve"):  # faster on one (ffid.util.blas)
        rb, beta, rho2 = _diagonal_on_triangle_qr(s, lower)
    return UpperSolve(data, s, rb, beta, rho2, lf)


class UpperSolve(FactoredSolve):
    """:func:`upper_solve`'s result: a :class:`FactoredSolve` whose factor is applied by
    recursions (formed only on request)."""

    def __init__(self, data: RegressionData, noise_variance: float, rb: NDArray[np.float64],
                 beta: NDArray[np.float64], rho2: float, lf: UpperTriangular) -> None:
        super().__init__(data, None, noise_variance, rb, beta, rho2)
        self.lf = lf

    @functools.cached_property
    def factor(self) -> NDArray[np.float64]:  # type: ignore[override]
        return self.lf.matrix()

    def r_factor(self) -> NDArray[np.float64]:
        """``R_phi L`` (upper triangular), formed again by the recursions, ``O(n_theta^2)``."""
        if self._r_factor is None:
            a = np.array(self.data.R_phi, dtype=float, order="F")
            self.lf.right_multiply(a)
            self._r_factor = a
        return self._r_factor

    @property
    def rank(self) -> int:
        return self.lf.n

    @property
    def coef(self) -> NDArray[np.float64]:
        return self.lf.left_multiply(self.beta)

    def covariance_function(self) -> Callable[[], NDArray[np.float64]]:
        """``s L P^{-1} L^T`` on request (the function holds ``rb`` and the factor's terms)."""
        rb, lf, s = self.rb, self.lf, self.noise_variance

        def covariance() -> NDArray[np.float64]:
            x = lf.left_multiply(s * _p_inverse(rb))
            return lf.left_multiply(x.T)

        return covariance
