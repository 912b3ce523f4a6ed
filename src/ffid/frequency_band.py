"""Credible bands of a frequency response: the Gaussian of ``F(e^{iw})`` in the complex plane.

For a FIR model with a Gaussian posterior ``theta ~ N(coef, C)``, the response at one
frequency, ``F(e^{iw}) = a(w)^T theta`` with ``a_k = e^{-iwk}``, is a bivariate Gaussian
in ``(Re F, Im F)``. :func:`frequency_band` takes its ``band``-sigma ellipse and returns the
exact range of ``|z|`` and of ``arg z`` over it (:class:`FrequencyBand`): the magnitude band
reaches 0 and the phase is undetermined where the ellipse holds the origin. For small
ellipses the band reduces to the first-order (delta-method) band
``|F| +- band * std(|F|)``, ``arg F +- band * std(arg F)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.systems import dtft_matrix
from ffid.util.blas import blas_threads
from ffid.util.validation import ValidationError, as_positive_float, as_real_array, readonly

__all__ = ["FrequencyBand", "frequency_band", "response_covariance"]

#: Bisection steps of the secular equations (each halves a bracket that starts at the scale of the ellipse).
_BISECTION_STEPS = 200


@dataclass(frozen=True)
class FrequencyBand:
    """A frequency response with its ``band``-sigma credible region at each frequency.

    Attributes
    ----------
    w : ndarray, shape (m,)
        Frequencies in rad/sample.
    response : ndarray of complex, shape (m,)
        The estimate ``F(e^{iw})`` (posterior mean).
    covariance : ndarray, shape (m, 2, 2)
        Posterior covariance of ``(Re F, Im F)`` at each frequency.
    mag_lower, mag_upper : ndarray, shape (m,)
        Smallest and largest ``|z|`` over the ellipse
        ``{z : (z - F)^T S^-1 (z - F) <= band^2}``; ``mag_lower`` is exactly 0 where the
        ellipse holds the origin.
    phase_lower, phase_upper : ndarray, shape (m,)
        Smallest and largest ``arg z`` over the ellipse (rad), as the unwrapped phase of
        the estimate (:attr:`phase`) plus offsets in ``(-pi, 0]`` and ``[0, pi)``; where
        the phase is undetermined they are ``phase - pi`` and ``phase + pi``.
    phase_undetermined : ndarray of bool, shape (m,)
        True where the ellipse holds the origin: every phase is in the band.
    band : float
        Half-width of the region in standard deviations.
    fs : float or None
        Sampling frequency in Hz, if the frequencies were given in Hz.
    """

    w: NDArray[np.float64]
    response: NDArray[np.complex128]
    covariance: NDArray[np.float64]
    mag_lower: NDArray[np.float64]
    mag_upper: NDArray[np.float64]
    phase_lower: NDArray[np.float64]
    phase_upper: NDArray[np.float64]
    phase_undetermined: NDArray[np.bool_]
    band: float
    fs: float | None = None

    @property
    def freq(self) -> NDArray[np.float64]:
        """Frequencies in Hz when `fs` is set, else in rad/sample."""
        return self.w if self.fs is None else self.w * self.fs / (2 * np.pi)

    @property
    def magnitude(self) -> NDArray[np.float64]:
        """``|F|`` of the estimate."""
        return np.abs(self.response)

    @property
    def phase(self) -> NDArray[np.float64]:
        """Unwrapped phase of the estimate (rad), along `w` in the order given."""
        return np.unwrap(np.angle(self.response))

    @property
    def mag_std(self) -> NDArray[np.float64]:
        """First-order standard deviation of ``|F|``: of the component of F along F."""
        return np.sqrt(_rotated(self.covariance, self.response)[0])

    @property
    def phase_std(self) -> NDArray[np.float64]:
        """First-order standard deviation of ``arg F`` (rad): the component across F over ``|F|``."""
        syy = _rotated(self.covariance, self.response)[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.magnitude > 0, np.sqrt(syy) / self.magnitude, np.inf)

    def contains(
        self, h_true: ArrayLike
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
        """Whether a response at the same frequencies lies in the band.

        Parameters
        ----------
        h_true : array_like of complex, shape (m,)
            The (true) response at :attr:`w`.

        Returns
        -------
        mag_in : ndarray of bool
            ``mag_lower <= |h_true| <= mag_upper``.
        phase_in : ndarray of bool
            ``arg h_true - arg F`` (wrapped to ``(-pi, pi]``) lies between the phase offsets
            (to within ``1e-12 (1 + |phase|)`` rad of rounding); always True where the phase is
            undetermined.
        complex_in : ndarray of bool
            ``h_true`` lies in the ellipse (Mahalanobis distance at most `band`). A degenerate
            (singular) covariance is widened by ``1e-12`` of its trace.
        """
        h = np.asarray(h_true)
        if h.shape != self.response.shape:
            raise ValidationError(f"h_true must have the shape of the band's response, {self.response.shape}; "
                                  f"got {h.shape}")
        h = h.astype(np.complex128)
        if not np.all(np.isfinite(h)):
            raise ValidationError("h_true must be finite")
        mag = np.abs(h)
        mag_in = (mag >= self.mag_lower) & (mag <= self.mag_upper)
        offset = np.angle(h * np.conj(self.response))
        phase = self.phase
        lo, hi = self.phase_lower - phase, self.phase_upper - phase
        tol = 1e-12 * (1.0 + np.abs(phase))  # the offsets went through the unwrapped phase
        phase_in = self.phase_undetermined | ((offset >= lo - tol) & (offset <= hi + tol))
        d = h - self.response
        s = self.covariance
        sxx, sxy, syy = s[:, 0, 0], s[:, 0, 1], s[:, 1, 1]
        det = np.maximum(sxx * syy - sxy**2, 1e-12 * (sxx + syy) ** 2)
        quad = syy * d.real**2 - 2 * sxy * d.real * d.imag + sxx * d.imag**2
        with np.errstate(divide="ignore", invalid="ignore"):
            complex_in = np.where(det > 0, quad <= self.band**2 * det, d == 0)
        return mag_in, phase_in, complex_in

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready lists (phases in rad, frequencies in rad/sample and, with `fs`, in Hz)."""
        out: dict[str, Any] = {
            "band": self.band,
            "w": self.w.tolist(),
            "response_real": self.response.real.tolist(),
            "response_imag": self.response.imag.tolist(),
            "mag_lower": self.mag_lower.tolist(),
            "mag_upper": self.mag_upper.tolist(),
            "phase": self.phase.tolist(),
            "phase_lower": self.phase_lower.tolist(),
            "phase_upper": self.phase_upper.tolist(),
            "phase_undetermined": self.phase_undetermined.tolist(),
        }
        if self.fs is not None:
            out["fs"] = self.fs
            out["freq_hz"] = self.freq.tolist()
        return out


def response_covariance(
    lags: ArrayLike, cov: ArrayLike, w: ArrayLike
) -> NDArray[np.float64]:
    """Covariance of ``(Re F, Im F)`` at each frequency, for coefficients with covariance `cov`.

    With ``a_k = e^{-iwk} = c_k - i s_k``: ``var Re F = c^T C c``, ``var Im F = s^T C s``,
    ``cov(Re F, Im F) = -c^T C s``. Computed as ``(E C) * E`` row sums, never forming an
    ``(m, n, n)`` array.

    Parameters
    ----------
    lags : array_like of int, shape (n,)
    cov : array_like, shape (n, n)
        Covariance of the coefficients in lag order.
    w : array_like, shape (m,)
        Frequencies in rad/sample.

    Returns
    -------
    ndarray, shape (m, 2, 2)
    """
    lags = np.asarray(lags, dtype=float)
    cov = as_real_array(cov, "cov")
    if cov.shape != (lags.size, lags.size):
        raise ValidationError(f"cov must be an ({lags.size}, {lags.size}) matrix for {lags.size} lags; "
                              f"got shape {cov.shape}")
    w = as_real_array(w, "w")
    if w.ndim != 1:
        raise ValidationError(f"w must be 1-D; got an array of shape {w.shape}")
    a = dtft_matrix(lags, w)
    re, im = a.real, a.imag
    with blas_threads("frequency_response"):
        re_c, im_c = re @ cov, im @ cov
    out = np.empty((w.size, 2, 2))
    out[:, 0, 0] = np.einsum("ij,ij->i", re_c, re)
    out[:, 0, 1] = out[:, 1, 0] = np.einsum("ij,ij->i", re_c, im)
    out[:, 1, 1] = np.einsum("ij,ij->i", im_c, im)
    return out


def frequency_band(
    lags: ArrayLike,
    coef: ArrayLike,
    cov: ArrayLike,
    w: ArrayLike,
    *,
    band: float = 1.96,
    fs: float | None = None,
) -> FrequencyBand:
    """The ``band``-sigma credible region of ``F(e^{iw})``: exact magnitude and phase ranges.

    Parameters
    ----------
    lags, coef : array_like, shape (n,)
        The FIR model (lag order, docs/conventions.md).
    cov : array_like, shape (n, n)
        Posterior covariance of the coefficients.
    w : array_like, shape (m,)
        Frequencies in rad/sample, or in Hz when `fs` is given.
    band : float, default 1.96
        Size of the region in standard deviations (> 0).
    fs : float, optional
        Sampling frequency in Hz.

    Returns
    -------
    FrequencyBand

    Notes
    -----
    At each frequency ``z = (Re F, Im F)`` is Gaussian with mean ``F`` and covariance ``S``
    (:func:`response_covariance`); the region is the ellipse
    ``E = {z : (z - F)^T S^-1 (z - F) <= band^2}``, which holds ``z`` with probability
    ``1 - exp(-band^2 / 2)`` (85.4 % at 1.96).

    * Phase: where the origin is outside ``E``, the extreme arguments are those of the two
      tangents from the origin. In coordinates along and across ``F`` (``F = (r, 0)``,
      covariance ``S'``), a line through the origin at angle ``phi`` touches ``E`` when
      ``r^2 sin^2 phi = band^2 n^T S' n``, ``n = (-sin phi, cos phi)``, i.e.
      ``P cos 2phi + Q sin 2phi = K`` with ``P = r^2 + b^2 (S'yy - S'xx)``,
      ``Q = -2 b^2 S'xy``, ``K = r^2 - b^2 (S'xx + S'yy)``: closed form. Each tangent bounds
      a half-plane of probability ``Phi(-band)``, so ``arg z`` lies in the phase band with
      probability at least ``2 Phi(band) - 1`` (95 % at 1.96). Where ``E`` holds the origin
      (``r^2 S'yy <= band^2 det S'``) every phase is in the band.
    * Magnitude: the smallest and largest distances from the origin to ``E`` (0 inside),
      from the secular equations of the nearest and farthest points of an ellipse
      (Lagrange multipliers in its principal axes), solved by bisection to machine
      precision; the farthest point is always a point of ``E``, also in the degenerate
      ("hard") case. The lower edge is a supporting line of ``E``, so
      ``P(|z| < mag_lower) <= Phi(-band)``; above ``mag_upper`` the probability is at most
      ``exp(-band^2 / 2)`` and close to ``Phi(-band)`` unless ``E`` is long across ``F``
      (docs/validation.md gives the measured coverage).
    * For ``band * std -> 0`` the half-widths tend to ``band * std(|F|)`` and
      ``band * std(arg F)``, the first-order (delta-method) band.

    The cost is that of two ``(m, n) @ (n, n)`` products.
    """
    band = as_positive_float(band, "band")
    lags = as_real_array(lags, "lags")
    coef = as_real_array(coef, "coef")
    if lags.ndim != 1 or coef.shape != lags.shape:
        raise ValidationError(f"coef must be 1-D with one value per lag ({lags.size}); got shape {coef.shape}")
    if cov is None:
        raise ValidationError("cov must be a covariance matrix; got None (a least-squares fit has no band)")
    w = as_real_array(w, "w")
    if fs is not None:
        fs = as_positive_float(fs, "fs")
        w = 2 * np.pi * w / fs
    s = response_covariance(lags, cov, w)
    diag = np.stack([s[:, 0, 0], s[:, 1, 1]])
    if np.any(diag < -1e-12 * np.max(np.abs(diag), initial=0.0)):
        raise ValidationError("cov must be positive semi-definite; it gives a negative variance of the response")
    h = dtft_matrix(lags, w) @ coef
    r = np.abs(h)
    sxx, sxy, syy = _rotated(s, h)
    b2 = band**2
    det = np.maximum(sxx * syy - sxy**2, 0.0)
    # the origin in E: F^T S^-1 F <= b^2, i.e. r^2 S'yy <= b^2 det S' (and r^2 <= b^2 S'xx for a
    # singular S); within rounding of S'yy (eps S'xx, for a segment along F) counts as in E
    tol = 8 * np.finfo(float).eps * r**2 * (sxx + syy)
    undetermined = (r**2 * syy <= b2 * det + tol) & (r**2 <= b2 * sxx * (1 + 8 * np.finfo(float).eps))
    lo_off, hi_off = _phase_offsets(r, sxx, sxy, syy, band)
    lo_off = np.where(undetermined, -np.pi, lo_off)
    hi_off = np.where(undetermined, np.pi, hi_off)
    mag_lo, mag_hi = _magnitude_range(r, sxx, sxy, syy, band, undetermined)
    phase = np.unwrap(np.angle(h))
    return FrequencyBand(w=readonly(w), response=readonly(h), covariance=readonly(s), mag_lower=readonly(mag_lo),
                         mag_upper=readonly(mag_hi), phase_lower=readonly(phase + lo_off),
                         phase_upper=readonly(phase + hi_off), phase_undetermined=readonly(undetermined),
                         band=band, fs=fs)


def _rotated(s: NDArray[np.float64], h: NDArray[np.complex128]) -> tuple[NDArray[np.float64], ...]:
    """``(S'xx, S'xy, S'yy)``: the covariance in coordinates along and across `h` (along Re where h = 0)."""
    r = np.abs(h)
    safe = np.where(r > 0, r, 1.0)
    c, sn = np.where(r > 0, h.real / safe, 1.0), np.where(r > 0, h.imag / safe, 0.0)
    xx, xy, yy = s[:, 0, 0], s[:, 0, 1], s[:, 1, 1]
    sxx = c * c * xx + 2 * c * sn * xy + sn * sn * yy
    syy = sn * sn * xx - 2 * c * sn * xy + c * c * yy
    sxy = (c * c - sn * sn) * xy + c * sn * (yy - xx)
    return np.maximum(sxx, 0.0), sxy, np.maximum(syy, 0.0)


def _phase_offsets(r: NDArray[np.float64], sxx: NDArray[np.float64], sxy: NDArray[np.float64],
                   syy: NDArray[np.float64], band: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angles of the tangents from the origin, as offsets from arg F in ``(-pi, 0]`` and ``[0, pi)``.

    Meaningful only where the ellipse does not hold the origin (the caller masks the rest).
    """
    b2 = band**2
    p = r**2 + b2 * (syy - sxx)
    q = -2 * b2 * sxy
    k = r**2 - b2 * (sxx + syy)
    # rho^2 - K^2 = 4 b^2 (r^2 S'yy - b^2 det S'): no cancellation for small ellipses
    spread = 2 * band * np.sqrt(np.maximum(r**2 * syy - b2 * (sxx * syy - sxy**2), 0.0))
    centre = np.arctan2(q, p)
    half = np.arctan2(spread, k)
    # the two tangent lines (directions modulo pi), as representatives in (-pi/2, pi/2]
    lines = np.stack([(centre + half) / 2, (centre - half) / 2])
    lines = lines - np.pi * np.ceil(lines / np.pi - 0.5)
    big, small = lines.max(axis=0), lines.min(axis=0)
    # The cone of E holds direction 0 and is narrower than pi. Where E lies in front of the origin
    # (r >= b sqrt(S'xx) along F), the cone is within +-pi/2 and its edges are the two lines; a
    # degenerate E (a segment along F) gives two lines at 0 that rounding may put on one side.
    front = r**2 >= b2 * sxx
    # Behind the origin, one edge is beyond 90 degrees: both lines on one side of 0.
    both_up, both_down = ~front & (small > 0), ~front & (big < 0)
    upper = np.where(both_up, small, np.where(both_down, small + np.pi, big))
    lower = np.where(both_up, big - np.pi, np.where(both_down, big, small))
    return np.minimum(lower, 0.0), np.maximum(upper, 0.0)


def _magnitude_range(r: NDArray[np.float64], sxx: NDArray[np.float64], sxy: NDArray[np.float64],
                     syy: NDArray[np.float64], band: float,
                     inside: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Nearest and farthest distances from the origin to the ellipse (0 where `inside`).

    In the principal axes of ``S'`` (semi-axes ``a1 >= a2``), the origin is at ``q``
    relative to the centre. A stationary point of ``|x - q|`` on the ellipse is
    ``x_i = q_i a_i^2 / (a_i^2 - mu)`` with ``sum_i (a_i q_i / (a_i^2 - mu))^2 = 1``; the
    nearest point has ``mu < 0`` (origin outside), the farthest ``mu > a1^2``, and the
    left side is monotone on each interval.
    """
    b2 = band**2
    half_tr = (sxx + syy) / 2
    root = np.hypot((sxx - syy) / 2, sxy)
    l1 = half_tr + root
    det = np.maximum(sxx * syy - sxy**2, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        l2 = np.where(l1 > 0, det / l1, 0.0)
    a1sq, a2sq = b2 * l1, b2 * np.minimum(l2, l1)
    gamma = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    q1, q2 = -r * np.cos(gamma), r * np.sin(gamma)  # the origin relative to F = (r, 0)
    a1, a2 = np.sqrt(a1sq), np.sqrt(a2sq)
    scale = np.sqrt(a1sq * q1**2 + a2sq * q2**2)
    gap = a1sq - a2sq

    # farthest point: nu = mu - a1^2 > 0, h(nu) = (a1 q1 / nu)^2 + (a2 q2 / (gap + nu))^2 decreasing
    def h_far(nu: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t1 = np.where(q1 == 0, 0.0, (a1 * q1 / nu) ** 2)
            t2 = np.where(q2 == 0, 0.0, (a2 * q2 / (gap + nu)) ** 2)
        return t1 + t2

    nu = _bisect_decreasing(h_far, scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        x2_over_a2 = np.where(q2 == 0, 0.0, -q2 * a2 / (gap + nu))
    x2_over_a2 = np.clip(np.nan_to_num(x2_over_a2), -1.0, 1.0)
    abs_x1 = a1 * np.sqrt(1.0 - x2_over_a2**2)  # on the ellipse, opposite to q along axis 1
    far = np.hypot(abs_x1 + np.abs(q1), a2 * x2_over_a2 - q2)

    # nearest point (origin outside): kappa = -mu > 0, h(kappa) = sum (a_i q_i / (a_i^2 + kappa))^2 decreasing
    def h_near(kappa: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return (a1 * q1 / (a1sq + kappa)) ** 2 + np.where(a2sq + kappa > 0, (a2 * q2 / (a2sq + kappa)) ** 2, 0.0)

    kappa = _bisect_decreasing(h_near, scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        near = kappa * np.hypot(q1 / (a1sq + kappa), np.where(a2sq + kappa > 0, q2 / (a2sq + kappa), 0.0))
    near = np.where(inside, 0.0, np.minimum(np.nan_to_num(near), r))
    # a zero-size ellipse is the point F
    tiny = a1sq == 0
    return np.where(tiny, r, near), np.where(tiny, r, np.maximum(far, r))


def _bisect_decreasing(fun: Any, hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """The root of ``fun(x) = 1`` in ``(0, hi]`` for each element, fun decreasing with ``fun(hi) <= 1``.

    Where ``fun > 1`` nowhere on the bracket's interior, returns (nearly) 0.
    """
    lo = np.zeros_like(hi)
    hi = hi.copy()
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        above = fun(mid) > 1.0
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
        if np.all(hi - lo <= 4 * np.finfo(float).eps * hi):
            break
    return 0.5 * (lo + hi)
