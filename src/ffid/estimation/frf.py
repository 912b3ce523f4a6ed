"""The frequency route to kernel poles: a Welch frequency response and a rational fit.

A non-parametric frequency response ``F(e^{iw})`` from Welch spectra with its
coherence (:func:`frf_estimate`, the paper's "inexpensive FRF measurement")
and a rational fit to it by Sanathanan–Koerner iterations
(:func:`fit_rational_frf`). Roots of the denominator inside the unit circle
are causal poles, those outside anti-causal ones. It needs excitation over the
band of interest (``benchmarks/pole_routes.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.estimation.realization import MAX_RADIUS, as_max_radius, pole_locations
from ffid.regression.records import Records
from ffid.systems import dtft_matrix
from ffid.util.validation import ValidationError, as_nonneg_int

__all__ = ["FRFEstimate", "frf_estimate", "welch_frf", "fit_rational_frf"]


@dataclass(frozen=True)
class FRFEstimate:
    """A non-parametric frequency response ``F(e^{iw})`` of ``y = F(q) u + v``.

    Attributes
    ----------
    w : ndarray
        Frequencies in rad/sample, ``0 .. pi``.
    response : ndarray of complex
        ``S_uy / S_uu`` (the H1 estimate: unbiased for noise on `y`).
    coherence : ndarray
        Magnitude-squared coherence of ``u`` and ``y``, in ``[0, 1]``.
    nperseg : int
        Welch segment length.
    n_segments : int
        Number of (overlapping) segments averaged, all records.
    """

    w: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64]
    nperseg: int
    n_segments: int

    def weights(self) -> NDArray[np.float64]:
        """Inverse-variance weights ``gamma^2 / (1 - gamma^2)`` of the H1 estimate (up to a constant)."""
        g = np.clip(self.coherence, 0.0, 1.0 - 1e-12)
        return g / (1.0 - g)

    def to_dict(self) -> dict[str, Any]:
        return {"nperseg": self.nperseg, "n_segments": self.n_segments, "n_frequencies": int(self.w.size),
                "median_coherence": float(np.median(self.coherence))}


def frf_estimate(
    u: ArrayLike | Sequence[ArrayLike],
    y: ArrayLike | Sequence[ArrayLike],
    *,
    nperseg: int | None = None,
) -> FRFEstimate:
    """Welch estimate of ``F(e^{iw})`` and the coherence, from one or several records.

    Cross and auto spectra (Hann window, 50 % overlap,
    :func:`scipy.signal.csd` and :func:`scipy.signal.welch`) are averaged over
    all records, weighted by their segment counts; ``F = S_uy / S_uu`` and
    ``gamma^2 = |S_uy|^2 / (S_uu S_yy)``.

    Parameters
    ----------
    u, y : array_like or list of array_like
        Input and output records (equal lengths pairwise).
    nperseg : int, optional
        Segment length; default ``min(256, N // 4)`` for the shortest record
        length ``N`` (at least 7 segments per record), and at least 8.
    """
    return welch_frf(Records.from_signals(u, y), nperseg=nperseg)


def welch_frf(records: Records, *, nperseg: int | None = None) -> FRFEstimate:
    """:func:`frf_estimate` of records already validated."""
    from scipy import signal

    shortest = records.shortest
    if nperseg is None:
        nperseg = max(min(256, shortest // 4), min(8, shortest))
    nperseg = as_nonneg_int(nperseg, "nperseg")
    if not 8 <= nperseg <= shortest:
        raise ValidationError(f"nperseg must lie in [8, {shortest}] (the shortest record); got {nperseg}")
    suu = syy = 0.0
    suy: Any = 0.0
    total = 0
    for a, b in records:
        n_seg = 1 + (a.size - nperseg) // (nperseg - nperseg // 2)  # scipy's default overlap
        _, p_uu = signal.welch(a, nperseg=nperseg, detrend=False)
        _, p_yy = signal.welch(b, nperseg=nperseg, detrend=False)
        f, p_uy = signal.csd(a, b, nperseg=nperseg, detrend=False)
        suu = suu + n_seg * p_uu
        syy = syy + n_seg * p_yy
        suy = suy + n_seg * p_uy
        total += n_seg
    suu_a = np.asarray(suu)
    if not np.all(suu_a > 0):
        raise ValidationError("u has no power at some frequencies (an all-zero record?); the FRF is undefined there")
    response = np.asarray(suy) / suu_a
    with np.errstate(invalid="ignore", divide="ignore"):
        coh = np.where(np.asarray(syy) > 0, np.abs(suy) ** 2 / (suu_a * np.asarray(syy)), 0.0)
    return FRFEstimate(2 * np.pi * np.asarray(f), response.astype(np.complex128), np.clip(coh, 0.0, 1.0),
                       nperseg, total)


def fit_rational_frf(
    w: ArrayLike,
    response: ArrayLike,
    *,
    n_poles: int,
    n_preview: int = 0,
    weights: ArrayLike | None = None,
    iterations: int = 30,
    max_radius: float = MAX_RADIUS,
) -> tuple[complex, ...]:
    """Poles, by location, of a rational fit to a frequency response (the ``"frf"`` route).

    Fits ``F(e^{iw}) ~ B / A`` with ``A = 1 + sum_{k=1}^{n} a_k e^{-iwk}`` and
    ``B = sum_{k=-d}^{n} b_k e^{-iwk}`` (``d = n_preview`` preview taps) by
    Sanathanan–Koerner iterations: each solves the real linear least-squares
    problem ``min sum_j w_j |B_j - F_j A_j|^2 / |A_j^{prev}|^2``. Roots of
    ``A`` inside the unit circle are causal poles, outside anti-causal ones; a
    bounded non-causal response on the unit circle has the same rational
    expression as a causal one, so no split is imposed.

    Parameters
    ----------
    w : array_like
        Frequencies in rad/sample.
    response : array_like of complex
    n_poles : int
        Denominator order, >= 1.
    n_preview : int
        Numerator taps at negative lags.
    weights : array_like, optional
        Non-negative weights per frequency (e.g. :meth:`FRFEstimate.weights`).
    iterations : int
        Sanathanan–Koerner iterations (the first is Levy's linearised fit).
    max_radius : float
        Basis-parameter radii are kept at most this (see module docstring).

    Returns
    -------
    tuple of complex
        Causal poles, then anti-causal ones.
    """
    w = np.asarray(w, dtype=float)
    f = np.asarray(response, dtype=complex)
    if w.ndim != 1 or f.shape != w.shape:
        raise ValidationError(f"w and response must be 1-D of equal length; got shapes {w.shape} and {f.shape}")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(f))):
        raise ValidationError("w and response must be finite")
    n = as_nonneg_int(n_poles, "n_poles")
    d = as_nonneg_int(n_preview, "n_preview")
    if n < 1:
        raise ValidationError(f"n_poles must be >= 1; got {n}")
    wt = np.ones_like(w) if weights is None else np.asarray(weights, dtype=float)
    if wt.shape != w.shape or not np.all(np.isfinite(wt)) or np.any(wt < 0):
        raise ValidationError("weights must be finite, non-negative and one per frequency")
    n_unknowns = (n + d + 1) + n
    if np.count_nonzero(wt) * 2 < n_unknowns:
        raise ValidationError(
            f"the fit has {n_unknowns} unknowns but only {np.count_nonzero(wt)} weighted frequencies "
            "(two equations each); lower n_poles or give more frequencies"
        )
    iterations = as_nonneg_int(iterations, "iterations")
    max_radius = as_max_radius(max_radius)
    eb = dtft_matrix(np.arange(-d, n + 1), w)
    ea = dtft_matrix(np.arange(1, n + 1), w)
    a = np.zeros(n)
    for _ in range(max(iterations, 1)):
        s = np.sqrt(wt) / np.maximum(np.abs(1.0 + ea @ a), 1e-12)
        m = np.hstack([eb, -f[:, None] * ea]) * s[:, None]
        rhs = f * s
        x = np.linalg.lstsq(np.vstack([m.real, m.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
        a_new = x[n + d + 1 :]
        if np.allclose(a_new, a, rtol=1e-12, atol=1e-14):
            a = a_new
            break
        a = a_new
    roots = np.roots(np.r_[1.0, a]).astype(np.complex128)
    inside = np.abs(roots) < 1.0
    return pole_locations(roots[inside], 1.0 / roots[~inside], max_radius)
