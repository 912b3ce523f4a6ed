"""The kernel base class, its declared hyperparameters and the sum of kernels.

A kernel is an immutable object that gives its matrix ``D`` on a
:class:`~ffid.regression.LagWindow`, the form of a factor ``L L^T = D``
(:meth:`Kernel.factor_form`, :mod:`ffid.kernels.factors`) and declares its
hyperparameters (:class:`Hyperparameter`: value, bounds, fixed or free).
Kernels add with ``+`` (:class:`Sum`). A new kernel subclasses
:class:`Kernel` as a frozen dataclass, implements :meth:`Kernel.matrix` and
:attr:`Kernel.hyperparameters` (and :meth:`Kernel.factor_form` where it has a
structured factor), and is registered in :data:`ffid.kernels.serialize.KERNELS`.
"""

from __future__ import annotations

import dataclasses
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Literal, Union

import numpy as np
from numpy.typing import NDArray

from ffid.kernels.factors import Dense, FactorForm, LowRank, eig_factor
from ffid.regression.window import LagWindow
from ffid.util.validation import ValidationError, pole_pairs

__all__ = [
    "Bounds",
    "Hyperparameter",
    "Kernel",
    "Sum",
    "check_bounds",
    "as_pair",
    "as_scalar",
    "prefixed",
    "split_prefixed",
]

Bounds = Union[tuple[float, float], Literal["fixed"], None]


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


def check_bounds(value: float, bounds: Bounds | None, name: str, kind: str) -> tuple[tuple[float, float], bool]:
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
    low, high = as_pair(bounds, f"{name}_bounds")
    if not (domain[0] < low < high < domain[1]) or not np.isfinite(high):
        raise ValidationError(
            f"{name}_bounds must be finite with {domain[0]:g} < low < high < {domain[1]:g}; "
            f"got ({low:g}, {high:g})"
        )
    if not (low <= value <= high):
        raise ValidationError(f"{name}_bounds ({low:g}, {high:g}) must contain {name}={value:g}")
    return (low, high), False


def as_pair(bounds: Any, name: str) -> tuple[float, float]:
    try:
        items = [float(b) for b in bounds]
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a (low, high) pair or 'fixed'; got {bounds!r}") from None
    if len(items) != 2:
        raise ValidationError(f"{name} must be a (low, high) pair or 'fixed'; got {bounds!r}")
    return items[0], items[1]


def as_scalar(value: Any, name: str, domain: tuple[float, float]) -> float:
    """`value` as a float strictly inside the open interval `domain`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValidationError(f"{name} must be a real number in ({domain[0]:g}, {domain[1]:g}); got {value!r}")
    value = float(value)
    lo, hi = domain
    if not np.isfinite(value) or not (lo < value < hi):
        raise ValidationError(f"{name} must be a real number in ({lo:g}, {hi:g}); got {value!r}")
    return value


class Kernel(ABC):
    """Base class of kernels; subclasses are frozen dataclasses (their fields are the
    constructor arguments, which :meth:`to_dict` writes)."""

    @abstractmethod
    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        """The kernel matrix ``D`` on `window`, shape ``(n_theta, n_theta)``."""

    def factor_form(self, window: LagWindow) -> FactorForm:
        """The form of a factor ``L L^T = D`` on `window` (:mod:`ffid.kernels.factors`).

        The solvers pick their route from it
        (:func:`ffid.estimation.solvers.choose_route`). The default is
        :class:`~ffid.kernels.factors.Dense`: ``D`` from :meth:`matrix` and
        the factor from :meth:`factor` (an eigendecomposition unless
        overridden), both formed on request. Kernels with a structured factor
        (low rank, ``F diag(w) F^T``, upper triangular in the lag order)
        override it.
        """
        return Dense(lambda: self.matrix(window), lambda: self.factor(window))

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        """A factor ``L`` (``n_theta x rank``) with ``L L^T = D``, formed.

        The default drops eigen-directions with eigenvalue below
        ``FACTOR_RTOL`` times the largest (they carry no prior variance to
        double precision), which makes numerically singular kernels safe.
        """
        return eig_factor(self.matrix(window))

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

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Values of all hyperparameters by name (``deep`` is accepted for scikit-learn)."""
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

    def __sklearn_clone__(self) -> "Kernel":
        """Kernels are immutable, so :func:`sklearn.base.clone` may share them."""
        return self

    @property
    def name(self) -> str:
        return type(self).__name__

    def to_dict(self) -> dict[str, Any]:
        """The constructor arguments as JSON-ready data, with the class ``name``.

        Poles are written as ``[real, imag]`` pairs; bounds as ``null``,
        ``"fixed"`` or ``[low, high]``; parts of composite kernels as nested
        dictionaries. :func:`ffid.kernels.kernel_from_dict` inverts it exactly;
        model files store kernels in this form (``docs/model-file.md``).
        """
        out: dict[str, Any] = {"name": type(self).__name__}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, Kernel):
                out[f.name] = value.to_dict()
            elif isinstance(value, tuple) and value and all(isinstance(v, Kernel) for v in value):
                out[f.name] = [v.to_dict() for v in value]
            elif f.name == "poles":
                out[f.name] = pole_pairs(value)
            else:
                out[f.name] = _jsonable(value, f"{type(self).__name__}.{f.name}")
        return out

    def __add__(self, other: "Kernel") -> "Sum":
        if not isinstance(other, Kernel):
            return NotImplemented
        return Sum(self, other)


def _jsonable(value: Any, name: str) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_jsonable(v, name) for v in value]
    raise TypeError(f"kernel parameter {name} cannot be written as JSON; got {type(value).__name__}")


def prefixed(prefix: str, kernel: Kernel) -> tuple[Hyperparameter, ...]:
    """The hyperparameters of a part of a composite kernel, named ``prefix__name``."""
    return tuple(dataclasses.replace(h, name=f"{prefix}__{h.name}") for h in kernel.hyperparameters)


def split_prefixed(values: dict[str, Any], prefixes: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Split ``{"k1__scale": v}`` into ``{"k1": {"scale": v}}`` (names already checked)."""
    out: dict[str, dict[str, Any]] = {p: {} for p in prefixes}
    for key, value in values.items():
        head, _, tail = key.partition("__")
        out[head][tail] = value
    return out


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

    def factor_form(self, window: LagWindow) -> LowRank:
        return LowRank(self.factor(window))

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        out = {}
        for prefix, part in (("k1", self.k1), ("k2", self.k2)):
            for name, g in part.matrix_gradient(window).items():
                out[f"{prefix}__{name}"] = g
        return out

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        return prefixed("k1", self.k1) + prefixed("k2", self.k2)

    def _replace(self, values: dict[str, Any]) -> "Sum":
        parts = split_prefixed(values, ("k1", "k2"))
        return Sum(self.k1.with_params(**parts["k1"]), self.k2.with_params(**parts["k2"]))

    @property
    def name(self) -> str:
        return f"{self.k1.name} + {self.k2.name}"
