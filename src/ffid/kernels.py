"""Kernels (prior covariances) for non-causal FIR coefficients.

A kernel is an immutable object that gives its matrix ``D`` on a
:class:`~ffid.structure.LagWindow` and declares its hyperparameters
(:class:`Hyperparameter`: value, bounds, fixed or free). Kernels combine with
``+`` (:class:`Sum`) and :class:`TwoSided` (separate causal and anti-causal
blocks).

* :class:`OBF` -- the paper's non-causal kernel, eq. (7), built from rational
  orthonormal basis functions (:mod:`ffid.basis`), times a scale.
* :class:`TC`, :class:`DC`, :class:`SS` -- the standard kernels of the field
  (tuned/correlated, diagonal/correlated, stable spline). On a window with
  anti-causal lags they mean their two-sided version: the same kernel on the
  causal lags ``k >= 1`` (index ``k``) and, independently, on the lags
  ``k <= 0`` (index ``1 - k``, so the direct term belongs to the anti-causal
  block, as for the OBF kernel; NOTES item 4).

Every kernel also gives a factor ``L`` with ``L L^T = D`` (:meth:`Kernel.factor`),
of low rank where the kernel has one; estimators use only the factor, which is
what makes singular kernels safe.
"""

from __future__ import annotations

import dataclasses
import numbers
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Literal, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid._validation import ValidationError, as_nonneg_int, as_poles, pole_pairs
from ffid.basis import orthonormal_basis
from ffid.structure import LagWindow

__all__ = [
    "Hyperparameter",
    "Kernel",
    "OBF",
    "TC",
    "DC",
    "SS",
    "Ridge",
    "TwoSided",
    "Sum",
]

Bounds = Union[tuple[float, float], Literal["fixed"], None]
#: One block of :meth:`Kernel.upper_factor`: ``(lo, hi, pre, rho, post)``.
UpperBlock = tuple[int, int, Optional[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]

#: Relative eigenvalue threshold below which a kernel direction is dropped from its factor.
FACTOR_RTOL = 1e-12


@dataclass(frozen=True)
class Hyperparameter:
    """Declaration of one hyperparameter of a kernel.

    Attributes
    ----------
    name : str
        Name, as accepted by :meth:`Kernel.with_params` (composite kernels
        prefix their parts' names: ``"causal__decay"``, ``"k1__scale"``).
    kind : {"positive", "unit", "correlation", "poles"}
        Domain, which fixes the transformation a tuner uses: ``"positive"``
        (log), ``"unit"`` in (0, 1), ``"correlation"`` in (-1, 1), ``"poles"``
        a conjugate-closed pole set whose causal members stay inside and whose
        anti-causal members stay outside the unit circle.
    value : float or ndarray
    bounds : tuple of float
        Interval for a scalar (``(value, value)`` when fixed); for ``"poles"``,
        the interval for the radius of the basis parameters ``xi`` (``|p|``
        causal, ``1/|p|`` anti-causal).
    fixed : bool
        A fixed hyperparameter is never tuned.
    """

    name: str
    kind: str
    value: Any
    bounds: tuple[float, float]
    fixed: bool = False


#: Default bounds per kind, widened where needed so that they contain the start value
#: (a "positive" start outside the box gets ten decades on that side).
_DEFAULT_BOUNDS = {
    "positive": (1e-10, 1e10),
    "unit": (1e-4, 0.9999),
    "correlation": (-0.9999, 0.9999),
}
_DOMAINS = {"positive": (0.0, np.inf), "unit": (0.0, 1.0), "correlation": (-1.0, 1.0)}


def _check_bounds(value: float, bounds: Bounds | None, name: str, kind: str) -> tuple[tuple[float, float], bool]:
    """Validate the bounds of a scalar hyperparameter; returns ``(bounds, fixed)``.

    Bounds lie strictly inside the domain of `kind` and are finite (a tuner
    maps them through a log or logit). ``None`` means the default bounds of the
    kind, widened to contain `value`; ``"fixed"`` means not tuned.
    """
    domain = _DOMAINS[kind]
    if bounds is None:
        low, high = _DEFAULT_BOUNDS[kind]
        if kind == "positive":
            # A start outside the default box gets ten decades on its side of the box
            # (one decade left the optimum of data in other units, e.g. y * 1e9, on the bound).
            if value / 10.0 < low:
                low = value / 1e10
            if value * 10.0 > high:
                high = value * 1e10
            return (low, high), False
        return (min(low, value), max(high, value)), False
    if isinstance(bounds, str):
        if bounds != "fixed":
            raise ValidationError(f"{name}_bounds must be a (low, high) pair or 'fixed'; got {bounds!r}")
        return (value, value), True
    low, high = _as_pair(bounds, f"{name}_bounds")
    if not (domain[0] < low < high < domain[1]) or not np.isfinite(high):
        raise ValidationError(
            f"{name}_bounds must be finite with {domain[0]:g} < low < high < {domain[1]:g}; "
            f"got ({low:g}, {high:g})"
        )
    if not (low <= value <= high):
        raise ValidationError(f"{name}_bounds ({low:g}, {high:g}) must contain {name}={value:g}")
    return (low, high), False


def _as_pair(bounds: Any, name: str) -> tuple[float, float]:
    try:
        items = [float(b) for b in bounds]
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a (low, high) pair or 'fixed'; got {bounds!r}") from None
    if len(items) != 2:
        raise ValidationError(f"{name} must be a (low, high) pair or 'fixed'; got {bounds!r}")
    return items[0], items[1]


def _scalar(value: Any, name: str, domain: tuple[float, float], *, open_: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValidationError(f"{name} must be a real number in ({domain[0]:g}, {domain[1]:g}); got {value!r}")
    value = float(value)
    lo, hi = domain
    if not np.isfinite(value) or not (lo < value < hi):
        raise ValidationError(f"{name} must be a real number in ({lo:g}, {hi:g}); got {value!r}")
    return value


class Kernel(ABC):
    """Base class of kernels; subclasses are frozen dataclasses."""

    @abstractmethod
    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        """The kernel matrix ``D`` on `window`, shape ``(n_theta, n_theta)``."""

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        """A factor ``L`` (``n_theta x rank``) with ``L L^T = D``.

        The default drops eigen-directions with eigenvalue below
        ``FACTOR_RTOL`` times the largest (they carry no prior variance to
        double precision), which makes numerically singular kernels safe.
        """
        return _eig_factor(self.matrix(window))

    def structured_factor(
        self, window: LagWindow
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]] | None:
        """``(F, w, dw)`` with ``D = F diag(w) F^T`` and ``F`` independent of the
        hyperparameters, where the kernel has that form (TC kernels); else None.

        ``dw`` holds ``dw/dh`` for each scalar hyperparameter. A tuner can then
        precompute everything that involves ``F`` and the data once.
        """
        return None

    def structured_weights(
        self, window: LagWindow
    ) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]] | None:
        """``(w, dw)`` of :meth:`structured_factor` without forming ``F`` (``O(n_theta)``)."""
        out = self.structured_factor(window)
        return None if out is None else (out[1], out[2])

    def upper_factor(self, window: LagWindow) -> list[UpperBlock] | None:
        """An upper-triangular factor ``L`` (``L L^T = D``) in the lag order, by its generators.

        ``D`` is block-diagonal over blocks ``(lo, hi, pre, rho, post)`` (the
        coefficients ``lo, ..., hi - 1``), and within a block
        ``L[i, l] = pre_i (rho_{i+1} ... rho_l) post_l`` for ``i <= l`` (zero
        below the diagonal; ``pre`` None means ones; ``rho[0]`` is unused).
        Such a factor is applied to a vector, or taken times ``R_phi``, by
        first-order recursions in ``O(n_theta)`` per vector
        (:func:`ffid.solvers.upper_solve`). None where the kernel has none (the
        default); TC and DC kernels have one, exactly (no truncation).
        """
        return None

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        """Derivatives ``dD/dh`` of the matrix by scalar hyperparameter ``h`` (natural units).

        Hyperparameters of kind ``"poles"`` are not included; a tuner
        differentiates those numerically through the basis functions.
        """
        raise NotImplementedError(f"{self.name} has no analytic matrix gradient")

    @property
    @abstractmethod
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        """The declared hyperparameters, in a fixed order."""

    def get_params(self) -> dict[str, Any]:
        """Values of all hyperparameters by name."""
        return {h.name: h.value for h in self.hyperparameters}

    def with_params(self, **values: Any) -> "Kernel":
        """A copy with some hyperparameter values replaced (bounds and flags kept)."""
        own = [h.name for h in self.hyperparameters]
        unknown = sorted(set(values) - set(own))
        if unknown:
            raise ValidationError(
                f"unknown hyperparameter {unknown[0]!r} for {self.name}; expected one of {own}"
            )
        return self._replace(values)

    def _replace(self, values: dict[str, Any]) -> "Kernel":
        return dataclasses.replace(self, **values)  # type: ignore[type-var]

    @property
    def name(self) -> str:
        return type(self).__name__

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description: name and hyperparameters."""
        params = {}
        for h in self.hyperparameters:
            v = h.value
            if h.kind == "poles":
                v = pole_pairs(v)
            params[h.name] = {"value": v, "bounds": list(h.bounds), "fixed": h.fixed, "kind": h.kind}
        return {"name": self.name, "hyperparameters": params}

    def __add__(self, other: "Kernel") -> "Sum":
        if not isinstance(other, Kernel):
            return NotImplemented
        return Sum(self, other)


# --------------------------------------------------------------------------- OBF


@dataclass(frozen=True)
class OBF(Kernel):
    """The paper's non-causal kernel, eq. (7), with a scale (NOTES item 7).

    ``D = scale * Psi Psi^T`` where the columns of ``Psi`` are real orthonormal
    basis functions (:func:`ffid.basis.orthonormal_basis`) for `poles` and
    `n_inf` poles at infinity.

    Parameters
    ----------
    poles : array_like of complex
        Poles by location: ``|p| < 1`` causal, ``|p| > 1`` anti-causal (the
        basis uses ``1/p``; NOTES item 2). Complex poles in conjugate pairs;
        repeated poles allowed.
    n_inf : int
        Number of poles at infinity (anti-causal parameters 0): the direct term
        and ``n_inf - 1`` preview taps. A relative degree ``d`` of T needs
        ``d + 1``.
    scale : float
        Prior variance scale, > 0.
    scale_bounds : (float, float) or "fixed"
    poles_bounds : (float, float), "fixed" or None
        Interval for the radius of the basis parameters ``xi`` (causal ``|p|``,
        anti-causal ``1/|p|``) during tuning; None means ``(0, 0.999)``
        (widened to contain the poles). Default ``"fixed"``.

    Notes
    -----
    The kernel has rank ``n_funcs = len(poles) + n_inf``; its factor is
    ``sqrt(scale) * Psi`` and costs no eigendecomposition.
    """

    poles: Any = ()
    n_inf: int = 0
    scale: float = 1.0
    scale_bounds: Bounds = None
    poles_bounds: Bounds = "fixed"

    def __post_init__(self) -> None:
        poles = as_poles(self.poles, "poles") if np.size(self.poles) else np.zeros(0, complex)
        # Kept as a tuple of Python complex numbers: hashable, comparable and immutable.
        object.__setattr__(self, "poles", tuple(complex(p) for p in poles))
        object.__setattr__(self, "n_inf", as_nonneg_int(self.n_inf, "n_inf"))
        if poles.size == 0 and self.n_inf == 0:
            raise ValidationError("OBF needs at least one pole or n_inf >= 1; got no poles and n_inf=0")
        object.__setattr__(self, "scale", _scalar(self.scale, "scale", (0.0, np.inf)))
        _ = self.hyperparameters

    @property
    def xi_radii(self) -> NDArray[np.float64]:
        """Radii of the basis parameters: ``|p|`` for causal, ``1/|p|`` for anti-causal poles."""
        mod = np.abs(np.asarray(self.poles, dtype=complex))
        return np.where(mod < 1, mod, 1 / np.maximum(mod, 1e-300))

    def _poles_bounds(self) -> tuple[tuple[float, float], bool]:
        radii = self.xi_radii
        if isinstance(self.poles_bounds, str):
            if self.poles_bounds != "fixed":
                raise ValidationError(
                    f"poles_bounds must be a (low, high) pair or 'fixed'; got {self.poles_bounds!r}"
                )
            span = (float(radii.min()), float(radii.max())) if radii.size else (0.0, 0.0)
            return span, True
        if self.poles_bounds is None:
            high = max(0.999, float(radii.max())) if radii.size else 0.999
            return (0.0, high), False
        low, high = _as_pair(self.poles_bounds, "poles_bounds")
        if not (0.0 <= low < high < 1.0):
            raise ValidationError(f"poles_bounds must satisfy 0 <= low < high < 1; got ({low:g}, {high:g})")
        slack = 1e-12  # round-off of the tuner's transforms
        if radii.size and not (np.all(radii >= low - slack) and np.all(radii <= high + slack)):
            raise ValidationError(
                f"poles_bounds ({low:g}, {high:g}) must contain the radii of the basis "
                f"parameters; got radii from {radii.min():g} to {radii.max():g}"
            )
        return (low, high), False

    def basis(self, window: LagWindow) -> NDArray[np.float64]:
        """The orthonormal basis functions on `window`, shape ``(n_theta, n_funcs)``.

        Built by the Kautz construction (:func:`ffid.basis.orthonormal_basis`,
        ``method="kautz"``), about five times faster than the state-space one;
        both give the same kernel to 1e-12 (tested).
        """
        return orthonormal_basis(self.poles, n_ac=window.n_ac, n_c=window.n_c, n_inf=self.n_inf, method="kautz")

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        psi = self.basis(window)
        return self.scale * (psi @ psi.T)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return np.sqrt(self.scale) * self.basis(window)

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        psi = self.basis(window)
        return {"scale": psi @ psi.T}

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = _check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        pb, pf = self._poles_bounds()
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("poles", "poles", self.poles, pb, pf),  # type: ignore[arg-type]
        )

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["n_inf"] = self.n_inf
        return out


# ------------------------------------------------------------ standard kernels


@dataclass(frozen=True)
class Ridge(Kernel):
    """``D = scale * I``: ridge regression, the plainest prior (no decay, no smoothness).

    Parameters
    ----------
    scale : float
        > 0.
    scale_bounds : (float, float) or "fixed"
    """

    scale: float = 1.0
    scale_bounds: Bounds = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", _scalar(self.scale, "scale", (0.0, np.inf)))
        _ = self.hyperparameters

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return self.scale * np.eye(window.n_theta)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return np.sqrt(self.scale) * np.eye(window.n_theta)

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        return {"scale": np.eye(window.n_theta)}

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = _check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        return (Hyperparameter("scale", "positive", self.scale, sb, sf),)


class _UpperFactor:
    """The upper-triangular factor of :meth:`Kernel.upper_factor`, applied by recursions in
    ``O(n_theta)`` per vector without being formed (:func:`ffid.solvers.upper_solve`).

    Within a block, ``L[i, l] = pre_i (rho_{i+1} ... rho_l) post_l`` (``i <= l``), so
    ``a L`` is ``T_t = rho_t T_{t-1} + pre_t a_t``, ``(a L)_t = post_t T_t`` over the
    columns, and ``L x`` is ``Z_t = post_t x_t + rho_{t+1} Z_{t+1}``, ``(L x)_t = pre_t Z_t``:
    first-order recursions with ``|rho| <= 1``, so no growth of rounding errors.
    """

    def __init__(self, blocks: list[UpperBlock]) -> None:
        self.blocks = blocks
        self.n = int(blocks[-1][1]) if blocks else 0

    def right_multiply(self, a: NDArray[np.float64]) -> None:
        """``a <- a L`` in place (`a` Fortran-ordered, so that columns are contiguous)."""
        for lo, hi, pre, rho, post in self.blocks:
            blk = a[:, lo:hi]
            if pre is not None:
                blk *= pre
            if np.all(rho[1:] == 1.0):
                np.cumsum(blk, axis=1, out=blk)
            else:
                for t in range(1, hi - lo):
                    if rho[t] != 0.0:
                        blk[:, t] += rho[t] * blk[:, t - 1]
            blk *= post

    def left_multiply(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``L x`` for a vector or a matrix `x` (rows by coefficient)."""
        out = np.array(x, dtype=float, copy=True)
        for lo, hi, pre, rho, post in self.blocks:
            blk = out[lo:hi]
            shape = (-1,) + (1,) * (blk.ndim - 1)
            blk *= post.reshape(shape)
            if np.all(rho[1:] == 1.0):
                blk[:] = np.cumsum(blk[::-1], axis=0)[::-1]
            else:
                for t in range(hi - lo - 2, -1, -1):
                    if rho[t + 1] != 0.0:
                        blk[t] += rho[t + 1] * blk[t + 1]
            if pre is not None:
                blk *= pre.reshape(shape)
        return out

    def matrix(self) -> NDArray[np.float64]:
        return self.left_multiply(np.eye(self.n))


class _OneSided(Kernel):
    """A kernel defined on positive indices m = 1, 2, ... and applied two-sidedly.

    On a window, the causal lags k >= 1 use m = k and the lags k <= 0 use
    m = 1 - k, with no covariance between the two blocks.
    """

    @abstractmethod
    def block(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Kernel matrix on the positive indices `m` (1-D)."""

    @abstractmethod
    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Derivatives of :meth:`block` by each hyperparameter."""

    def block_factor(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        """A factor ``L`` with ``L L^T = block(m)`` (eigendecomposition unless overridden)."""
        return _eig_factor(self.block(m))

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return TwoSided(self, self).matrix(window)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return TwoSided(self, self).factor(window)

    def structured_factor(self, window: LagWindow):  # type: ignore[no-untyped-def]
        out = TwoSided(self, self).structured_factor(window)
        if out is None:
            return None
        return (out[0], *self.structured_weights(window))

    def upper_factor(self, window: LagWindow) -> list[UpperBlock] | None:
        return TwoSided(self, self).upper_factor(window)

    def upper_generators(
        self, m: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64], NDArray[np.float64]] | None:
        """``(pre, rho, post)`` of an upper-triangular factor of ``block(m)`` (see
        :meth:`Kernel.upper_factor`), for indices `m` that rise or fall along the block; None
        where the kernel has no such closed form (the default)."""
        return None

    def structured_weights(self, window: LagWindow):  # type: ignore[no-untyped-def]
        out = TwoSided(self, self).structured_weights(window)
        if out is None:
            return None
        w, dw = out
        names = [h.name for h in self.hyperparameters]
        return w, {n: dw[f"anticausal__{n}"] + dw[f"causal__{n}"] for n in names}

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        both = TwoSided(self, self).matrix_gradient(window)
        names = [h.name for h in self.hyperparameters]
        return {n: both[f"anticausal__{n}"] + both[f"causal__{n}"] for n in names}


def _max(m: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.maximum.outer(m, m)


@dataclass(frozen=True)
class _ScaleDecay(_OneSided):
    """A one-sided kernel with a scale and a decay rate (TC and SS)."""

    scale: float = 1.0
    decay: float = 0.9
    scale_bounds: Bounds = None
    decay_bounds: Bounds = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", _scalar(self.scale, "scale", (0.0, np.inf)))
        object.__setattr__(self, "decay", _scalar(self.decay, "decay", (0.0, 1.0)))
        _ = self.hyperparameters

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = _check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        db, df = _check_bounds(self.decay, self.decay_bounds, "decay", "unit")
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("decay", "unit", self.decay, db, df),
        )


@dataclass(frozen=True)
class TC(_ScaleDecay):
    """Tuned/correlated (first-order stable spline) kernel ``scale * decay^max(i, j)``.

    Parameters
    ----------
    scale : float
        > 0.
    decay : float
        In (0, 1).
    scale_bounds, decay_bounds : (float, float) or "fixed"
    """


    def block(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.scale * self.decay ** _max(m)

    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        mx = _max(m)
        return {"scale": self.decay**mx, "decay": self.scale * mx * self.decay ** (mx - 1.0)}

    def block_weights(
        self, m: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
        """``(F, w, dw)`` with ``block(m) = F diag(w) F^T``, ``F[i, k] = [rank(m_i) <= k]``.

        See :meth:`block_factor` for ``w``; ``F`` does not depend on the
        hyperparameters.
        """
        order = np.argsort(m, kind="stable")
        f = np.zeros((m.size, m.size))
        f[order] = np.triu(np.ones((m.size, m.size)))
        return (f, *self.sorted_weights(m))

    def sorted_weights(self, m: NDArray[np.float64]) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
        """``(w, dw)`` of :meth:`block_weights` (indices sorted increasingly), without ``F``."""
        if m.size == 0:  # an empty block (no causal lags, say)
            return np.zeros(0), {"scale": np.zeros(0), "decay": np.zeros(0)}
        ms = np.sort(m, kind="stable")
        pw = self.decay**ms
        dpw = ms * self.decay ** (ms - 1.0)
        w = self.scale * np.append(pw[:-1] - pw[1:], pw[-1])
        ddecay = self.scale * np.append(dpw[:-1] - dpw[1:], dpw[-1])
        return np.clip(w, 0.0, None), {"scale": w / self.scale, "decay": ddecay}

    def upper_generators(self, m: NDArray[np.float64]):  # type: ignore[no-untyped-def]
        """``block(m) = scale * decay^max(m_i, m_j)`` for `m` rising or falling along the block.

        Rising (causal lags): ``decay^max(m_i, m_j) = sum_{l >= max(i, j)} w_l`` with
        ``w_l = decay^m_l (1 - decay^(m_{l+1} - m_l))`` (``w_last = decay^m_last``), so
        ``pre = 1``, ``rho = 1``, ``post = sqrt(scale w)``. Falling (anti-causal lags, the
        index ``m = 1 - k`` falls along the lags): ``decay^max(m_i, m_j) = S_min(i, j)``
        with ``S_t = decay^m_t`` rising, and ``S_min(i,j) = sum_{l >= max(i,j)} U_il U_jl``
        for ``U_il = (S_i / S_l) g_l``, ``g_l^2 = S_l (1 - S_l / S_{l+1})``
        (``g_last^2 = S_last``), since ``1 / S_max = sum_{l >= max} (1/S_l - 1/S_{l+1})``;
        so ``pre = 1``, ``rho_t = S_{t-1} / S_t = decay^(m_{t-1} - m_t)`` (in (0, 1)),
        ``post = sqrt(scale) g``.
        """
        if m.size == 0:
            return None
        step = np.diff(m)
        rising = bool(np.all(step > 0))
        if not (rising or np.all(step < 0)):
            return None
        gap = np.abs(step)
        tail = np.append(-np.expm1(gap * np.log(self.decay)), 1.0)  # 1 - decay^gap, no cancellation
        rho = np.ones(m.size) if rising else np.append(0.0, self.decay**gap)
        return None, rho, np.sqrt(self.scale * self.decay**m * tail)

    def block_factor(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Closed-form factor, no eigendecomposition.

        With the indices sorted increasingly, ``decay^max(m_i, m_j) =
        sum_{k >= max(i, j)} w_k`` where ``w_k = decay^m_k - decay^m_{k+1}``
        (and ``w_last = decay^m_last``), so ``L[i, k] = [k >= i] sqrt(scale w_k)``.

        Only columns with ``w_k = 0`` (underflow) are dropped. Columns that are
        merely small relative to the largest are kept: their prior variance is
        exact, and it is not negligible against the noise when the regressor
        is large (Case II data: dropping ``w_k < 1e-12 max(w)`` moved the log
        marginal likelihood by 3e-5 relative).
        """
        if m.size == 0:
            return np.zeros((0, 0))
        order = np.argsort(m, kind="stable")
        pw = self.decay ** m[order]
        w = np.append(pw[:-1] - pw[1:], pw[-1])
        w = np.clip(w, 0.0, None)
        keep = w > 0.0
        upper = np.triu(np.ones((m.size, m.size)))[:, keep]
        factor_sorted = upper * np.sqrt(self.scale * w[keep])
        out = np.empty_like(factor_sorted)
        out[order] = factor_sorted
        return out



@dataclass(frozen=True)
class DC(_OneSided):
    """Diagonal/correlated kernel ``scale * decay^((i+j)/2) * corr^|i-j|``.

    Parameters
    ----------
    scale : float
        > 0.
    decay : float
        In (0, 1).
    corr : float
        In (-1, 1).
    scale_bounds, decay_bounds, corr_bounds : (float, float) or "fixed"
    """

    scale: float = 1.0
    decay: float = 0.9
    corr: float = 0.5
    scale_bounds: Bounds = None
    decay_bounds: Bounds = None
    corr_bounds: Bounds = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", _scalar(self.scale, "scale", (0.0, np.inf)))
        object.__setattr__(self, "decay", _scalar(self.decay, "decay", (0.0, 1.0)))
        object.__setattr__(self, "corr", _scalar(self.corr, "corr", (-1.0, 1.0)))
        _ = self.hyperparameters

    def block(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        half = np.sqrt(self.decay) ** m
        dist = np.abs(np.subtract.outer(m, m))
        return self.scale * np.outer(half, half) * self.corr**dist

    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        half = np.sqrt(self.decay) ** m
        dist = np.abs(np.subtract.outer(m, m))
        base = np.outer(half, half)
        d = base * self.corr**dist
        dcorr = base * dist * np.where(dist > 0, self.corr ** np.maximum(dist - 1.0, 0.0), 0.0)
        return {
            "scale": d,
            "decay": self.scale * d * np.add.outer(m, m) / (2.0 * self.decay),
            "corr": self.scale * dcorr,
        }

    def block_factor(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Closed-form factor from :meth:`upper_generators` (exact: no eigendecomposition, no
        directions dropped); the eigendecomposition for indices that neither rise nor fall."""
        gens = self.upper_generators(m)
        if gens is None:
            return super().block_factor(m)
        return _UpperFactor([(0, m.size, *gens)]).matrix()

    def upper_generators(self, m: NDArray[np.float64]):  # type: ignore[no-untyped-def]
        """``block(m) = scale h_i h_j corr^|m_i - m_j|``, ``h = decay^(m/2)``, for integer `m`
        rising or falling along the block.

        The correlation is that of a first-order autoregression run backwards along the
        block: with gaps ``d_t = |m_t - m_{t-1}|``, ``U_il = corr^(p_l - p_i) g_l``
        (``p`` the cumulative gaps), ``g_l^2 = 1 - corr^(2 d_{l+1})`` and ``g_last = 1``
        gives ``U U^T = corr^|p_i - p_j|`` (the sum over ``l >= max(i, j)`` telescopes). So
        ``pre = sqrt(scale) h``, ``rho_t = corr^d_t``, ``post = g``.
        """
        if m.size == 0:
            return None
        step = np.diff(m)
        gap = np.abs(step)
        if not (np.all(step > 0) or np.all(step < 0)) or not np.array_equal(gap, np.round(gap)):
            return None
        pre = np.sqrt(self.scale) * np.sqrt(self.decay) ** m
        rho = np.append(0.0, self.corr**gap)
        post = np.append(np.sqrt((1.0 - self.corr**gap) * (1.0 + self.corr**gap)), 1.0)
        return pre, rho, post

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = _check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        db, df = _check_bounds(self.decay, self.decay_bounds, "decay", "unit")
        cb, cf = _check_bounds(self.corr, self.corr_bounds, "corr", "correlation")
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("decay", "unit", self.decay, db, df),
            Hyperparameter("corr", "correlation", self.corr, cb, cf),
        )


@dataclass(frozen=True)
class SS(_ScaleDecay):
    """Second-order stable spline kernel.

    ``scale * (decay^(i+j+max(i,j)) / 2 - decay^(3 max(i,j)) / 6)``.

    Parameters
    ----------
    scale : float
        > 0.
    decay : float
        In (0, 1).
    scale_bounds, decay_bounds : (float, float) or "fixed"
    """


    def block(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        mx = _max(m)
        s = np.add.outer(m, m)
        return self.scale * (self.decay ** (s + mx) / 2.0 - self.decay ** (3.0 * mx) / 6.0)

    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        mx = _max(m)
        e1 = np.add.outer(m, m) + mx
        e2 = 3.0 * mx
        lam = self.decay
        return {
            "scale": lam**e1 / 2.0 - lam**e2 / 6.0,
            "decay": self.scale * (e1 * lam ** (e1 - 1.0) / 2.0 - e2 * lam ** (e2 - 1.0) / 6.0),
        }



# ----------------------------------------------------------------- composites


def _prefixed(prefix: str, kernel: Kernel) -> tuple[Hyperparameter, ...]:
    return tuple(dataclasses.replace(h, name=f"{prefix}__{h.name}") for h in kernel.hyperparameters)


def _split_prefixed(values: dict[str, Any], prefixes: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Split ``{"k1__scale": v}`` into ``{"k1": {"scale": v}}`` (names already checked)."""
    out: dict[str, dict[str, Any]] = {p: {} for p in prefixes}
    for key, value in values.items():
        head, _, tail = key.partition("__")
        out[head][tail] = value
    return out


@dataclass(frozen=True)
class TwoSided(Kernel):
    """Block-diagonal non-causal kernel from a causal and an anti-causal part.

    The causal lags ``k >= 1`` get ``causal`` at indices ``m = k``; the lags
    ``k <= 0`` get ``anticausal`` at indices ``m = 1 - k``. The two blocks are
    independent a priori.

    Parameters
    ----------
    causal, anticausal : TC, DC or SS
        One-sided kernels (any kernel with a ``block`` method).
    """

    causal: Kernel
    anticausal: Kernel

    def __post_init__(self) -> None:
        for name in ("causal", "anticausal"):
            part = getattr(self, name)
            if not hasattr(part, "block"):
                raise ValidationError(
                    f"{name} must be a one-sided kernel such as TC, DC or SS; got {type(part).__name__}"
                )

    def _blocks(self, window: LagWindow) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        m_ac, m_c = self._indices(window)
        return self.anticausal.block(m_ac), self.causal.block(m_c)  # type: ignore[attr-defined]

    def structured_factor(self, window: LagWindow):  # type: ignore[no-untyped-def]
        weights = self.structured_weights(window)
        if weights is None:
            return None
        m_ac, m_c = self._indices(window)
        n = m_ac.size
        f = np.zeros((window.n_theta, window.n_theta))
        f[:n, :n] = self.anticausal.block_weights(m_ac)[0]  # type: ignore[attr-defined]
        f[n:, n:] = self.causal.block_weights(m_c)[0]  # type: ignore[attr-defined]
        return (f, *weights)

    def upper_factor(self, window: LagWindow) -> list[UpperBlock] | None:
        m_ac, m_c = self._indices(window)
        out: list[UpperBlock] = []
        for lo, part, m in ((0, self.anticausal, m_ac), (m_ac.size, self.causal, m_c)):
            if m.size == 0:
                continue
            gens = part.upper_generators(m)  # type: ignore[attr-defined]
            if gens is None:
                return None
            out.append((lo, lo + m.size, *gens))
        return out

    def structured_weights(self, window: LagWindow):  # type: ignore[no-untyped-def]
        if not (hasattr(self.anticausal, "sorted_weights") and hasattr(self.causal, "sorted_weights")):
            return None
        m_ac, m_c = self._indices(window)
        n, n_theta = m_ac.size, window.n_theta
        w = np.zeros(n_theta)
        dw: dict[str, NDArray[np.float64]] = {}
        for prefix, part, m, sl in (("anticausal", self.anticausal, m_ac, slice(0, n)),
                                    ("causal", self.causal, m_c, slice(n, n_theta))):
            wb, dwb = part.sorted_weights(m)  # type: ignore[attr-defined]
            w[sl] = wb
            for name, d in dwb.items():
                full = np.zeros(n_theta)
                full[sl] = d
                dw[f"{prefix}__{name}"] = full
        return w, dw

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        m_ac, m_c = self._indices(window)
        n = m_ac.size
        out = {}
        for prefix, part, m, sl in (("anticausal", self.anticausal, m_ac, slice(0, n)),
                                    ("causal", self.causal, m_c, slice(n, None))):
            for name, g in part.block_gradient(m).items():  # type: ignore[attr-defined]
                full = np.zeros((window.n_theta, window.n_theta))
                full[sl, sl] = g
                out[f"{prefix}__{name}"] = full
        return out

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        d = np.zeros((window.n_theta, window.n_theta))
        ac, c = self._blocks(window)
        n = ac.shape[0]
        d[:n, :n] = ac
        d[n:, n:] = c
        return d

    def _indices(self, window: LagWindow) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return (1 - window.lags[window.anticausal]).astype(float), window.lags[window.causal].astype(float)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        m_ac, m_c = self._indices(window)
        blocks = [self.anticausal.block_factor(m_ac), self.causal.block_factor(m_c)]  # type: ignore[attr-defined]
        n = m_ac.size
        out = np.zeros((window.n_theta, blocks[0].shape[1] + blocks[1].shape[1]))
        out[:n, : blocks[0].shape[1]] = blocks[0]
        out[n:, blocks[0].shape[1] :] = blocks[1]
        return out

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        return _prefixed("anticausal", self.anticausal) + _prefixed("causal", self.causal)

    def _replace(self, values: dict[str, Any]) -> "TwoSided":
        parts = _split_prefixed(values, ("anticausal", "causal"))
        return TwoSided(
            causal=self.causal.with_params(**parts["causal"]),
            anticausal=self.anticausal.with_params(**parts["anticausal"]),
        )

    @property
    def name(self) -> str:
        return f"TwoSided({self.anticausal.name}, {self.causal.name})"

    def to_dict(self) -> dict[str, Any]:
        return {"name": "TwoSided", "anticausal": self.anticausal.to_dict(), "causal": self.causal.to_dict()}


#: Relative size of a negative eigenvalue beyond round-off: such a "kernel" is not PSD.
_NOT_PSD_RTOL = 1e-8


def _eig_factor(d: NDArray[np.float64]) -> NDArray[np.float64]:
    if d.size == 0:
        return np.zeros((d.shape[0], 0))
    if not np.all(np.isfinite(d)):
        raise ValidationError("the kernel matrix must be finite; got NaN or inf entries")
    w, v = np.linalg.eigh(d)
    if w[0] < -_NOT_PSD_RTOL * max(abs(w[0]), abs(w[-1])):
        from ffid._validation import NumericalWarning

        warnings.warn(
            f"the kernel matrix is not positive semi-definite (eigenvalue {w[0]:.3g} against a "
            f"largest {w[-1]:.3g}); its negative directions are dropped from the factor",
            NumericalWarning,
            stacklevel=3,
        )
    keep = w > FACTOR_RTOL * max(w[-1], 0.0)
    return v[:, keep] * np.sqrt(w[keep])


@dataclass(frozen=True)
class Sum(Kernel):
    """Sum of two kernels, ``D = D1 + D2``; its factor is ``[L1 L2]``."""

    k1: Kernel
    k2: Kernel

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            if not isinstance(getattr(self, name), Kernel):
                raise TypeError(f"{name} must be a Kernel; got {type(getattr(self, name)).__name__}")

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return self.k1.matrix(window) + self.k2.matrix(window)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return np.hstack([self.k1.factor(window), self.k2.factor(window)])

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        out = {}
        for prefix, part in (("k1", self.k1), ("k2", self.k2)):
            for name, g in part.matrix_gradient(window).items():
                out[f"{prefix}__{name}"] = g
        return out

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        return _prefixed("k1", self.k1) + _prefixed("k2", self.k2)

    def _replace(self, values: dict[str, Any]) -> "Sum":
        parts = _split_prefixed(values, ("k1", "k2"))
        return Sum(self.k1.with_params(**parts["k1"]), self.k2.with_params(**parts["k2"]))

    @property
    def name(self) -> str:
        return f"{self.k1.name} + {self.k2.name}"

    def to_dict(self) -> dict[str, Any]:
        return {"name": "Sum", "k1": self.k1.to_dict(), "k2": self.k2.to_dict()}
