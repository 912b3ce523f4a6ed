"""Hyperparameter tuning by empirical Bayes (marginal likelihood), GCV or cross-validation.

The paper (section V-C) notes that the kernel's poles "can be treated as
hyperparameters"; here every free hyperparameter of every kernel is tuned,
poles included, by bounded quasi-Newton (L-BFGS-B) in transformed
coordinates:

============  ===================================  ==============================
kind          coordinate                           range
============  ===================================  ==============================
positive      ``log v``                            ``log`` of the bounds
unit          ``logit v``                          (decay rates in (0, 1))
correlation   ``atanh v``                          (in (-1, 1))
pole pair     ``logit |xi|`` and ``angle xi``      radius bounds; angle in (0, pi)
real pole     ``logit |xi|`` (sign kept)           radius bounds
noise         ``log sigma^2``                      (1e-8, 1e8) times the start
============  ===================================  ==============================

``xi = p`` for a causal pole and ``xi = 1/conj(p)`` for an anti-causal one,
so causal poles stay inside and anti-causal poles outside the unit circle
(paper note 2). The marginal-likelihood gradient is analytic for scalar
hyperparameters (:mod:`ffid.estimation.evidence`) and for the poles of an OBF kernel
(:func:`ffid.kernels.basis.basis_derivatives`), by central differences of the kernel
matrix for the pole coordinates of other kernels (sums); so is the gradient of ``log GCV``
(:func:`ffid.estimation.evidence.gcv_gradient`; differences where a kernel has no
``matrix_gradient``); cross-validation uses finite differences.

Every tuning runs on normalised data (``_Units``: ``Phi`` divided by its RMS column norm
``a``, ``y`` by its RMS ``b``; the prior-variance scales, their given bounds and the noise
variance moved with them) and maps its result back, so that it is the same computation,
up to rounding, whatever the units or magnitude of ``u`` and ``y``; the reported log
marginal likelihoods (and GCV values) are those of the data as given. The optimisers
minimise ``f(x) - f(x_start)``, so that their relative stopping rules do not depend on the
size of ``|log ML|``; each start's record says what its optimiser stopped on. Tuning,
set-up included, runs on one BLAS thread, so that it does not depend on the machine's
thread count (nor does the QR compression of the data, :mod:`ffid.regression.compression`).

Start 0 is the kernel as given (its free scales moved to the scale of the data
when they are more than three decades off, see ``_matched_scale``); ``n_restarts`` more starts are drawn uniformly
in the transformed box from a seeded generator, so results are reproducible
and more restarts never give a worse optimum. A :class:`BoundaryWarning` is
issued when an optimum sits on a bound.

A start's record says ``converged`` only at a stationary point (projected gradient in
the optimiser's coordinates; a start that stopped short of it is continued), the best
optimum is checked along the common scale of its kernel and the noise variance (a
data-driven restart where that is better by more than one nat), and a
:class:`ConvergenceWarning` says when no start is stationary or the starts disagree
(:func:`tune_kernel`, Notes; ``docs/tuning.md``). Cross-validation (``criterion="cv"``)
evaluates ``K`` ReLS solves on the folds' training data, its gradient by differences.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Literal, Sequence

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from ffid.estimation.evidence import (
    cv_value,
    factor_gradient,
    gcv_gradient,
    gcv_value,
    kernel_gradient,
    noise_gradient,
)
from ffid.estimation.noise import NoiseVariance, enough_spare_rows, resolve_noise_variance
from ffid.estimation.pilot import pilot_kernel
from ffid.estimation.results import StartRecord, TuningResult
from ffid.estimation.solvers import CHOLESKY_MIN_N, Route, TriangularData, TriangularSolve, choose_route, kernel_solve, solve
from ffid.kernels.base import Kernel, check_bounds
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperTriangular
from ffid.kernels.obf import OBF
from ffid.regression.compression import RegressionData
from ffid.regression.folds import Folds
from ffid.util.blas import blas_threads
from ffid.util.progress import Progress
from ffid.util.validation import ValidationError, as_choice, as_nonneg_int, as_rng, renamed_keyword, require_excitation

__all__ = [
    "BoundaryWarning",
    "ConvergenceWarning",
    "CRITERIA",
    "STARTS",
    "RADIUS_FLOOR",
    "tune_kernel",
    "ml_coordinates",
]

Criterion = Literal["ml", "gcv", "cv"]
#: The tuning criteria: marginal likelihood (maximised), GCV and cross-validation (minimised).
CRITERIA: tuple[str, ...] = ("ml", "gcv", "cv")
#: The values of ``start`` (:func:`tune_kernel`): the better of the two, the kernel as given, the pilot.
STARTS: tuple[str, ...] = ("auto", "given", "pilot")

_ANGLE_MARGIN = 1e-4
#: Smallest basis-parameter radius a tuner (and a repeated pole's start) uses.
RADIUS_FLOOR = 1e-4
_FD_STEP = 1e-6
#: Seconds a tuning runs before it reports its progress (``ffid.progress`` logger).
_PROGRESS_DELAY = 2.0
_TINY = np.finfo(float).tiny
#: A start kernel whose prior output power differs from ``y^T y`` by more than this
#: factor has its free scale hyperparameters moved to the data first (see tune_kernel).
_SCALE_MISMATCH = 1e3

log = logging.getLogger("ffid")


class BoundaryWarning(UserWarning):
    """A tuned hyperparameter ended on (or within a hair of) one of its bounds."""


class ConvergenceWarning(UserWarning):
    """Tuning found no stationary point, or its starts ended at optima that disagree by more
    than one nat (of the log marginal likelihood; for GCV and CV, ``N/2`` times the log of
    the criterion)."""


# ------------------------------------------------------------ parametrisation


def _logit(v: float) -> float:
    return float(np.log(v) - np.log1p(-v))


def _expit(x: float) -> float:
    return float(1.0 / (1.0 + np.exp(-x)))


@dataclass(frozen=True)
class _Coord:
    label: str
    hp: str
    kind: str  # log, logit, atanh, radius, angle, noise
    lo: float
    hi: float
    group: int = -1  # pole group index for radius/angle


@dataclass(frozen=True)
class _PoleGroup:
    causal: bool
    pair: bool
    sign: float  # real poles: sign of xi


def _pole_groups(poles: tuple[complex, ...]) -> list[tuple[_PoleGroup, complex]]:
    """Split a validated pole tuple into groups (pairs as the upper member, reals)."""
    out = []
    i = 0
    while i < len(poles):
        p = complex(poles[i])
        causal = abs(p) < 1
        xi = p if causal else 1.0 / np.conj(p)
        if p.imag != 0.0:
            out.append((_PoleGroup(causal, True, 1.0), complex(xi.real, abs(xi.imag))))
            i += 2
        else:
            out.append((_PoleGroup(causal, False, 1.0 if xi.real >= 0 else -1.0), complex(xi.real, 0.0)))
            i += 1
    return out


def _poles_from_xi(groups: list[_PoleGroup], xis: list[complex]) -> tuple[complex, ...]:
    out: list[complex] = []
    for g, xi in zip(groups, xis):
        p = xi if g.causal else 1.0 / np.conj(xi)
        if g.pair:
            out.extend([complex(p), complex(np.conj(p))])
        else:
            out.append(complex(p.real, 0.0))
    return tuple(out)


class _Parametrisation:
    """Maps between a kernel (+ noise variance) and the optimiser's vector."""

    def __init__(self, kernel: Kernel, noise_start: float, tune_noise: bool) -> None:
        self.kernel = kernel
        self.noise_start = noise_start
        self.tune_noise = tune_noise
        self.coords: list[_Coord] = []
        self.pole_groups: dict[str, list[_PoleGroup]] = {}
        # natural bounds of the scalar hyperparameters: a coordinate on its bound maps back
        # through exp/expit/tanh with rounding (exp(log(100)) = 100.00000000000004)
        self._scalar_bounds = {h.name: h.bounds for h in kernel.hyperparameters if h.kind != "poles"}
        x0: list[float] = []
        for h in kernel.hyperparameters:
            if h.fixed:
                continue
            lo, hi = h.bounds
            if h.kind == "positive":
                self.coords.append(_Coord(h.name, h.name, "log", np.log(lo), np.log(hi)))
                x0.append(np.log(h.value))
            elif h.kind == "unit":
                self.coords.append(_Coord(h.name, h.name, "logit", _logit(lo), _logit(hi)))
                x0.append(_logit(h.value))
            elif h.kind == "correlation":
                self.coords.append(_Coord(h.name, h.name, "atanh", np.arctanh(lo), np.arctanh(hi)))
                x0.append(float(np.arctanh(h.value)))
            elif h.kind == "poles":
                groups = _pole_groups(tuple(h.value))
                self.pole_groups[h.name] = [g for g, _ in groups]
                rlo, rhi = _logit(max(lo, RADIUS_FLOOR)), _logit(hi)
                for j, (g, xi) in enumerate(groups):
                    radius = min(max(abs(xi), max(lo, RADIUS_FLOOR)), hi)
                    side = "causal" if g.causal else "anticausal"
                    self.coords.append(_Coord(f"{h.name}[{j}].radius ({side})", h.name, "radius", rlo, rhi, j))
                    x0.append(_logit(radius))
                    if g.pair:
                        self.coords.append(_Coord(f"{h.name}[{j}].angle ({side})", h.name, "angle",
                                                  _ANGLE_MARGIN, np.pi - _ANGLE_MARGIN, j))
                        x0.append(float(np.clip(np.angle(xi), _ANGLE_MARGIN, np.pi - _ANGLE_MARGIN)))
            else:  # pragma: no cover - kinds are declared by the kernels
                raise ValidationError(f"cannot tune hyperparameter {h.name!r} of kind {h.kind!r}")
        if tune_noise:
            self.coords.append(_Coord("noise_variance", "noise_variance", "noise",
                                      np.log(noise_start) - np.log(1e8), np.log(noise_start) + np.log(1e8)))
            x0.append(np.log(noise_start))
        self.x0 = np.clip(np.asarray(x0, dtype=float), self.lower, self.upper)

    @property
    def lower(self) -> NDArray[np.float64]:
        return np.array([c.lo for c in self.coords])

    @property
    def upper(self) -> NDArray[np.float64]:
        return np.array([c.hi for c in self.coords])

    def values(self, x: NDArray[np.float64]) -> tuple[dict[str, Any], float]:
        """Natural hyperparameter values (kernel names) and the noise variance at `x`."""
        x = np.clip(x, self.lower, self.upper)
        params: dict[str, Any] = {}
        noise = self.noise_start
        xis: dict[str, list[complex]] = {}
        for name in self.pole_groups:
            xis[name] = _start_xis(self.kernel.get_params()[name])
        for c, v in zip(self.coords, x):
            if c.kind in ("log", "logit", "atanh"):
                value = float(np.exp(v)) if c.kind == "log" else (_expit(v) if c.kind == "logit" else float(np.tanh(v)))
                lo, hi = self._scalar_bounds[c.hp]
                params[c.hp] = min(max(value, lo), hi)
            elif c.kind == "noise":
                noise = float(np.exp(v))
            elif c.kind == "radius":
                g = self.pole_groups[c.hp][c.group]
                old = xis[c.hp][c.group]
                radius = _expit(v)
                angle = np.angle(old) if g.pair else 0.0
                xis[c.hp][c.group] = radius * np.exp(1j * angle) if g.pair else complex(g.sign * radius, 0.0)
            elif c.kind == "angle":
                old = xis[c.hp][c.group]
                xis[c.hp][c.group] = abs(old) * np.exp(1j * v)
        for name, groups in self.pole_groups.items():
            params[name] = _poles_from_xi(groups, xis[name])
        return params, noise

    def kernel_at(self, x: NDArray[np.float64]) -> tuple[Kernel, float]:
        params, noise = self.values(x)
        return (self.kernel.with_params(**params) if params else self.kernel), noise


def _start_xis(poles: tuple[complex, ...]) -> list[complex]:
    return [xi for _, xi in _pole_groups(tuple(poles))]


# ------------------------------------------------------------------ objective


_SCALAR_KINDS: dict[str, Callable[[float], float]] = {
    "log": lambda v: v,
    "logit": lambda v: v * (1 - v),
    "atanh": lambda v: 1 - v * v,
}


class _Derivatives:
    """The gradient and the exact Hessian of an objective at one point, each formed when first
    asked for, sharing the triangular inverse ``Rb^{-1}`` that both need (formed once: the
    gradient reads its row norms, the Hessian then turns it into ``P^{-1}`` in place).

    Calling it gives ``(gradient, Hessian)``.
    """

    def __init__(self, gradient: Callable[[Any], NDArray[np.float64]],
                 hessian: Callable[[Any], NDArray[np.float64]], inverse: Callable[[], Any]) -> None:
        self._gradient_fn, self._hessian_fn, self._inverse_fn = gradient, hessian, inverse
        self._inverse: Any = None
        self._g: NDArray[np.float64] | None = None
        self._h: NDArray[np.float64] | None = None

    @classmethod
    def constant(cls, g: NDArray[np.float64], h: NDArray[np.float64]) -> "_Derivatives":
        return cls(lambda _: g, lambda _: h, lambda: None)

    def gradient(self) -> NDArray[np.float64]:
        if self._g is None:
            if self._h is None:
                self._inverse = self._inverse_fn()
            self._g = self._gradient_fn(self._inverse)
        return self._g.copy()

    def release(self) -> None:
        """Let go of the triangular inverse (an ``n_theta^2`` array) where the Hessian will
        likely not be needed; :meth:`hessian` then inverts again."""
        self._inverse = None

    def hessian(self) -> NDArray[np.float64]:
        if self._h is None:
            # the inverse is overwritten by P^{-1}: the gradient first, if it is to share it
            self._h = self._hessian_fn(self._inverse)
            self._inverse = None
        return self._h.copy()

    def __call__(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.gradient(), self.hessian()


def _structured_objective(par: _Parametrisation, tri: TriangularData) -> Callable[[NDArray[np.float64]], Any]:
    """Marginal likelihood for kernels ``D = F diag(w) F^T`` with ``F`` fixed (TC kernels).

    The data are arranged once (:class:`ffid.estimation.solvers.TriangularData`); one
    evaluation is then one QR of a triangle on a diagonal (``2/3 n^3`` flops,
    backward stable however badly conditioned ``Phi`` is) and one triangular
    inverse for ``diag(P^{-1})`` in the gradient
    (:meth:`ffid.estimation.solvers.TriangularSolve.weight_gradient`).

    With the noise variance fixed, the returned function has a ``newton``
    attribute that gives the value and the derivatives (:class:`_Derivatives`:
    the gradient and the exact Hessian in the optimiser's coordinates, each
    formed only where :func:`_newton` asks for it: not at line-search trials,
    the Hessian not where the previous one serves, and sharing one triangular
    inverse)
    (:meth:`ffid.estimation.solvers.TriangularSolve.weight_hessian`; the second
    derivatives of the weights by central differences of their analytic first
    derivatives), for :func:`_newton`.
    """
    window = tri.data.window
    coords = [co for co in par.coords if co.kind != "noise"]

    def jacobian(x: NDArray[np.float64]) -> NDArray[np.float64]:
        kernel, _ = par.kernel_at(x)
        dw = _diagonalised(kernel, window).gradients
        params = kernel.get_params()
        return np.array([dw[co.hp] * _SCALAR_KINDS[co.kind](params[co.hp]) for co in coords])

    last: dict[str, Any] = {}
    names = {co.hp for co in coords}

    def gradient_at(x: NDArray[np.float64], sol: TriangularSolve, kernel: Kernel, form: Diagonalised, s: float,
                    rb_inv: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """``-d log p / dx`` (the optimiser's coordinates); `form` is `kernel`'s."""
        g, g_s = sol.weight_gradient({h: form.gradients[h] for h in names}, form.weights,
                                     noise=par.tune_noise, rb_inv=rb_inv)
        params = kernel.get_params()
        grad = np.zeros(x.size)
        for i, co in enumerate(par.coords):
            if co.kind == "noise":
                grad[i] = g_s * s  # type: ignore[operator]
            else:
                grad[i] = g[co.hp] * _SCALAR_KINDS[co.kind](params[co.hp])
        return -grad

    def evaluate(x: NDArray[np.float64], hessian: bool) -> tuple[Any, ...]:
        kernel, s = par.kernel_at(x)
        form = _diagonalised(kernel, window)
        w = form.weights
        # the last factorisation is kept: Newton's end point is evaluated again for its gradient
        # (the stationarity check), which then costs no second O(n^3) factorisation, and
        # neither does that gradient where Newton formed it there
        key = np.asarray(x, dtype=float).tobytes()
        if last.get("key") != key:
            last.clear()
            last.update(key=key, sol=tri.solve(w, s))
        sol = last["sol"]
        value = sol.log_ml
        if not np.isfinite(value):
            if hessian:
                return 1e300, _Derivatives.constant(np.zeros(x.size), np.eye(x.size))
            return 1e300, np.zeros(x.size)
        if hessian:
            def hessian_at(rb_inv: NDArray[np.float64] | None) -> NDArray[np.float64]:
                jac = jacobian(x)
                jac2 = np.empty((x.size, x.size, w.size))
                lower, upper = par.lower, par.upper
                for j in range(x.size):
                    up, dn = x.copy(), x.copy()
                    up[j] = min(x[j] + _FD_STEP_HESSIAN, upper[j])
                    dn[j] = max(x[j] - _FD_STEP_HESSIAN, lower[j])
                    jac2[:, j] = (jacobian(up) - jacobian(dn)) / (up[j] - dn[j])
                jac2 = 0.5 * (jac2 + jac2.transpose(1, 0, 2))
                return -sol.weight_hessian(jac, jac2, w, rb_inv=rb_inv)[1]

            def gradient_kept(rb_inv: NDArray[np.float64]) -> NDArray[np.float64]:
                grad = gradient_at(x, sol, kernel, form, s, rb_inv)
                if last.get("key") == key:
                    last["grad"] = grad.copy()
                return grad

            return -value, _Derivatives(gradient_kept, hessian_at, sol.inverse_factor)
        if "grad" not in last:
            last["grad"] = gradient_at(x, sol, kernel, form, s)
        return -value, last["grad"].copy()

    def ml(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        return evaluate(x, False)  # type: ignore[return-value]

    if not par.tune_noise:
        ml.newton = lambda x: evaluate(x, True)  # type: ignore[attr-defined]
    return ml


#: Central-difference step (optimiser coordinates) for the second derivatives of TC weights.
_FD_STEP_HESSIAN = 1e-5
#: L-BFGS-B's default stopping rules, used by :func:`_newton` too.
_FTOL = 1e7 * np.finfo(float).eps
_PGTOL = 1e-5


#: Newton keeps the previous point's Hessian where it predicts a reduction below this many
#: nats (near the optimum, where the Hessian changes little): a chord step, which needs only
#: the gradient (a new Hessian is formed if that step fails its line search).
_LAGGED_HESSIAN_NATS = 1e-3


def _newton(fun: Callable[[NDArray[np.float64]], tuple[float, Any]],
            x0: NDArray[np.float64], lower: NDArray[np.float64], upper: NDArray[np.float64],
            maxiter: int) -> scipy.optimize.OptimizeResult:
    """Bounded Newton with backtracking, for objectives with an exact Hessian.

    `fun` gives the value and the derivatives there: an object whose ``gradient()`` and
    ``hessian()`` form them on request (:class:`_Derivatives`), asked for only at
    accepted points from which the iteration goes on.

    Coordinates on a bound whose gradient points outward are held; on the
    others the step solves the Hessian system with eigenvalues replaced by
    their absolute values (floored at 1e-6 of the largest), so that it is a
    descent direction also away from a minimum; steps longer than 3 (in the
    transformed coordinates) are shortened; Armijo backtracking, then
    projection on the box. Near the optimum (the previous Hessian, convex,
    predicts a reduction below ``_LAGGED_HESSIAN_NATS``) the previous Hessian
    is used again (a chord step: the gradient costs a third of the Hessian on
    the TC route); where such a step fails its line search, a new Hessian is
    formed. Stops with L-BFGS-B's rules: projected gradient below ``1e-5`` or
    relative decrease below ``1e7 eps`` (achieved, or predicted by a convex
    quadratic model: the Newton decrement, also of the previous Hessian).
    """
    x = np.clip(np.asarray(x0, dtype=float), lower, upper)
    f, derivs = fun(x)
    g = derivs.gradient()
    h_prev: NDArray[np.float64] | None = None
    nfev = 1

    def model(h: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Eigenvalues and vectors of `h` on the free coordinates, and the gradient in them."""
        lam, vec = np.linalg.eigh(h[np.ix_(free, free)])
        return lam, vec, vec.T @ g[free]

    for _ in range(maxiter):
        held = ((x <= lower) & (g > 0)) | ((x >= upper) & (g < 0))
        free = ~held
        if not np.any(free) or np.max(np.abs(g[free])) <= _PGTOL:
            return scipy.optimize.OptimizeResult(x=x, fun=f, success=True, nfev=nfev,
                                                 message="Newton: projected gradient below 1e-5")
        lagged = False
        if h_prev is not None:
            lam, vec, coeffs = model(h_prev)
            lagged = bool(lam[0] > 0) and 0.5 * float(coeffs @ (coeffs / lam)) <= _LAGGED_HESSIAN_NATS
            if lagged:  # the point's inverse is not needed unless the chord step fails
                derivs.release()
        for attempt in range(2):
            if not lagged:
                h = derivs.hessian()
                lam, vec, coeffs = model(h)
            convex = bool(lam[0] > 0)
            lam = np.maximum(np.abs(lam), 1e-6 * max(float(np.max(np.abs(lam))), 1e-300))
            # Newton decrement: where the model is convex and predicts a decrease below the
            # relative tolerance, the step is not worth an evaluation.
            if convex and 0.5 * float(coeffs @ (coeffs / lam)) <= _FTOL * max(abs(f), 1.0):
                return scipy.optimize.OptimizeResult(x=x, fun=f, success=True, nfev=nfev,
                                                     message="Newton: predicted reduction below 1e7 eps")
            step = np.zeros_like(x)
            step[free] = -(vec @ (coeffs / lam))
            longest = float(np.max(np.abs(step)))
            if longest > 3.0:
                step *= 3.0 / longest
            t = 1.0
            for _ in range(12):
                x_new = np.clip(x + t * step, lower, upper)
                f_new, derivs_new = fun(x_new)
                nfev += 1
                if f_new <= f + 1e-4 * float(g @ (x_new - x)):
                    break
                t *= 0.25
            else:
                if lagged:  # the chord step failed: again with this point's own Hessian
                    lagged = False
                    continue
                return scipy.optimize.OptimizeResult(x=x, fun=f, success=False, nfev=nfev,
                                                     message="Newton: no decrease along the step")
            break
        small = f - f_new <= _FTOL * max(abs(f), abs(f_new), 1.0)
        if not lagged:
            h_prev = h
        x, f, derivs = x_new, f_new, derivs_new
        if small:
            return scipy.optimize.OptimizeResult(x=x, fun=f, success=True, nfev=nfev,
                                                 message="Newton: relative reduction below 1e7 eps")
        g = derivs.gradient()
    return scipy.optimize.OptimizeResult(x=x, fun=f, success=False, nfev=nfev,
                                         message="Newton: iteration limit reached")


def _diagonalised(kernel: Kernel, window: Any) -> Diagonalised:
    form = kernel.factor_form(window)
    assert isinstance(form, Diagonalised)  # the route was chosen for this form
    return form


def _scale_objective(par: _Parametrisation, data: RegressionData, form: LowRank) -> Callable[[NDArray[np.float64]], Any]:
    """Marginal likelihood of a kernel ``lambda B B^T`` with ``B`` fixed (an OBF kernel with
    fixed poles, Ridge): only its scale ``lambda`` (and the noise variance) vary.

    With ``A = R_phi B = V diag(sigma) W^T`` (thin SVD, formed once, ``O(n_theta^2 r)``),
    ``c = V^T Q^T y`` and ``rho_perp^2 = ||Q^T y - V c||^2``, the kernel ``lambda B B^T``
    and noise variance ``s`` give (determinant lemma and Woodbury, as in
    :mod:`ffid.estimation.evidence`)

    ``log det Sigma = (N - r) log s + sum_i log(s + lambda sigma_i^2)``,
    ``y^T Sigma^{-1} y = (rss_LS + rho_perp^2) / s + sum_i c_i^2 / (s + lambda sigma_i^2)``,

    so one evaluation, with its gradient, costs ``O(r)``.
    """
    psi = form.unit
    scale_name = form.scale_of
    v, sig, _ = np.linalg.svd(data.r_phi_product(psi), full_matrices=False)
    c = v.T @ data.r_proj
    outside = data.r_proj - v @ c
    rest = data.rss_ls + float(outside @ outside)  # the part of y^T y no kernel direction explains
    sig2, c2 = sig**2, c**2
    n_rows, rank = data.n_samples, psi.shape[1]
    given_scale = par.kernel.get_params()[scale_name]

    def ml(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        params, s = par.values(x)  # the scale alone: no kernel is built per evaluation
        lam = params.get(scale_name, given_scale)  # a fixed scale is not among the coordinates
        den = s + lam * sig2
        value = -0.5 * (rest / s + np.sum(c2 / den) + (n_rows - rank) * np.log(s) + np.sum(np.log(den))
                        + n_rows * np.log(2 * np.pi))
        grad = np.zeros(x.size)
        for i, co in enumerate(par.coords):
            if co.kind == "noise":  # s * d log p / d s
                grad[i] = -0.5 * (-rest / s - s * np.sum(c2 / den**2) + (n_rows - rank) + s * np.sum(1.0 / den))
            else:  # log scale: lambda * d log p / d lambda
                grad[i] = -0.5 * lam * (np.sum(sig2 / den) - np.sum(c2 * sig2 / den**2))
        return -float(value), -grad

    # the ray check (_ray_start) of this route reads the spectrum instead of forming it again:
    # the kernel at any point is its scale times the unit basis
    ml.spectrum = (sig2, c, rest, rank, scale_name)  # type: ignore[attr-defined]
    return ml


def tuning_route(data: RegressionData, kernel: Kernel, criterion: str, free: Sequence[str]) -> tuple[Route, FactorForm]:
    """The route :func:`ffid.estimation.solvers.choose_route` gives for tuning `kernel`, and the
    kernel's factor form it was chosen from."""
    form = kernel.factor_form(data.window)
    return choose_route(form, criterion=criterion, free=free), form


@dataclass(frozen=True)
class _CVData:
    """The folds of a cross-validation in the normalised units: the training data of each
    fold (every other fold) and the held-out fold's triangular factor."""

    trainings: list[RegressionData]
    validations: list[NDArray[np.float64]]
    n_rows: int

    @classmethod
    def of(cls, folds: Folds, units: "_Units") -> "_CVData":
        trainings = [units.normalised(folds.training(k)) for k in range(folds.n_folds)]
        validations = []
        for r_k in folds.factors:
            v = np.array(r_k, dtype=float)
            v[:, :-1] /= units.a
            v[:, -1] /= units.b
            validations.append(v)
        return cls(trainings, validations, folds.n_samples)


def _cv_objective(par: _Parametrisation, cv: _CVData) -> Callable[[NDArray[np.float64]], float]:
    """Cross-validation (:func:`ffid.estimation.evidence.cv_value`): ``K`` ReLS solves per
    evaluation, one per fold; its gradient by differences."""

    def value(x: NDArray[np.float64]) -> float:
        kernel, s = par.kernel_at(x)
        out = cv_value(cv.trainings, cv.validations, kernel, s, cv.n_rows)
        return out if np.isfinite(out) else 1e300

    return value


def _objective(par: _Parametrisation, data: RegressionData, criterion: str,
               tri: TriangularData | None = None, cv: _CVData | None = None) -> Callable[[NDArray[np.float64]], Any]:
    if criterion == "cv":
        assert cv is not None
        return _cv_objective(par, cv)
    route, form = tuning_route(data, par.kernel, criterion, [c.hp for c in par.coords])
    if route == "low-rank-scale":
        return _scale_objective(par, data, form)  # type: ignore[arg-type]
    if route == "triangular" and criterion == "ml":
        return _structured_objective(par, TriangularData(data, form) if tri is None else tri)  # type: ignore[attr-defined]
    return _general_objective(par, data, criterion)


def _matrix_derivatives(par: _Parametrisation, kernel: Kernel, x: NDArray[np.float64],
                        window: Any) -> dict[str, NDArray[np.float64]]:
    """``dD / d(.)`` for every kernel coordinate of `par` at `x` (`kernel` is ``par.kernel_at(x)``):
    by the hyperparameter for the scalar ones (``matrix_gradient``, chained to the coordinate by
    :func:`_chained`); for the pole coordinates of an OBF kernel from the analytic derivatives of
    its basis (:meth:`OBF.basis_derivatives`), of other kernels (sums) by central differences of
    the kernel matrix in the coordinate itself. The ML and the GCV gradients of the general route
    take them."""
    scalar = [c for c in par.coords if c.kind in _SCALAR_KINDS]
    all_grads = kernel.matrix_gradient(window) if scalar else {}
    d_mats = {c.label: all_grads[c.hp] for c in scalar}
    poles = [c for c in par.coords if c.kind in ("radius", "angle")]
    if poles and isinstance(kernel, OBF):  # D = scale Psi Psi^T: dD = scale (dPsi Psi^T + Psi dPsi^T)
        psi, d_psi = kernel.basis_derivatives(window)
        for c in poles:
            half = kernel.scale * (_pole_derivative(par, kernel, c, d_psi) @ psi.T)
            d_mats[c.label] = half + half.T
        return d_mats
    for i, c in enumerate(par.coords):
        if c.kind in ("radius", "angle"):
            step = np.zeros(x.size)
            step[i] = _FD_STEP
            k_up, _ = par.kernel_at(x + step)
            k_dn, _ = par.kernel_at(x - step)
            d_mats[c.label] = (k_up.matrix(window) - k_dn.matrix(window)) / (2 * _FD_STEP)
    return d_mats


def _pole_derivative(par: _Parametrisation, kernel: Kernel, c: _Coord,
                     d_psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """The derivative of the basis by the pole coordinate `c` (``logit |xi|`` or ``arg xi``
    of group ``c.group``), from ``d_psi`` by ``|xi|`` and ``arg xi`` (:meth:`OBF.basis_derivatives`)."""
    groups = par.pole_groups[c.hp]
    row = sum(2 if g.pair else 1 for g in groups[: c.group])
    if c.kind == "angle":
        return d_psi[row + 1]
    radius = abs(_start_xis(kernel.get_params()[c.hp])[c.group])
    return d_psi[row] * (radius * (1.0 - radius))  # d|xi| / d logit|xi|


def _chained(c: _Coord, g: dict[str, float], params: dict[str, Any]) -> float:
    """A criterion's derivative by coordinate `c`, from `g` (by hyperparameter for the scalar
    kinds, by the coordinate itself for the others)."""
    return g[c.label] * _SCALAR_KINDS[c.kind](params[c.hp]) if c.kind in _SCALAR_KINDS else g[c.label]


def _general_objective(par: _Parametrisation, data: RegressionData, criterion: str) -> Callable[[NDArray[np.float64]], Any]:
    window = data.window

    def ml(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        kernel, s = par.kernel_at(x)
        direct_obf = isinstance(kernel, OBF)
        obf_poles = direct_obf and any(c.kind in ("radius", "angle") for c in par.coords)
        # the route of a fit (OBF: the low-rank QR with its factor; DC: the upper-triangular
        # route, one dtpqrt instead of an eigendecomposition and a dense QR)
        if obf_poles:  # the basis and its derivatives by the pole coordinates in one pass
            psi, d_psi = kernel.basis_derivatives(window)  # type: ignore[union-attr]
            sol = solve(data, kernel.low_rank(psi), s)  # type: ignore[union-attr]
        else:
            sol = solve(data, kernel.factor_form(window), s)
        value = sol.log_ml
        if not np.isfinite(value):
            return 1e300, np.zeros(x.size)
        grad = np.zeros(x.size)
        params = kernel.get_params()
        d_mats: dict[str, NDArray[np.float64]] = {}
        d_facs: dict[str, NDArray[np.float64]] = {}
        if direct_obf:
            # Low-rank route: derivatives of the factor sqrt(scale) * Psi, O(n r) each; by the
            # poles analytic (ffid.kernels.basis.basis_derivatives), chained to the coordinates
            for c in par.coords:
                if c.hp == "scale":
                    d_facs[c.label] = sol.factor / (2.0 * kernel.scale)  # type: ignore[union-attr]
                elif c.kind in ("radius", "angle"):
                    d_facs[c.label] = np.sqrt(kernel.scale) * _pole_derivative(  # type: ignore[union-attr]
                        par, kernel, c, d_psi)
        else:
            d_mats = _matrix_derivatives(par, kernel, x, window)
        g = kernel_gradient(sol, d_mats) if d_mats else {}
        if d_facs:
            g.update(factor_gradient(sol, d_facs))
        for i, c in enumerate(par.coords):
            grad[i] = noise_gradient(sol) * s if c.kind == "noise" else _chained(c, g, params)
        return -value, -grad

    def gcv(x: NDArray[np.float64]) -> float:
        kernel, s = par.kernel_at(x)
        value = gcv_value(kernel_solve(data, kernel, s))
        return value if np.isfinite(value) else 1e300

    def gcv_with_gradient(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        # GCV and the gradient of log GCV from one Cholesky (evidence.gcv_gradient): analytic
        # for the scalar hyperparameters, by central differences of the kernel matrix for pole
        # coordinates, as for ML. The value is that of `gcv` up to rounding; `gcv` itself
        # (gcv_with_gradient.value) gives the values a tuning keeps (starts and ends).
        kernel, s = par.kernel_at(x)
        params = kernel.get_params()
        value, g = gcv_gradient(data, kernel.matrix(window), s, _matrix_derivatives(par, kernel, x, window))
        if not np.isfinite(value):
            return 1e300, np.zeros(x.size)
        return value, np.array([_chained(c, g, params) for c in par.coords])

    if criterion == "ml":
        return ml
    if _has_gcv_gradient(par, window):
        gcv_with_gradient.log_gradient = True  # type: ignore[attr-defined]
        gcv_with_gradient.value = gcv  # type: ignore[attr-defined]
        return gcv_with_gradient
    return gcv


def _has_gcv_gradient(par: _Parametrisation, window: Any) -> bool:
    """GCV has its analytic gradient where every coordinate is a kernel hyperparameter (GCV
    never tunes the noise variance) and the kernel has :meth:`~ffid.kernels.Kernel.matrix_gradient`
    for its scalar ones."""
    if any(c.kind == "noise" for c in par.coords):
        return False
    if not any(c.kind in _SCALAR_KINDS for c in par.coords):
        return True
    try:
        par.kernel.matrix_gradient(window)
    except NotImplementedError:
        return False
    return True


# ------------------------------------------------------------------ units


def _times(value: float, mantissa: float, exponent: int, clip: bool = True) -> float:
    """``value * mantissa * 2**exponent`` without intermediate overflow; with `clip`, kept in
    ``[1e-300, 1e300]`` (the normalised units of a start that is off by more than that, which
    :func:`_matched_scale` moves to the data anyway)."""
    out = float(np.ldexp(value * mantissa, exponent))
    return min(max(out, 1e-300), 1e300) if clip else out


def _rms(x: NDArray[np.float64], count: int) -> float:
    """``sqrt(sum(x^2) / count)`` without overflow or underflow of the squares."""
    big = float(np.max(np.abs(x))) if x.size else 0.0
    if not big > 0 or count <= 0:
        return 1.0
    return big * float(np.sqrt(np.sum((x / big) ** 2) / count))


@dataclass(frozen=True)
class _Units:
    """The normalisation under which every tuning runs, and the maps back to the user's units.

    ``Phi`` is divided by ``a = sqrt(tr(Phi^T Phi) / n_theta)`` and ``y`` by
    ``b = sqrt(y^T y / N)`` (columns of ``R``). Under ``Phi -> Phi / a``, ``y -> y / b`` the
    kernel ``D a^2 / b^2`` and noise variance ``s / b^2`` give ``Sigma / b^2``, so the same
    posterior, and a log marginal likelihood larger by ``N log b`` (GCV smaller by ``b^2``).
    Every ``"positive"`` hyperparameter is a prior-variance scale (``D`` is linear in it:
    TC, DC, SS, Ridge, OBF, and the parts of two-sided kernels and sums), so the kernel moves
    by multiplying those and their given bounds by ``c = a^2 / b^2``. The tuning is then the
    same computation, up to rounding, whatever the units of ``u`` and ``y`` (issue 18), and
    |log ML| is of the order of ``N``, whatever the data's magnitude.

    ``a / b = mantissa * 2**exponent`` is kept as a mantissa and a binary exponent, so that
    ``c`` is applied without overflow for data between about 1e-150 and 1e150.
    """

    a: float
    b: float
    n_samples: int

    @classmethod
    def of(cls, data: RegressionData) -> "_Units":
        a = _rms(data.R_phi, data.n_params)
        b = _rms(data.R[:, -1], data.n_samples)
        return cls(a, b, data.n_samples)

    def normalised(self, data: RegressionData) -> RegressionData:
        r = np.array(data.R, dtype=float)
        r[:, :-1] /= self.a
        r[:, -1] /= self.b
        return dataclasses.replace(data, R=r, jitter=data.jitter / self.a**2)

    @functools.cached_property
    def _c(self) -> tuple[float, int]:
        """``c = a^2 / b^2`` as ``(mantissa, exponent)``."""
        ma, ea = np.frexp(self.a)
        mb, eb = np.frexp(self.b)
        return float((ma / mb) ** 2), int(2 * (ea - eb))

    @functools.cached_property
    def _inv_c(self) -> tuple[float, int]:
        mant, exp = self._c
        return 1.0 / mant, -exp

    def kernel_to(self, kernel: Kernel) -> Kernel:
        """`kernel` in the normalised units: scales and their given bounds times ``c``."""
        return _rescaled(kernel, *self._c)

    def kernel_from(self, params: dict[str, Any], kernel: Kernel) -> Kernel:
        """The user's `kernel` with the tuned (normalised) `params` moved back, each scale
        clipped into its own bounds (it was tuned in bounds moved by rounding)."""
        if not params:
            return kernel
        bounds = {h.name: h.bounds for h in kernel.hyperparameters if h.kind == "positive"}
        values = {}
        for name, value in params.items():
            if name in bounds:
                value = _times(float(value), *self._inv_c, clip=False)
                given = kernel.get_params()[name]
                lo, hi = bounds[name] if bounds[name] != check_bounds(given, None, name, "positive")[0] \
                    else (0.0, np.inf)
                value = min(max(value, lo), hi)
            values[name] = value
        return kernel.with_params(**values)

    def noise_to(self, s: float) -> float:
        m, e = np.frexp(self.b)
        return _times(s, 1.0 / (m * m), -2 * int(e))

    def noise_from(self, s: float) -> float:
        m, e = np.frexp(self.b)
        return _times(s, m * m, 2 * int(e), clip=False)

    def value_from(self, value: float, criterion: str) -> float:
        """log ML (``- N log b``) or GCV (``* b^2``) of the user's data."""
        if criterion == "ml":
            return float(value - self.n_samples * np.log(self.b))
        return self.noise_from(value)

    def named_from(self, named: dict[str, Any], kernel: Kernel) -> dict[str, Any]:
        """A start record's hyperparameters in the user's units."""
        params = {k: v for k, v in named.items() if k != "noise_variance"}
        moved = self.kernel_from(params, kernel).get_params() if params else {}
        out = {k: moved[k] for k in params}
        if "noise_variance" in named:
            out["noise_variance"] = self.noise_from(named["noise_variance"])
        return out


def _rescaled(kernel: Kernel, mantissa: float, exponent: int) -> Kernel:
    """`kernel` with every ``"positive"`` hyperparameter (a prior-variance scale) and its
    given bounds multiplied by ``mantissa * 2**exponent``; parts of composite kernels too."""
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(kernel):  # type: ignore[arg-type]
        part = getattr(kernel, f.name)
        if isinstance(part, Kernel):
            changes[f.name] = _rescaled(part, mantissa, exponent)
        elif isinstance(part, tuple) and part and all(isinstance(k, Kernel) for k in part):
            changes[f.name] = tuple(_rescaled(k, mantissa, exponent) for k in part)
    for h in kernel.hyperparameters:
        if h.kind != "positive" or "__" in h.name:  # prefixed: a part's, moved with the part
            continue
        if changes and not hasattr(kernel, f"{h.name}_bounds"):  # a part's, shared (ffid.kernels.Repeated)
            continue
        if not hasattr(kernel, f"{h.name}_bounds"):  # pragma: no cover - every kernel declares them
            raise ValidationError(f"cannot move hyperparameter {h.name!r} of {kernel.name} to other units")
        changes[h.name] = _times(float(h.value), mantissa, exponent)
        given = getattr(kernel, f"{h.name}_bounds")
        if given is not None and not isinstance(given, str):
            lo, hi = _times(float(h.bounds[0]), mantissa, exponent), _times(float(h.bounds[1]), mantissa, exponent)
            changes[f"{h.name}_bounds"] = (min(lo, changes[h.name]), max(hi, changes[h.name]))
    return dataclasses.replace(kernel, **changes) if changes else kernel  # type: ignore[type-var]


# ---------------------------------------------------------------------- tune


#: The normalisation of data that :func:`normalisation_kept` keeps, by ``id``: (data, units, normalised).
_KEPT_NORMALISATION: dict[int, tuple[RegressionData, _Units, RegressionData]] = {}


@contextlib.contextmanager
def normalisation_kept(data: RegressionData) -> Iterator[None]:
    """Within the block, every :func:`tune_kernel` of `data` checks and normalises it once
    (:class:`_Units`: three ``O(n_theta^2)`` passes and a copy of ``R`` per call otherwise): the pole searches tune
    dozens of candidates on the same data. Nothing is kept after the block."""
    key = id(data)
    outer = key in _KEPT_NORMALISATION and _KEPT_NORMALISATION[key][0] is data
    if not outer:
        require_excitation(data.R_phi, "u")
        units = _Units.of(data)
        _KEPT_NORMALISATION[key] = (data, units, units.normalised(data))
    try:
        yield
    finally:
        if not outer:
            _KEPT_NORMALISATION.pop(key, None)


def _normalisation(data: RegressionData) -> tuple[_Units, RegressionData]:
    """The units of `data` and `data` in them (kept ones within :func:`normalisation_kept`), after
    :func:`~ffid.util.validation.require_excitation` (an ``O(n_theta^2)`` pass, once per data there)."""
    kept = _KEPT_NORMALISATION.get(id(data))
    if kept is not None and kept[0] is data:
        return kept[1], kept[2]
    require_excitation(data.R_phi, "u")
    units = _Units.of(data)
    return units, units.normalised(data)


def _matched_scale(data: RegressionData, kernel: Kernel, tri: TriangularData | None = None) -> Kernel:
    """The start kernel, with its free scale hyperparameters moved to the data if far off.

    The marginal likelihood is flat in a kernel scale that is many decades
    away from the data (the prior either swamps or vanishes against the
    noise), so a local optimiser stops at such a start: with ``y`` scaled by
    ``1e9`` and the default ``scale=1`` the tuned estimate was zero. When the
    prior output power ``tr(Phi D Phi^T)`` differs from ``y^T y`` by more than
    :data:`_SCALE_MISMATCH`, every free ``"positive"`` (scale) hyperparameter is
    multiplied by ``g = y^T y / tr(Phi D Phi^T)``, which makes the start, and so
    the tuned estimate, equivariant under scaling of ``u`` and ``y``. Default
    bounds follow the new value (they are widened to contain it); bounds given
    by the user clip it. Kernels within the factor are left exactly as given.
    """
    free = [h for h in kernel.hyperparameters if h.kind == "positive" and not h.fixed]
    if not free:
        return kernel
    if tri is not None:  # sum_k w_k ||Phi F e_k||^2, O(n_theta^2)
        w = _diagonalised(kernel, data.window).weights
        prior_power = float(w @ np.einsum("ij,ij->j", tri.b, tri.b))
    else:
        a = data.r_phi_product(kernel.factor(data.window))
        prior_power = float(np.sum(a * a))
    if not (prior_power > 0 and data.yty > 0 and np.isfinite(prior_power)):
        return kernel
    g = data.yty / prior_power
    if 1.0 / _SCALE_MISMATCH <= g <= _SCALE_MISMATCH:
        return kernel
    values = {}
    for h in free:
        value = float(h.value) * g
        if h.bounds != check_bounds(float(h.value), None, h.name, "positive")[0]:
            value = min(max(value, h.bounds[0]), h.bounds[1])
        values[h.name] = value
    log.debug("tuning: start scale hyperparameters multiplied by %.3g to match the data", g)
    return kernel.with_params(**values)


def tune_kernel(
    data: RegressionData,
    kernel: Kernel,
    *,
    criterion: Criterion = "ml",
    noise_variance: float | Literal["auto", "estimate", "tune"] = "auto",
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    maxiter: int = 200,
    folds: Folds | None = None,
    start: Literal["auto", "given", "pilot"] = "auto",
    **deprecated: Any,
) -> TuningResult:
    """Tune the free hyperparameters of `kernel` on `data`.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel
        Start values, bounds and fixed flags come from its hyperparameters.
    criterion : {"ml", "gcv", "cv"}
        Maximise the log marginal likelihood (empirical Bayes), or minimise
        generalised cross-validation or cross-validation over `folds`
        (:func:`ffid.estimation.evidence.cross_validation`). (Formerly ``method``,
        which still works with a DeprecationWarning.)
    noise_variance : float, "auto", "estimate" or "tune"
        Fixed at a given value; fixed at the least-squares residual estimate;
        tuned jointly (``"ml"`` only; it starts from the least-squares estimate
        where there is one); or ``"auto"`` (default): the estimate where the
        regression has enough spare rows, tuned (``"ml"``) where it has not;
        :func:`ffid.estimation.noise.resolve_noise_variance`.
    n_restarts : int
        Extra starts drawn uniformly in the transformed bounds.
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    maxiter : int
        Iteration limit per start.
    folds : Folds, optional
        The cross-validation folds of the rows of `data` (``criterion="cv"`` only, and
        needed there): :meth:`ffid.regression.folds.Folds.from_records`, whose
        :attr:`~ffid.regression.folds.Folds.data` is `data`.
    start : {"auto", "given", "pilot"}
        Start 0 of the optimiser. ``"given"``: the kernel as given (its scales moved to the
        data when far off). ``"pilot"``: for TC, DC and SS kernels (one- or two-sided) with
        ``criterion="ml"``, the scale and decay read from a pilot estimate
        (:func:`ffid.estimation.pilot.pilot_kernel`; the given kernel for other kernels).
        ``"auto"`` (default): for TC and DC kernels (one- or two-sided) tuned by ML on windows
        of at least :data:`ffid.estimation.solvers.CHOLESKY_MIN_N` coefficients, of the
        two, the one with the higher marginal likelihood (one more evaluation;
        ``StartRecord.origin`` is ``"pilot"`` when that one is taken); else the given start
        (a better start need not lead to the better optimum: on Case II it did not).

    Returns
    -------
    TuningResult

    Notes
    -----
    A start has converged (``StartRecord.converged``) only when it ends on a stationary
    point: its projected gradient in the optimiser's coordinates is below
    ``1e-2`` nats per unit (ML), or ``0.2 / N`` per unit for ``log GCV`` and ``log CV``
    (the same tenth of a nat with ``N/2 log`` of the criterion as the log likelihood;
    analytic for GCV, by central differences for CV). A start that stopped on a rule of
    relative reduction short of that is continued (L-BFGS-B, twice at most). After the
    starts, the best point is moved along the common scale of its kernel (every
    ``"positive"`` hyperparameter times ``g``) and, where it is tuned, the noise variance,
    on a grid of the criterion's closed form along that ray (one SVD of ``R_phi L``; GCV's
    for CV); where that gives a point better by more than one nat, tuning restarts there
    (``origin="ray"``). A :class:`ConvergenceWarning` says when no start is stationary,
    or when the start from the kernel as given ended more than one nat worse than the
    best one (the best is kept).
    """
    criterion = renamed_keyword(deprecated, "method", "criterion", criterion, "ml", where="tune_kernel")
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a ffid.kernels.Kernel to tune; got {type(kernel).__name__}")
    criterion = as_choice(criterion, "tune", CRITERIA)  # type: ignore[assignment]
    start = as_choice(start, "start", STARTS)  # type: ignore[assignment]
    _check_folds(folds, data, criterion)
    units, norm = _normalisation(data)  # refuses a regressor that is identically zero
    n_restarts = as_nonneg_int(n_restarts, "n_restarts")
    maxiter = as_nonneg_int(maxiter, "maxiter")
    gen = as_rng(rng)
    nv, fixed_noise = _noise_in_units(data, norm, units, noise_variance, criterion)
    sign = -1.0 if criterion == "ml" else 1.0  # stored values: log ML (higher better), GCV, CV (lower better)
    with blas_threads("solve"):  # the training sets of the folds: one QR each, as the tuning runs
        cv = _CVData.of(folds, units) if criterion == "cv" else None  # type: ignore[arg-type]
    with _tuning_problem(norm, units.kernel_to(kernel), criterion, nv.value, nv.tuned, cv,
                         start) as (par, evaluations, origin):
        start_value = sign * evaluations.value(par.x0)
        best_x, best_f, records, best_i = par.x0, sign * start_value, (), None
        if par.x0.size:
            starts = [par.x0] + [gen.uniform(par.lower, par.upper) for _ in range(n_restarts)]
            best_x, best_f, records, best_i = _optimise_starts(evaluations, par, starts, norm, criterion=criterion,
                                                               sign=sign, maxiter=maxiter, origin=origin)
    on = _bound_report(par, best_x, criterion) if par.x0.size else ()
    params, s = par.values(best_x)
    records = tuple(dataclasses.replace(
        r, start=units.named_from(r.start, kernel), end=units.named_from(r.end, kernel),
        value=units.value_from(r.value, criterion)) for r in records)
    s = units.noise_from(s) if fixed_noise is None else fixed_noise
    return TuningResult(criterion, units.kernel_from(params, kernel), s, nv.method,
                        units.value_from(sign * best_f, criterion), units.value_from(start_value, criterion),
                        records, on, best_i)


def ml_coordinates(
    data: RegressionData, kernel: Kernel, noise_variance: float, *, tune_noise: bool = False,
) -> tuple[NDArray[np.float64], tuple[str, ...], NDArray[np.float64], NDArray[np.float64],
           Callable[[NDArray[np.float64]], tuple[Kernel, float]], Callable[[NDArray[np.float64]], NDArray[np.float64]],
           Callable[[NDArray[np.float64]], NDArray[np.float64]] | None]:
    """The tuner's coordinates at `kernel`, and the derivatives of the log marginal likelihood in them.

    The coordinates are those :func:`tune_kernel` optimises (module docstring: ``log`` of
    the scales, ``logit`` of the decays, pole radii and angles, ``log`` of the noise
    variance when `tune_noise`), in the units of `data` as given: a log-scale coordinate
    differs from the tuner's normalised one by a constant, so derivatives are the same.
    The derivatives come from the objective of the tuner's own route (for TC kernels the
    triangular route, whose Hessian is exact where the noise variance is fixed).

    Returns
    -------
    x : ndarray, shape (p,)
        The coordinates of `kernel` (and of `noise_variance`).
    labels : tuple of str
        One per coordinate, as in :attr:`TuningResult.at_bounds`.
    lower, upper : ndarray, shape (p,)
        The coordinates' bounds.
    kernel_at : callable
        ``kernel_at(x) -> (kernel, noise_variance)``.
    gradient : callable
        ``gradient(x)``: the gradient of ``log p(y | kernel, noise_variance)`` by the
        coordinates (analytic for the scalar hyperparameters and OBF poles, central
        differences of the kernel matrix for the pole coordinates of sums).
    hessian : callable or None
        ``hessian(x)``: the Hessian of ``log p(y)`` by the coordinates, where the route has
        it (else None).
    """
    par = _Parametrisation(kernel, float(noise_variance), bool(tune_noise))
    objective = _objective(par, data, "ml")

    def gradient(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return -np.asarray(objective(x)[1], dtype=float)

    hessian = None
    if hasattr(objective, "newton"):
        def hessian(x: NDArray[np.float64]) -> NDArray[np.float64]:
            return -np.asarray(objective.newton(x)[1]()[1], dtype=float)  # type: ignore[attr-defined]

    return (par.x0.copy(), tuple(c.label for c in par.coords), par.lower, par.upper,
            par.kernel_at, gradient, hessian)


def _check_folds(folds: Any, data: RegressionData, criterion: str) -> None:
    """`folds` must be given with ``criterion="cv"`` (and only then), for the rows of `data`."""
    if criterion != "cv":
        if folds is not None:
            raise ValidationError(f"folds applies to criterion='cv'; got folds with criterion={criterion!r}")
        return
    if folds is None:
        raise ValidationError(
            "criterion='cv' needs folds (a ffid.regression.Folds of the rows of data, e.g. "
            "Folds.from_records(records, window), whose .data is data; fit_fir(tune='cv') builds them)"
        )
    if not isinstance(folds, Folds):
        raise TypeError(f"folds must be a ffid.regression.Folds; got {type(folds).__name__}")
    if folds.window != data.window or folds.n_samples != data.n_samples or folds.edges != data.edges:
        raise ValidationError(
            f"folds must split the rows of data: got folds on window {folds.window} with {folds.n_samples} rows "
            f"(edges={folds.edges!r}) and data on window {data.window} with {data.n_samples} rows "
            f"(edges={data.edges!r})"
        )


def _noise_in_units(data: RegressionData, norm: RegressionData, units: "_Units", noise_variance: Any,
                    criterion: str) -> tuple[NoiseVariance, float | None]:
    """The noise-variance option in the normalised data's units, and the value in the user's units
    where it is not tuned (a given one exactly as given; the least-squares estimate as a fit at
    fixed hyperparameters computes it), else None. Resolved once: the least-squares estimate
    (and its rank-deficiency warning) is not computed on both data."""
    if isinstance(noise_variance, str) and noise_variance == "auto" and criterion == "ml" \
            and not enough_spare_rows(data):
        noise_variance = "tune"  # what "auto" resolves to; tuned from the start in the normalised units
    if isinstance(noise_variance, str) and noise_variance == "tune":
        return resolve_noise_variance(norm, noise_variance, criterion=criterion), None
    given = resolve_noise_variance(data, noise_variance, criterion=criterion)
    return NoiseVariance(units.noise_to(given.value), given.method), given.value


@contextlib.contextmanager
def _tuning_problem(data: RegressionData, kernel: Kernel, criterion: str, noise_start: float,
                    tune_noise: bool, cv: _CVData | None = None,
                    start: str = "given") -> Iterator[tuple[_Parametrisation, _StartEvaluations, str]]:
    """The parametrisation and objective of a tuning, the origin of start 0, and the BLAS
    threads it runs on.

    The kernel's free scales are first moved to the data where they are far
    off (:func:`_matched_scale`); with `start` ``"pilot"`` or ``"auto"`` the pilot start
    (:func:`ffid.estimation.pilot.pilot_kernel`) replaces it (``"auto"``: where its
    objective is lower).
    """
    # Every route runs on one BLAS thread, set-up included. Threaded BLAS sums in an order that
    # depends on the thread count, and the optimisers' decisions (line-search acceptance,
    # stopping) amplify that rounding: free-pole OBF and SS optima differed by 1e-5 in the
    # coefficients with 1 and 2 threads (issue 18). One thread is also the faster here (the
    # blocks are n_theta-sized: two-sided TC at Case II size tuned in 1.16 s with 2 OpenBLAS
    # threads, 0.36 s with one; an OBF evaluation with its pole gradient 22 ms and 10 ms).
    with blas_threads("solve"):
        free = [c.hp for c in _Parametrisation(kernel, noise_start, tune_noise).coords]
        route, form = tuning_route(data, kernel, criterion, free)
        tri = TriangularData(data, form) if route == "triangular" and criterion == "ml" else None  # type: ignore[attr-defined]
        kernel = _matched_scale(data, kernel, tri)
        par = _Parametrisation(kernel, noise_start, tune_noise)
        evaluations = _StartEvaluations(_objective(par, data, criterion, tri, cv))
        origin = "given"
        # "auto" reads a pilot for the kernels with a triangular factor (TC, DC: the long-record
        # routes); SS (a formed factor, L-BFGS-B) only when asked for: from a start near its
        # flat optimum L-BFGS-B ends less reproducibly (1e-9 relative across units of the data)
        # and, under "auto", only for long windows (at least CHOLESKY_MIN_N coefficients), where
        # an evaluation costs seconds: on Case II (1001 coefficients) the pilot's lower starting
        # objective led to a lower optimum (log ML 6091.44 against 6091.58 from the given start)
        wanted = start == "pilot" or (start == "auto" and route in ("triangular", "upper")
                                      and data.n_params >= CHOLESKY_MIN_N)
        pilot = (pilot_kernel(data, kernel, workspace=tri.workspace if tri is not None else None)
                 if wanted and criterion == "ml" and par.x0.size else None)
        if pilot is not None:
            par_p = _Parametrisation(pilot, noise_start, tune_noise)
            evaluations_p = _StartEvaluations(_objective(par_p, data, criterion, tri, cv))
            if start == "pilot" or evaluations_p.value(par_p.x0) < evaluations.value(par.x0):
                par, evaluations, origin = par_p, evaluations_p, "pilot"
        yield par, evaluations, origin


class _StartEvaluations:
    """The objective, with its evaluations at the starts kept: the optimisers evaluate a start again.

    Where the objective has an exact Hessian (its ``newton`` attribute, see
    :func:`_structured_objective`) a start is evaluated by ``newton``, whose
    derivatives are formed only when :func:`_newton` asks for them, and
    :meth:`newton` hands the kept evaluation to :func:`_newton`.
    """

    def __init__(self, fun: Callable[[NDArray[np.float64]], Any]) -> None:
        self.fun = fun
        self.exact_hessian = hasattr(fun, "newton")
        #: The objective is a criterion (GCV) with the gradient of its log: ``fun(x)`` gives
        #: ``(criterion, d log criterion / dx)``, and ``fun.value(x)`` the criterion alone, as
        #: the tuning keeps it (:func:`_general_objective`).
        self.log_gradient = bool(getattr(fun, "log_gradient", False))
        self._kept: dict[bytes, Any] = {}
        self.criterion = fun.value if self.log_gradient else fun  # type: ignore[attr-defined]
        if self.log_gradient:
            self.fun = self._last_kept(fun)

    @staticmethod
    def _last_kept(fun: Callable[[NDArray[np.float64]], Any]) -> Callable[[NDArray[np.float64]], Any]:
        """`fun` with its last evaluation kept: the end of a start is evaluated again for its
        value and its stationarity check (an evaluation with the GCV gradient costs several
        ``n_theta^3``)."""
        last: dict[str, Any] = {}

        def kept(x: NDArray[np.float64]) -> Any:
            key = np.asarray(x, dtype=float).tobytes()
            if last.get("key") != key:
                last.update(key=key, out=fun(x))
            value, grad = last["out"]
            return value, grad.copy()

        return kept

    @staticmethod
    def _key(x: NDArray[np.float64]) -> bytes:
        return np.asarray(x, dtype=float).tobytes()

    def value(self, x: NDArray[np.float64]) -> float:
        """The objective at a start `x` (evaluated once, then kept)."""
        key = self._key(x)
        if key not in self._kept:
            self._kept[key] = (self.fun.newton(x) if self.exact_hessian  # type: ignore[attr-defined]
                               else self.criterion(x))
        out = self._kept[key]
        return float(out[0] if isinstance(out, tuple) else out)

    def newton(self, x: NDArray[np.float64]) -> Any:
        """``fun.newton(x)``: the kept evaluation where `x` is a start, handed over once (from
        then on only its value is kept: its derivatives hold the solve's ``n_theta^2`` factors)."""
        key = self._key(x)
        out = self._kept.get(key)
        if isinstance(out, tuple) and out[1] is not None:
            self._kept[key] = (out[0], None)
            return out
        return self.fun.newton(x)  # type: ignore[attr-defined]


#: Stationarity: largest projected gradient of ``-log ML`` (nats per unit of a coordinate).
_STATIONARY_ML = 1e-2
#: Stationarity for GCV and CV: largest projected gradient of ``(N / 2) log criterion``.
_STATIONARY_LOG = 0.1
#: Starts whose optima differ by more than this (nats) disagree (ConvergenceWarning).
_DISAGREE_NATS = 1.0
#: Central-difference step (optimiser coordinates) for the stationarity check of GCV and CV.
_FD_STEP_STATIONARY = 1e-4
#: A continuation that gains no more than this (nats) finds the end stationary to the
#: precision of the criterion.
_NEGLIGIBLE_NATS = 1e-6
#: Continuations of a start that stopped short of stationarity.
_CONTINUATIONS = 2
#: The ray check (one SVD of R_phi L, n_theta x r) is skipped above this many flops.
_RAY_MAX_WORK = 2.5e8


def _nats(f: float, criterion: str, n_rows: int) -> float:
    """The objective `f` (``-log ML``, or GCV / CV) on the scale of nats: ``f`` itself for ML,
    ``(N / 2) log f`` for GCV and CV (a Gaussian log likelihood of ``N`` rows with the noise
    variance at its maximum is ``-N/2 log(rss / N)`` plus a constant)."""
    if criterion == "ml":
        return float(f)
    return 0.5 * n_rows * float(np.log(max(f, _TINY)))


def _projected_gradient(evaluations: _StartEvaluations, par: _Parametrisation, x: NDArray[np.float64],
                        criterion: str, n_rows: int) -> float:
    """Largest component of the projected gradient of the objective on the scale of nats
    (:func:`_nats`) at `x`: analytic for ML and, where the objective has it, GCV; by central
    differences for CV and the GCV of kernels without an analytic gradient; a
    component held at a bound by a gradient pointing out of the box counts zero."""
    lower, upper = par.lower, par.upper
    if criterion == "ml":
        out = evaluations.fun(x)
        g = np.asarray(out[1], dtype=float)
    elif evaluations.log_gradient:  # (N / 2) d log GCV
        out = evaluations.fun(x)
        g = 0.5 * n_rows * np.asarray(out[1], dtype=float)
    else:
        g = np.empty(x.size)
        for i in range(x.size):
            up, dn = x.copy(), x.copy()
            up[i] = min(x[i] + _FD_STEP_STATIONARY, upper[i])
            dn[i] = max(x[i] - _FD_STEP_STATIONARY, lower[i])
            g[i] = (_nats(evaluations.fun(up), criterion, n_rows) - _nats(evaluations.fun(dn), criterion, n_rows)) \
                / (up[i] - dn[i])
    span = np.maximum(upper - lower, 1.0)
    at_lower = (x - lower <= 1e-9 * span) & (g > 0)
    at_upper = (upper - x <= 1e-9 * span) & (g < 0)
    pg = np.where(at_lower | at_upper, 0.0, g)
    return float(np.max(np.abs(pg))) if pg.size and np.all(np.isfinite(pg)) else (0.0 if not pg.size else np.inf)


def _stationary(pg: float, criterion: str) -> bool:
    return pg <= (_STATIONARY_ML if criterion == "ml" else _STATIONARY_LOG)


def _optimise_starts(evaluations: _StartEvaluations, par: _Parametrisation, starts: list[NDArray[np.float64]],
                     data: RegressionData, *, criterion: str, sign: float, maxiter: int,
                     origin: str = "given") -> tuple[NDArray[np.float64], float, tuple[StartRecord, ...], int]:
    """Minimise from every start; the best point, its objective value, a record per start and
    the index of the best record.

    A start whose optimiser ends above its own value keeps the start. A start that ends
    short of stationarity is continued; the best point is then checked along its scale ray
    (:func:`_ray_start`) and tuning restarts there if that is better by more than one nat.
    """
    records: list[StartRecord] = []
    best = {"x": par.x0, "f": evaluations.value(par.x0), "i": -1}
    n_rows = data.n_samples
    log = criterion != "ml"  # GCV and CV are minimised as log criterion(x) - log criterion(x_start)
    gradient = criterion == "ml" or evaluations.log_gradient

    def run(x_start: NDArray[np.float64], origin: str) -> None:
        f_start = evaluations.value(x_start)
        res = _minimise(evaluations, x_start, par, gradient=gradient, log=log, maxiter=maxiter)
        x_end, f_end = (res.x, float(res.fun)) if res.fun <= f_start else (x_start, f_start)
        message, nfev = str(res.message), int(res.nfev)
        pg = _projected_gradient(evaluations, par, x_end, criterion, n_rows)
        stationary = _stationary(pg, criterion)
        for _ in range(_CONTINUATIONS):
            if stationary:
                break
            more = _minimise(evaluations, x_end, par, gradient=gradient, log=log, maxiter=maxiter,
                             newton=False, ftol=0.0)
            nfev += int(more.nfev)
            gain = _nats(f_end, criterion, n_rows) - _nats(float(more.fun), criterion, n_rows)
            message += (f"; not stationary (projected gradient {pg:.3g}), continued by L-BFGS-B "
                        f"(gain {gain:.3g} nats): {more.message}")
            if gain <= _NEGLIGIBLE_NATS:
                # no decrease beyond the rounding of the objective: stationary to its precision
                # (the end is kept: a continuation in a flat direction wanders by rounding)
                stationary = True
                message += "; stationary to the precision of the criterion"
                break
            x_end, f_end = more.x, float(more.fun)
            pg = _projected_gradient(evaluations, par, x_end, criterion, n_rows)
            stationary = _stationary(pg, criterion)
        records.append(StartRecord(
            start=_named(par, x_start), end=_named(par, x_end), value=sign * f_end,
            converged=stationary, message=message, n_evaluations=nfev, origin=origin,
            projected_gradient=pg,
        ))
        if best["i"] < 0 or f_end < best["f"]:
            best.update(x=x_end, f=f_end, i=len(records) - 1)

    # progress lines when the starts take long (silent inside a pole search or a Monte Carlo run)
    with Progress(f"tuning ({criterion})", total=len(starts), unit="starts", delay=_PROGRESS_DELAY) as progress:
        for k, x_start in enumerate(starts):
            run(x_start, origin if k == 0 else "random")
            progress.advance()
    for _ in range(2):
        x_ray = _ray_start(par, data, best["x"], criterion, evaluations, best["f"])
        if x_ray is None:
            break
        run(x_ray, "ray")
    _warn_convergence(records, int(best["i"]), criterion, n_rows, sign)
    return best["x"], float(best["f"]), tuple(records), int(best["i"])


def _warn_convergence(records: list[StartRecord], best: int, criterion: str, n_rows: int, sign: float) -> None:
    """A :class:`ConvergenceWarning` when no start is stationary, or when the start from the
    kernel as given ended more than one nat worse than the best start."""
    if not any(r.converged for r in records):
        warnings.warn(
            f"tuning ({criterion}) ended on no stationary point in {len(records)} start(s) (largest projected "
            f"gradient at the best end {records[best].projected_gradient:.3g}); the result is the best point "
            "found: raise maxiter, give other start values or fix some hyperparameters",
            ConvergenceWarning, stacklevel=4,
        )
    given, top = records[0], records[best]
    gap = _nats(sign * given.value, criterion, n_rows) - _nats(sign * top.value, criterion, n_rows)
    if gap > _DISAGREE_NATS:
        warnings.warn(
            f"tuning ({criterion}): the start from the kernel as given"
            f"{' (its pilot start)' if given.origin == 'pilot' else ''} stopped at a local optimum {gap:.3g} nats "
            f"worse than the best start (start {best}, {top.origin}); the best is kept. The criterion has "
            "several optima: more restarts (n_restarts, CLI --restarts) may find a better one",
            ConvergenceWarning, stacklevel=4,
        )


def _ray_start(par: _Parametrisation, data: RegressionData, x: NDArray[np.float64], criterion: str,
               evaluations: _StartEvaluations, f_x: float) -> NDArray[np.float64] | None:
    """A data-driven restart: the best point on the ray through `x` that multiplies every
    scale of the kernel by a common ``g`` (and sets the noise variance, where it is tuned),
    if it is better than `x` by more than one nat; else None.

    With ``A = R_phi L = V diag(sigma) W^T`` for the kernel ``D = L L^T`` at `x`,
    ``c = V^T Q^T y`` and ``rest = ||Q^T y - V c||^2 + rss_LS``, the kernel ``g D`` with
    noise variance ``s`` gives in closed form (as in :func:`_scale_objective`)
    ``-2 log ML = rest / s + sum c_i^2 / (s + g sigma_i^2) + (N - r) log s
    + sum log(s + g sigma_i^2) + N log 2 pi``, and the ReLS residual
    ``||e||^2 = rest + sum (s c_i / (s + g sigma_i^2))^2`` with
    ``df = sum g sigma_i^2 / (s + g sigma_i^2)`` for GCV (used for CV too). The criterion is
    evaluated on a grid of ``log g`` (12 decades) and ``log s`` (9 decades) within the
    bounds; the best grid point is checked with the objective itself. The ray exists when
    every ``"positive"`` hyperparameter is free (``D`` is then linear in ``g``) or the noise
    variance is tuned; it is skipped when the SVD costs more than :data:`_RAY_MAX_WORK`.
    """
    kernel = par.kernel
    scales = [i for i, c in enumerate(par.coords) if c.kind == "log"]
    if any(h.kind == "positive" and h.fixed for h in kernel.hyperparameters):
        scales = []
    noise = [i for i, c in enumerate(par.coords) if c.kind == "noise"]
    if not scales and not noise:
        return None
    k_x, s_x = par.kernel_at(x)
    n = data.n_params
    spectrum = getattr(evaluations.fun, "spectrum", None)  # the low-rank scale route's, formed once
    if spectrum is not None:
        sig2_unit, c, rest, r, scale_name = spectrum
        if r == 0:
            return None
        sig2 = np.zeros(r)
        sig2[: sig2_unit.size] = k_x.get_params()[scale_name] * sig2_unit
        c2 = np.zeros(r)
        c2[: c.size] = c**2
    else:
        if isinstance(k_x.factor_form(data.window), (Diagonalised, UpperTriangular)) and n ** 3 > _RAY_MAX_WORK:
            return None  # a full-rank factor (TC, DC) too large for the SVD: decided before forming it
        factor = k_x.factor(data.window)
        n, r = factor.shape
        if r == 0 or n * r * min(n, r) > _RAY_MAX_WORK:
            return None
        v, sig, _ = np.linalg.svd(data.r_phi_product(factor), full_matrices=False)
        sig2 = np.zeros(r)
        sig2[: sig.size] = sig**2
        c2 = np.zeros(r)
        c = v.T @ data.r_proj
        c2[: c.size] = c**2
        rest = data.rss_ls + float(np.sum((data.r_proj - v @ c) ** 2))
    n_rows = data.n_samples
    lower, upper = par.lower, par.upper

    def shifts(idx: list[int], decades: tuple[float, float], count: int) -> NDArray[np.float64]:
        if not idx:
            return np.zeros(1)
        lo = max(max(lower[i] - x[i] for i in idx), decades[0] * np.log(10))
        hi = min(min(upper[i] - x[i] for i in idx), decades[1] * np.log(10))
        return np.linspace(lo, hi, count) if hi > lo else np.zeros(1)

    dg = shifts(scales, (-6.0, 6.0), 97)[:, None, None]
    ds = shifts(noise, (-6.0, 3.0), 73)[None, :, None]
    g, s = np.exp(dg), s_x * np.exp(ds)
    den = s + g * sig2
    if criterion == "ml":
        crit = 0.5 * (rest / s[..., 0] + np.sum(c2 / den, axis=-1) + (n_rows - r) * np.log(s[..., 0])
                      + np.sum(np.log(den), axis=-1))
    else:
        rss = rest + np.sum((s * np.sqrt(c2) / den) ** 2, axis=-1)
        df = np.sum(g * sig2 / den, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            crit = 0.5 * n_rows * np.log(np.where(n_rows - df > 0, rss / (n_rows - df) ** 2, np.inf))
    if not np.any(np.isfinite(crit)):
        return None
    i, j = np.unravel_index(int(np.nanargmin(np.where(np.isfinite(crit), crit, np.nan))), crit.shape)
    x_new = x.copy()
    for k in scales:
        x_new[k] = x[k] + float(dg[i, 0, 0])
    for k in noise:
        x_new[k] = x[k] + float(ds[0, j, 0])
    x_new = np.clip(x_new, lower, upper)
    if np.array_equal(x_new, x):
        return None
    f_new = evaluations.value(x_new)
    if _nats(f_x, criterion, n_rows) - _nats(f_new, criterion, n_rows) > _DISAGREE_NATS:
        log.debug("tuning: the scale ray through the best optimum has a point better by more than one nat; "
                  "restarting there")
        return x_new
    return None


def _minimise(evaluations: _StartEvaluations, x_start: NDArray[np.float64], par: _Parametrisation, *,
              gradient: bool, maxiter: int, log: bool = False, newton: bool = True,
              ftol: float | None = None) -> scipy.optimize.OptimizeResult:
    """One start: :func:`_newton` where there is an exact Hessian; L-BFGS-B from the start,
    or to finish what Newton could not.

    Both minimise ``f(x) - f(x_start)``: their stopping rules on the decrease are relative
    to ``max(|f|, 1)``, which for ``f`` itself (``|log ML|`` grows with ``N`` and, in other
    units of ``y``, with ``N |log b|``) let a start 30 nats from the optimum pass as
    converged (issue 18). Shifted, ``|f| <= 1`` near the start, and the rule is absolute
    (``1e7 eps`` nats) until the gain exceeds one nat, relative to the gain after. GCV is
    minimised (`log`) as ``log GCV(x) - log GCV(x_start)``, with the gradient of ``log GCV``
    where the objective gives it (`gradient`). The returned ``fun`` is ``f`` again.
    """
    f0 = evaluations.value(x_start)
    res = None
    if evaluations.exact_hessian and newton:
        def shifted_newton(x: NDArray[np.float64]) -> Any:
            f, derivatives = evaluations.newton(x)
            return f - f0, derivatives

        res = _newton(shifted_newton, x_start, par.lower, par.upper, maxiter)
    if res is None or not res.success:
        begin = x_start if res is None else res.x

        def shifted(x: NDArray[np.float64]) -> Any:
            out = evaluations.fun(x)
            if not log:
                return out[0] - f0, out[1]
            # GCV, CV (> 0): log GCV - log GCV(start), so that the rules are relative to GCV,
            # which is of the order of the noise fraction of y^T y / N (against its absolute
            # gradient rule, 1e-5, SS scales moved by 7% in other units); the objective gives
            # the gradient of log GCV where it has one, else L-BFGS-B differences
            if isinstance(out, tuple):
                return float(np.log(max(out[0], _TINY)) - np.log(max(f0, _TINY))), out[1]
            return float(np.log(max(out, _TINY)) - np.log(max(f0, _TINY)))

        more = scipy.optimize.minimize(
            shifted, begin, jac=gradient, method="L-BFGS-B", bounds=list(zip(par.lower, par.upper)),
            options={"maxiter": maxiter} if ftol is None else {"maxiter": maxiter, "ftol": ftol},
        )
        if res is not None:
            more.nfev += res.nfev
            more.message = f"{res.message}; then L-BFGS-B: {more.message}"
        res = more
    if log:  # the criterion itself at the end
        res.fun = float(evaluations.criterion(res.x))
    else:
        res.fun = float(res.fun) + f0
    return res


def _bound_report(par: _Parametrisation, x: NDArray[np.float64], criterion: str) -> tuple[str, ...]:
    """The coordinates of `x` on (within ``1e-6`` of the span of) a bound, with a
    :class:`BoundaryWarning` pointing at the caller of :func:`tune_kernel` if any."""
    span = par.upper - par.lower
    on = [c.label for c, v, lo, hi, w in zip(par.coords, x, par.lower, par.upper, span)
          if min(v - lo, hi - v) <= 1e-6 * max(w, 1.0)]
    if on:
        warnings.warn(
            f"tuning ({criterion}) ended on a bound for {', '.join(on)}; widen the bounds or fix "
            "these hyperparameters",
            BoundaryWarning,
            stacklevel=3,
        )
    return tuple(on)


def _named(par: _Parametrisation, x: NDArray[np.float64]) -> dict[str, Any]:
    params, noise = par.values(x)
    if par.tune_noise:
        params["noise_variance"] = noise
    return params
