"""A coupled two-axis stand-in with a non-minimum-phase transmission zero (``docs/twoaxis.md``).

Two axes, each driven by a velocity-mode drive (velocity command in mm/s, first-order
drive lag), each measured by its own encoder. Each encoder sees its own drive through a
compliant transmission (a first-order lag, ``direct_lag``) and the other drive at once,
scaled by ``cross_gain`` (a stiff cross member). Because the fast path to each output is
the *cross* path, ``det P(s)`` has a zero in the right half plane,
``s_z = (1/cross_gain - 1) / direct_lag``, although no entry of ``P`` has one: a
transmission zero, a pole of every entry of ``P^{-1}`` (and of ``T^{-1}``).

Each axis has a PD controller (decentralised, ``C = diag(C_0, C_1)``); plant and
controller are sampled at 1 kHz by zero-order hold, like the printer stand-in
(:mod:`ffid.cases.printer`). :func:`twoaxis_experiment` makes identification data for the
backward regression ``r = F(q) y + v`` with ``F ~ T^{-1}`` (``u = y`` of shape (N, 2),
``y = r_measured`` of shape (N, 2) in :func:`ffid.fit_fir`) and gives the true
coefficients on the window, for the coefficient fit of MIMO estimates.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from ffid.cases.case2 import Move, point_to_point
from ffid.feedforward.inversion import MIMOStableInverse, mimo_stable_inverse
from ffid.feedforward.loop import MIMOClosedLoop, mimo_closed_loop
from ffid.signals import fit_percent
from ffid.systems import MIMOSystem, mimo_system
from ffid.util.validation import ValidationError, as_nonneg_int, as_positive_float, as_rng, readonly

__all__ = [
    "TwoAxisParameters",
    "TwoAxisExperiment",
    "twoaxis_continuous_plant",
    "twoaxis_plant",
    "twoaxis_controller",
    "twoaxis_loop",
    "twoaxis_inverse",
    "twoaxis_tasks",
    "twoaxis_experiment",
    "mimo_coefficient_fit",
    "twoaxis_markdown",
    "TWOAXIS_NOISE_VARIANCE",
]

#: Variance of the white noise on each measured reference of :func:`twoaxis_experiment`
#: (mm^2): least squares on 2 x 201 taps per output from N = 1000 samples then reaches
#: about 66 % coefficient fit (``docs/twoaxis.md``).
TWOAXIS_NOISE_VARIANCE = 19.0


@dataclass(frozen=True)
class TwoAxisParameters:
    """Parameters of the two-axis stand-in (SI units, positions in mm).

    Attributes
    ----------
    drive_lag : float
        Time constant in s of each velocity-mode drive (command to carriage velocity).
    direct_lag : float
        Time constant in s of the compliant transmission from a carriage to its own encoder.
    cross_gain : float
        Part of the other carriage's position that each encoder sees at once (0 < g < 1).
    kp : float
        Proportional gain of each PD controller, 1/s (mm/s of command per mm of error).
    pd_zero_rad_s : float
        Zero of the PD controller, rad/s (``kd = kp / pd_zero_rad_s``).
    dt : float
        Sampling time in s (zero-order hold).
    """

    drive_lag: float = 0.5e-3
    direct_lag: float = 10e-3
    cross_gain: float = 0.4
    kp: float = 50.0
    pd_zero_rad_s: float = 100.0
    dt: float = 1e-3

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            object.__setattr__(self, name, as_positive_float(value, name))
        if not self.cross_gain < 1.0:
            raise ValidationError(f"cross_gain must be below 1 (the cross path is weaker than the direct one at DC); "
                                  f"got {self.cross_gain}")

    @property
    def transmission_zero_rad_s(self) -> float:
        """The continuous right-half-plane transmission zero ``(1/cross_gain - 1) / direct_lag``."""
        return (1.0 / self.cross_gain - 1.0) / self.direct_lag

    def to_dict(self) -> dict[str, float]:
        out = asdict(self)
        out["transmission_zero_rad_s"] = self.transmission_zero_rad_s
        return out


def twoaxis_continuous_plant(params: TwoAxisParameters | None = None) -> tuple[NDArray[np.float64], ...]:
    """``(A, B, C, D)`` of the continuous plant.

    States ``(q_0, v_0, q_1, v_1, l_0, l_1)``: carriage positions and velocities, and the
    lagged positions ``l_i`` that reach encoder ``i`` through its transmission:
    ``v_i' = (u_i - v_i) / drive_lag``, ``l_i' = (q_i - l_i) / direct_lag``,
    ``y_i = l_i + cross_gain q_j`` (``j`` the other axis).
    """
    p = TwoAxisParameters() if params is None else params
    a = np.zeros((6, 6))
    b = np.zeros((6, 2))
    c = np.zeros((2, 6))
    for i, (q, v, lag) in enumerate(((0, 1, 4), (2, 3, 5))):
        a[q, v] = 1.0
        a[v, v] = -1.0 / p.drive_lag
        b[v, i] = 1.0 / p.drive_lag
        a[lag, q] = 1.0 / p.direct_lag
        a[lag, lag] = -1.0 / p.direct_lag
        c[i, lag] = 1.0
    c[0, 2] = c[1, 0] = p.cross_gain
    return a, b, c, np.zeros((2, 2))


def twoaxis_plant(params: TwoAxisParameters | None = None) -> MIMOSystem:
    """The plant sampled by zero-order hold at ``dt``: 2 x 2, order 6."""
    p = TwoAxisParameters() if params is None else params
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete(twoaxis_continuous_plant(p), p.dt, method="zoh")
    return mimo_system(ad, bd, cd, dd, dt=p.dt)


def twoaxis_controller(params: TwoAxisParameters | None = None) -> MIMOSystem:
    """``diag(C, C)`` with the discrete PD ``C(z) = kp + kd (1 - z^-1) / dt``, ``kd = kp / pd_zero_rad_s``."""
    p = TwoAxisParameters() if params is None else params
    a = p.kp / p.pd_zero_rad_s / p.dt
    pd = (np.array([p.kp + a, -a]), np.array([1.0, 0.0]))
    return MIMOSystem.diagonal([pd, pd], dt=p.dt)


def twoaxis_loop(params: TwoAxisParameters | None = None) -> MIMOClosedLoop:
    """The closed loop (``T = (I + PC)^-1 PC``, ``S``, ``PS``) of the stand-in."""
    return mimo_closed_loop(twoaxis_plant(params), twoaxis_controller(params))


def twoaxis_inverse(params: TwoAxisParameters | None = None, *, n_ac: int = 100, n_c: int = 100) -> MIMOStableInverse:
    """The exact stable inverse ``T^{-1}`` on the lags ``-n_ac..n_c`` (coefficients (2, 2, n_theta))."""
    return mimo_stable_inverse(twoaxis_loop(params).T, n_ac=n_ac, n_c=n_c)


def twoaxis_tasks(params: TwoAxisParameters | None = None) -> dict[str, NDArray[np.float64]]:
    """Two tracking tasks, smooth references of shape (N, 2) (fourth-order moves per axis, mm).

    ``"estimation task"``: 1500 samples, axis 0 out 10 mm and back, axis 1 out 6 mm and back,
    overlapping in time. ``"second task"``: 1200 samples, shorter and faster moves, the axes
    moving in opposite directions at the same time.
    """
    p = TwoAxisParameters() if params is None else params
    first = np.column_stack([
        point_to_point(1500, (Move(0.2, 0.3, 10.0), Move(0.8, 0.3, -10.0)), dt=p.dt),
        point_to_point(1500, (Move(0.35, 0.25, 6.0), Move(0.9, 0.25, -6.0)), dt=p.dt),
    ])
    second = np.column_stack([
        point_to_point(1200, (Move(0.2, 0.15, 4.0), Move(0.6, 0.15, -4.0)), dt=p.dt),
        point_to_point(1200, (Move(0.2, 0.15, -5.0), Move(0.6, 0.15, 5.0)), dt=p.dt),
    ])
    return {"estimation task": first, "second task": second}


@dataclass(frozen=True)
class TwoAxisExperiment:
    """Identification data of the two-axis stand-in and the true inverse on the window.

    Attributes
    ----------
    r : ndarray, shape (N, 2)
        The closed-loop excitation (reference of each axis).
    r_measured : ndarray, shape (N, 2)
        ``r`` with white noise of variance `noise_variance` per axis: the regression target.
    y : ndarray, shape (N, 2)
        The measured output (white, unit variance): the regressor.
    theta : ndarray, shape (2, 2, n_ac + n_c + 1)
        ``T^{-1}`` on the lags ``-n_ac..n_c`` (entry ``[i, j]`` from output ``j`` of the
        loop to reference ``i``): what ``fit_fir(y, r_measured, n_ac=, n_c=)`` estimates.
    lags : ndarray of int
    noise_variance : float
    """

    r: NDArray[np.float64]
    r_measured: NDArray[np.float64]
    y: NDArray[np.float64]
    theta: NDArray[np.float64]
    lags: NDArray[np.int64]
    noise_variance: float

    @property
    def n_ac(self) -> int:
        return int(-self.lags[0])

    @property
    def n_c(self) -> int:
        return int(self.lags[-1])

    def coefficient_fit(self, coef: Any) -> float | None:
        """:func:`mimo_coefficient_fit` of an estimate (coefficients (2, 2, n_theta) or an object with ``coef``)."""
        return mimo_coefficient_fit(self.theta, getattr(coef, "coef", coef))


def twoaxis_experiment(
    rng: np.random.Generator | int | None = 0,
    *,
    params: TwoAxisParameters | None = None,
    n_samples: int = 1000,
    n_ac: int = 100,
    n_c: int = 100,
    noise_variance: float = TWOAXIS_NOISE_VARIANCE,
    sim_half_length: int = 2000,
) -> TwoAxisExperiment:
    """One closed-loop identification experiment on the stand-in (the Case I recipe, two axes).

    Parameters
    ----------
    rng : Generator, int or None
        Seed or generator (default 0).
    params : TwoAxisParameters, optional
    n_samples : int
        ``N`` (default 1000).
    n_ac, n_c : int
        The window of the true coefficients (default 100 and 100: 201 taps per pair).
    noise_variance : float
        Of the white noise on each measured reference (default :data:`TWOAXIS_NOISE_VARIANCE`).
    sim_half_length : int
        Half-length of the two-sided response of ``T^{-1}`` used to simulate.

    Returns
    -------
    TwoAxisExperiment

    Notes
    -----
    The excitation is chosen so that the loop's output is white: ``y`` is drawn white
    (unit variance per axis, zero outside ``t = 0..N-1``) and ``r = T^{-1}(q) y`` with the
    bounded two-sided inverse on ``-sim_half_length..sim_half_length`` lags (its tails
    beyond are below 1e-100), so that running the loop on ``r`` gives ``y`` back. The
    measured reference is ``r + w`` (the paper's noise setting, ``noise="reference"``):
    the backward regression has noise only in its target. As in Case I the zero-edge
    regression on the window is exact up to the truncation of ``T^{-1}`` to it.
    """
    p = TwoAxisParameters() if params is None else params
    n = as_nonneg_int(n_samples, "n_samples")
    if n < 1:
        raise ValidationError(f"n_samples must be at least 1; got {n}")
    half = as_nonneg_int(sim_half_length, "sim_half_length")
    s2 = float(noise_variance)
    if not np.isfinite(s2) or s2 < 0:
        raise ValidationError(f"noise_variance must be a finite number >= 0; got {noise_variance!r}")
    gen = as_rng(rng)
    t_loop = twoaxis_loop(p).T
    long = mimo_stable_inverse(t_loop, n_ac=half, n_c=half).coef
    y = gen.standard_normal((n, 2))
    r = np.zeros((n, 2))
    for i in range(2):
        for j in range(2):
            r[:, i] += np.convolve(y[:, j], long[i, j])[half:half + n]
    r_meas = r + np.sqrt(s2) * gen.standard_normal((n, 2))
    theta = mimo_stable_inverse(t_loop, n_ac=n_ac, n_c=n_c)
    return TwoAxisExperiment(r=readonly(r), r_measured=readonly(r_meas), y=readonly(y), theta=theta.coef,
                             lags=theta.lags, noise_variance=s2)


def mimo_coefficient_fit(theta: Any, estimate: Any) -> float | None:
    """``100 (1 - ||theta_hat - theta|| / ||theta||)`` over all pairs stacked (Frobenius norms).

    Both of shape ``(p, m, n_theta)``: :func:`ffid.signals.fit_percent` with ``centred=False``
    on the stacked coefficients (the SISO Case I measure, all pairs at once).
    """
    ref = np.asarray(theta, dtype=float)
    est = np.asarray(estimate, dtype=float)
    if ref.ndim != 3 or ref.shape != est.shape:
        raise ValidationError(f"theta and estimate must both have shape (p, m, n_theta); got {ref.shape} and {est.shape}")
    return fit_percent(ref.ravel(), est.ravel(), centred=False)


def _fmt(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}i"


def twoaxis_markdown(params: TwoAxisParameters | None = None) -> str:
    """The tables of ``docs/twoaxis.md``: zeros of the plant, poles of the loop and of ``T^{-1}``."""
    p = TwoAxisParameters() if params is None else params
    plant = twoaxis_plant(p)
    loop = twoaxis_loop(p)
    inv = twoaxis_inverse(p)
    cont = mimo_system(*twoaxis_continuous_plant(p))
    lines = ["| | values |", "|---|---|"]
    lines.append("| continuous transmission zeros [rad/s] | " + ", ".join(_fmt(z) for z in cont.transmission_zeros()) + " |")
    lines.append("| discrete transmission zeros of P | " + ", ".join(_fmt(z) for z in plant.transmission_zeros()) + " |")
    poles = sorted(loop.poles, key=lambda z: (abs(z), z.imag))
    lines.append("| poles of the closed loop | " + ", ".join(_fmt(z) for z in poles if z.imag >= -1e-12) + " |")
    ip = sorted(inv.poles[np.abs(inv.poles) > 1e-8], key=abs)
    lines.append("| poles of T^-1 (outside: anti-causal) | " + ", ".join(_fmt(z) for z in ip) + " |")
    lines.append(f"| preview of T^-1 (relative degree per output) | {', '.join(str(d) for d in inv.preview)} |")
    norms = np.linalg.norm(inv.coef, axis=2)
    lines.append("| norm of the taps of T^-1 per entry [[00, 01], [10, 11]] | "
                 f"[[{norms[0, 0]:.4g}, {norms[0, 1]:.4g}], [{norms[1, 0]:.4g}, {norms[1, 1]:.4g}]] |")
    lines.append(f"| energy of T^-1 outside -100..100 (relative) | {inv.omitted_energy:.2g} |")
    return "\n".join(lines) + "\n"
