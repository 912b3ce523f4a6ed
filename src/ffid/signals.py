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

When the coefficients have a covariance ``Cov`` (the posterior of a kernel
fit, ``FIRResult.cov``), ``r_tilde(t) = phi_t^T theta`` has the variance
``phi_t^T Cov phi_t`` (``phi_t`` holds ``r(t - k)``, ``k = -n_ac..n_c``):
:attr:`FeedforwardSignal.std`, computed by :func:`convolution_std` without
forming ``Phi_r Cov Phi_r^T`` (``docs/uncertainty.md``).

:func:`fit_percent` is the one fit measure of ffid (output fit, and the
fit of coefficients against true ones).
"""

from __future__ import annotations

import decimal
import functools
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.util.blas import blas_threads
from ffid.util.validation import (ValidationError, as_nonneg_int, as_positive_float, as_real_array, as_signal,
                                  readonly)

__all__ = ["FeedforwardSignal", "NonCausalFilter", "apply_fir", "as_fir", "as_mimo_fir", "convolution_std", "fit_percent",
           "sample_times"]

#: Memory for one block of convolved factor columns in :func:`convolution_std`.
_BLOCK_BYTES = 32 * 2**20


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


def _window_of(lags: NDArray[np.int64]) -> tuple[int, int]:
    """``(n_ac, n_c)`` of a filter's lags, which must be the contiguous window ``-n_ac..n_c``."""
    lo, hi = int(lags[0]), int(lags[-1])
    if lo > 0 or hi < 0 or not np.array_equal(lags, np.arange(lo, hi + 1)):
        raise ValidationError(
            "filter lags must be the contiguous window -n_ac..n_c (n_ac, n_c >= 0); got "
            f"lags from {lo} to {hi} ({lags.size} values)"
        )
    return -lo, hi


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
        return (coef, *_window_of(lags))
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
    """A feedforward signal ``F(q) r`` on its sample axis, with its standard deviation.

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
    std : ndarray or None
        Standard deviation of ``r_tilde(t)`` on :attr:`t` under the covariance of
        the filter's coefficients (``sqrt(phi_t^T Cov phi_t)``); None when the
        filter has none (least squares, a model file saved without the
        covariance, a model-based inverse). Computed on first access from
        ``std_source`` (it may form the filter's covariance first), then kept.
    std_source : ndarray, callable or None
        What :attr:`std` comes from: the array itself, or a function of no
        arguments returning it (or None).
    """

    t: NDArray[np.int64]
    values: NDArray[np.float64]
    n_samples: int
    n_ac: int
    n_c: int
    std_source: Any = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def std(self) -> NDArray[np.float64] | None:
        """Standard deviation of the signal on :attr:`t` (None without a covariance)."""
        source = self.std_source
        return readonly(source() if callable(source) else source)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        # pickles hold the standard deviation, not the function that computes it
        state["std_source"] = state["std"] = self.std
        return state

    @property
    def clipped(self) -> bool:
        """True when the signal is restricted to the reference axis ``0..N-1``."""
        return int(self.t[0]) == 0 and self.t.size == self.n_samples

    def clip(self) -> "FeedforwardSignal":
        """The signal on the reference axis ``t = 0..N-1`` only (its std likewise)."""
        keep = (self.t >= 0) & (self.t < self.n_samples)
        source = None if self.std_source is None else _part_of_std(self, keep)
        return FeedforwardSignal(readonly(self.t[keep]), readonly(self.values[keep]),
                                 self.n_samples, self.n_ac, self.n_c, source)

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
        return _on_axis(self.t, self.values, t)

    def std_on(self, t: ArrayLike) -> NDArray[np.float64] | None:
        """The standard deviation at the sample indices `t` (zero outside the stored axis;
        None without one)."""
        std = self.std
        return None if std is None else _on_axis(self.t, std, t)

    def lower(self, band: float = 1.96) -> NDArray[np.float64]:
        """``values - band * std``: the lower edge of the band of `band` standard deviations.

        Raises
        ------
        ValidationError
            If the signal has no standard deviation (its filter has no covariance).
        """
        return self.values - self._band_width(band)

    def upper(self, band: float = 1.96) -> NDArray[np.float64]:
        """``values + band * std``: the upper edge of the band (see :meth:`lower`)."""
        return self.values + self._band_width(band)

    def _band_width(self, band: float) -> NDArray[np.float64]:
        band = as_positive_float(band, "band")
        std = self.std
        if std is None:
            raise ValidationError(
                "the feedforward signal has no standard deviation: its filter has no covariance "
                "(least squares, a model file saved without --save-cov, or an array filter "
                "applied without cov=); got std=None"
            )
        return band * std

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form; ``"std"`` is present when the signal has one."""
        std = self.std
        return {
            "t": self.t.tolist(),
            "values": self.values.tolist(),
            "n_samples": self.n_samples,
            "n_ac": self.n_ac,
            "n_c": self.n_c,
            **({} if std is None else {"std": std.tolist()}),
        }


def _on_axis(axis: NDArray[np.int64], values: NDArray[np.float64], t: ArrayLike) -> NDArray[np.float64]:
    """`values` (given on the contiguous `axis`) at the indices `t`, zero outside."""
    t = np.asarray(t, dtype=np.int64)
    out = np.zeros(t.shape + values.shape[1:])
    idx = t - int(axis[0])
    ok = (idx >= 0) & (idx < axis.size)
    out[ok] = values[idx[ok]]
    return out


def _part_of_std(signal: FeedforwardSignal, keep: NDArray[np.bool_]) -> Callable[[], Any]:
    """A source for the std of a part of `signal`: its std at `keep`, formed when asked."""

    def part() -> NDArray[np.float64] | None:
        std = signal.std
        return None if std is None else std[keep]

    return part


def _covariance_factor(cov: NDArray[np.float64], name: str, *, rtol: float | None = None) -> NDArray[np.float64]:
    """``C`` with ``C C^T = cov`` (to round-off): a Cholesky factor, or fewer columns for a
    rank-deficient `cov`.

    A positive definite `cov` (and ``rtol=None``) gives its Cholesky factor (``n_theta^3 / 3``
    flops). When that fails, or with `rtol`, an eigendecomposition ``cov = V diag(w) V^T``:
    eigenvalues below ``rtol * max(w)`` (default ``n_theta * eps``: rounding of a
    rank-deficient covariance, negative ones included) are dropped, so a covariance of rank
    ``q`` gives ``q`` columns and a zero covariance none.
    """
    n = cov.shape[0]
    sym = 0.5 * (cov + cov.T)
    if rtol is None:
        try:
            with blas_threads("factor"):
                return np.linalg.cholesky(sym)
        except np.linalg.LinAlgError:
            pass  # singular or nearly: keep only the directions that carry variance
    with blas_threads("factor"):
        w, v = np.linalg.eigh(sym)
    top = float(w[-1])
    if top <= 0.0:
        if w[0] < 0.0:
            raise ValidationError(f"{name} must be positive semi-definite; got an eigenvalue {w[0]:.3g} "
                                  f"and none above {top:.3g}")
        return np.zeros((n, 0))
    if w[0] < -np.sqrt(np.finfo(float).eps) * top:
        raise ValidationError(
            f"{name} must be positive semi-definite; got an eigenvalue {w[0]:.3g} against a largest of {top:.3g}"
        )
    tol = (n * np.finfo(float).eps if rtol is None else rtol) * top
    keep = w > tol
    return v[:, keep] * np.sqrt(w[keep])


def _as_covariance(cov: ArrayLike, name: str, n_theta: int | None = None) -> NDArray[np.float64]:
    """A finite, symmetric (to round-off), non-empty square array (``n_theta x n_theta`` if given)."""
    arr = as_real_array(cov, name)
    n = arr.shape[0] if arr.ndim == 2 and arr.shape[0] == arr.shape[1] and arr.size else None
    if n is None or (n_theta is not None and n != n_theta):
        want = "a non-empty square matrix" if n_theta is None else f"an {n_theta}x{n_theta} matrix (n_theta of the filter)"
        raise ValidationError(f"{name} must be {want}; got shape {arr.shape}")
    size = float(np.max(np.abs(arr)))
    asym = float(np.max(np.abs(arr - arr.T)))
    if asym > 1e-8 * size:
        raise ValidationError(f"{name} must be symmetric; got max |cov - cov^T| = {asym:.3g} against max |cov| = {size:.3g}")
    return arr


def convolution_std(
    r: ArrayLike,
    cov: ArrayLike,
    *,
    rtol: float | None = None,
) -> NDArray[np.float64]:
    """Standard deviation of the full convolution ``r * theta`` for ``theta ~ (., cov)``.

    Parameters
    ----------
    r : array_like, shape (N,) or (N, m)
        The signal (zero outside its record); ``m`` columns for one output of a MIMO
        filter, ``sum_j r_j * theta_j``.
    cov : array_like, shape (n_theta, n_theta) or (m n_theta, m n_theta)
        Covariance of the coefficients ``theta`` (lag order; for ``m`` columns the
        coefficients of the ``m`` inputs stacked input by input), symmetric positive
        semi-definite.
    rtol : float, optional
        Eigenvalues of `cov` below ``rtol`` times the largest are dropped. By default a
        positive definite `cov` is used whole (its Cholesky factor) and a singular one
        loses the eigenvalues below ``n_theta * eps`` times the largest (rounding).

    Returns
    -------
    ndarray, shape (N + n_theta - 1,)
        ``sqrt(phi_j^T cov phi_j)`` where ``phi_j`` holds ``r(j - i)``,
        ``i = 0..n_theta-1``: index ``j`` of ``numpy.convolve(r, theta)``, which is the
        time ``t = j - n_ac`` of :func:`apply_fir` (see :attr:`FeedforwardSignal.std`).

    Notes
    -----
    With ``cov = C C^T`` (``C`` the Cholesky factor, or for a singular `cov` the ``q < n_theta``
    eigenvectors kept, scaled by the square roots of their eigenvalues),
    ``phi_j^T cov phi_j = sum_i (r * c_i)(j)^2``:
    ``q`` convolutions of `r` with the columns of ``C`` by overlap-add FFT
    (:func:`scipy.signal.oaconvolve`), done in blocks of columns whose squares are
    summed, so that memory is ``O(N * block)`` and time ``O(n_theta^3 + q N log n_theta)``;
    ``Phi_r cov Phi_r^T`` (``N x N``) and the ``(N + n_theta - 1) x n_theta``
    regressor are never formed.
    """
    if np.ndim(r) == 2:
        x = as_real_array(r, "r")
        if x.shape[0] < 1 or x.shape[1] < 1:
            raise ValidationError(f"r must have shape (N, m) with N, m >= 1; got shape {x.shape}")
        cov = _as_covariance(cov, "cov")
        if cov.shape[0] % x.shape[1]:
            raise ValidationError(
                f"cov must be (m n_theta) x (m n_theta) for r with m = {x.shape[1]} columns; got shape {cov.shape}"
            )
        if rtol is not None:
            rtol = as_positive_float(rtol, "rtol")
        return _mimo_std_from_factor(x, _covariance_factor(cov, "cov", rtol=rtol))
    r = as_signal(r, "r")
    cov = _as_covariance(cov, "cov")
    if rtol is not None:
        rtol = as_positive_float(rtol, "rtol")
    return _std_from_factor(r, _covariance_factor(cov, "cov", rtol=rtol))


def _std_from_factor(r: NDArray[np.float64], factor: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sqrt(sum_i (r * c_i)^2)`` over the columns ``c_i`` of `factor`, in blocks of columns."""
    n_theta, q = factor.shape
    length = r.size + n_theta - 1
    var = np.zeros(length)
    if q == 0 or not np.any(r):
        return var
    import scipy.signal  # imported here: it costs ~1 s, and `import ffid` need not pay it

    block = int(max(1, min(q, _BLOCK_BYTES // (8 * 4 * length))))
    for start in range(0, q, block):
        part = scipy.signal.oaconvolve(r[:, None], factor[:, start:start + block], axes=0)
        var += np.einsum("ij,ij->i", part, part)
    return np.sqrt(var)


def apply_fir(
    filt: NonCausalFilter | ArrayLike,
    r: ArrayLike,
    *,
    n_ac: int | None = None,
    clip: bool = False,
    cov: ArrayLike | None = None,
) -> FeedforwardSignal:
    """Feedforward signal ``r_tilde = F(q) r`` of a non-causal FIR on a finite reference.

    Parameters
    ----------
    filt : FIRResult, StableInverse, ZPETC or array_like
        The filter: an object with ``lags`` (``-n_ac..n_c``) and ``coef``, or
        the coefficients in lag order (then give `n_ac`). Coefficients of shape
        ``(p, m, n_theta)`` are a MIMO filter (entry ``[i, j]`` the FIR from input
        ``j`` to output ``i``; :class:`ffid.feedforward.MIMOStableInverse`, a MIMO
        ``FIRResult``): see Notes.
    r : array_like, shape (N,) or (N, m)
        Reference on ``t = 0..N-1``, zero outside its record; one column per input
        of a MIMO filter.
    n_ac : int, optional
        Anti-causal lags of an array `filt` (not allowed with an object).
    clip : bool
        Return only ``t = 0..N-1`` (what the regression ``Phi(r) theta`` gives)
        instead of the extended axis ``t = -n_ac..N-1+n_c``.
    cov : array_like, shape (n_theta, n_theta), optional
        Covariance of the coefficients, for the signal's :attr:`~FeedforwardSignal.std`.
        By default the filter's own ``cov`` (``FIRResult.cov``) when it has one; give it
        for an array filter (or to use another covariance for an object).

    Returns
    -------
    FeedforwardSignal
        Its ``std`` is computed on first access (:func:`convolution_std`), so a caller
        who does not use it does not pay for it; None without a covariance.

    Notes
    -----
    ``r_tilde(t) = sum_k theta_k r(t - k)`` (paper eq. 2 applied to ``r``); the
    full linear convolution of ``r`` with ``theta`` has ``N + n_ac + n_c``
    samples and its index ``j`` is the time ``t = j - n_ac``. The direct
    convolution is exact (no FFT rounding). The variance is
    ``var(t) = phi_t^T Cov phi_t`` with ``phi_t`` holding ``r(t - k)``,
    ``k = -n_ac..n_c`` (:func:`convolution_std`).

    **MIMO.** With ``coef`` of shape ``(p, m, n_theta)`` and ``r`` of shape ``(N, m)``,
    ``r_tilde_i(t) = sum_j sum_k theta_{ij,k} r_j(t - k)`` for ``i = 0..p-1``: the signal's
    ``values`` have shape ``(N + n_ac + n_c, p)`` on the same extended axis (every output
    with its pre-actuation), each column the sum of SISO :func:`apply_fir` of the entries of
    its row. `cov` is then one covariance per output, shape ``(p, m n_theta, m n_theta)``,
    of that output's coefficients stacked input by input (``[theta_i0; theta_i1; ...]``,
    each in lag order), and ``std`` has the shape of ``values``. A ``(1, 1, n_theta)``
    filter on an ``(N, 1)`` reference gives the SISO numbers in one column.

    Examples
    --------
    >>> import numpy as np
    >>> ff = apply_fir([1.0, 0.5, 0.0], [1.0, 2.0], n_ac=1)   # r(t+1) + 0.5 r(t)
    >>> ff.t.tolist(), ff.values.tolist()
    ([-1, 0, 1, 2], [1.0, 2.5, 1.0, 0.0])
    """
    if not isinstance(clip, (bool, np.bool_)):
        raise TypeError(f"clip must be a bool; got {type(clip).__name__}")
    if _is_mimo(filt):
        return _apply_mimo_fir(filt, r, n_ac=n_ac, clip=bool(clip), cov=cov)
    coef, n_ac_, n_c = as_fir(filt, n_ac=n_ac)
    r = as_signal(r, "r")
    values = np.convolve(r, coef)
    t = np.arange(-n_ac_, r.size + n_c, dtype=np.int64)
    out = FeedforwardSignal(readonly(t), readonly(values), r.size, n_ac_, n_c, _std_source(filt, r, cov, coef.size))
    return out.clip() if clip else out


def _std_source(filt: Any, r: NDArray[np.float64], cov: ArrayLike | None, n_theta: int) -> Any:
    """What the std of ``F(q) r`` comes from: an explicit `cov` (checked now), the filter's
    ``cov`` (read when the std is asked for), or nothing."""
    if cov is not None:
        factor = _covariance_factor(_as_covariance(cov, "cov", n_theta), "cov")
        return lambda: _std_from_factor(r, factor)
    if not (hasattr(filt, "lags") and hasattr(filt, "coef")):
        return None  # an array of coefficients, without cov=

    def from_filter() -> NDArray[np.float64] | None:
        c = getattr(filt, "cov", None)  # read only now: FIRResult forms its covariance on first access
        if c is None:
            return None
        return _std_from_factor(r, _covariance_factor(_as_covariance(c, "filter cov", n_theta), "filter cov"))

    return from_filter


def _is_mimo(filt: Any) -> bool:
    """True when `filt` (an object with ``coef``, or an array) holds a 3-D coefficient array."""
    coef = filt.coef if hasattr(filt, "lags") and hasattr(filt, "coef") else filt
    try:
        return np.ndim(coef) == 3
    except Exception:  # ragged input: as_fir gives the message
        return False


def as_mimo_fir(filt: Any, *, n_ac: int | None = None) -> tuple[NDArray[np.float64], int, int]:
    """Return ``(coef, n_ac, n_c)`` of a MIMO non-causal FIR, ``coef`` of shape ``(p, m, n_theta)``.

    Parameters
    ----------
    filt : object with ``lags`` and ``coef``, or array_like
        ``coef[i, j]`` is the FIR from input ``j`` to output ``i`` on the lags
        ``-n_ac..n_c`` (``docs/conventions.md``), the same window for every entry.
    n_ac : int, optional
        Required (and only allowed) when `filt` is an array, as for :func:`as_fir`.
    """
    is_object = hasattr(filt, "lags") and hasattr(filt, "coef")
    coef = as_real_array(filt.coef if is_object else filt, "filter coef" if is_object else "coef")
    if coef.ndim != 3 or 0 in coef.shape:
        raise ValidationError(f"MIMO filter coef must have shape (p, m, n_theta), none of them 0; got {coef.shape}")
    if is_object:
        if n_ac is not None:
            raise ValidationError(
                "n_ac must not be given with a filter object (its lags fix the window); "
                f"got n_ac={n_ac!r}"
            )
        lags = np.asarray(filt.lags)
        if lags.shape != coef.shape[-1:] or lags.dtype.kind not in "iu":
            raise ValidationError(
                f"filter lags must be integers, one per tap ({coef.shape[-1]}); got dtype {lags.dtype} and "
                f"shape {lags.shape}"
            )
        return (coef, *_window_of(lags))
    if n_ac is None:
        raise ValidationError(
            "n_ac must be given when the filter is an array of coefficients (lag order "
            "-n_ac..n_c, docs/conventions.md); got n_ac=None"
        )
    n_ac = as_nonneg_int(n_ac, "n_ac")
    if n_ac > coef.shape[-1] - 1:
        raise ValidationError(f"n_ac must be at most n_theta - 1 = {coef.shape[-1] - 1}; got {n_ac}")
    return coef, n_ac, coef.shape[-1] - 1 - n_ac


def _as_mimo_signal(r: ArrayLike, name: str, m: int) -> NDArray[np.float64]:
    """`r` as a finite real ``(N, m)`` array, ``N >= 1``."""
    arr = as_real_array(r, name)
    if arr.ndim != 2 or arr.shape[1] != m or arr.shape[0] < 1:
        raise ValidationError(
            f"{name} must have shape (N, {m}) (one column per input of the filter, N >= 1); got shape {arr.shape}"
        )
    return arr


def _apply_mimo_fir(filt: Any, r: ArrayLike, *, n_ac: int | None, clip: bool, cov: ArrayLike | None) -> FeedforwardSignal:
    """:func:`apply_fir` for a ``(p, m, n_theta)`` filter on an ``(N, m)`` reference."""
    coef, n_ac_, n_c = as_mimo_fir(filt, n_ac=n_ac)
    p, m, n_theta = coef.shape
    x = _as_mimo_signal(r, "r", m)
    n = x.shape[0]
    values = np.zeros((n + n_theta - 1, p))
    for i in range(p):
        for j in range(m):
            values[:, i] += np.convolve(x[:, j], coef[i, j])
    t = np.arange(-n_ac_, n + n_c, dtype=np.int64)
    source = _mimo_std_source(filt, x, cov, (p, m * n_theta))
    out = FeedforwardSignal(readonly(t), readonly(values), n, n_ac_, n_c, source)
    return out.clip() if clip else out


def _as_mimo_covariances(cov: ArrayLike, name: str, shape: tuple[int, int]) -> NDArray[np.float64]:
    """One symmetric covariance per output: shape ``(p, m n_theta, m n_theta)``."""
    p, size = shape
    arr = as_real_array(cov, name)
    if arr.shape != (p, size, size):
        raise ValidationError(
            f"{name} must have shape ({p}, {size}, {size}) (one covariance per output of the coefficients stacked "
            f"input by input); got shape {arr.shape}"
        )
    return np.stack([_as_covariance(c, f"{name}[{i}]", size) for i, c in enumerate(arr)])


def _mimo_std_source(filt: Any, x: NDArray[np.float64], cov: ArrayLike | None, shape: tuple[int, int]) -> Any:
    """As :func:`_std_source` for a MIMO filter: the std of every output, shape ``(n_t, p)``."""

    def from_covariances(covs: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        return np.column_stack([_mimo_std_from_factor(x, _covariance_factor(c, f"{name}[{i}]"))
                                for i, c in enumerate(covs)])

    if cov is not None:
        covs = _as_mimo_covariances(cov, "cov", shape)
        return lambda: from_covariances(covs, "cov")
    if not (hasattr(filt, "lags") and hasattr(filt, "coef")):
        return None

    def from_filter() -> NDArray[np.float64] | None:
        c = getattr(filt, "cov", None)  # read only now, as for SISO
        if c is None:
            return None
        return from_covariances(_as_mimo_covariances(c, "filter cov", shape), "filter cov")

    return from_filter


def _mimo_std_from_factor(x: NDArray[np.float64], factor: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sqrt(sum_c (sum_j x_j * c_j)^2)`` over the columns ``c`` of `factor` (``m n_theta`` rows,
    input by input), in blocks of columns."""
    n, m = x.shape
    rows, q = factor.shape
    n_theta = rows // m
    length = n + n_theta - 1
    var = np.zeros(length)
    if q == 0 or not np.any(x):
        return var
    import scipy.signal  # imported here, as in _std_from_factor

    blocks = factor.reshape(m, n_theta, q)
    block = int(max(1, min(q, _BLOCK_BYTES // (8 * 4 * length))))
    for start in range(0, q, block):
        part = sum(scipy.signal.oaconvolve(x[:, j:j + 1], blocks[j, :, start:start + block], axes=0) for j in range(m))
        var += np.einsum("ij,ij->i", part, part)
    return np.sqrt(var)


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
