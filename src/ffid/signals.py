"""Signals: applying a non-causal FIR filter to a finite reference, and comparing signals.

Given ``F(q) = sum_{k=-n_ac}^{n_c} theta_k q^{-k}`` (paper eq. 2) and a
reference ``r`` on ``t = 0, ..., N-1`` (zero outside its record, the
``edges="zero"`` convention of ``docs/conventions.md``), the feedforward
signal of the serial arrangement of the paper's Fig. 1 is

.. math:: \\tilde r(t) = \\sum_{k=-n_{ac}}^{n_c} \\theta_k\\, r(t - k),
          \\qquad t = -n_{ac}, \\dots, N - 1 + n_c .

It is non-zero up to ``n_ac`` samples *before* the reference starts (the
pre-actuation that a non-minimum-phase system needs, paper Fig. 7) and up to
``n_c`` samples after it ends; outside that extended axis it is exactly zero.
On the original axis ``t = 0..N-1`` it equals ``Phi(r) theta`` with the
zero-edge regressor of :func:`ffid.regression.regressor`.

:func:`fit_percent` is the one fit measure of ffid (output fit, and the
fit of coefficients against true ones).
"""

from __future__ import annotations

import decimal
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.util.validation import ValidationError, as_nonneg_int, as_positive_float, as_signal, readonly

__all__ = ["FeedforwardSignal", "NonCausalFilter", "apply_fir", "as_fir", "fit_percent", "sample_times"]


@runtime_checkable
class NonCausalFilter(Protocol):
    """Anything with contiguous increasing integer ``lags`` and ``coef`` beside them.

    :class:`ffid.estimation.FIRResult`, :class:`ffid.feedforward.StableInverse` and
    :class:`ffid.feedforward.ZPETC` are such filters.
    """

    @property
    def lags(self) -> NDArray[np.int64]: ...  # pragma: no cover

    @property
    def coef(self) -> NDArray[np.float64]: ...  # pragma: no cover


def as_fir(filt: Any, *, n_ac: int | None = None) -> tuple[NDArray[np.float64], int, int]:
    """Return ``(coef, n_ac, n_c)`` of a non-causal FIR given as an object or an array.

    Parameters
    ----------
    filt : NonCausalFilter or array_like
        An object with ``lags`` and ``coef`` (lags ``-n_ac..n_c``, contiguous,
        increasing), or the coefficients themselves in lag order.
    n_ac : int, optional
        Required (and only allowed) when `filt` is an array: the number of
        anti-causal lags; then ``n_c = len(coef) - 1 - n_ac``.
    """
    if hasattr(filt, "lags") and hasattr(filt, "coef"):
        if n_ac is not None:
            raise ValidationError(
                "n_ac must not be given with a filter object (its lags fix the window); "
                f"got n_ac={n_ac!r}"
            )
        coef = as_signal(filt.coef, "filter coef")
        lags = np.asarray(filt.lags)
        if lags.shape != coef.shape or lags.dtype.kind not in "iu":
            raise ValidationError(
                f"filter lags must be integers with the shape of coef {coef.shape}; got "
                f"dtype {lags.dtype} and shape {lags.shape}"
            )
        lo, hi = int(lags[0]), int(lags[-1])
        if lo > 0 or hi < 0 or not np.array_equal(lags, np.arange(lo, hi + 1)):
            raise ValidationError(
                "filter lags must be the contiguous window -n_ac..n_c (n_ac, n_c >= 0); got "
                f"lags from {lo} to {hi} ({lags.size} values)"
            )
        return coef, -lo, hi
    if n_ac is None:
        raise ValidationError(
            "n_ac must be given when the filter is an array of coefficients (lag order "
            "-n_ac..n_c, docs/conventions.md); got n_ac=None"
        )
    coef = as_signal(filt, "coef")
    n_ac = as_nonneg_int(n_ac, "n_ac")
    if n_ac > coef.size - 1:
        raise ValidationError(
            f"n_ac must be at most len(coef) - 1 = {coef.size - 1}; got {n_ac}"
        )
    return coef, n_ac, coef.size - 1 - n_ac


@dataclass(frozen=True)
class FeedforwardSignal:
    """A feedforward signal ``F(q) r`` on its sample axis.

    Attributes
    ----------
    t : ndarray of int
        Sample indices; ``-n_ac .. N-1+n_c`` for the full signal, ``0 .. N-1``
        when clipped. ``t = 0`` is the first sample of the reference.
    values : ndarray
        ``r_tilde(t)``.
    n_samples : int
        Length ``N`` of the reference.
    n_ac, n_c : int
        Window of the filter that produced the signal.
    """

    t: NDArray[np.int64]
    values: NDArray[np.float64]
    n_samples: int
    n_ac: int
    n_c: int

    @property
    def clipped(self) -> bool:
        """True when the signal is restricted to the reference axis ``0..N-1``."""
        return int(self.t[0]) == 0 and self.t.size == self.n_samples

    def clip(self) -> "FeedforwardSignal":
        """The signal on the reference axis ``t = 0..N-1`` only."""
        keep = (self.t >= 0) & (self.t < self.n_samples)
        return FeedforwardSignal(readonly(self.t[keep]), readonly(self.values[keep]),
                                 self.n_samples, self.n_ac, self.n_c)

    @property
    def pre_actuation(self) -> NDArray[np.float64]:
        """The part before the reference starts (``t < 0``); empty when clipped."""
        return self.values[self.t < 0]

    @property
    def tail(self) -> NDArray[np.float64]:
        """The part after the reference ends (``t >= N``); empty when clipped."""
        return self.values[self.t >= self.n_samples]

    def time(self, *, dt: float) -> NDArray[np.float64]:
        """Times ``t * dt`` in seconds (the reference starts at 0), as :func:`sample_times` gives them."""
        return sample_times(self.t, dt)

    def on(self, t: ArrayLike) -> NDArray[np.float64]:
        """Values at the sample indices `t` (zero outside the stored axis)."""
        t = np.asarray(t, dtype=np.int64)
        out = np.zeros(t.shape)
        idx = t - int(self.t[0])
        ok = (idx >= 0) & (idx < self.t.size)
        out[ok] = self.values[idx[ok]]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "t": self.t.tolist(),
            "values": self.values.tolist(),
            "n_samples": self.n_samples,
            "n_ac": self.n_ac,
            "n_c": self.n_c,
        }


def apply_fir(
    filt: NonCausalFilter | ArrayLike,
    r: ArrayLike,
    *,
    n_ac: int | None = None,
    clip: bool = False,
) -> FeedforwardSignal:
    """Feedforward signal ``r_tilde = F(q) r`` of a non-causal FIR on a finite reference.

    Parameters
    ----------
    filt : FIRResult, StableInverse, ZPETC or array_like
        The filter: an object with ``lags`` (``-n_ac..n_c``) and ``coef``, or
        the coefficients in lag order (then give `n_ac`).
    r : array_like, shape (N,)
        Reference on ``t = 0..N-1``, zero outside its record.
    n_ac : int, optional
        Anti-causal lags of an array `filt` (not allowed with an object).
    clip : bool
        Return only ``t = 0..N-1`` (what the regression ``Phi(r) theta`` gives)
        instead of the extended axis ``t = -n_ac..N-1+n_c``.

    Returns
    -------
    FeedforwardSignal

    Notes
    -----
    ``r_tilde(t) = sum_k theta_k r(t - k)`` (paper eq. 2 applied to ``r``); the
    full linear convolution of ``r`` with ``theta`` has ``N + n_ac + n_c``
    samples and its index ``j`` is the time ``t = j - n_ac``. The direct
    convolution is exact (no FFT rounding).

    Examples
    --------
    >>> import numpy as np
    >>> ff = apply_fir([1.0, 0.5, 0.0], [1.0, 2.0], n_ac=1)   # r(t+1) + 0.5 r(t)
    >>> ff.t.tolist(), ff.values.tolist()
    ([-1, 0, 1, 2], [1.0, 2.5, 1.0, 0.0])
    """
    coef, n_ac_, n_c = as_fir(filt, n_ac=n_ac)
    r = as_signal(r, "r")
    if not isinstance(clip, (bool, np.bool_)):
        raise TypeError(f"clip must be a bool; got {type(clip).__name__}")
    values = np.convolve(r, coef)
    t = np.arange(-n_ac_, r.size + n_c, dtype=np.int64)
    out = FeedforwardSignal(readonly(t), readonly(values), r.size, n_ac_, n_c)
    return out.clip() if clip else out


def fit_percent(reference: ArrayLike, estimate: ArrayLike, *, centred: bool = True) -> float | None:
    """``100 (1 - ||reference - estimate|| / ||reference - c||)``, the fit in percent.

    With ``centred=True`` (default) ``c = mean(reference)``: the
    system-identification output fit (MATLAB's ``compare``). With
    ``centred=False`` ``c = 0``: the fit of estimated coefficients to true
    ones, ``100 (1 - ||theta_hat - theta0|| / ||theta0||)`` (the paper's Case I
    measure, with ``reference = theta0``). None when the denominator is zero
    (a constant reference, or a zero one without centring).
    """
    ref = np.asarray(reference, dtype=float)
    est = np.asarray(estimate, dtype=float)
    if ref.shape != est.shape:
        raise ValidationError(f"reference and estimate must have the same shape; got {ref.shape} and {est.shape}")
    den = np.linalg.norm(ref - ref.mean()) if centred else np.linalg.norm(ref)
    if den == 0.0:
        return None
    return float(100.0 * (1.0 - np.linalg.norm(ref - est) / den))


def sample_times(t: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Times ``t * dt`` in seconds of the sample indices `t`, to the decimals of `dt`.

    The product in floating point gives ``-199 * 0.05 = -9.950000000000001``; the
    times here are the doubles nearest to the decimal products (``-9.95``), so
    that files print them as written. The difference is below one unit in the
    last place.

    Parameters
    ----------
    t : array_like of int
        Sample indices.
    dt : float
        Sampling time in seconds, > 0.

    Returns
    -------
    ndarray of float
        The times; ``t * dt`` unchanged where the decimal product has more than
        15 decimals or does not fit in 15 significant digits.

    Examples
    --------
    >>> sample_times([-199, 0, 3], 0.05).tolist()
    [-9.95, 0.0, 0.15]
    """
    dt = as_positive_float(dt, "dt")
    times = np.asarray(t) * dt
    exponent = decimal.Decimal(repr(dt)).as_tuple().exponent
    decimals = max(0, -int(exponent))
    if decimals > 15 or times.size == 0 or np.max(np.abs(times)) * 10.0**decimals >= 1e15:
        return times
    return np.round(times, decimals) + 0.0  # + 0.0: no negative zeros
