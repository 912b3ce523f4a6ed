"""Interop with scipy.signal and python-control: systems in, non-causal FIR models out.

* :func:`as_discrete_tf` -- the one place where ffid turns a transfer function given
  by a user into its ``(num, den)`` pair (descending powers of ``z``,
  ``docs/conventions.md``): a ``(num, den)`` pair, a :class:`scipy.signal.dlti`
  (``TransferFunction``, ``ZerosPolesGain`` or ``StateSpace``, discrete) or a
  python-control ``TransferFunction`` / ``StateSpace`` with a sampling time.
  Continuous-time systems are refused (discretise first, e.g. with
  :func:`ffid.systems.c2d_zoh` or ``sys.to_discrete(dt)``), and a sampling time
  that differs from a given ``dt`` is refused.
* :func:`fir_to_dlti` / :func:`fir_to_control` -- a non-causal FIR model
  ``F(z) = sum_{k=-n_ac}^{n_c} theta_k z^{-k}`` as a scipy / python-control
  system. ``F`` is improper when ``n_ac > 0`` (it holds ``z^{n_ac}``), and those
  libraries hold proper systems only, so what is exported is the causal, shifted
  filter ``z^{-n_ac} F(z) = sum_j theta_{j - n_ac} z^{-j}``, ``j = 0..n_ac + n_c``,
  together with its delay ``n_ac``: the output of the exported system is the
  output of ``F`` delayed by ``n_ac`` samples. Without ``shift=True`` a
  non-causal model is refused.

python-control is optional: it is imported only when one of its systems is given
or asked for. scipy.signal is imported on first use (it costs about a second).
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.systems import as_transfer_function
from ffid.util.validation import ValidationError, as_positive_float, as_signal

__all__ = ["DelayedSystem", "as_discrete_tf", "fir_to_dlti", "fir_to_control"]

#: Relative tolerance when a system's sampling time is compared with ``dt``.
DT_RTOL = 1e-9


class DelayedSystem(NamedTuple):
    """An exported model: the causal system and the delay, in samples, it has against ``F``.

    ``system`` applied to ``u`` gives ``(F u)(t - delay)``; unpack it as
    ``sys, delay = result.to_dlti()``.
    """

    system: Any
    delay: int


def _from_scipy(system: Any, name: str) -> tuple[Any, Any, float | None]:
    import scipy.signal as ss

    if isinstance(system, ss.lti):
        raise ValidationError(
            f"{name} must be a discrete-time system; got a continuous-time scipy.signal "
            f"{type(system).__name__} (discretise it first, e.g. {name}.to_discrete(dt))"
        )
    with warnings.catch_warnings():
        # a StateSpace's numerator starts with D, often (close to) zero: scipy trims it with a
        # BadCoefficients warning, and as_transfer_function trims exact leading zeros anyway
        warnings.simplefilter("ignore", ss.BadCoefficients)
        tf = system.to_tf()
    num, den = np.asarray(tf.num, dtype=float), np.asarray(tf.den, dtype=float)
    if num.ndim > 1:
        if num.shape[0] != 1:
            raise ValidationError(f"{name} must be single-input single-output; got {num.shape[0]} outputs")
        num = num[0]
    dt = None if system.dt is True else float(system.dt)
    return num, den, dt


def _from_control(system: Any, name: str) -> tuple[Any, Any, float | None]:
    import control

    if getattr(system, "ninputs", 1) != 1 or getattr(system, "noutputs", 1) != 1:
        raise ValidationError(f"{name} must be single-input single-output; got {system.noutputs} outputs "
                              f"and {system.ninputs} inputs")
    dt = system.dt
    if dt is None or (dt is not True and dt == 0):
        raise ValidationError(
            f"{name} must be a discrete-time system; got a python-control {type(system).__name__} with "
            f"dt={dt!r} ({'continuous time' if dt == 0 else 'no timebase'}; discretise it first, e.g. "
            f"control.sample_system({name}, dt))"
        )
    num, den = control.tfdata(system)
    return np.asarray(num[0][0], dtype=float), np.asarray(den[0][0], dtype=float), (
        None if dt is True else float(dt))


def as_discrete_tf(
    system: Any,
    *,
    name: str = "system",
    dt: float | None = None,
    proper: bool = False,
    zero_num: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A discrete transfer function given in any of the accepted forms, as ``(num, den)``.

    Parameters
    ----------
    system : (num, den) pair, scipy.signal.dlti or python-control LTI system
        Descending powers of ``z`` for a pair (as scipy and python-control
        store them). Single input, single output, discrete time.
    name : str
        What the argument is called, for messages (``"plant"``, ``"T"``).
    dt : float, optional
        The sampling time in seconds the system must have. Checked against the
        system's own when it has one (a scipy ``dt=True`` or python-control
        ``dt=True`` system has none); a ``(num, den)`` pair carries no sampling
        time and is not checked.
    proper, zero_num : bool
        As :func:`ffid.systems.as_transfer_function`.

    Returns
    -------
    num, den : ndarray
        Validated by :func:`ffid.systems.as_transfer_function` (leading zeros
        removed).

    Raises
    ------
    ValidationError
        A continuous-time system, a MIMO system, or a sampling time other than `dt`.
    TypeError
        Anything else.
    """
    if dt is not None:
        dt = as_positive_float(dt, "dt")
    module = type(system).__module__
    if isinstance(system, (tuple, list)):
        if len(system) != 2:
            raise ValidationError(f"{name} must be a (num, den) pair of coefficient arrays; got a "
                                  f"{type(system).__name__} of length {len(system)}")
        num, den, own_dt = system[0], system[1], None
    elif module.startswith("scipy.signal"):
        num, den, own_dt = _from_scipy(system, name)
    elif module.startswith("control.") or module == "control":
        num, den, own_dt = _from_control(system, name)
    else:
        raise ValidationError(
            f"{name} must be a (num, den) pair, a scipy.signal dlti or a python-control "
            f"TransferFunction/StateSpace; got {type(system).__name__}"
        )
    if dt is not None and own_dt is not None and abs(own_dt - dt) > DT_RTOL * dt:
        raise ValidationError(f"{name} must have the sampling time dt = {dt:g} s; got a system with "
                              f"dt = {own_dt:g} s")
    return as_transfer_function(num, den, name=name, proper=proper, zero_num=zero_num)


def _shifted(coef: ArrayLike, lags: ArrayLike, shift: bool) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """``(num, den, delay)`` of ``z^{-n_ac} F(z)`` for taps `coef` on the contiguous `lags`."""
    coef = as_signal(coef, "coef")
    lags = np.asarray(lags)
    if lags.shape != coef.shape or np.any(np.diff(lags) != 1):
        raise ValidationError(f"lags must be contiguous and match coef; got {lags.size} lags for {coef.size} taps")
    n_ac = int(-lags[0])
    if n_ac < 0:
        raise ValidationError(f"lags must start at -n_ac <= 0; got a first lag of {int(lags[0])}")
    if n_ac > 0 and not shift:
        raise ValidationError(
            f"shift must be True for a non-causal model: F(z) has {n_ac} preview taps (z^{n_ac}), which "
            "no proper discrete system holds; shift=True exports z^-n_ac F(z) and returns the delay n_ac"
        )
    # z^{-n_ac} F(z) = sum_j theta_{j-n_ac} z^{-j} = (sum_j theta_{j-n_ac} z^{n-j}) / z^n, n = n_ac + n_c
    den = np.zeros(coef.size)
    den[0] = 1.0
    return coef.copy(), den, n_ac


def _sampling_time(dt: float | None) -> Any:
    return True if dt is None else as_positive_float(dt, "dt")


def fir_to_dlti(coef: ArrayLike, lags: ArrayLike, *, dt: float | None = None, shift: bool = True) -> DelayedSystem:
    """A non-causal FIR model as a :class:`scipy.signal.dlti` transfer function and its delay.

    Parameters
    ----------
    coef, lags : array_like
        Taps ``theta_k`` on the contiguous lags ``k = -n_ac..n_c`` (lag order).
    dt : float, optional
        Sampling time in seconds (default: scipy's ``dt=True``, unspecified).
    shift : bool
        Export ``z^{-n_ac} F(z)`` (required when ``n_ac > 0``).

    Returns
    -------
    DelayedSystem
        ``(system, delay)``: a ``TransferFunction`` with ``num = theta`` (lag order)
        and ``den = z^{n_ac + n_c}``, and ``delay = n_ac``.
    """
    import scipy.signal as ss

    num, den, delay = _shifted(coef, lags, shift)
    with warnings.catch_warnings():
        # scipy drops leading numerator coefficients below 1e-14 (the first preview taps of an
        # estimate that has decayed there) with a BadCoefficients warning; den keeps its length,
        # so the system is the same to that precision
        warnings.simplefilter("ignore", ss.BadCoefficients)
        system = ss.dlti(num, den, dt=_sampling_time(dt))
    return DelayedSystem(system, delay)


def fir_to_control(coef: ArrayLike, lags: ArrayLike, *, dt: float | None = None, shift: bool = True) -> DelayedSystem:
    """As :func:`fir_to_dlti`, a python-control ``TransferFunction`` (``pip install control``)."""
    try:
        import control
    except ImportError as exc:
        raise ImportError("to_control needs python-control: pip install control") from exc
    num, den, delay = _shifted(coef, lags, shift)
    return DelayedSystem(control.tf(num, den, _sampling_time(dt)), delay)
