"""Closed-loop simulation with serial feedforward (paper Fig. 1) and closed-loop experiments.

The configuration of paper section II-A: a plant ``P``, a stabilising feedback
controller ``C`` and a feedforward filter ``F`` in series before the loop,

.. math:: y = T \\tilde r + S v, \\qquad \\tilde r = F r, \\qquad e = r - y,

with ``T = PC/(1 + PC)``, ``S = 1/(1 + PC)`` and ``v`` a disturbance at the
plant output (the paper's ``H(q) epsilon``). A non-causal ``F`` acts up to
``n_ac`` samples before the reference starts, so the simulation runs on the
extended axis ``t = -n_ac, ..., N - 1 + n_c`` (plus optional settling
samples), with the loop at rest before its first sample and the reference
zero outside ``0..N-1`` (``docs/conventions.md``, edges).

When ``F`` has a covariance (``FIRResult.cov``), the tracking error
``e = r - T Phi_r theta - S v`` is affine in the coefficients, and
:func:`simulate` gives its standard deviation over them,
``TrackingResult.e_std`` (``docs/uncertainty.md``).

Identification data (paper section II-B) come from :func:`closed_loop_experiment`
in one of two noise settings:

* ``noise="reference"`` -- the paper's setting (Fig. 2b, Case II): ``y = T r``
  is exact and the *measured reference* is ``r + w``. The backward regression
  ``r = F(q) y + v`` then has noise only in its target: least squares is
  unbiased.
* ``noise="loop"`` -- as a real machine has it: the noise enters through the
  feedback loop, ``y = T r + S v``, and ``r`` is known exactly. The regressors
  ``y(t - k)`` of the backward regression are then noisy
  (errors-in-variables), and least squares is **biased**: it shrinks the
  estimate in the directions where the noise power ``|S|^2 sigma^2`` is not
  negligible against the signal power ``|T|^2 Phi_r``.
  :func:`fit_inverse_model` warns with :class:`ClosedLoopNoiseWarning`.
  Instrumental variables (the reference as instrument, paper refs. [11, 12])
  remove this bias; they are not part of ffid.

Several axes: :func:`mimo_closed_loop` builds the loop of a square plant ``P`` (``m`` inputs
and outputs) and a full or diagonal controller ``C``, with ``T = (I + PC)^{-1} PC``,
``S = (I + PC)^{-1}`` and ``PS = (I + PC)^{-1} P`` in state space; :func:`simulate` runs it
with a MIMO feedforward ``F`` (coefficients ``(m, m, n_theta)``) added to the reference
(``F ~ T^{-1}``, as for one axis) or at the plant input (``F ~ P^{-1}``), and returns a
:class:`MIMOTrackingResult` with the tracking error of every axis.

Transfer functions are ``(num, den)`` in descending powers of ``z``.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.estimation.fit import fit_fir
from ffid.estimation.results import FIRResult
from ffid.interop import as_discrete_tf
from ffid.signals import FeedforwardSignal, apply_fir, convolution_std
from ffid.systems import MIMOSystem, as_mimo_system, frequency_response, mimo_system
from ffid.util.validation import (ValidationError, as_choice, as_nonneg_int, as_positive_float, as_real_array, as_rng,
                                  as_signal, readonly)

__all__ = [
    "ClosedLoop",
    "ClosedLoopExperiment",
    "ClosedLoopNoiseWarning",
    "MIMOClosedLoop",
    "MIMOTrackingResult",
    "TrackingResult",
    "UnstableLoopError",
    "closed_loop",
    "closed_loop_experiment",
    "fit_inverse_model",
    "mimo_closed_loop",
    "simulate",
    "tracking_measures",
]

TF = tuple[NDArray[np.float64], NDArray[np.float64]]


class UnstableLoopError(ValidationError):
    """The closed loop (or a given ``T``) has a pole on or outside the unit circle."""


class ClosedLoopNoiseWarning(UserWarning):
    """The backward regression uses a noisy output as regressor: the estimate is biased."""


# ----------------------------------------------------------------- helpers


def _as_tf(tf: Any, name: str, dt: float | None = None) -> TF:
    """A transfer function to simulate: proper, an all-zero numerator allowed.

    A ``(num, den)`` pair, a scipy.signal dlti or a python-control system
    (:func:`ffid.interop.as_discrete_tf`; continuous time refused, sampling time
    checked against `dt` when given).
    """
    return as_discrete_tf(tf, name=name, dt=dt, proper=True)


def _check_stable(den: NDArray[np.float64], name: str) -> None:
    if den.size <= 1:
        return
    poles = np.roots(den)
    mod = np.abs(poles)
    if np.any(mod >= 1.0):
        bad = complex(poles[np.argmax(mod)])
        raise UnstableLoopError(
            f"{name} must be stable (all poles inside the unit circle); got a pole at "
            f"{bad:.6g} with |p| = {abs(bad):.6g}"
        )


def _lfilter(tf: TF, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``H(q) x`` from rest, for ``H = num/den`` in descending powers of ``z``."""
    num, den = tf
    b = np.concatenate([np.zeros(den.size - num.size), num])
    import scipy.signal  # imported here: it costs ~1 s, and `import ffid` need not pay it

    return scipy.signal.lfilter(b, den, x)


# ----------------------------------------------------------- closed loop


@dataclass(frozen=True)
class ClosedLoop:
    """A stable closed loop: ``T`` and, when the loop is known, ``S``, ``P`` and ``C``.

    Build one with :func:`closed_loop`.

    Attributes
    ----------
    T : (num, den)
        Complementary sensitivity ``PC/(1+PC)`` (or the given ``T``).
    S : (num, den) or None
        Sensitivity ``1/(1+PC)``; None when only ``T`` was given.
    plant, controller : (num, den) or None
    """

    T: TF
    S: TF | None = None
    plant: TF | None = None
    controller: TF | None = None

    @property
    def order(self) -> int:
        """Order of ``T`` (degree of its denominator)."""
        return int(self.T[1].size - 1)

    @property
    def poles(self) -> NDArray[np.complex128]:
        return np.roots(self.T[1]) if self.T[1].size > 1 else np.zeros(0, complex)

    @property
    def zeros(self) -> NDArray[np.complex128]:
        return np.roots(self.T[0]) if self.T[0].size > 1 else np.zeros(0, complex)

    @property
    def relative_degree(self) -> int:
        return int(self.T[1].size - self.T[0].size)

    @property
    def dc_gain(self) -> float:
        return float(np.polyval(self.T[0], 1.0) / np.polyval(self.T[1], 1.0))

    def T_response(self, w: ArrayLike) -> NDArray[np.complex128]:
        """``T(e^{iw})`` at `w` rad/sample (:func:`ffid.systems.frequency_response`)."""
        return frequency_response(self.T[0], self.T[1], w)

    def to_dict(self) -> dict[str, Any]:
        def tf(x: TF | None) -> Any:
            return None if x is None else {"num": x[0].tolist(), "den": x[1].tolist()}

        return {"T": tf(self.T), "S": tf(self.S), "plant": tf(self.plant), "controller": tf(self.controller)}


def closed_loop(
    plant: Any = None,
    controller: Any = None,
    *,
    T: Any = None,
    dt: float | None = None,
) -> ClosedLoop:
    """The closed loop of paper Fig. 1, from ``P`` and ``C`` or from ``T`` directly.

    Parameters
    ----------
    plant, controller : (num, den), scipy.signal dlti or python-control system
        Discrete ``P`` and ``C``, proper, descending powers of ``z``
        (docs/interop.md: continuous-time systems are refused).
    T : (num, den) or system, optional
        Give ``T`` instead of ``P`` and ``C`` (then ``S`` is unknown and noise
        through the loop cannot be simulated).
    dt : float, optional
        Sampling time in seconds: systems that carry one must have this one.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    UnstableLoopError
        If ``T`` has a pole on or outside the unit circle.

    Notes
    -----
    With ``P = nP/dP`` and ``C = nC/dC``: ``T = nP nC / (dP dC + nP nC)`` and
    ``S = dP dC / (dP dC + nP nC)`` (numpy polynomial products; no common
    factors are cancelled).
    """
    if T is not None:
        if plant is not None or controller is not None:
            raise ValidationError(
                "give either plant and controller, or T; got both T and "
                + ("plant" if plant is not None else "controller")
            )
        t = _as_tf(T, "T", dt)
        _check_stable(t[1], "T")
        scale = t[1][0]
        return ClosedLoop(T=(readonly(t[0] / scale), readonly(t[1] / scale)))
    if plant is None or controller is None:
        raise ValidationError(
            "plant and controller must both be given (or T alone); got "
            f"plant={'given' if plant is not None else None}, "
            f"controller={'given' if controller is not None else None}"
        )
    n_p, d_p = _as_tf(plant, "plant", dt)
    n_c, d_c = _as_tf(controller, "controller", dt)
    num_l = np.polymul(n_p, n_c)
    den_l = np.polymul(d_p, d_c)
    den = np.polyadd(den_l, num_l)
    nz = np.flatnonzero(den)
    if nz.size == 0 or den.size - nz[0] < num_l.size:
        raise ValidationError(
            "the loop must be well posed (1 + P(inf) C(inf) != 0); got a closed-loop "
            "denominator of lower degree than the loop numerator"
        )
    den = den[nz[0]:]
    scale = den[0]
    _check_stable(den, "T = PC/(1+PC)")
    t = (readonly(num_l / scale), readonly(den / scale))
    s = (readonly(den_l / scale), t[1])
    return ClosedLoop(T=t, S=s, plant=(readonly(n_p), readonly(d_p)), controller=(readonly(n_c), readonly(d_c)))


# ------------------------------------------------------------ simulation


def tracking_measures(e: ArrayLike, motion: ArrayLike | None = None) -> dict[str, float]:
    """``||e||_2``, ``max |e|``, and the RMS of ``e`` over the motion samples.

    Parameters
    ----------
    e : array_like
        Tracking error.
    motion : array_like of bool, optional
        Mask of the samples over which the RMS is taken; all samples if None.
    """
    e = as_signal(e, "e")
    if motion is None:
        m = np.ones(e.size, dtype=bool)
    else:
        m = np.asarray(motion, dtype=bool)
        if m.shape != e.shape:
            raise ValidationError(f"motion must have the shape of e {e.shape}; got {m.shape}")
    rms = float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else 0.0
    return {
        "norm2": float(np.linalg.norm(e)),
        "max_abs": float(np.max(np.abs(e))),
        "rms_motion": rms,
    }


@dataclass(frozen=True)
class TrackingResult:
    """One closed-loop run on the extended time axis.

    Attributes
    ----------
    t : ndarray of int
        Sample indices ``-n_ac .. N - 1 + n_c + settle``; the reference starts at 0.
    r : ndarray
        Reference (zero outside ``0..N-1``).
    r_ff : ndarray
        Feedforward signal ``r_tilde = F r`` entering the loop.
    y : ndarray
        Output ``T r_tilde + S v``.
    e : ndarray
        Tracking error ``r - y``.
    v : ndarray or None
        Output disturbance, if any.
    r_ff_std, e_std : ndarray or None
        Standard deviations of ``r_ff`` and of ``e`` over the posterior of the
        feedforward filter's coefficients, the disturbance `v` held fixed
        (:func:`simulate`); None when the filter has no covariance or the
        feedforward was given as a precomputed signal. Computed on first access
        from ``r_ff_std_source`` and ``e_std_source`` (arrays, or functions of no
        arguments), then kept.
    """

    t: NDArray[np.int64]
    r: NDArray[np.float64]
    r_ff: NDArray[np.float64]
    y: NDArray[np.float64]
    e: NDArray[np.float64]
    v: NDArray[np.float64] | None = None
    r_ff_std_source: Any = field(default=None, repr=False, compare=False)
    e_std_source: Any = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def r_ff_std(self) -> NDArray[np.float64] | None:
        """Standard deviation of the feedforward signal on :attr:`t` (None without a covariance)."""
        source = self.r_ff_std_source
        return readonly(source() if callable(source) else source)

    @functools.cached_property
    def e_std(self) -> NDArray[np.float64] | None:
        """Standard deviation of the tracking error on :attr:`t` (None without a covariance)."""
        source = self.e_std_source
        return readonly(source() if callable(source) else source)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        # pickles hold the standard deviations, not the functions that compute them
        state["r_ff_std_source"] = state["r_ff_std"] = self.r_ff_std
        state["e_std_source"] = state["e_std"] = self.e_std
        return state

    def e_band(self, band: float = 1.96) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(e - band * e_std, e + band * e_std)``: the predicted tracking-error band.

        Raises
        ------
        ValidationError
            If there is no :attr:`e_std` (the feedforward filter has no covariance).
        """
        width = as_positive_float(band, "band")
        std = self.e_std
        if std is None:
            raise ValidationError(
                "the tracking error has no band: the feedforward filter has no covariance "
                "(least squares, a model without its covariance, or a precomputed signal); got e_std=None"
            )
        return self.e - width * std, self.e + width * std

    @property
    def motion(self) -> NDArray[np.bool_]:
        """Samples from the first to the last change of the reference (inclusive)."""
        d = np.abs(np.diff(self.r))
        m = np.zeros(self.r.size, dtype=bool)
        if d.size and d.max() > 0:
            moving = np.flatnonzero(d > 1e-12 * d.max())
            m[moving[0]: moving[-1] + 2] = True
        return m

    @property
    def norm2(self) -> float:
        """``||e||_2`` over the whole axis."""
        return float(np.linalg.norm(self.e))

    @property
    def max_abs(self) -> float:
        return float(np.max(np.abs(self.e)))

    @property
    def rms_motion(self) -> float:
        """RMS of ``e`` over :attr:`motion`."""
        return tracking_measures(self.e, self.motion)["rms_motion"]

    def measures(self) -> dict[str, float]:
        """``{"norm2", "max_abs", "rms_motion"}``, and with a band ``"e_std_max"`` (the
        largest :attr:`e_std`) and ``"e_std_rms_motion"`` (its RMS over :attr:`motion`)."""
        out = tracking_measures(self.e, self.motion)
        std = self.e_std
        if std is not None:
            band = tracking_measures(std, self.motion)
            out.update(e_std_max=band["max_abs"], e_std_rms_motion=band["rms_motion"])
        return out

    def time(self, *, dt: float) -> NDArray[np.float64]:
        return self.t * float(dt)

    def plot(self, *, dt: float | None = None, title: str | None = None) -> Any:
        """Reference, output and tracking error: :func:`ffid.plotting.plot_tracking` (the figure)."""
        from ffid.plotting import plot_tracking

        return plot_tracking(self, dt=dt, title=title)

    def to_dict(self) -> dict[str, Any]:
        return {
            "t": self.t.tolist(),
            "r": self.r.tolist(),
            "r_ff": self.r_ff.tolist(),
            "y": self.y.tolist(),
            "e": self.e.tolist(),
            **({} if self.e_std is None else {"e_std": self.e_std.tolist()}),
            "measures": self.measures(),
        }


def simulate(
    loop: ClosedLoop,
    r: ArrayLike,
    *,
    feedforward: Any = None,
    settle: int = 0,
    v: ArrayLike | None = None,
    noise_variance: float = 0.0,
    rng: np.random.Generator | int | None = None,
    at: str = "reference",
) -> Any:
    """Track a finite reference with serial feedforward (paper Fig. 1).

    Parameters
    ----------
    loop : ClosedLoop or MIMOClosedLoop
        A MIMO loop gives a :class:`MIMOTrackingResult` (`r` of shape ``(N, m)``, a MIMO
        filter as `feedforward`, `v` of shape ``(n_t, m)``; see :func:`mimo_closed_loop`).
    r : array_like, shape (N,)
        Reference on ``t = 0..N-1`` (zero outside).
    feedforward : FIRResult, StableInverse, ZPETC, FeedforwardSignal or None
        The filter ``F`` (any object with ``lags`` and ``coef``, applied with
        :func:`ffid.feedforward.apply_fir`), a precomputed full (unclipped)
        :class:`~ffid.feedforward.FeedforwardSignal`, or None for no
        feedforward (``r_tilde = r``, i.e. ``F = 1``).
    settle : int
        Extra samples simulated after ``N - 1 + n_c`` (the loop settling
        once feedforward and reference have ended).
    v : array_like, optional
        Output disturbance on the simulation axis (its length must match).
    noise_variance : float
        Alternatively, white Gaussian output noise of this variance, drawn
        from `rng` (``y = T r_tilde + S v``).
    rng : Generator, int or None
    at : {"reference", "input"}
        Where the feedforward enters: ``"reference"`` (serial, ``y = T F r``); ``"input"``
        (MIMO loops only: added to the controller output, ``y = T r + PS F r``).

    Returns
    -------
    TrackingResult or MIMOTrackingResult

    Notes
    -----
    ``y = T r_tilde + S v`` by :func:`scipy.signal.lfilter` from rest at the
    first sample ``t = -n_ac``; ``e = r - y`` on the whole axis.

    When the filter has a covariance ``Cov`` (``feedforward.cov``, e.g. a
    kernel fit), the feedforward ``r_tilde = Phi_r theta`` enters the loop
    through ``T``, so ``e = r - T (Phi_r theta) - S v``, affine in ``theta``.
    ``T`` commutes with the convolution, ``T (Phi_r theta) = Phi_{Tr} theta``,
    so ``e_std(t) = sqrt(phi_t^T Cov phi_t)`` with ``phi_t`` holding
    ``(T r)(t - k)``: the feedforward band of the reference filtered by ``T``
    (:func:`ffid.signals.convolution_std`), computed on first access of
    :attr:`TrackingResult.e_std`. It is the spread over the coefficients for
    the given disturbance; the disturbance's own spread is not in it.
    """
    if isinstance(loop, MIMOClosedLoop):
        return _simulate_mimo(loop, r, feedforward=feedforward, at=at, settle=settle, v=v,
                              noise_variance=noise_variance, rng=rng)
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"loop must be a ClosedLoop or a MIMOClosedLoop (see closed_loop, mimo_closed_loop); got "
                        f"{type(loop).__name__}")
    if at != "reference":
        raise ValidationError(f"at must be 'reference' for a SISO loop (serial feedforward); got {at!r}")
    r = as_signal(r, "r")
    settle = as_nonneg_int(settle, "settle")
    if feedforward is None:
        ff = FeedforwardSignal(np.arange(r.size), r, r.size, 0, 0)
    elif isinstance(feedforward, FeedforwardSignal):
        ff = feedforward
        if ff.n_samples != r.size or ff.clipped and (ff.n_ac or ff.n_c):
            raise ValidationError(
                "feedforward must be the full (unclipped) signal of a reference of length "
                f"{r.size}; got one for N={ff.n_samples}" + (" that is clipped" if ff.clipped else "")
            )
    else:
        ff = apply_fir(feedforward, r)
    t = np.arange(int(ff.t[0]), r.size + ff.n_c + settle, dtype=np.int64)
    r_ff_std, e_std = _band_sources(loop, r, feedforward, ff, t)
    r_ext = np.zeros(t.size)
    r_ext[(t >= 0) & (t < r.size)] = r
    r_ff = ff.on(t)
    y = _lfilter(loop.T, r_ff)
    v_arr = None
    if v is not None or noise_variance:
        if loop.S is None:
            raise ValidationError(
                "noise through the loop needs S; build the loop from plant and controller "
                "(closed_loop(plant, controller)), not from T alone"
            )
        if v is not None:
            if noise_variance:
                raise ValidationError("give v or noise_variance, not both")
            v_arr = as_signal(v, "v")
            if v_arr.size != t.size:
                raise ValidationError(
                    f"v must have one sample per simulation step ({t.size}); got {v_arr.size}"
                )
        else:
            if not noise_variance > 0:
                raise ValidationError(f"noise_variance must be >= 0; got {noise_variance}")
            v_arr = np.sqrt(float(noise_variance)) * as_rng(rng).standard_normal(t.size)
        y = y + _lfilter(loop.S, v_arr)
    e = r_ext - y
    return TrackingResult(
        t=readonly(t), r=readonly(r_ext), r_ff=readonly(r_ff), y=readonly(y), e=readonly(e),
        v=None if v_arr is None else readonly(v_arr), r_ff_std_source=r_ff_std, e_std_source=e_std,
    )


def _band_sources(loop: ClosedLoop, r: NDArray[np.float64], filt: Any, ff: FeedforwardSignal,
                  t: NDArray[np.int64]) -> tuple[Any, Any]:
    """Functions forming the std of ``r_ff`` and of ``e`` on `t` when asked (None, None for no
    filter or a precomputed signal)."""
    if filt is None or isinstance(filt, FeedforwardSignal):
        return None, None

    def r_ff_std() -> NDArray[np.float64] | None:
        return ff.std_on(t)

    def e_std() -> NDArray[np.float64] | None:
        cov = getattr(filt, "cov", None)  # read only now: FIRResult forms its covariance on first access
        if cov is None:
            return None
        # e = r - T Phi_r theta - S v; T Phi_r theta = Phi_{T r} theta on t = -n_ac .. (T r from rest at 0)
        r_t = _lfilter(loop.T, np.concatenate([r, np.zeros(t.size - r.size)]))
        return convolution_std(r_t, cov)[: t.size]

    return r_ff_std, e_std


# ------------------------------------------------------------ MIMO loops


@dataclass(frozen=True, eq=False)
class MIMOClosedLoop:
    """A stable closed loop of a square MIMO plant and controller (``m`` axes).

    Build one with :func:`mimo_closed_loop`. ``y = T r + PS w + S v`` with ``r`` the
    reference, ``w`` an input added to the controller output (the plant input) and ``v``
    a disturbance at the plant output; ``e = r - y``.

    Attributes
    ----------
    plant, controller : MIMOSystem
    T : MIMOSystem
        ``(I + PC)^{-1} PC``, from ``r`` to ``y``.
    S : MIMOSystem
        ``(I + PC)^{-1}``, from ``v`` to ``y``.
    PS : MIMOSystem
        ``(I + PC)^{-1} P``, from ``w`` to ``y``.
    system : MIMOSystem
        The whole interconnection: inputs ``[r, w, v]`` (``3 m``), outputs ``[y, u]``
        (``2 m``, ``u`` the controller output).
    """

    plant: MIMOSystem
    controller: MIMOSystem
    T: MIMOSystem
    S: MIMOSystem
    PS: MIMOSystem
    system: MIMOSystem

    @property
    def n_axes(self) -> int:
        return self.plant.n_inputs

    @property
    def poles(self) -> NDArray[np.complex128]:
        return self.system.poles

    def T_response(self, w: ArrayLike) -> NDArray[np.complex128]:
        """``T(e^{iw})``, shape ``(len(w), m, m)``."""
        return self.T.frequency_response(w)


def _as_controller(controller: Any, m: int) -> MIMOSystem:
    """A MIMO controller: a system, or a sequence of ``m`` SISO ``(num, den)`` (a diagonal one)."""
    if isinstance(controller, (list, tuple)) and len(controller) == m and not (
            len(controller) == 4 and all(np.ndim(x) == 2 for x in controller)):
        return MIMOSystem.diagonal([_as_tf(c, f"controller[{i}]") for i, c in enumerate(controller)])
    return as_mimo_system(controller, "controller")


def mimo_closed_loop(plant: Any, controller: Any) -> MIMOClosedLoop:
    """The closed loop of a square MIMO plant and a full or diagonal controller.

    Parameters
    ----------
    plant : MIMOSystem, (A, B, C, D) or scipy.signal.StateSpace
        Discrete, ``m`` inputs and ``m`` outputs.
    controller : MIMOSystem, (A, B, C, D), scipy.signal.StateSpace, or a sequence of m SISO systems
        A sequence of ``m`` transfer functions ``(num, den)`` (or scipy / python-control
        systems) is the diagonal (decentralised) controller ``diag(C_0, ..., C_{m-1})``.

    Returns
    -------
    MIMOClosedLoop

    Raises
    ------
    UnstableLoopError
        If the closed loop has a pole on or outside the unit circle.

    Notes
    -----
    With ``P = (A_p, B_p, C_p, D_p)``, ``C = (A_c, B_c, C_c, D_c)``, ``u = C e``, ``e = r - y``,
    ``y = P (u + w) + v``: ``(I + D_c D_p) u = C_c x_c - D_c C_p x_p + D_c (r - D_p w - v)``
    (well posed when ``I + D_c D_p`` is invertible), and the loop's state ``[x_p; x_c]``
    follows; ``T``, ``PS`` and ``S`` are its columns for ``r``, ``w`` and ``v``. The
    realisation is not reduced (``S`` and ``T`` share its poles).
    """
    p_sys = as_mimo_system(plant, "plant")
    if p_sys.n_inputs != p_sys.n_outputs:
        raise ValidationError(f"plant must be square (as many inputs as outputs); got shape {p_sys.shape}")
    m = p_sys.n_inputs
    c_sys = _as_controller(controller, m)
    if c_sys.shape != (m, m):
        raise ValidationError(f"controller must be {m} x {m} (the plant has {m} axes); got shape {c_sys.shape}")
    ap, bp, cp, dp = p_sys.A, p_sys.B, p_sys.C, p_sys.D
    ac, bc, cc, dc = c_sys.A, c_sys.B, c_sys.C, c_sys.D
    np_, nc = ap.shape[0], ac.shape[0]
    eye = np.eye(m)
    well = eye + dc @ dp
    if np.linalg.cond(well) > 1e12:
        raise ValidationError("the loop must be well posed (I + D_c D_p invertible); got a singular I + D_c D_p")
    inv = np.linalg.inv(well)
    zero = np.zeros((m, m))
    # u = Ku x + Lu [r; w; v]
    ku = inv @ np.hstack([-dc @ cp, cc])
    lu = inv @ np.hstack([dc, -dc @ dp, -dc])
    sel_w = np.hstack([zero, eye, zero])
    sel_v = np.hstack([zero, zero, eye])
    sel_r = np.hstack([eye, zero, zero])
    uw_x, uw_in = ku, lu + sel_w                       # u + w
    y_x = np.hstack([cp, np.zeros((m, nc))]) + dp @ uw_x
    y_in = dp @ uw_in + sel_v
    a = np.vstack([np.hstack([ap, np.zeros((np_, nc))]) + bp @ uw_x, np.hstack([np.zeros((nc, np_)), ac]) - bc @ y_x])
    b = np.vstack([bp @ uw_in, bc @ (sel_r - y_in)])
    whole = mimo_system(a, b, np.vstack([y_x, ku]), np.vstack([y_in, lu]), dt=p_sys.dt or c_sys.dt)
    if whole.order and not whole.is_stable:
        bad = complex(whole.poles[np.argmax(np.abs(whole.poles))])
        raise UnstableLoopError(f"the closed loop must be stable (all poles inside the unit circle); got a pole at "
                                f"{bad:.6g} with |p| = {abs(bad):.6g}")

    def part(k: int) -> MIMOSystem:
        cols = slice(k * m, (k + 1) * m)
        return mimo_system(a, b[:, cols], y_x, y_in[:, cols], dt=whole.dt)

    return MIMOClosedLoop(plant=p_sys, controller=c_sys, T=part(0), S=part(2), PS=part(1), system=whole)


@dataclass(frozen=True)
class MIMOTrackingResult:
    """One run of a MIMO closed loop on the extended time axis (:func:`simulate`).

    Attributes
    ----------
    t : ndarray of int
        Sample indices ``-n_ac .. N - 1 + n_c + settle``.
    r, r_ff, y, e : ndarray, shape (len(t), m)
        Reference (zero outside ``0..N-1``), feedforward signal ``F r``, output, tracking
        error ``r - y``; one column per axis.
    v : ndarray or None
        Output disturbance, if any.
    at : str
        Where the feedforward entered: ``"reference"`` or ``"input"``.
    """

    t: NDArray[np.int64]
    r: NDArray[np.float64]
    r_ff: NDArray[np.float64]
    y: NDArray[np.float64]
    e: NDArray[np.float64]
    v: NDArray[np.float64] | None = None
    at: str = "reference"

    @property
    def n_axes(self) -> int:
        return int(self.r.shape[1])

    def axis(self, i: int) -> TrackingResult:
        """Axis `i` as a SISO :class:`TrackingResult` (its measures, its plot)."""
        if not isinstance(i, (int, np.integer)) or not 0 <= i < self.n_axes:
            raise ValidationError(f"i must be an axis index 0..{self.n_axes - 1}; got {i!r}")
        col = slice(int(i), int(i) + 1)
        return TrackingResult(t=self.t, r=readonly(self.r[:, col].ravel()), r_ff=readonly(self.r_ff[:, col].ravel()),
                              y=readonly(self.y[:, col].ravel()), e=readonly(self.e[:, col].ravel()),
                              v=None if self.v is None else readonly(self.v[:, col].ravel()))

    @property
    def norm2(self) -> NDArray[np.float64]:
        """``||e_i||_2`` of every axis over the whole axis."""
        return np.linalg.norm(self.e, axis=0)

    def measures(self) -> list[dict[str, float]]:
        """:meth:`TrackingResult.measures` of every axis (its motion from its own reference)."""
        return [self.axis(i).measures() for i in range(self.n_axes)]

    def to_dict(self) -> dict[str, Any]:
        return {"t": self.t.tolist(), "r": self.r.tolist(), "r_ff": self.r_ff.tolist(), "y": self.y.tolist(),
                "e": self.e.tolist(), "at": self.at, "measures": self.measures()}


def _simulate_mimo(loop: MIMOClosedLoop, r: ArrayLike, *, feedforward: Any, at: str, settle: int,
                   v: ArrayLike | None, noise_variance: float, rng: Any) -> MIMOTrackingResult:
    m = loop.n_axes
    at = as_choice(at, "at", ("reference", "input"))
    x = as_real_array(r, "r")
    if x.ndim != 2 or x.shape[1] != m or x.shape[0] < 1:
        raise ValidationError(f"r must have shape (N, {m}) (one column per axis of the loop); got shape {x.shape}")
    settle = as_nonneg_int(settle, "settle")
    n = x.shape[0]
    if feedforward is None:
        ff = FeedforwardSignal(np.arange(n), x if at == "reference" else np.zeros_like(x), n, 0, 0)
    elif isinstance(feedforward, FeedforwardSignal):
        ff = feedforward
        if ff.n_samples != n or np.shape(ff.values)[1:] != (m,):
            raise ValidationError(f"feedforward must be the full (unclipped) MIMO signal of a reference of shape "
                                  f"({n}, {m}); got one of shape ({ff.n_samples}, ...) with values {np.shape(ff.values)}")
    else:
        ff = apply_fir(feedforward, x)
        if np.ndim(ff.values) != 2 or ff.values.shape[1] != m:
            raise ValidationError(f"feedforward must be a MIMO filter with {m} outputs (coef of shape ({m}, {m}, "
                                  f"n_theta)); got a signal of shape {np.shape(ff.values)}")
    t = np.arange(int(ff.t[0]), n + ff.n_c + settle, dtype=np.int64)
    r_ext = np.zeros((t.size, m))
    r_ext[(t >= 0) & (t < n)] = x
    r_ff = ff.on(t)
    v_arr = None
    if v is not None:
        if noise_variance:
            raise ValidationError("give v or noise_variance, not both")
        v_arr = as_real_array(v, "v")
        if v_arr.shape != (t.size, m):
            raise ValidationError(f"v must have shape ({t.size}, {m}) (one sample per simulation step and axis); got "
                                  f"shape {v_arr.shape}")
    elif noise_variance:
        if not noise_variance > 0:
            raise ValidationError(f"noise_variance must be >= 0; got {noise_variance}")
        v_arr = np.sqrt(float(noise_variance)) * as_rng(rng).standard_normal((t.size, m))
    ref, w = (r_ff, np.zeros_like(r_ff)) if at == "reference" else (r_ext, r_ff)
    inputs = np.hstack([ref, w, np.zeros_like(ref) if v_arr is None else v_arr])
    y = loop.system.simulate(inputs)[:, :m]
    return MIMOTrackingResult(t=readonly(t), r=readonly(r_ext), r_ff=readonly(r_ff), y=readonly(y),
                              e=readonly(r_ext - y), v=None if v_arr is None else readonly(v_arr), at=at)


# ------------------------------------------------- closed-loop experiments

NoiseSetting = Literal["reference", "loop"]
NOISE_SETTINGS: tuple[str, ...] = ("reference", "loop")


@dataclass(frozen=True)
class ClosedLoopExperiment:
    """Identification data ``(r_measured, y)`` from one closed-loop run (no feedforward).

    Attributes
    ----------
    r : ndarray
        The reference applied (exact).
    r_measured : ndarray
        The reference as used for identification: ``r + w`` for
        ``noise="reference"``, ``r`` for ``noise="loop"``.
    y : ndarray
        The measured output: ``T r`` for ``noise="reference"``, ``T r + S v``
        for ``noise="loop"``.
    noise : {"reference", "loop"}
    noise_variance : float
        Variance of ``w`` or ``v``.
    """

    r: NDArray[np.float64]
    r_measured: NDArray[np.float64]
    y: NDArray[np.float64]
    noise: str
    noise_variance: float

    @property
    def biased_backward_regression(self) -> bool:
        """True when the regressors of ``r = F(q) y + v`` are noisy (errors-in-variables)."""
        return self.noise == "loop" and self.noise_variance > 0


def closed_loop_experiment(
    loop: ClosedLoop,
    r: ArrayLike,
    *,
    noise: NoiseSetting,
    noise_variance: float,
    rng: np.random.Generator | int | None = None,
) -> ClosedLoopExperiment:
    """Run the loop on ``r`` (no feedforward) and return identification data.

    Parameters
    ----------
    loop : ClosedLoop
    r : array_like, shape (N,)
        Reference; the loop starts at rest at ``t = 0``.
    noise : {"reference", "loop"}
        ``"reference"``: the paper's setting (Fig. 2b), ``y = T r`` and the
        measured reference ``r + w``, ``w`` white with `noise_variance`.
        ``"loop"``: ``y = T r + S v`` with ``v`` white output noise of
        `noise_variance` entering through the feedback loop; ``r`` exact.
    noise_variance : float
        ``>= 0``.
    rng : Generator, int or None

    Returns
    -------
    ClosedLoopExperiment
    """
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"loop must be a ClosedLoop (see closed_loop); got {type(loop).__name__}")
    noise = as_choice(noise, "noise", NOISE_SETTINGS)  # type: ignore[assignment]
    r = as_signal(r, "r")
    try:
        s2 = float(noise_variance)
    except (TypeError, ValueError):
        raise ValidationError(f"noise_variance must be a number >= 0; got {noise_variance!r}") from None
    if not np.isfinite(s2) or s2 < 0:
        raise ValidationError(f"noise_variance must be a finite number >= 0; got {noise_variance!r}")
    gen = as_rng(rng)
    y = _lfilter(loop.T, r)
    if noise == "reference":
        r_meas = r + np.sqrt(s2) * gen.standard_normal(r.size)
    else:
        if loop.S is None:
            raise ValidationError(
                "noise='loop' needs S; build the loop from plant and controller, not from T alone"
            )
        y = y + _lfilter(loop.S, np.sqrt(s2) * gen.standard_normal(r.size))
        r_meas = r.copy()
    return ClosedLoopExperiment(
        r=readonly(r), r_measured=readonly(r_meas), y=readonly(y), noise=noise, noise_variance=s2
    )


def fit_inverse_model(
    experiment: ClosedLoopExperiment | Sequence[ClosedLoopExperiment],
    *,
    n_ac: int,
    n_c: int,
    **fit_kwargs: Any,
) -> FIRResult:
    """Backward regression ``r = F(q) y + v`` (paper section II-B) on closed-loop data.

    Calls :func:`ffid.fit_fir` with ``u = y`` (the measured output) and
    ``y = r_measured``; `fit_kwargs` go through (``kernel``,
    ``noise_variance``, ``edges``, ...).

    Warns
    -----
    ClosedLoopNoiseWarning
        When the output is noisy (``noise="loop"``): the regressors then
        contain noise and the estimate is biased towards zero where
        ``|S|^2 sigma^2`` is not small against ``|T|^2 Phi_r``, whatever the
        kernel; more data do not remove the bias.
    """
    exps = [experiment] if isinstance(experiment, ClosedLoopExperiment) else list(experiment)
    if not exps or not all(isinstance(x, ClosedLoopExperiment) for x in exps):
        raise TypeError("experiment must be a ClosedLoopExperiment or a sequence of them")
    if any(x.biased_backward_regression for x in exps):
        warnings.warn(
            "the measured output y contains noise that entered through the feedback loop "
            "(noise='loop'); the backward regression r = F(q) y + v then has noisy regressors "
            "(errors-in-variables) and its estimate is biased. Use data whose noise is on the "
            "reference side, average repeated experiments, or an instrumental-variable method",
            ClosedLoopNoiseWarning,
            stacklevel=2,
        )
    u = [x.y for x in exps] if len(exps) > 1 else exps[0].y
    y = [x.r_measured for x in exps] if len(exps) > 1 else exps[0].r_measured
    return fit_fir(u, y, n_ac=n_ac, n_c=n_c, **fit_kwargs)
