"""Model-based inversion: the exact stable (bounded, non-causal) inverse and ZPETC.

These are the model-based references an estimated feedforward filter is
compared against (paper section III-B; Case II, section VI-B).

* :func:`stable_inverse` -- the bounded two-sided impulse response of ``T^{-1}``
  for a rational ``T = num/den`` with zeros on both sides of the unit circle
  (paper eq. 1): zeros of ``T`` inside the unit circle expand causally, zeros
  outside anti-causally, and the improper part (relative degree ``d`` of ``T``)
  gives ``d`` preview taps (``docs/paper-notes.md``, "Conventions"). Applied to
  ``T`` it gives a unit impulse up to the truncation of its tails.
* :func:`zpetc` -- Tomizuka's zero-phase-error tracking controller (1987): the
  poles and the acceptable (minimum-phase) zeros of ``T`` are cancelled; each
  unacceptable zero is replaced by its reflected counterpart, so that
  ``T F = Bu(z) Bu(1/z) / Bu(1)^2`` is real, non-negative and equal to one at
  DC.

Both are returned as non-causal FIR filters on a lag window ``-n_ac..n_c``
(``docs/conventions.md``), either given or chosen from a tolerance on the
relative energy of the omitted tails, and can be applied with
:func:`ffid.signals.apply_fir`.

* :func:`mimo_stable_inverse` -- the same for a square MIMO system (``m`` inputs and
  outputs) given in state space: the poles of ``P^{-1}`` are the transmission zeros of
  ``P``, split into a causal (inside) and an anti-causal (outside) part shared by all
  entries; or from the frequency response, inverted frequency by frequency
  (:func:`inverse_fir_from_frf`). Coefficients ``(m, m, n_theta)``.

Transfer functions are ``(num, den)`` in descending powers of ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.interop import as_discrete_tf
from ffid.regression.window import NonCausalFIR
from ffid.systems import MIMOSystem, as_mimo_system, as_transfer_function, two_sided_impulse_response
from ffid.util.validation import (
    ValidationError,
    as_choice,
    as_nonneg_int,
    as_positive_float,
    check_roots_off_circle,
    pole_pairs,
    readonly,
)

_ZERO_ON_CIRCLE = "T^-1 would have a pole there"

__all__ = ["StableInverse", "ZPETC", "stable_inverse", "zpetc", "relative_degree", "MIMOStableInverse",
           "mimo_stable_inverse", "inverse_fir_from_frf"]

#: Longest one-sided window tried when the window is chosen from a tolerance.
MAX_HALF_LENGTH = 1 << 18
_START_HALF_LENGTH = 64


# ----------------------------------------------------------------- helpers


def _as_tf(num: Any, den: ArrayLike | None, dt: float | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A transfer function to invert: neither part may be all zero.

    ``(num, den)``, or ``den`` left out and `num` a scipy.signal dlti or
    python-control system (:func:`ffid.interop.as_discrete_tf`).
    """
    if den is not None:
        return as_transfer_function(num, den, zero_num=False)
    if isinstance(num, (tuple, list, np.ndarray)) or np.isscalar(num):
        raise ValidationError(
            "den must be given with a numerator array; leave it out only when the first argument is a "
            f"scipy.signal dlti or a python-control system; got den=None with a {type(num).__name__}"
        )
    return as_discrete_tf(num, name="T", dt=dt, zero_num=False)


def relative_degree(num: Any, den: ArrayLike | None = None) -> int:
    """``deg den - deg num`` of ``T = num/den`` (leading zeros ignored); `num` may be a system."""
    n, d = _as_tf(num, den)
    return int(d.size - n.size)


def _tail_window(h: NDArray[np.float64], half: int, tol: float) -> tuple[int, int, float]:
    """Smallest (n_ac, n_c) whose omitted energy per side is <= tol/2 of the total.

    `h` holds the taps on ``-half..half``; returns the window and the relative
    energy it omits (of `h`).
    """
    e = h * h
    total = float(e.sum())
    if total == 0.0:
        return 0, 0, 0.0
    anti = e[:half][::-1]          # lags -1, -2, ..., -half
    caus = e[half + 1:]            # lags 1, 2, ..., half
    # omitted energy when keeping lags down to -n: sum of anti[n:]
    anti_tail = np.concatenate([np.cumsum(anti[::-1])[::-1], [0.0]])
    caus_tail = np.concatenate([np.cumsum(caus[::-1])[::-1], [0.0]])
    limit = 0.5 * tol * total
    n_ac = int(np.argmax(anti_tail <= limit))
    n_c = int(np.argmax(caus_tail <= limit))
    return n_ac, n_c, float((anti_tail[n_ac] + caus_tail[n_c]) / total)


def _windowed(
    taps: Callable[[int, int], NDArray[np.float64]],
    n_ac: int | None,
    n_c: int | None,
    tol: float,
    min_ac: int,
) -> tuple[NDArray[np.float64], int, int, float]:
    """Taps on a given window, or on the smallest window meeting `tol`.

    Returns ``(coef, n_ac, n_c, omitted)`` where `omitted` is the relative
    energy outside the window (estimated on a window long enough that its
    own outer half holds less than ``tol * 1e-3`` of the energy).
    """
    if (n_ac is None) != (n_c is None):
        raise ValidationError(
            "n_ac and n_c must be given together (or both left out to choose the window "
            f"from tol); got n_ac={n_ac!r}, n_c={n_c!r}"
        )
    half = _START_HALF_LENGTH
    if n_ac is not None and n_c is not None:
        n_ac = as_nonneg_int(n_ac, "n_ac")
        n_c = as_nonneg_int(n_c, "n_c")
        half = max(half, n_ac, n_c)
    while True:
        h = taps(2 * half, 2 * half)
        e = h * h
        total = float(e.sum())
        outer = float(e[: half].sum() + e[3 * half + 1:].sum())
        if total == 0.0 or outer <= 1e-3 * tol * total:
            break
        if 2 * half > MAX_HALF_LENGTH:
            raise ValidationError(
                f"the inverse does not decay to tol={tol:g} (relative tail energy) within "
                f"{MAX_HALF_LENGTH} lags on either side; its poles are too close to the unit "
                "circle. Give n_ac and n_c explicitly, or a larger tol"
            )
        half *= 2
    centre = 2 * half
    if n_ac is None or n_c is None:
        n_ac, n_c, _ = _tail_window(h, centre, tol)
        n_ac = max(n_ac, min_ac)
    # Omitted energy summed from the tails themselves (a difference of totals
    # would lose everything below the rounding of the total).
    lo = max(centre - n_ac, 0)
    hi = min(centre + n_c + 1, e.size)
    omitted = float((e[:lo].sum() + e[hi:].sum()) / total) if total > 0 else 0.0
    return taps(n_ac, n_c), n_ac, n_c, omitted


# ---------------------------------------------------------- stable inverse


@dataclass(frozen=True)
class StableInverse(NonCausalFIR):
    """The bounded two-sided inverse ``T^{-1}`` of a rational model, on a lag window.

    Attributes
    ----------
    lags : ndarray of int
        ``-n_ac..n_c``.
    coef : ndarray
        Taps of ``T^{-1}`` (paper eq. 1, ``theta^0_k``) on the window.
    num, den : ndarray
        ``T^{-1} = num/den`` (the denominator and numerator of ``T``).
    omitted_energy : float
        Energy of the taps outside the window relative to the total.
    relative_degree : int
        Of ``T``; ``T^{-1}`` has that many preview taps from its improper part.
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    omitted_energy: float
    relative_degree: int

    @property
    def anticausal_poles(self) -> NDArray[np.complex128]:
        """Poles of ``T^{-1}`` outside the unit circle (non-minimum-phase zeros of ``T``)."""
        p = np.roots(self.den)
        return p[np.abs(p) > 1]

    @property
    def causal_poles(self) -> NDArray[np.complex128]:
        """Poles of ``T^{-1}`` inside the unit circle (minimum-phase zeros of ``T``)."""
        p = np.roots(self.den)
        return p[np.abs(p) < 1]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "stable_inverse",
            "lags": self.lags.tolist(),
            "coef": self.coef.tolist(),
            "num": self.num.tolist(),
            "den": self.den.tolist(),
            "omitted_energy": self.omitted_energy,
            "relative_degree": self.relative_degree,
        }


def stable_inverse(
    num: Any,
    den: ArrayLike | None = None,
    *,
    n_ac: int | None = None,
    n_c: int | None = None,
    tol: float = 1e-20,
    dt: float | None = None,
) -> StableInverse:
    """Exact stable inversion: the bounded non-causal impulse response of ``T^{-1}``.

    Parameters
    ----------
    num, den : array_like
        ``T(z) = num(z)/den(z)`` in descending powers of ``z``. ``num`` must
        have no root on the unit circle; roots on both sides are allowed.
        Or ``T`` itself as `num`, without `den`: a discrete scipy.signal dlti or
        python-control system (docs/interop.md).
    n_ac, n_c : int, optional
        The lag window. Both left out: the smallest window whose omitted tail
        energy is at most ``tol`` relative to the total (``tol/2`` per side),
        and never fewer preview lags than the relative degree of ``T``.
    tol : float
        Relative energy of the omitted tails when the window is chosen
        (default ``1e-20``: tap errors around ``1e-10`` of the largest tap).
        The energy is dominated by the largest taps: when those are large
        preview taps (fast sampling, sampling zeros far outside the circle) a
        slow low-frequency tail may still be ``sqrt(tol) ||h||`` in amplitude;
        give a smaller `tol` or the window.
    dt : float, optional
        Sampling time in seconds: a system given as `num` must have this one.

    Returns
    -------
    StableInverse

    Notes
    -----
    ``T^{-1} = den/num`` expanded in the annulus that contains the unit circle
    (paper eq. 1, section III-B) by
    :func:`ffid.systems.two_sided_impulse_response`: zeros of ``T`` inside the
    unit circle give causal terms, zeros outside give anti-causal ones, and
    the polynomial part of the improper ``den/num`` gives the direct term and
    ``d`` preview taps, ``d`` the relative degree of ``T``.

    Examples
    --------
    >>> inv = stable_inverse([1.0, -2.0], [1.0, 0.0], n_ac=3, n_c=0)   # T = 1 - 2 z^-1
    >>> inv.coef.tolist()                                                 # -(1/2)^k z^k
    [-0.0625, -0.125, -0.25, -0.5]
    """
    num, den = _as_tf(num, den, dt)
    tol = as_positive_float(tol, "tol")
    check_roots_off_circle(np.roots(num) if num.size > 1 else np.zeros(0, complex), "num", why=_ZERO_ON_CIRCLE)
    d = int(den.size - num.size)

    def taps(a: int, c: int) -> NDArray[np.float64]:
        return two_sided_impulse_response(den, num, n_ac=a, n_c=c)

    coef, n_ac_, n_c_, omitted = _windowed(taps, n_ac, n_c, tol, max(d, 0))
    return StableInverse(
        lags=readonly(np.arange(-n_ac_, n_c_ + 1, dtype=np.int64)),
        coef=readonly(coef),
        num=readonly(den / num[0]),
        den=readonly(num / num[0]),
        omitted_energy=omitted,
        relative_degree=d,
    )


# ------------------------------------------------------------------- ZPETC


@dataclass(frozen=True)
class ZPETC(NonCausalFIR):
    """Tomizuka's zero-phase-error tracking controller for a model ``T``, on a lag window.

    Attributes
    ----------
    lags, coef : ndarray
        Taps on ``-n_ac..n_c``.
    num, den : ndarray
        The rational ``F = num/den`` (descending powers of ``z``).
    unacceptable_zeros : ndarray of complex
        Zeros of ``T`` that are not cancelled (``|z| >= radius``).
    omitted_energy : float
        Energy of the taps outside the window relative to the total.
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    unacceptable_zeros: NDArray[np.complex128]
    omitted_energy: float

    @property
    def preview(self) -> int:
        """Number of preview taps of the exact filter: ``d + (number of unacceptable zeros)``."""
        return int(self.num.size - self.den.size)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "zpetc",
            "lags": self.lags.tolist(),
            "coef": self.coef.tolist(),
            "num": self.num.tolist(),
            "den": self.den.tolist(),
            "unacceptable_zeros": pole_pairs(self.unacceptable_zeros),
            "omitted_energy": self.omitted_energy,
        }


def zpetc(
    num: Any,
    den: ArrayLike | None = None,
    *,
    n_ac: int | None = None,
    n_c: int | None = None,
    tol: float = 1e-20,
    radius: float = 1.0,
    dt: float | None = None,
) -> ZPETC:
    """Zero-phase-error tracking controller (Tomizuka 1987) as a non-causal FIR.

    Parameters
    ----------
    num, den : array_like
        ``T(z) = num(z)/den(z)`` in descending powers of ``z``, with no zero
        on the unit circle. Or ``T`` itself as `num`, without `den`: a
        discrete scipy.signal dlti or python-control system (docs/interop.md).
    n_ac, n_c : int, optional
        Lag window (give the same as for :func:`stable_inverse` to compare
        with the same preview); both left out: chosen from `tol` as there.
    tol : float
        Relative omitted tail energy when the window is chosen.
    radius : float
        Zeros with ``|z| >= radius`` are unacceptable (not cancelled). The
        default 1 treats exactly the non-minimum-phase zeros so; a value
        below one also keeps poorly damped zeros close to the circle.
    dt : float, optional
        Sampling time in seconds: a system given as `num` must have this one.

    Returns
    -------
    ZPETC

    Notes
    -----
    Write ``T(z) = K Ba(z) Bu(z) / A(z)`` with monic ``A`` (poles), ``Ba``
    (acceptable zeros, cancelled) and ``Bu = prod_i (z - z_i)`` (the ``mu``
    unacceptable zeros). In Tomizuka's notation ``T = z^-d B_a(z^-1)
    B_u(z^-1)/A(z^-1)`` and ``F = z^d A(z^-1) B_u(z) / (B_a(z^-1) B_u(1)^2)``;
    in descending powers of ``z``,

    ``F(z) = A(z) Bu*(z) / (K Ba(z) z^mu Bu(1)^2)``, ``Bu*(z) = prod_i (1 - z_i z)``,

    so that ``T F = Bu(z) Bu(1/z) / Bu(1)^2``, which on the unit circle is
    ``|Bu(e^{iw})|^2 / Bu(1)^2``: real, non-negative, one at ``w = 0``. Its
    taps are those of the causal-plus-preview ``A/(K Ba)`` convolved with the
    causal FIR ``Bu*(z) z^-mu / Bu(1)^2`` (lags ``0..mu``); the filter has
    ``d + mu`` preview taps.
    """
    num, den = _as_tf(num, den, dt)
    tol = as_positive_float(tol, "tol")
    radius = as_positive_float(radius, "radius")
    zeros = np.roots(num) if num.size > 1 else np.zeros(0, complex)
    check_roots_off_circle(zeros, "num", why=_ZERO_ON_CIRCLE)
    bad = np.abs(zeros) >= radius
    zu = zeros[bad]
    k = num[0] / den[0]
    a = den / den[0]
    bu = np.real(np.poly(zu)) if zu.size else np.ones(1)
    # Ba by deflating num (not from its computed roots), so that K Ba Bu reproduces
    # num to rounding and T F cancels the poles and acceptable zeros exactly.
    ba, _ = np.polydiv(num / num[0], bu)
    bu_at_1 = float(np.real(np.prod(1.0 - zu))) if zu.size else 1.0
    mu = int(zu.size)
    # Bu*(z) = prod (1 - z_i z) = prod(-z_i) * prod (z - 1/z_i), descending powers of z.
    bu_star = (np.real(np.prod(-zu)) * np.real(np.poly(1.0 / zu))) if mu else np.ones(1)
    q = bu_star[::-1] / bu_at_1**2     # coefficient of z^j at index j -> lag mu - j
    q_lags = mu - np.arange(mu + 1)    # lags of q's entries
    q_by_lag = np.zeros(mu + 1)
    q_by_lag[q_lags] = q               # q_by_lag[l] multiplies z^-l, l = 0..mu
    ba = np.asarray(ba, dtype=np.float64)
    d_total = int(a.size - ba.size)    # preview of A/(K Ba) = d + mu

    def taps(n_a: int, n_cc: int) -> NDArray[np.float64]:
        g = two_sided_impulse_response(a, k * ba, n_ac=n_a + mu, n_c=n_cc)
        full = np.convolve(g, q_by_lag)          # lags -(n_a + mu) .. n_cc + mu
        return full[mu: mu + n_a + n_cc + 1]     # lags -n_a .. n_cc

    coef, n_ac_, n_c_, omitted = _windowed(taps, n_ac, n_c, tol, max(d_total, 0))
    num_f = np.real(np.polymul(a, bu_star))
    den_f = k * bu_at_1**2 * np.polymul(ba, np.concatenate([[1.0], np.zeros(mu)]))
    return ZPETC(
        lags=readonly(np.arange(-n_ac_, n_c_ + 1, dtype=np.int64)),
        coef=readonly(coef),
        num=readonly(num_f / den_f[0]),
        den=readonly(den_f / den_f[0]),
        unacceptable_zeros=readonly(zu.astype(np.complex128)),
        omitted_energy=omitted,
    )


# ------------------------------------------------------------------- MIMO


@dataclass(frozen=True)
class MIMOStableInverse(NonCausalFIR):
    """The bounded two-sided inverse ``P^{-1}`` of a square MIMO system, on a lag window.

    Attributes
    ----------
    lags : ndarray of int
        ``-n_ac..n_c``.
    coef : ndarray, shape (m, m, n_theta)
        ``coef[i, j]``: the taps from input ``j`` to output ``i`` of ``P^{-1}`` (input ``j``
        of the inverse is output ``j`` of ``P``), lag order.
    poles : ndarray of complex
        Poles of ``P^{-1}`` (the transmission zeros of ``P``; for the state-space route
        also the ``sum(preview)`` poles at 0 that the improper part leaves); empty for the
        frequency-response route.
    preview : tuple of int
        Per output ``i`` of ``P`` its relative degree ``d_i``: column ``i`` of ``P^{-1}``
        has taps down to lag ``-d_i`` from the improper part (state-space route; zeros for
        the frequency-response route).
    omitted_energy : float
        Energy of the taps outside the window relative to the total (over all entries).
    method : str
        ``"state-space"`` or ``"frf"``.
    """

    poles: NDArray[np.complex128]
    preview: tuple[int, ...]
    omitted_energy: float
    method: str

    @property
    def anticausal_poles(self) -> NDArray[np.complex128]:
        """Poles outside the unit circle: the non-minimum-phase transmission zeros of ``P``."""
        return self.poles[np.abs(self.poles) > 1]

    @property
    def causal_poles(self) -> NDArray[np.complex128]:
        """Poles inside the unit circle."""
        return self.poles[np.abs(self.poles) < 1]

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.coef.shape[0]), int(self.coef.shape[1])

    def entry(self, i: int, j: int) -> NonCausalFIR:
        """The SISO filter from input `j` to output `i` (for :func:`ffid.signals.apply_fir` or plots)."""
        return NonCausalFIR(lags=self.lags, coef=readonly(self.coef[i, j].copy()))

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "mimo_stable_inverse",
            "lags": self.lags.tolist(),
            "coef": self.coef.tolist(),
            "poles": pole_pairs(self.poles),
            "preview": list(self.preview),
            "omitted_energy": self.omitted_energy,
            "method": self.method,
        }


def _square(system: Any) -> MIMOSystem:
    sys = as_mimo_system(system)
    p, m = sys.shape
    if p != m:
        raise ValidationError(f"system must be square to be inverted; got p = {p} outputs and m = {m} inputs")
    return sys


def _decoupled(sys: MIMOSystem) -> tuple[tuple[int, ...], NDArray[np.float64], NDArray[np.float64]]:
    """Row relative degrees ``d_i``, and ``C~``, ``E`` of ``diag(z^{d_i}) P = (A, B, C~, E)``.

    Row ``i`` of the Markov parameters ``M_0 = D``, ``M_k = C A^{k-1} B`` is zero for
    ``k < d_i``; then ``z^{d_i} P_i(z) = C_i A^{d_i} (zI - A)^{-1} B + C_i A^{d_i - 1} B``.
    """
    a, b, c, d = sys.A, sys.B, sys.C, sys.D
    n, m = sys.order, sys.n_inputs
    scale = max(float(np.max(np.abs(sys.impulse_response(n + 1)))), np.finfo(float).tiny)
    degrees = []
    c_new = np.zeros((m, n))
    e = np.zeros((m, m))
    for i in range(m):
        row, ci = d[i], c[i]
        k = 0
        while np.max(np.abs(row)) <= 1e-12 * scale:
            if k >= n:
                raise ValidationError(
                    f"system output {i} does not depend on the inputs (zero Markov parameters up to lag {n}); "
                    "the system is not invertible"
                )
            row = ci @ b
            ci = ci @ a
            k += 1
        degrees.append(k)
        c_new[i] = ci
        e[i] = row
    return tuple(degrees), c_new, e


def _two_sided_markov(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], d: NDArray[np.float64],
                      lo: int, hi: int) -> NDArray[np.float64]:
    """Taps on lags ``lo..hi`` (``lo <= 0 <= hi``) of the bounded response of ``(A, B, C, D)``.

    A real Schur form ordered inside/outside the unit circle, block-diagonalised by a
    Sylvester equation, splits ``A`` into ``A_1`` (inside: ``h_k = C_1 A_1^{k-1} B_1``,
    ``k >= 1``) and ``A_2`` (outside: ``h_{-n} = -C_2 A_2^{-(n+1)} B_2``, ``n >= 0``), plus
    ``D`` at lag 0. Shape ``(p, m, hi - lo + 1)``.
    """
    import scipy.linalg

    p, m = d.shape
    out = np.zeros((p, m, hi - lo + 1))
    out[:, :, -lo] += d
    n = a.shape[0]
    if n == 0:
        return out
    t, z, n1 = scipy.linalg.schur(a, output="real", sort="iuc")
    t11, t12, t22 = t[:n1, :n1], t[:n1, n1:], t[n1:, n1:]
    x = scipy.linalg.solve_sylvester(t11, -t22, -t12) if 0 < n1 < n else np.zeros((n1, n - n1))
    bz, cz = z.T @ b, c @ z
    b1 = bz[:n1] - x @ bz[n1:]
    b2 = bz[n1:]
    c1 = cz[:, :n1]
    c2 = cz[:, :n1] @ x + cz[:, n1:]
    state = b1.copy()                   # A_1^{k-1} B_1
    for k in range(1, hi + 1):
        out[:, :, k - lo] += c1 @ state
        state = t11 @ state
    if n1 < n:
        state = np.linalg.solve(t22, b2)  # A_2^{-(n+1)} B_2 for n = 0
        for k in range(0, -lo + 1):
            out[:, :, -k - lo] -= c2 @ state
            state = np.linalg.solve(t22, state)
    return out


def mimo_stable_inverse(
    system: Any,
    *,
    n_ac: int,
    n_c: int,
    method: str = "state-space",
    n_fft: int | None = None,
) -> MIMOStableInverse:
    """Exact stable inversion of a square MIMO system: the bounded non-causal ``P^{-1}``.

    Parameters
    ----------
    system : MIMOSystem, (A, B, C, D) or scipy.signal.StateSpace
        Square (``m`` inputs, ``m`` outputs), discrete time. No transmission zero on the
        unit circle (the inverse would have an undamped pole there).
    n_ac, n_c : int
        The lag window ``-n_ac..n_c`` of the coefficients.
    method : {"state-space", "frf"}
        ``"state-space"`` (exact, see Notes); ``"frf"``: the frequency response on
        ``n_fft`` points inverted frequency by frequency (:func:`inverse_fir_from_frf`),
        which needs no decoupling structure but aliases tails longer than ``n_fft / 2``.
    n_fft : int, optional
        Points of the frequency grid for ``method="frf"`` (default: the smallest power of
        two >= ``max(4096, 8 (n_ac + n_c + 1))``).

    Returns
    -------
    MIMOStableInverse
        ``coef`` of shape ``(m, m, n_ac + n_c + 1)``.

    Notes
    -----
    State-space route. Let ``d_i`` be the relative degree of output ``i`` (the first
    nonzero row ``i`` of the Markov parameters ``D, CB, CAB, ...``) and ``E`` the matrix of
    those rows (the decoupling matrix). If ``E`` is invertible,
    ``diag(z^{d_i}) P = (A, B, C~, E)`` with ``C~_i = C_i A^{d_i}`` is biproper, its inverse
    is ``(A - B E^{-1} C~, B E^{-1}, -E^{-1} C~, E^{-1})``, whose poles are the finite
    transmission zeros of ``P`` (and ``sum d_i`` at 0), and
    ``P^{-1} = (diag(z^{d_i}) P)^{-1} diag(z^{d_i})``: column ``i`` is shifted ``d_i`` lags
    into preview. The bounded response of the biproper inverse follows from its state
    matrix split at the unit circle (an ordered real Schur form): eigenvalues inside give
    the causal taps, outside the anti-causal ones, shared by every entry of the inverse
    (the SISO rule of paper eq. 1, :func:`stable_inverse`). A singular ``E`` (no such row
    structure) is refused: use ``method="frf"``.
    """
    sys = _square(system)
    n_ac = as_nonneg_int(n_ac, "n_ac")
    n_c = as_nonneg_int(n_c, "n_c")
    method = as_choice(method, "method", ("state-space", "frf"))
    n_theta = n_ac + n_c + 1
    if method == "frf":
        size = _fft_size(n_fft, n_theta)
        frf = sys.frequency_response(2 * np.pi * np.arange(size) / size)
        coef = inverse_fir_from_frf(frf, n_ac=n_ac, n_c=n_c)
        wide = inverse_fir_from_frf(frf, n_ac=size // 2 - 1, n_c=size // 2)
        total = float(np.sum(wide ** 2))
        omitted = max(0.0, (total - float(np.sum(coef ** 2))) / total) if total > 0 else 0.0
        return MIMOStableInverse(lags=readonly(np.arange(-n_ac, n_c + 1, dtype=np.int64)), coef=readonly(coef),
                                 poles=readonly(np.zeros(0, complex)), preview=(0,) * sys.n_inputs,
                                 omitted_energy=omitted, method="frf")
    degrees, c_new, e = _decoupled(sys)
    if np.linalg.cond(e) > 1e12:
        raise ValidationError(
            "system has a singular decoupling matrix (rows C_i A^(d_i - 1) B of its Markov parameters, relative "
            f"degrees {list(degrees)}): the state-space route cannot invert it; use method='frf'"
        )
    e_inv = np.linalg.inv(e)
    a_i = sys.A - sys.B @ e_inv @ c_new
    poles = np.linalg.eigvals(a_i) if sys.order else np.zeros(0, complex)
    check_roots_off_circle(poles, "the transmission zeros of system", why="P^-1 would have a pole there")
    b_i, c_i = sys.B @ e_inv, -e_inv @ c_new
    d_max = max(degrees)

    def taps(lo: int, hi: int) -> NDArray[np.float64]:
        # F[:, i] at lag k is the biproper inverse's column i at lag k + d_i
        h = _two_sided_markov(a_i, b_i, c_i, e_inv, lo, hi + d_max)
        out = np.empty((sys.n_inputs, sys.n_inputs, hi - lo + 1))
        for i, d_i in enumerate(degrees):
            out[:, i, :] = h[:, i, d_i:d_i + hi - lo + 1]
        return out

    coef = taps(-n_ac, n_c)
    wide = taps(-(4 * n_ac + 64), 4 * n_c + 64)
    total = float(np.sum(wide ** 2))
    omitted = max(0.0, (total - float(np.sum(coef ** 2))) / total) if total > 0 else 0.0
    return MIMOStableInverse(lags=readonly(np.arange(-n_ac, n_c + 1, dtype=np.int64)), coef=readonly(coef),
                             poles=readonly(poles), preview=degrees, omitted_energy=omitted, method="state-space")


def _fft_size(n_fft: int | None, n_theta: int) -> int:
    if n_fft is None:
        return 1 << int(np.ceil(np.log2(max(4096, 8 * n_theta))))
    size = as_nonneg_int(n_fft, "n_fft")
    if size < n_theta:
        raise ValidationError(f"n_fft must be at least n_ac + n_c + 1 = {n_theta}; got {size}")
    return size


def inverse_fir_from_frf(frf: ArrayLike, *, n_ac: int, n_c: int) -> NDArray[np.float64]:
    """Two-sided impulse response of ``G^{-1}`` from ``G`` on a uniform frequency grid.

    Parameters
    ----------
    frf : array_like of complex, shape (L, m, m)
        ``G(e^{i w_k})`` at ``w_k = 2 pi k / L``, ``k = 0..L-1`` (the full circle, as
        :meth:`ffid.systems.MIMOSystem.frequency_response` gives it on that grid).
    n_ac, n_c : int
        The lag window; ``n_ac + n_c + 1 <= L``.

    Returns
    -------
    ndarray, shape (m, m, n_ac + n_c + 1)
        ``h_k = (1/L) sum_l G^{-1}(e^{i w_l}) e^{i w_l k}``, ``k = -n_ac..n_c`` (the inverse
        DFT): the bounded two-sided inverse up to aliasing of the taps beyond ``L/2``
        lags, which decays as the inverse's slowest pole.

    Raises
    ------
    ValidationError
        If `frf` has the wrong shape, is singular at a frequency, or its inverse has a
        non-negligible imaginary impulse response (not a real system).
    """
    g = np.asarray(frf)
    if g.ndim != 3 or g.shape[1] != g.shape[2] or g.shape[0] < 1 or g.shape[1] < 1:
        raise ValidationError(f"frf must have shape (L, m, m) (a square response on L frequencies); got {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ValidationError("frf must be finite; got a non-finite value")
    n_ac = as_nonneg_int(n_ac, "n_ac")
    n_c = as_nonneg_int(n_c, "n_c")
    size = g.shape[0]
    if n_ac + n_c + 1 > size:
        raise ValidationError(f"n_ac + n_c + 1 must be at most the number of frequencies L = {size}; "
                              f"got {n_ac + n_c + 1}")
    cond = np.linalg.cond(g)
    if np.any(~np.isfinite(cond)) or np.max(cond) > 1e14:
        k = int(np.argmax(np.where(np.isfinite(cond), cond, np.inf)))
        raise ValidationError(f"frf must be invertible at every frequency; got condition number {cond[k]:.3g} at "
                              f"w = 2 pi {k}/{size}")
    h = np.fft.ifft(np.linalg.inv(g), axis=0)          # lag k at index k mod L
    lags = np.arange(-n_ac, n_c + 1)
    taps = h[lags % size]                                 # (n_theta, m, m)
    scale = float(np.max(np.abs(h)))
    if float(np.max(np.abs(taps.imag))) > 1e-8 * max(scale, np.finfo(float).tiny):
        raise ValidationError("frf must be the response of a real system (conjugate symmetric in w); its inverse "
                              f"has an imaginary impulse response of {float(np.max(np.abs(taps.imag))):.3g}")
    return np.ascontiguousarray(np.moveaxis(taps.real, 0, -1))
