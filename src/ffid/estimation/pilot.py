"""A data-driven start for the scale-and-decay kernels (TC, DC, SS, and two-sided ones).

A local optimiser of the marginal likelihood started at a decay far from the data's (the
default ``TC()`` has ``decay=0.9``, about ten taps of memory) needs many evaluations,
each an ``O(n_theta^3)`` factorisation: 13 at ``N = 10^6``, ``n_theta = 4001`` (issue 17).
:func:`pilot_kernel` reads a start from the data instead:

1. a pilot estimate (:func:`pilot_estimate`): least squares ``R_phi^{-1} Q^T y`` where
   ``R_phi`` is well conditioned (LAPACK ``dtrcon`` estimate of ``cond_1`` at most
   :data:`PILOT_MAX_CONDITION`; one triangular solve), else ridge regression with the
   prior variance matched to the output power (one ``dtpqrt``);
2. on each side (causal lags ``k >= 1`` at index ``m = k``, lags ``k <= 0`` at
   ``m = 1 - k``), the envelope of the pilot: ``theta_m ~ N(0, c r^m + v)``
   independently, fitted by maximum likelihood over the level ``c``, the rate ``r`` and a
   floor ``v`` (the pilot's own estimation noise), a three-parameter problem over
   ``n_theta`` numbers;
3. the kernel's free hyperparameters from ``(c, r)``: its prior variance on the diagonal
   is ``scale decay^m`` for TC and DC (``scale = c``, ``decay = r``) and
   ``scale decay^(3m) / 3`` for SS (``decay = r^(1/3)``, ``scale = 3 c``), clipped into
   the bounds. Where both sides share the hyperparameters (``TC()`` on a non-causal
   window) one envelope is fitted to both.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import scipy.optimize
from numpy.typing import NDArray

from ffid.estimation.solvers import upper_solve
from ffid.kernels.base import Kernel
from ffid.kernels.factors import UpperTriangular
from ffid.kernels.standard import DC, SS, ScaleDecay
from ffid.kernels.twosided import TwoSided
from ffid.regression.compression import RegressionData
from ffid.util.workspace import Workspace

__all__ = ["PILOT_MAX_CONDITION", "pilot_estimate", "pilot_kernel"]

#: Largest estimated ``cond_1(R_phi)`` for which the pilot is least squares (else ridge).
PILOT_MAX_CONDITION: float = 1e6


def pilot_estimate(data: RegressionData, *, workspace: Workspace | None = None) -> NDArray[np.float64]:
    """A pilot estimate of the coefficients (lag order): least squares where ``R_phi`` is
    well conditioned, else ridge regression (module docstring).

    LAPACK reads ``R_phi`` from a copy in Fortran order: in an array of `workspace` where
    given (a tuner's, whose evaluations then reuse that memory).

    The ridge prior variance ``p`` matches the output power the least-squares residual
    leaves, ``p tr(Phi^T Phi) = max(y^T y - N s, 1e-3 y^T y)`` with ``s`` the residual
    variance estimate (a tenth of ``y^T y / N`` where there are no spare rows).
    """
    # one copy for LAPACK, not one per call
    r = workspace.copy(data.R_phi) if workspace is not None else np.asfortranarray(data.R_phi)
    n = r.shape[0]
    rcond, info = scipy.linalg.lapack.dtrcon(r, norm="1", uplo="U", diag="N")
    if info == 0 and rcond * PILOT_MAX_CONDITION >= 1.0:
        return scipy.linalg.solve_triangular(r, data.r_proj, check_finite=False)
    n_rows = data.n_samples
    s = data.rss_ls / (n_rows - n) if n_rows > n else 0.1 * data.yty / max(n_rows, 1)
    power = float(np.sum(r * r))
    p = max(data.yty - n_rows * s, 1e-3 * data.yty) / max(power, np.finfo(float).tiny)
    s = max(s, 1e-12 * data.yty / max(n_rows, 1), np.finfo(float).tiny)
    ident = UpperTriangular([(0, n, None, np.zeros(n), np.full(n, np.sqrt(p)))])
    return upper_solve(data, ident, s).coef


def _envelope(parts: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
              rate_bounds: tuple[float, float]) -> tuple[float, float]:
    """``(c, r)`` of the maximum-likelihood fit ``theta_m ~ N(0, c r^m + v)`` to the
    ``(m, theta)`` pairs of `parts` (one level, rate and floor for all of them)."""
    m = np.concatenate([p[0] for p in parts])
    t2 = np.concatenate([p[1] for p in parts]) ** 2
    m = m - m.min()  # level at the first index; moved back below
    mean = float(np.mean(t2))
    if not mean > 0:
        return 0.0, float(np.clip(0.9, *rate_bounds))
    t2 = t2 / mean
    lo, hi = (np.log(rate_bounds[0]) - np.log1p(-rate_bounds[0]), np.log(rate_bounds[1]) - np.log1p(-rate_bounds[1]))
    lo, hi = max(lo, -30.0), min(hi, 30.0)

    def nll(x: NDArray[np.float64]) -> float:
        logc, z, logv = x
        logr = -np.logaddexp(0.0, -z)  # log expit(z)
        var = np.exp(logc + m * logr) + np.exp(logv)
        return float(np.sum(np.log(var) + t2 / var))

    head = float(np.mean(t2[m <= max(1.0, 0.05 * m.max())]))
    tail = float(np.median(t2[m >= 0.75 * m.max()])) if m.max() > 0 else 1e-3
    best = None
    for length in (2.0, 10.0, 50.0, 250.0, 1250.0):  # e-folding lengths of the start
        r0 = np.exp(-1.0 / length)
        z0 = float(np.clip(np.log(r0) - np.log1p(-r0), lo, hi))
        x0 = np.array([np.log(max(head, 1e-12)), z0, np.log(max(tail, 1e-12))])
        res = scipy.optimize.minimize(nll, x0, method="L-BFGS-B",
                                      bounds=[(-60.0, 60.0), (lo, hi), (-60.0, 60.0)])
        if best is None or res.fun < best.fun:
            best = res
    logc, z, _ = best.x  # type: ignore[union-attr]
    # On a grid of 1e-3 in log c and logit r: the same data in other units (equal up to
    # rounding once normalised) then give the same start, not one that differs in the last
    # digits the optimiser's stopping amplifies (tuning is equivariant under units, issue 18).
    z = round(float(z), 3)
    r = float(1.0 / (1.0 + np.exp(-z)))
    shift = float(np.concatenate([p[0] for p in parts]).min())
    c = float(np.exp(round(float(logc + np.log(mean) - shift * np.log(r)), 3)))  # level at m = 0
    return c, r


def _side_values(part: Kernel, c: float, r: float) -> dict[str, float]:
    """The free scale and decay of a one-sided `part` from the envelope ``c r^m``, in its bounds."""
    if isinstance(part, SS):
        scale, decay = 3.0 * c, r ** (1.0 / 3.0)
    else:
        scale, decay = c, r
    out = {}
    for h in part.hyperparameters:
        if h.fixed or h.name not in ("scale", "decay"):
            continue
        value = scale if h.name == "scale" else decay
        if not (np.isfinite(value) and value > 0):
            continue
        out[h.name] = float(min(max(value, h.bounds[0]), h.bounds[1]))
    return out


def _supported(part: Kernel) -> bool:
    return isinstance(part, (ScaleDecay, DC))


def _rate_bounds(part: Kernel) -> tuple[float, float]:
    lo, hi = next(h.bounds for h in part.hyperparameters if h.name == "decay")
    if isinstance(part, SS):
        lo, hi = lo**3, hi**3
    return max(lo, 1e-12), min(hi, 1.0 - 1e-12)


def pilot_kernel(data: RegressionData, kernel: Kernel,
                 theta: NDArray[np.float64] | None = None, *,
                 workspace: Workspace | None = None) -> Kernel | None:
    """`kernel` with its free scale and decay hyperparameters read from a pilot estimate
    (module docstring); None where the kernel is not TC, DC or SS (one- or two-sided) or
    nothing is free.

    Parameters
    ----------
    data : RegressionData
    kernel : Kernel
        ``TC``, ``DC`` or ``SS`` (the same kernel on both sides of a non-causal window), or
        a :class:`~ffid.kernels.twosided.TwoSided` of them (each side its own envelope).
    theta : ndarray, optional
        The pilot estimate (lag order); :func:`pilot_estimate` when not given.
    workspace : ffid.util.workspace.Workspace, optional
        Passed to :func:`pilot_estimate`.
    """
    window = data.window
    lags = window.lags
    causal = lags >= 1
    sides = {"anticausal": (1.0 - lags[~causal], ~causal), "causal": (lags[causal].astype(float), causal)}
    if isinstance(kernel, TwoSided):
        if not (_supported(kernel.causal) and _supported(kernel.anticausal)):
            return None
        groups = [((name,), getattr(kernel, name)) for name in ("anticausal", "causal")]
    elif _supported(kernel):
        groups = [(("anticausal", "causal"), kernel)]
    else:
        return None
    if not any(not h.fixed and h.name.split("__")[-1] in ("scale", "decay") for h in kernel.hyperparameters):
        return None
    if theta is None:
        theta = pilot_estimate(data, workspace=workspace)
    values: dict[str, float] = {}
    for names, part in groups:
        parts = [(sides[nm][0], theta[sides[nm][1]]) for nm in names if np.any(sides[nm][1])]
        if not parts:
            continue
        c, r = _envelope(parts, _rate_bounds(part))
        if not c > 0:
            continue
        side = _side_values(part, c, r)
        if isinstance(kernel, TwoSided):
            values.update({f"{names[0]}__{k}": v for k, v in side.items()})
        else:
            values.update(side)
    if not values:
        return None
    return kernel.with_params(**values)
