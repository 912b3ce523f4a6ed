"""Periodic excitation: finding the period of a signal, averaging over periods, and the noise
variance from the period-to-period variation.

A record of ``M`` whole periods of length ``P`` of a periodic input ``u`` and the output
``y(t) = F(q) u(t) + v(t)`` in steady state holds ``M`` repetitions of the same noise-free
output, ``y_m(t) = y_0(t) + v_m(t)`` (``t = 0..P-1``, period ``m = 0..M-1``). Then

* the **average** over periods, ``ybar(t) = (1/M) sum_m y_m(t)``, is one period of the output
  with noise ``vbar`` of variance ``sigma^2 / M`` (white noise, independent between periods);
* the **sample variance across periods**,

  .. math:: \\hat\\sigma^2 = \\frac{1}{P (M - 1)} \\sum_{t=0}^{P-1} \\sum_{m=0}^{M-1}
            (y_m(t) - \\bar y(t))^2,

  is an unbiased estimate of ``sigma^2`` that does not depend on the model (its ``P (M - 1)``
  degrees of freedom are those of the variation about the period mean).

The averaged period is fitted with ``edges="periodic"`` (``docs/conventions.md``):
``ffid.fit_fir(u, y, ..., edges="periodic", period=P, noise_variance="periods")``.

May import :mod:`ffid.util` (layer 1, beside :mod:`ffid.signals`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

from ffid.util.validation import ValidationError, as_signal, readonly

__all__ = ["DetectedPeriod", "PeriodAverage", "detect_period", "period_average", "DEFAULT_MIN_CORRELATION"]

#: Smallest correlation between a signal and itself one period later that
#: :func:`detect_period` calls periodic (a periodic signal in white noise of equal power gives 0.5).
DEFAULT_MIN_CORRELATION = 0.5


@dataclass(frozen=True)
class DetectedPeriod:
    """A period found by :func:`detect_period`.

    Attributes
    ----------
    period : int
        The period in samples.
    correlation : float
        How periodic the signal is: the correlation coefficient of ``x(t)`` and ``x(t + period)``
        over the samples where both exist (1 for a signal that repeats exactly; about
        ``S / (S + N)`` for a periodic signal of power ``S`` in white noise of power ``N``).
    n_periods : int
        Whole periods in the signal, ``len(x) // period``.
    """

    period: int
    correlation: float
    n_periods: int


def _lag_correlation(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``rho(m)``, ``m = 0..N-1``: correlation coefficient of ``x(0..N-1-m)`` and ``x(m..N-1)``.

    Sums over the overlap only (linear, not circular, correlation by FFT), normalised by the
    energies of the two overlapping segments, so that a signal that repeats exactly after ``m``
    samples has ``rho(m) = 1`` whatever the overlap.
    """
    n = x.size
    nfft = scipy.fft.next_fast_len(2 * n - 1, real=True)
    fx = scipy.fft.rfft(x, nfft)
    cross = scipy.fft.irfft(np.conj(fx) * fx, nfft)[:n]  # sum_t x(t) x(t + m)
    energy = np.concatenate([[0.0], np.cumsum(x * x)])
    head = energy[n - np.arange(n)]                      # sum_{t < N - m} x(t)^2
    tail = energy[n] - energy[np.arange(n)]              # sum_{t >= m} x(t)^2
    den = np.sqrt(head * tail)
    out = np.zeros(n)
    ok = den > 0
    out[ok] = cross[ok] / den[ok]
    return np.clip(out, -1.0, 1.0)


def detect_period(
    x: ArrayLike,
    *,
    min_period: int = 2,
    max_period: int | None = None,
    min_correlation: float = DEFAULT_MIN_CORRELATION,
) -> DetectedPeriod | None:
    """The period of a signal that repeats (exactly or nearly), from its lag correlation.

    Parameters
    ----------
    x : array_like, shape (N,)
        The signal (typically the designed input ``u``: a multisine or periodic noise).
    min_period : int
        Shortest period considered (default 2).
    max_period : int, optional
        Longest period considered; default ``N // 2`` (at least two periods in the record).
    min_correlation : float
        Smallest correlation (``DetectedPeriod.correlation``) accepted as periodic, in (0, 1].

    Returns
    -------
    DetectedPeriod or None
        None when no lag in ``min_period..max_period`` reaches `min_correlation` (an aperiodic
        signal, or fewer than two periods in the record) or the signal is constant.

    Notes
    -----
    With the mean removed, ``rho(m)`` is the correlation coefficient of ``x(t)`` and
    ``x(t + m)`` over their overlap. Lags up to the first one where ``rho`` turns negative are
    skipped (a smooth signal is strongly correlated with itself a few samples later; a
    zero-mean periodic signal's correlation must turn negative within a period). Of the
    remaining lags, the largest ``rho`` is found, and the period is the smallest lag that is a
    local maximum of ``rho`` and comes close to that largest value (within
    ``min(0.5 (1 - best), 0.1 best) + 1e-9``: the noise's share of the shortfall): a multiple
    of the period correlates as well as the period itself, and the smallest such lag is the
    period. It is returned if its own ``rho`` reaches `min_correlation`.

    Examples
    --------
    >>> import numpy as np
    >>> u = np.tile(np.random.default_rng(0).standard_normal(50), 6)
    >>> found = detect_period(u)
    >>> found.period, round(found.correlation, 12), found.n_periods
    (50, 1.0, 6)
    """
    x = as_signal(x, "x")
    n = x.size
    if isinstance(min_period, bool) or not isinstance(min_period, (int, np.integer)) or min_period < 1:
        raise ValidationError(f"min_period must be an integer >= 1; got {min_period!r}")
    if max_period is None:
        max_period = n // 2
    elif isinstance(max_period, bool) or not isinstance(max_period, (int, np.integer)) or max_period < min_period:
        raise ValidationError(f"max_period must be an integer >= min_period={min_period}; got {max_period!r}")
    max_period = min(int(max_period), n - 1)
    if not isinstance(min_correlation, (int, float, np.floating)) or not 0 < float(min_correlation) <= 1:
        raise ValidationError(f"min_correlation must be a number in (0, 1]; got {min_correlation!r}")
    centred = x - x.mean()
    if max_period < min_period or not np.any(centred):
        return None
    rho = _lag_correlation(centred)
    negative = np.flatnonzero(rho[1:] < 0)
    if negative.size == 0:
        return None
    first = max(int(negative[0]) + 1, int(min_period))
    if first > max_period:
        return None
    lags = np.arange(first, max_period + 1)
    values = rho[first: max_period + 1]
    best = float(values.max())
    # local maxima (a lag at the end of the range counts if it is above its left neighbour)
    left = rho[lags - 1]
    right = np.where(lags + 1 < n, rho[np.minimum(lags + 1, n - 1)], -np.inf)
    peaks = (values >= left) & (values >= right)
    good = peaks & (values >= best - _tolerance(best))
    m = int(lags[np.flatnonzero(good)[0]]) if np.any(good) else int(lags[int(np.argmax(values))])
    if rho[m] < min_correlation:
        return None
    return DetectedPeriod(period=m, correlation=float(rho[m]), n_periods=n // m)


def _tolerance(best: float) -> float:
    """How far below the best correlation a smaller lag may be and still be the period: half the
    shortfall from 1 (the noise's share), at most a tenth of the best, and 1e-9 for rounding, so
    that a signal that repeats exactly after ``P`` samples is not taken for one that nearly
    repeats sooner."""
    return min(0.5 * (1.0 - best), 0.1 * best) + 1e-9


@dataclass(frozen=True)
class PeriodAverage:
    """Records averaged over their periods (:func:`period_average`).

    Attributes
    ----------
    u, y : tuple of ndarray, shape (period,)
        The average period of each record.
    period : int
    n_periods : tuple of int
        Whole periods of each record.
    noise_variance : float or None
        ``hat sigma^2``: the sample variance of ``y`` across periods, pooled over records
        (unbiased for the variance of the noise of one sample); None with a single period.
    dof : int
        Its degrees of freedom, ``sum_i P (M_i - 1)``.
    input_variance : float or None
        The same for ``u``: 0 for an exactly periodic input. The average is right only for
        an input that repeats (up to noise that is small against its variation).
    """

    u: tuple[NDArray[np.float64], ...]
    y: tuple[NDArray[np.float64], ...]
    period: int
    n_periods: tuple[int, ...]
    noise_variance: float | None
    dof: int
    input_variance: float | None

    @property
    def noise_variance_of_mean(self) -> float | None:
        """Noise variance of an averaged sample, ``hat sigma^2 / M`` (all records the same ``M``)."""
        if self.noise_variance is None:
            return None
        if len(set(self.n_periods)) != 1:
            raise ValidationError(
                f"the averaged records must hold the same number of periods for one noise variance of "
                f"the average; got {list(self.n_periods)}"
            )
        return self.noise_variance / self.n_periods[0]

    def to_dict(self) -> dict[str, Any]:
        return {"period": self.period, "n_periods": list(self.n_periods), "noise_variance": self.noise_variance,
                "dof": self.dof, "input_variance": self.input_variance}


def _periods(x: NDArray[np.float64], period: int, name: str) -> NDArray[np.float64]:
    if x.size % period:
        raise ValidationError(
            f"{name} must hold whole periods: its length {x.size} is not a multiple of period={period} "
            f"({x.size // period} periods and {x.size % period} samples; trim the record to "
            f"{x.size // period * period} samples, e.g. drop the first {x.size % period} with their transient)"
        )
    return x.reshape(-1, period)


def _as_list(x: Any, name: str) -> list[NDArray[np.float64]]:
    if isinstance(x, (list, tuple)) and len(x) > 0 and all(np.ndim(r) >= 1 for r in x):
        return [as_signal(r, f"{name}[{i}]") for i, r in enumerate(x)]
    return [as_signal(x, name)]


def period_average(u: ArrayLike, y: ArrayLike, period: int) -> PeriodAverage:
    """Average one or several records over their periods.

    Parameters
    ----------
    u, y : array_like or list of array_like
        Input and output of one record, or lists of records; each record holds whole periods
        (its length a multiple of `period`; drop the transient at the start first).
    period : int
        The period in samples (:func:`detect_period` finds it from ``u``).

    Returns
    -------
    PeriodAverage
        The average period of each record, and the noise variance from the period-to-period
        variation of ``y`` (module docstring).

    Notes
    -----
    With ``M`` periods ``y_m`` of a record, ``ybar = mean_m y_m`` and
    ``hat sigma^2 = sum_{t, m} (y_m(t) - ybar(t))^2 / (P (M - 1))``; several records pool their
    sums of squares and degrees of freedom. For noise that is white (or at least uncorrelated
    between periods) of variance ``sigma^2``, ``E hat sigma^2 = sigma^2`` and the average has
    noise variance ``sigma^2 / M``, whatever the model.
    """
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise ValidationError(f"period must be a positive integer (samples); got {period!r}")
    period = int(period)
    us, ys = _as_list(u, "u"), _as_list(y, "y")
    if len(us) != len(ys):
        raise ValidationError(f"u and y must hold the same number of records; got {len(us)} and {len(ys)}")
    u_avg, y_avg, counts = [], [], []
    ss_y = ss_u = 0.0
    dof = 0
    for i, (ui, yi) in enumerate(zip(us, ys)):
        label = "" if len(us) == 1 else f"[{i}]"
        if ui.size != yi.size:
            raise ValidationError(f"u{label} and y{label} must have equal lengths; got {ui.size} and {yi.size}")
        pu, py = _periods(ui, period, f"u{label}"), _periods(yi, period, f"y{label}")
        mu, my = pu.mean(axis=0), py.mean(axis=0)
        u_avg.append(readonly(mu))
        y_avg.append(readonly(my))
        counts.append(pu.shape[0])
        ss_y += float(np.sum((py - my) ** 2))
        ss_u += float(np.sum((pu - mu) ** 2))
        dof += period * (pu.shape[0] - 1)
    return PeriodAverage(u=tuple(u_avg), y=tuple(y_avg), period=period, n_periods=tuple(counts),
                         noise_variance=ss_y / dof if dof else None, dof=dof,
                         input_variance=ss_u / dof if dof else None)
