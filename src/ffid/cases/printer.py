"""A printer-like benchmark system standing in for the paper's industrial printer.

The paper's Case II uses a 10th-order model of the closed loop ``T`` of an
Oce Arizona flatbed printer, with three zeros outside the unit circle and an
impulse response that starts in the negative direction; the model is not
public (paper note 10). This module builds a stand-in with those properties
from a physical description, written out in ``docs/printer.md``:

* a gantry: two X-carriages (left, right) joined by a beam through compliant
  joints; the beam translates and yaws, its yaw restrained by a torsional
  stiffness; the left motor drives, the right encoder measures
  (non-collocated: the modal signs alternate);
* a rigid-body mode and three lightly damped flexible modes (about 53, 144
  and 210 Hz; ``docs/printer.md`` tabulates them);
* a PD controller with a second-order low-pass, sampled with the plant at
  1 kHz by zero-order hold.

``T = PC/(1+PC)`` is 10th order with relative degree 2, unit DC gain (the
rigid-body double integrator), exactly three zeros outside the unit circle
(one from the continuous right-half-plane zero that the yaw coupling causes,
two sampling zeros) and an impulse response that first moves negative.

The plant is discretised mode by mode: the rigid-body mode is decoupled
exactly from the joint dampers (they act on relative motions only), so
``P(s) = c_0 / s^2 + P_flex(s)`` and its ZOH equivalent has an exact double
pole at ``z = 1``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

from ffid.util.validation import as_positive_float
from ffid.feedforward.loop import ClosedLoop, closed_loop
from ffid.systems import c2d_zoh

__all__ = [
    "PrinterParameters",
    "printer_mechanics",
    "printer_plant",
    "printer_controller",
    "printer_loop",
    "printer_modes",
    "printer_markdown",
]

TF = tuple[NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class PrinterParameters:
    """Physical parameters of the printer-like gantry and its controller (SI units).

    Mechanics (``docs/printer.md``): masses in kg, lengths in m, stiffnesses
    in N/m (N m/rad for yaw), damping in N s/m (N m s/rad). The input is the
    left motor force in N, the output the right carriage position in mm.
    Controller: PD with a second-order low-pass, crossover `crossover_hz` of
    the rigid-body loop.
    """

    m_left: float = 8.0
    m_right: float = 8.0
    m_beam: float = 25.0
    beam_length: float = 2.5
    k_joint: float = 4.0e6
    c_joint: float = 200.0
    k_yaw: float = 5.0e6
    c_yaw: float = 600.0
    output_scale: float = 1.0e3          # m -> mm
    crossover_hz: float = 6.0
    pd_zero_hz: float = 3.0
    lowpass_hz: float = 36.0
    lowpass_damping: float = 0.7
    dt: float = 1.0e-3

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            object.__setattr__(self, name, as_positive_float(value, name))

    @property
    def total_mass(self) -> float:
        return self.m_left + self.m_right + self.m_beam

    @property
    def beam_inertia(self) -> float:
        """Yaw inertia of a uniform beam, ``m L^2 / 12``."""
        return self.m_beam * self.beam_length**2 / 12.0

    @property
    def controller_gain(self) -> float:
        """``kp`` in N/mm: the rigid-body loop ``kp C0(s) / (M s^2)`` crosses 0 dB at `crossover_hz`."""
        wc = 2 * np.pi * self.crossover_hz
        return self.total_mass * wc**2 / abs(self._shape(1j * wc)) / self.output_scale

    def _shape(self, s: complex) -> complex:
        wd = 2 * np.pi * self.pd_zero_hz
        wl = 2 * np.pi * self.lowpass_hz
        return (1 + s / wd) * wl**2 / (s**2 + 2 * self.lowpass_damping * wl * s + wl**2)

    def to_dict(self) -> dict[str, float]:
        out = asdict(self)
        out["beam_inertia"] = self.beam_inertia
        out["controller_gain"] = self.controller_gain
        return out


def printer_mechanics(
    params: PrinterParameters | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mass, damping and stiffness matrices, input and output vectors.

    Degrees of freedom ``q = (x_L, x_B, theta, x_R)``: left carriage, beam
    centre, beam yaw, right carriage. The joints connect ``x_L`` to the beam's
    left end ``x_B - a theta`` and ``x_R`` to its right end ``x_B + a theta``
    (``a`` half the beam length); the yaw spring acts on ``theta``.

    Returns
    -------
    M, D, K : ndarray, shape (4, 4)
    b : ndarray, shape (4,)
        Force input (left carriage).
    c : ndarray, shape (4,)
        Output (right carriage, in mm).
    """
    p = PrinterParameters() if params is None else params
    a = p.beam_length / 2
    m = np.diag([p.m_left, p.m_beam, p.beam_inertia, p.m_right])
    g_l = np.array([1.0, -1.0, a, 0.0])      # x_L - (x_B - a theta)
    g_r = np.array([0.0, -1.0, -a, 1.0])     # x_R - (x_B + a theta)
    g_y = np.array([0.0, 0.0, 1.0, 0.0])
    k = p.k_joint * (np.outer(g_l, g_l) + np.outer(g_r, g_r)) + p.k_yaw * np.outer(g_y, g_y)
    d = p.c_joint * (np.outer(g_l, g_l) + np.outer(g_r, g_r)) + p.c_yaw * np.outer(g_y, g_y)
    b = np.array([1.0, 0.0, 0.0, 0.0])
    c = np.array([0.0, 0.0, 0.0, p.output_scale])
    return m, d, k, b, c


def _modal(params: PrinterParameters) -> dict[str, Any]:
    m, d, k, b, c = printer_mechanics(params)
    w2, phi = scipy.linalg.eigh(k, m)            # M-orthonormal: phi^T M phi = I
    order = np.argsort(w2)
    w2, phi = w2[order], phi[:, order]
    rigid = np.ones(4)
    rigid[2] = 0.0
    phi0 = rigid / np.sqrt(rigid @ m @ rigid)     # the exact rigid-body mode
    flex = phi[:, 1:]
    # Remove any numerical rigid-body component from the flexible modes.
    flex = flex - np.outer(phi0, phi0 @ m @ flex)
    return {
        "omega": np.sqrt(np.clip(w2[1:], 0, None)),
        "phi0": phi0,
        "flex": flex,
        "c0": float((c @ phi0) * (phi0 @ b)),
        "damping": flex.T @ d @ flex,
        "b_modal": flex.T @ b,
        "c_modal": c @ flex,
    }


def printer_modes(params: PrinterParameters | None = None) -> list[dict[str, float]]:
    """Flexible modes: frequency (Hz), damping ratio and modal coefficient ``phi_R phi_L``.

    The frequencies and damping ratios are those of the damped system
    (eigenvalues of the continuous state matrix); the coefficient is that of
    the undamped mode shape, in mm/N/s^2 (the rigid body has ``1/M``).
    """
    p = PrinterParameters() if params is None else params
    md = _modal(p)
    a_f, _, _ = _flex_state_space(md)
    lam = np.linalg.eigvals(a_f)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    coef = md["c_modal"] * md["b_modal"]
    out = [{"frequency_hz": 0.0, "damping_ratio": 0.0, "modal_coefficient": md["c0"]}]
    for li, ci in zip(lam, coef):
        out.append({
            "frequency_hz": float(abs(li) / (2 * np.pi)),
            "damping_ratio": float(-li.real / abs(li)),
            "modal_coefficient": float(ci),
        })
    return out


def _flex_state_space(md: dict[str, Any]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    n = md["omega"].size
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.diag(md["omega"] ** 2)
    a[n:, n:] = -md["damping"]
    b = np.concatenate([np.zeros(n), md["b_modal"]])[:, None]
    c = np.concatenate([md["c_modal"], np.zeros(n)])[None, :]
    return a, b, c


def printer_plant(params: PrinterParameters | None = None) -> TF:
    """Discrete plant ``P: F_L [N] -> x_R [mm]`` by zero-order hold, (num, den) in z.

    ``P(z) = c_0 dt^2 (z + 1) / (2 (z - 1)^2) + P_flex(z)``: the rigid-body
    term in closed form, the flexible modes (6 states, coupled by the joint
    dampers) by the matrix exponential. Order 8, relative degree 1.
    """
    p = PrinterParameters() if params is None else params
    md = _modal(p)
    a, b, c = _flex_state_space(md)
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((a, b, c, np.zeros((1, 1))), p.dt, method="zoh")
    num_f, den_f = scipy.signal.ss2tf(ad, bd, cd, dd)
    num_f = np.trim_zeros(np.real(num_f[0]), "f")
    den_f = np.real(den_f)
    double = np.array([1.0, -2.0, 1.0])
    rigid_num = md["c0"] * p.dt**2 / 2 * np.array([1.0, 1.0])
    num = np.polyadd(np.polymul(rigid_num, den_f), np.polymul(num_f, double))
    den = np.polymul(double, den_f)
    return num, den


def printer_controller(params: PrinterParameters | None = None) -> TF:
    """Discrete controller ``C`` (N/mm): PD with a second-order low-pass, ZOH at `dt`.

    ``C(s) = kp (1 + s/w_d) w_l^2 / (s^2 + 2 zeta_l w_l s + w_l^2)``. The ZOH
    equivalent keeps the controller strictly proper (a Tustin map of a
    strictly proper filter would add a zero at ``z = -1``).
    """
    p = PrinterParameters() if params is None else params
    wd = 2 * np.pi * p.pd_zero_hz
    wl = 2 * np.pi * p.lowpass_hz
    num = p.controller_gain * wl**2 * np.array([1 / wd, 1.0])
    den = np.array([1.0, 2 * p.lowpass_damping * wl, wl**2])
    return c2d_zoh(num, den, p.dt)


def printer_loop(params: PrinterParameters | None = None) -> ClosedLoop:
    """The closed loop of the printer stand-in (``T``, ``S``, ``P``, ``C``).

    ``T`` is 10th order, relative degree 2, unit DC gain, with three zeros
    outside the unit circle (see ``docs/printer.md`` for the table).
    """
    return closed_loop(printer_plant(params), printer_controller(params))


def _fmt_c(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}i"


def printer_markdown(params: PrinterParameters | None = None) -> str:
    """Tables of the modes and of the poles and zeros of ``T`` (as in ``docs/printer.md``)."""
    p = PrinterParameters() if params is None else params
    loop = printer_loop(p)
    lines = ["| mode | frequency [Hz] | damping ratio | modal coefficient phi_R phi_L [mm/(N s^2)] |",
             "|---|---:|---:|---:|"]
    for i, m in enumerate(printer_modes(p)):
        name = "rigid body" if i == 0 else f"flexible {i}"
        lines.append(f"| {name} | {m['frequency_hz']:.1f} | {m['damping_ratio']:.4f} | "
                     f"{m['modal_coefficient']:.5g} |")
    lines += ["", "| | location | abs | frequency [Hz] | damping ratio |", "|---|---|---:|---:|---:|"]

    def row(kind: str, z: complex) -> str:
        s = np.log(complex(z)) / p.dt if z != 0 else complex(-np.inf)
        f = abs(s) / (2 * np.pi) if np.isfinite(s) else float("nan")
        zeta = -s.real / abs(s) if np.isfinite(s) and abs(s) > 0 else float("nan")
        return f"| {kind} | {_fmt_c(z)} | {abs(z):.6g} | {f:.4g} | {zeta:.4g} |"

    def upper(values: NDArray[np.complex128]) -> list[complex]:
        vals = [complex(v) for v in values if v.imag >= -1e-12]
        return sorted(vals, key=lambda v: (abs(v), v.imag))

    for z in upper(loop.poles):
        lines.append(row("pole" + (" pair" if abs(z.imag) > 1e-12 else ""), z))
    for z in upper(loop.zeros):
        kind = "zero" + (" pair" if abs(z.imag) > 1e-12 else "") + (" (outside)" if abs(z) > 1 else "")
        lines.append(row(kind, z))
    lines.append("")
    lines.append(f"Order {loop.order}, relative degree {loop.relative_degree}, "
                 f"DC gain {loop.dc_gain:.9f}, zeros outside the unit circle: "
                 f"{int(np.sum(np.abs(loop.zeros) > 1))}. Frequency and damping of a discrete root z "
                 "are those of s = log(z)/dt (for a negative real z, log z has imaginary part pi: at or above the Nyquist frequency).")
    return "\n".join(lines) + "\n"
