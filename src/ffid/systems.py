"""Discrete-time LTI systems: discretisation, frequency responses, two-sided impulse responses.

Conventions
-----------
A discrete-time transfer function is a pair ``(num, den)`` of 1-D real
coefficient arrays in *descending* powers of ``z`` (the
:class:`scipy.signal.dlti` / ``TransferFunction`` convention), e.g.
``H(z) = (z - 0.5) / (z**2 + 0.1)`` is ``([1, -0.5], [1, 0, 0.1])``.

Lag ``k`` is the coefficient of ``z**-k``: ``H(z) = sum_k h_k z**-k``. An
improper ``H`` (``deg num > deg den``) therefore has taps at negative lags
(``z**d`` is lag ``-d``); a negative lag is preview (anticipation). Windows of
lags are ``k = -n_ac, ..., 0, ..., n_c`` and arrays over a window are ordered
by increasing lag, the same order as the FIR coefficients ``theta`` of the
paper (see ``docs/paper-notes.md``, "Conventions").

Frequencies are in radians per sample: ``w = 2 * pi * f * dt`` for a
frequency ``f`` in Hz and a sampling time ``dt`` in seconds.

Several inputs and outputs: :class:`MIMOSystem` is a discrete state-space model
``x(t+1) = A x(t) + B u(t)``, ``y(t) = C x(t) + D u(t)`` with ``m`` inputs and ``p``
outputs (:func:`mimo_system`, :meth:`MIMOSystem.from_transfer_functions`); its frequency
response has shape ``(len(w), p, m)``, its impulse response the coefficient layout
``(p, m, n)`` of a MIMO FIR (entry ``[i, j]`` from input ``j`` to output ``i``), and its
transmission zeros are the finite generalised eigenvalues of the Rosenbrock pencil.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import binom, gammaln

from ffid.util.validation import (
    UNIT_CIRCLE_TOL,
    ValidationError,
    as_nonneg_int,
    as_positive_float,
    as_real_array,
    as_signal,
    check_roots_off_circle,
)

__all__ = [
    "as_transfer_function",
    "c2d_zoh",
    "frequency_response",
    "two_sided_impulse_response",
    "impulse_response_dtft",
    "fir_frequency_response",
    "MIMOSystem",
    "mimo_system",
    "as_mimo_system",
    "minimal_realization",
]

#: Leading coefficients of a discretised numerator with |c| <= this times
#: max |c| are numerically zero and trimmed.
_TRIM_RTOL = 1e-14

#: Grouping tolerances tried, in order, by :func:`_partial_fractions` (the
#: first is scipy's default; 1e-2 catches high multiplicities, whose computed
#: roots scatter by ~eps**(1/m); the small ones separate close distinct
#: roots). A decomposition is accepted only if it
#: reproduces ``num/den`` on the unit circle to ``_PF_CHECK_RTOL``.
_RESIDUE_TOLS = (1e-3, 1e-2, 1e-5, 1e-7)
_PF_CHECK_RTOL = 1e-8
_PF_CHECK_POINTS = 256

#: Largest imaginary part (relative to the largest tap) accepted when taking
#: the real part of the two-sided impulse response.
_IMAG_RTOL = 1e-8

#: Number of (frequency, lag) pairs evaluated at once by impulse_response_dtft.
_DTFT_CHUNK = 1 << 20


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------


def as_transfer_function(
    num: ArrayLike, den: ArrayLike, *, name: str = "", zero_num: bool = True, proper: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate a discrete transfer function ``(num, den)``: the one check every module uses.

    Each part must be real, finite and 1-D (a scalar is one coefficient);
    exact leading zeros are removed. ``den`` must not be all zero; an all-zero
    ``num`` is returned as ``[0.]`` when `zero_num`, else refused. `proper`
    also requires ``deg num <= deg den``. `name` (``"plant"``, say) prefixes
    the parts' names in messages.
    """
    prefix = f"{name} " if name else ""
    out = []
    for part, p in (("num", num), ("den", den)):
        label = prefix + part
        try:
            raw = p if isinstance(p, (str, bytes)) else np.atleast_1d(np.asarray(p))
        except (TypeError, ValueError):  # ragged nested sequences
            raise TypeError(f"{label} must be a 1-D array of real numbers; got {type(p).__name__}") from None
        if getattr(raw, "dtype", None) is not None and raw.dtype.kind == "b":
            raise TypeError(f"{label} must contain real numbers; got dtype bool")
        arr = as_signal(raw, label)
        nz = np.flatnonzero(arr)
        if nz.size == 0:
            if part == "num" and zero_num:
                out.append(np.zeros(1))
                continue
            raise ValidationError(
                f"{label} must have at least one nonzero coefficient; got all zeros (length {arr.size})"
            )
        out.append(arr[nz[0]:])
    num_a, den_a = out
    if proper and num_a.size > den_a.size:
        raise ValidationError(
            f"{prefix}must be proper (deg num <= deg den) to be simulated causally; got "
            f"deg num = {num_a.size - 1} > deg den = {den_a.size - 1}"
        )
    return num_a, den_a


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------


def c2d_zoh(
    num: ArrayLike, den: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold discretisation of a continuous-time transfer function.

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator of ``G(s)``, 1-D real coefficients in
        descending powers of ``s``. ``den`` must not be all zero and ``G``
        must be proper (``deg num <= deg den``).
    dt : float
        Sampling time in seconds, finite and > 0.

    Returns
    -------
    numd, dend : ndarray
        1-D coefficients of ``G(z)`` in descending powers of ``z``,
        normalised so that ``dend[0] == 1``. Leading coefficients of
        ``numd`` that are numerically zero (``|c| <= 1e-14 * max|c|``) are
        trimmed, so a strictly proper ``G(s)`` gives a strictly proper
        ``G(z)``. A zero ``num`` gives ``([0.], [1.])``.

    Raises
    ------
    ValidationError
        If ``dt``, ``num`` or ``den`` violate the requirements above.

    Notes
    -----
    Uses :func:`scipy.signal.cont2discrete` with ``method="zoh"``:
    ``G(z) = (1 - z^-1) Z{ L^-1[G(s)/s](k dt) }``; the poles map as
    ``p_z = exp(p_s dt)``. The paper's Case I uses ``dt = 0.05`` s
    (paper note 1; the printed 0.02 s is a misprint).

    Examples
    --------
    >>> numd, dend = c2d_zoh([1.0], [1.0, 1.0], 0.1)
    >>> bool(np.isclose(dend[1], -np.exp(-0.1)))
    True
    """
    dt = as_positive_float(dt, "dt")
    num, den = as_transfer_function(num, den)
    if num.size > den.size:
        raise ValidationError(
            "num must not have a higher degree than den (the continuous system must be "
            f"proper); got deg num = {num.size - 1} > deg den = {den.size - 1}"
        )
    if not np.any(num):
        return np.zeros(1), np.ones(1)
    if den.size == 1:
        # Static gain: cont2discrete would return the unreduced (z-1)/(z-1).
        return num / den[0], np.ones(1)

    import scipy.signal  # imported here: it costs ~1 s, and `import ffid` need not pay it

    numd, dend, _ = scipy.signal.cont2discrete((num, den), dt, method="zoh")
    numd = np.asarray(numd, dtype=np.float64).ravel()
    dend = np.asarray(dend, dtype=np.float64).ravel()
    numd = numd / dend[0]
    dend = dend / dend[0]
    scale = np.max(np.abs(numd)) if numd.size else 0.0
    keep = np.flatnonzero(np.abs(numd) > _TRIM_RTOL * scale)
    numd = numd[keep[0]:] if keep.size else np.zeros(1)
    return numd, dend


def frequency_response(num: ArrayLike, den: ArrayLike, w: ArrayLike) -> NDArray[np.complex128]:
    """Frequency response ``H(e^{iw})`` of a discrete-time transfer function.

    Parameters
    ----------
    num, den : array_like
        1-D real coefficients of ``H(z)`` in descending powers of ``z``
        (``deg num > deg den`` is allowed). ``den`` must not be all zero.
    w : array_like
        Frequencies in **radians per sample** (``w = 2 pi f dt`` for ``f``
        in Hz); any shape, finite.

    Returns
    -------
    ndarray of complex
        ``polyval(num, z) / polyval(den, z)`` at ``z = exp(1j * w)``, same
        shape as ``w``.

    Raises
    ------
    ValidationError
        If an argument is invalid, or if some ``w`` hits a root of ``den``
        exactly (where ``H`` is unbounded).
    """
    num, den = as_transfer_function(num, den)
    w = as_real_array(w, "w")
    z = np.exp(1j * w)
    d = np.polyval(den, z)
    if np.any(d == 0):
        bad = w[d == 0].ravel()[0]
        raise ValidationError(
            f"w must not hit a root of den on the unit circle; got w = {bad}"
        )
    return np.polyval(num, z) / d


def impulse_response_dtft(h: ArrayLike, lags: ArrayLike, w: ArrayLike) -> NDArray[np.complex128]:
    """Discrete-time Fourier transform ``sum_k h_k exp(-1j w k)`` of a finite response.

    Parameters
    ----------
    h : array_like
        1-D taps (real or complex).
    lags : array_like
        1-D integer lags of the taps, same length as ``h`` (need not be
        sorted or contiguous; negative lags are anticipation).
    w : array_like
        Frequencies in radians per sample; any shape.

    Returns
    -------
    ndarray of complex
        The DTFT at ``w``, same shape as ``w``. With
        ``lags = np.arange(-n_ac, n_c + 1)`` and ``h`` from
        :func:`two_sided_impulse_response` this approximates
        :func:`frequency_response` once the tails have decayed.
    """
    h_arr = np.asarray(h)
    if h_arr.dtype == object or h_arr.dtype.kind in "USVMb":
        raise TypeError(f"h must contain numbers; got dtype {h_arr.dtype}")
    if h_arr.ndim != 1:
        raise ValidationError(f"h must be 1-D; got an array of shape {h_arr.shape}")
    h_arr = h_arr.astype(np.complex128)
    if not np.all(np.isfinite(h_arr)):
        raise ValidationError("h must be finite; got a non-finite tap")
    lag_arr = np.asarray(lags)
    if lag_arr.ndim != 1 or lag_arr.shape != h_arr.shape:
        raise ValidationError(
            f"lags must be 1-D with the same length as h ({h_arr.size}); "
            f"got shape {lag_arr.shape}"
        )
    if lag_arr.dtype.kind not in "iu":
        if lag_arr.dtype.kind != "f" or not np.all(np.isfinite(lag_arr)) or np.any(
            lag_arr != np.round(lag_arr)
        ):
            raise ValidationError(f"lags must be integers; got dtype {lag_arr.dtype}")
    lag_arr = lag_arr.astype(np.float64)
    w_arr = as_real_array(w, "w")
    flat = w_arr.ravel()
    out = np.empty(flat.shape, dtype=np.complex128)
    step = max(1, _DTFT_CHUNK // max(1, lag_arr.size))
    for start in range(0, flat.size, step):
        ws = flat[start:start + step]
        out[start:start + step] = dtft_matrix(lag_arr, ws) @ h_arr
    return out.reshape(w_arr.shape)


def fir_frequency_response(
    coef: ArrayLike, lags: ArrayLike, w: ArrayLike, *, fs: float | None = None
) -> NDArray[np.complex128]:
    """``F(e^{i w}) = sum_k theta_k e^{-i w k}`` of a FIR filter on its lags.

    The one FIR frequency response of ffid (estimates, model-based inverses,
    reports): :func:`impulse_response_dtft` with `w` in rad/sample, or in Hz
    when the sampling frequency `fs` is given. MIMO coefficients of shape
    ``(p, m, n_theta)`` give an array of shape ``w.shape + (p, m)``.
    """
    w = as_real_array(w, "w")
    if fs is not None:
        w = 2 * np.pi * w / as_positive_float(fs, "fs")
    if np.ndim(coef) == 3:
        # MIMO coefficients (p, m, n_theta): F[..., i, j] = sum_k theta_{ij,k} e^{-i w k}
        taps = as_real_array(coef, "coef")
        lag_arr = np.asarray(lags)
        if lag_arr.shape != taps.shape[-1:]:
            raise ValidationError(f"lags must have one entry per tap ({taps.shape[-1]}); got shape {lag_arr.shape}")
        out = dtft_matrix(lag_arr, w.ravel()) @ taps.reshape(-1, taps.shape[-1]).T
        return out.reshape(w.shape + taps.shape[:2])
    return impulse_response_dtft(coef, lags, w)


def dtft_matrix(lags: ArrayLike, w: ArrayLike) -> NDArray[np.complex128]:
    """``E[j, k] = exp(-i w_j lag_k)``: ``E @ h`` is the DTFT of taps `h` at `w` (no checks)."""
    return np.exp(-1j * np.multiply.outer(np.asarray(w, dtype=float), np.asarray(lags, dtype=float)))


def two_sided_impulse_response(
    num: ArrayLike, den: ArrayLike, *, n_ac: int, n_c: int
) -> NDArray[np.float64]:
    """Bounded (L2) two-sided impulse response of ``H(z) = num(z)/den(z)`` on a window.

    Parameters
    ----------
    num, den : array_like
        1-D real coefficients of ``H(z)`` in descending powers of ``z``.
        ``H`` may be improper (``deg num > deg den``); ``den`` must have no
        root on the unit circle (``||p| - 1| >= UNIT_CIRCLE_TOL``).
    n_ac : int
        Number of anti-causal lags (``k = -n_ac, ..., -1``), >= 0.
    n_c : int
        Number of causal lags (``k = 1, ..., n_c``), >= 0.

    Returns
    -------
    ndarray of float, shape (n_ac + n_c + 1,)
        ``h_k`` for ``k = -n_ac, ..., n_c`` (increasing lag), i.e. the
        coefficients of ``H(z) = sum_k h_k z^-k`` in its region of
        convergence containing the unit circle. Lags outside the window are
        simply not returned (no truncation correction).

    Raises
    ------
    ValidationError
        If ``n_ac`` or ``n_c`` is not a non-negative integer, if ``num`` or
        ``den`` is invalid, if ``den`` has a root on the unit circle, or if
        the partial-fraction expansion cannot be computed reliably (distinct
        roots of ``den`` so close that :func:`scipy.signal.residue` cannot
        separate them).

    Notes
    -----
    Partial fractions (:func:`scipy.signal.residue` in descending powers of
    ``z``) give ``H(z) = sum_i r_i / (z - p_i)^{j_i} + k(z)``. Each term is
    expanded in the annulus containing the unit circle (docs/paper-notes.md,
    "Conventions worth keeping"):

    * ``|p| < 1`` (causal): ``1/(z-p)^j = z^-j (1 - p z^-1)^-j``, so
      ``h_t = C(t-1, j-1) p^(t-j)`` for ``t >= j``;
    * ``|p| > 1`` (anti-causal): ``1/(z-p)^j = (-1/p)^j (1 - z/p)^-j``, so
      ``h_{-n} = (-1/p)^j C(n+j-1, j-1) p^-n`` for ``n >= 0``;
    * the polynomial part ``k[0] z^d + ... + k[d]`` gives ``h_{-d+i} = k[i]``.

    Powers are evaluated as ``exp(m log p)`` (never by repeated
    multiplication), so windows of 10^4 lags with ``|p|`` close to one give
    finite values. The decomposition is checked against ``num/den`` on the
    unit circle; if it does not reproduce it to 1e-8 relative for any of the
    grouping tolerances tried (1e-3, 1e-2, 1e-5, 1e-7), the call is rejected
    rather than return wrong taps. Multiplicities 2 and 3 are tested to
    1e-9; high multiplicities (about 5 and more, where the computed roots of
    ``den`` scatter by ``eps**(1/m)``) are typically rejected. The real part is returned after checking
    that the imaginary part is negligible.

    Examples
    --------
    >>> h = two_sided_impulse_response([1.0], [1.0, -2.0], n_ac=3, n_c=1)
    >>> np.allclose(h, [-1 / 16, -1 / 8, -1 / 4, -1 / 2, 0.0])
    True
    """
    n_ac = as_nonneg_int(n_ac, "n_ac")
    n_c = as_nonneg_int(n_c, "n_c")
    num, den = as_transfer_function(num, den)
    lags = np.arange(-n_ac, n_c + 1)
    h = np.zeros(lags.size, dtype=np.complex128)
    if not np.any(num):
        return h.real.copy()

    roots = np.roots(den)
    check_roots_off_circle(roots, "den")

    if den.size == 1:
        residues = np.zeros(0, dtype=np.complex128)
        poles = np.zeros(0, dtype=np.complex128)
        poly = num / den[0]
    else:
        residues, poles, poly = _partial_fractions(num, den, roots)
        check_roots_off_circle(poles, "den")

    # Polynomial part: k[0] z^d + ... + k[d] -> h_{-d+i} = k[i].
    poly = np.atleast_1d(np.asarray(poly, dtype=np.complex128))
    if poly.size:
        d = poly.size - 1
        poly_lags = np.arange(-d, 1)
        sel = (poly_lags >= -n_ac) & (poly_lags <= n_c)
        h[poly_lags[sel] + n_ac] += poly[sel]

    for r, p, j in _terms(residues, poles):
        if r == 0:
            continue
        if abs(p) < 1.0:
            t = lags[lags >= j]
            if t.size:
                h[t + n_ac] += r * _binom_power(t - 1, j - 1, p, t - j)
        else:
            n = -lags[lags <= 0]
            if n.size:
                coef = r * (-1.0 / p) ** j
                h[n_ac - n] += coef * _binom_power(n + j - 1, j - 1, 1.0 / p, n)

    scale = np.max(np.abs(h)) if h.size else 0.0
    imag = np.max(np.abs(h.imag)) if h.size else 0.0
    if imag > _IMAG_RTOL * max(scale, np.finfo(float).tiny):
        raise ValidationError(
            "den gives a partial-fraction expansion whose impulse response is not real "
            f"(max |imag| = {imag:.3g} vs max |h| = {scale:.3g}); its roots are too "
            "ill-conditioned"
        )
    return h.real.copy()


# ---------------------------------------------------------------------------
# MIMO state-space systems
# ---------------------------------------------------------------------------

#: Relative tolerance (to the largest singular value) of the rank decisions of
#: :func:`minimal_realization` and of a row of Markov parameters being zero.
_RANK_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class MIMOSystem:
    """A discrete-time LTI system in state space, ``m`` inputs and ``p`` outputs.

    ``x(t+1) = A x(t) + B u(t)``, ``y(t) = C x(t) + D u(t)``. Build one with
    :func:`mimo_system`, :meth:`from_transfer_functions` or :meth:`diagonal`.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)`` (``n = 0`` is a static gain).
    dt : float or None
        Sampling time in seconds, when known.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    dt: float | None = None

    @property
    def order(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.B.shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.C.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        """``(p, m)``: outputs, inputs (as the coefficient layout of a MIMO FIR)."""
        return self.n_outputs, self.n_inputs

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A``."""
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0, complex)

    @property
    def is_stable(self) -> bool:
        """All poles strictly inside the unit circle."""
        return bool(np.all(np.abs(self.poles) < 1.0))

    @classmethod
    def from_transfer_functions(cls, entries: Sequence[Sequence[Any]], *, dt: float | None = None,
                                minimal: bool = True) -> "MIMOSystem":
        """A system from a ``p x m`` matrix of transfer functions ``(num, den)`` (descending powers of z).

        Each entry is realised on its own (:func:`scipy.signal.tf2ss`), the realisations
        are stacked, and with `minimal` (default) reduced to a minimal one
        (:func:`minimal_realization`), so that :meth:`transmission_zeros` holds no
        decoupling zeros of the stacking. Every entry must be proper.
        """
        rows = [list(row) for row in entries]
        if not rows or not rows[0] or any(len(row) != len(rows[0]) for row in rows):
            raise ValidationError("entries must be a non-empty p x m nested sequence of (num, den) pairs, every row "
                                  f"of the same length; got rows of lengths {[len(r) for r in rows]}")
        import scipy.signal  # imported here: see c2d_zoh

        p, m = len(rows), len(rows[0])
        blocks = []
        for i, row in enumerate(rows):
            for j, entry in enumerate(row):
                try:
                    num, den = entry
                except (TypeError, ValueError):
                    raise ValidationError(f"entries[{i}][{j}] must be a (num, den) pair; got {type(entry).__name__}") from None
                num, den = as_transfer_function(num, den, name=f"entries[{i}][{j}]", proper=True)
                if den.size == 1 or not np.any(num):  # a static gain (or zero): no states
                    gain = float(num[0] / den[0]) if num.size == den.size else 0.0
                    blocks.append((i, j, np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), gain))
                    continue
                a, b, c, d = (np.atleast_2d(np.asarray(x, dtype=float)) for x in scipy.signal.tf2ss(num, den))
                blocks.append((i, j, a, b.reshape(-1, 1), c.reshape(1, -1), float(d.ravel()[0])))
        n = sum(blk[2].shape[0] for blk in blocks)
        a_all, b_all, c_all, d_all = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n)), np.zeros((p, m))
        start = 0
        for i, j, a, b, c, d in blocks:
            k = a.shape[0]
            a_all[start:start + k, start:start + k] = a
            b_all[start:start + k, j] = b[:, 0]
            c_all[i, start:start + k] = c[0]
            d_all[i, j] = d
            start += k
        out = mimo_system(a_all, b_all, c_all, d_all, dt=dt)
        return minimal_realization(out) if minimal else out

    @classmethod
    def diagonal(cls, tfs: Sequence[Any], *, dt: float | None = None) -> "MIMOSystem":
        """The diagonal system ``diag(G_0, G_1, ...)`` of SISO transfer functions ``(num, den)``."""
        tfs = list(tfs)
        if not tfs:
            raise ValidationError("tfs must hold at least one (num, den) pair; got none")
        zero = (np.zeros(1), np.ones(1))
        entries = [[tf if i == j else zero for j in range(len(tfs))] for i, tf in enumerate(tfs)]
        return cls.from_transfer_functions(entries, dt=dt, minimal=False)

    def frequency_response(self, w: ArrayLike) -> NDArray[np.complex128]:
        """``G(e^{iw}) = C (e^{iw} I - A)^{-1} B + D``, shape ``(len(w), p, m)`` (`w` in rad/sample, 1-D).

        Raises
        ------
        ValidationError
            If `w` is not 1-D, or hits a pole on the unit circle.
        """
        w = as_real_array(w, "w")
        if w.ndim != 1:
            raise ValidationError(f"w must be 1-D; got an array of shape {w.shape}")
        z = np.exp(1j * w)
        out = np.empty((w.size, self.n_outputs, self.n_inputs), dtype=np.complex128)
        eye = np.eye(self.order)
        for k, zk in enumerate(z):
            if self.order:
                try:
                    x = np.linalg.solve(zk * eye - self.A, self.B)
                except np.linalg.LinAlgError:
                    raise ValidationError(f"w must not hit a pole of the system on the unit circle; got w = {w[k]}") from None
                out[k] = self.C @ x + self.D
            else:
                out[k] = self.D
        return out

    def impulse_response(self, n: int) -> NDArray[np.float64]:
        """Markov parameters ``D, CB, CAB, ...`` at lags ``0..n-1``: shape ``(p, m, n)`` (the MIMO FIR layout)."""
        n = as_nonneg_int(n, "n")
        out = np.zeros((self.n_outputs, self.n_inputs, n))
        if n == 0:
            return out
        out[:, :, 0] = self.D
        x = self.B.copy()
        for k in range(1, n):
            out[:, :, k] = self.C @ x
            x = self.A @ x
        return out

    def transmission_zeros(self) -> NDArray[np.complex128]:
        """Finite transmission (invariant) zeros of a square system: the Rosenbrock pencil.

        The finite generalised eigenvalues ``z`` of ``[[A, B], [C, D]] - z [[I, 0], [0, 0]]``
        (:func:`scipy.linalg.eig`). For a minimal realisation these are the transmission
        zeros; a non-minimal one adds its decoupling zeros (see :func:`minimal_realization`).

        Raises
        ------
        ValidationError
            If the system is not square (``p != m``).
        """
        p, m = self.shape
        if p != m:
            raise ValidationError(f"the system must be square for its transmission zeros; got p = {p} outputs and "
                                  f"m = {m} inputs")
        n = self.order
        if n == 0:
            return np.zeros(0, complex)
        import scipy.linalg

        pencil = np.block([[self.A, self.B], [self.C, self.D]])
        mass = np.zeros_like(pencil)
        mass[:n, :n] = np.eye(n)
        alpha, beta = scipy.linalg.eig(pencil, mass, right=False, homogeneous_eigvals=True)
        scale = np.linalg.norm(pencil, 1) + 1.0
        finite = np.abs(beta) * 1e8 * scale > np.abs(alpha)
        finite &= np.abs(beta) > 1e3 * np.finfo(float).eps * np.hypot(np.abs(alpha), np.abs(beta))
        zeros = alpha[finite] / beta[finite]
        return zeros[np.argsort(np.abs(zeros))]

    def simulate(self, u: ArrayLike, *, x0: ArrayLike | None = None) -> NDArray[np.float64]:
        """Output ``y`` (shape ``(N, p)``) for the input `u` (shape ``(N, m)``), from rest or from `x0`."""
        u = as_real_array(u, "u")
        if u.ndim != 2 or u.shape[1] != self.n_inputs:
            raise ValidationError(f"u must have shape (N, {self.n_inputs}) (one column per input); got shape {u.shape}")
        x = np.zeros(self.order) if x0 is None else as_real_array(x0, "x0")
        if x.shape != (self.order,):
            raise ValidationError(f"x0 must have shape ({self.order},); got shape {x.shape}")
        states = np.empty((u.shape[0], self.order))
        bu = u @ self.B.T
        a = self.A
        for t in range(u.shape[0]):
            states[t] = x
            x = a @ x + bu[t]
        return states @ self.C.T + u @ self.D.T

    def to_dlti(self) -> Any:
        """This system as a :class:`scipy.signal.StateSpace` (discrete; ``dt=True`` when unknown)."""
        import scipy.signal

        return scipy.signal.StateSpace(self.A, self.B, self.C, self.D, dt=True if self.dt is None else self.dt)

    def to_dict(self) -> dict[str, Any]:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "D": self.D.tolist(), "dt": self.dt}


def mimo_system(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike | None = None, *,
                dt: float | None = None) -> MIMOSystem:
    """Validate a discrete state-space model ``(A, B, C, D)`` and return it as a :class:`MIMOSystem`.

    Parameters
    ----------
    A, B, C : array_like
        Real, finite; shapes ``(n, n)``, ``(n, m)``, ``(p, n)`` (``n = 0`` allowed with
        ``B`` of shape ``(0, m)`` and ``C`` of shape ``(p, 0)``).
    D : array_like, optional
        ``(p, m)``; zeros when left out.
    dt : float, optional
        Sampling time in seconds.
    """
    a = as_real_array(A, "A")
    b = as_real_array(B, "B")
    c = as_real_array(C, "C")
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValidationError(f"A must be a square matrix; got shape {a.shape}")
    n = a.shape[0]
    if b.ndim != 2 or b.shape[0] != n or b.shape[1] < 1:
        raise ValidationError(f"B must have shape ({n}, m) with m >= 1 (n = {n} states of A); got shape {b.shape}")
    if c.ndim != 2 or c.shape[1] != n or c.shape[0] < 1:
        raise ValidationError(f"C must have shape (p, {n}) with p >= 1 (n = {n} states of A); got shape {c.shape}")
    p, m = c.shape[0], b.shape[1]
    d = np.zeros((p, m)) if D is None else as_real_array(D, "D")
    if d.shape != (p, m):
        raise ValidationError(f"D must have shape ({p}, {m}) (outputs of C, inputs of B); got shape {d.shape}")
    dt_ = None if dt is None else as_positive_float(dt, "dt")
    return MIMOSystem(*(_readonly_copy(x) for x in (a, b, c, d)), dt=dt_)


def _readonly_copy(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only float64 copy of `x` (the matrices of a :class:`MIMOSystem` are never shared)."""
    out = np.array(x, dtype=np.float64)
    out.flags.writeable = False
    return out


def as_mimo_system(system: Any, name: str = "system") -> MIMOSystem:
    """A :class:`MIMOSystem` from one, from ``(A, B, C, D)``, or from an object with ``A, B, C, D``
    (a discrete :class:`scipy.signal.StateSpace`: its ``dt`` is kept unless it is ``True``)."""
    if isinstance(system, MIMOSystem):
        return system
    if all(hasattr(system, x) for x in "ABCD"):
        dt = getattr(system, "dt", None)
        if dt is None:
            raise ValidationError(f"{name} must be a discrete-time system; got a continuous-time {type(system).__name__}")
        return mimo_system(system.A, system.B, system.C, system.D, dt=None if dt is True else dt)
    if isinstance(system, (tuple, list)) and len(system) == 4:
        return mimo_system(*system)
    raise TypeError(f"{name} must be a MIMOSystem, an (A, B, C, D) tuple or a discrete scipy.signal.StateSpace; "
                    f"got {type(system).__name__}")


def _orth(x: NDArray[np.float64], tol: float) -> NDArray[np.float64]:
    """Orthonormal basis of the range of `x` (singular values above ``tol * max``)."""
    if x.size == 0:
        return np.zeros((x.shape[0], 0))
    u, sv, _ = np.linalg.svd(x, full_matrices=False)
    keep = sv > tol * sv[0] if sv.size and sv[0] > 0 else np.zeros(sv.size, bool)
    return u[:, keep]


def minimal_realization(system: Any, *, rtol: float = _RANK_RTOL) -> MIMOSystem:
    """A minimal realisation: the controllable part, then its observable part.

    The controllable subspace is the range of ``[B, AB, ..., A^{n-1} B]`` and the
    observable one that of ``[C; CA; ...]^T`` (orthonormal bases by SVD, rank decided at
    `rtol` times the largest singular value); both projections are exact for an
    invariant subspace, so the transfer function is unchanged. Meant for the small
    orders of the systems built here (the Krylov matrices lose accuracy for large ``n``).
    """
    sys = as_mimo_system(system)
    rtol = as_positive_float(rtol, "rtol")
    a, b, c = sys.A, sys.B, sys.C
    for _ in range(2):
        n = a.shape[0]
        krylov = [b]
        for _k in range(1, n):
            krylov.append(a @ krylov[-1])
        basis = _orth(np.hstack(krylov) if n else np.zeros((0, b.shape[1])), rtol)
        a, b, c = basis.T @ a @ basis, basis.T @ b, c @ basis
        # the dual: observability, by the same step on (A^T, C^T, B^T)
        a, b, c = a.T, c.T, b.T
    return mimo_system(a, b, c, sys.D, dt=sys.dt)


# ---------------------------------------------------------------------------
# private helpers
# ---------------------------------------------------------------------------


def _terms(residues: NDArray, poles: NDArray) -> list[tuple[complex, complex, int]]:
    """(residue, pole, power j) triples from scipy.signal.residue output.

    residue repeats a pole of multiplicity m m times (identical values) with
    the residues in ascending power order.
    """
    out: list[tuple[complex, complex, int]] = []
    j = 0
    for i, (r, p) in enumerate(zip(residues, poles)):
        j = j + 1 if i > 0 and p == poles[i - 1] else 1
        out.append((complex(r), complex(p), j))
    return out


def _evaluate_pf(residues: NDArray, poles: NDArray, poly: NDArray, z: NDArray) -> NDArray:
    val = np.polyval(poly, z) if np.size(poly) else np.zeros_like(z)
    for r, p, j in _terms(residues, poles):
        val = val + r / (z - p) ** j
    return val


def _partial_fractions(
    num: NDArray[np.float64], den: NDArray[np.float64], roots: NDArray[np.complex128]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.float64]]:
    """scipy.signal.residue with a check that the expansion reproduces num/den.

    The check evaluates both sides at points of the unit circle (where the
    L2 response is defined and both sides are finite). Roots of ``den``
    closer together than the grouping tolerance are merged by residue; if
    they are not truly repeated the check fails and a smaller tolerance is
    tried. If none passes, ``den`` is rejected.
    """
    # A uniform grid plus the angles of the roots, so that the resonance peak
    # of a root close to the unit circle is not missed by the grid.
    grid = 2.0 * np.pi * (np.arange(_PF_CHECK_POINTS) + 0.5) / _PF_CHECK_POINTS
    z = np.exp(1j * np.concatenate([grid, np.angle(roots)]))
    target = np.polyval(num, z) / np.polyval(den, z)
    scale = np.max(np.abs(target))
    best_err = np.inf
    import scipy.signal  # imported here: see c2d_zoh

    for tol in _RESIDUE_TOLS:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            r, p, k = scipy.signal.residue(num, den, tol=tol)
        r = np.asarray(r, dtype=np.complex128)
        p = np.asarray(p, dtype=np.complex128)
        k = np.asarray(k, dtype=np.float64)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(p))):
            continue
        if np.any(np.abs(np.abs(p) - 1.0) < UNIT_CIRCLE_TOL):
            # Roots on both sides of the circle merged into one on it.
            continue
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            err = np.max(np.abs(_evaluate_pf(r, p, k, z) - target)) / scale
        if not np.isfinite(err):
            continue
        if err <= _PF_CHECK_RTOL:
            return r, p, k
        best_err = min(best_err, err)
    raise ValidationError(
        "den must have roots that are either well separated or exactly repeated; the "
        "partial-fraction expansion of num/den could not be computed reliably "
        f"(best relative error {best_err:.2g} on the unit circle)"
    )


def _binom_power(top: NDArray, k: int, q: complex, m: NDArray) -> NDArray[np.complex128]:
    """``C(top, k) * q**m`` elementwise for integer arrays ``top, m >= 0`` and ``|q| < 1``.

    ``q**m`` is ``exp(m log q)`` (``q = 0`` handled exactly), and the
    binomial is taken in log form when it would overflow, so the result is
    finite for any window length.
    """
    top = np.asarray(top, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    if q == 0:
        return np.where(m == 0, binom(top, k), 0.0).astype(np.complex128)
    c = binom(top, k)
    log_q = np.log(complex(q))
    if np.all(np.isfinite(c)):
        return c * np.exp(m * log_q)
    log_c = gammaln(top + 1.0) - gammaln(k + 1.0) - gammaln(top - k + 1.0)
    return np.exp(log_c + m * log_q)
