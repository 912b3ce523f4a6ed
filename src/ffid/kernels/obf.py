"""The paper's non-causal kernel, eq. (7): orthonormal basis functions with causal and
anti-causal poles (:mod:`ffid.kernels.basis`), times a scale."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ffid.kernels.base import Bounds, Hyperparameter, Kernel, as_pair, as_scalar, check_bounds
from ffid.kernels.basis import basis_derivatives, orthonormal_basis
from ffid.kernels.factors import LowRank
from ffid.regression.window import LagWindow
from ffid.util.validation import ValidationError, as_nonneg_int, as_poles

__all__ = ["OBF"]


@dataclass(frozen=True)
class OBF(Kernel):
    """The paper's non-causal kernel, eq. (7), with a scale (paper note 7).

    ``D = scale * Psi Psi^T`` where the columns of ``Psi`` are real orthonormal
    basis functions (:func:`ffid.kernels.basis.orthonormal_basis`) for `poles` and
    `n_inf` poles at infinity.

    Parameters
    ----------
    poles : array_like of complex
        Poles by location: ``|p| < 1`` causal, ``|p| > 1`` anti-causal (the
        basis uses ``1/p``; paper note 2). Complex poles in conjugate pairs;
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
        object.__setattr__(self, "scale", as_scalar(self.scale, "scale", (0.0, np.inf)))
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
        low, high = as_pair(self.poles_bounds, "poles_bounds")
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

        Built by the Kautz construction (:func:`ffid.kernels.basis.orthonormal_basis`,
        ``construction="kautz"``), about five times faster than the state-space one;
        both give the same kernel to 1e-12 (tested).
        """
        return orthonormal_basis(self.poles, n_ac=window.n_ac, n_c=window.n_c, n_inf=self.n_inf, construction="kautz")

    def basis_derivatives(self, window: LagWindow) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The basis on `window` and its derivatives by the pole coordinates.

        Returns
        -------
        Psi : ndarray, shape (n_theta, n_funcs)
            :meth:`basis`.
        dPsi : ndarray, shape (n_params, n_theta, n_funcs)
            By the radius (and, for a conjugate pair, then the angle) of the basis parameter
            of each pole group, groups in the order of :attr:`poles`
            (:func:`ffid.kernels.basis.basis_derivatives`).
        """
        return basis_derivatives(self.poles, n_ac=window.n_ac, n_c=window.n_c, n_inf=self.n_inf)

    def low_rank(self, psi: NDArray[np.float64]) -> LowRank:
        """:meth:`factor_form` from a basis `psi` already computed (by :meth:`basis_derivatives`)."""
        return LowRank(np.sqrt(self.scale) * psi, scale_of="scale", unit=psi)

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        psi = self.basis(window)
        return self.scale * (psi @ psi.T)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return np.sqrt(self.scale) * self.basis(window)

    def factor_form(self, window: LagWindow) -> LowRank:
        """Low rank, ``sqrt(scale) Psi``; ``D = scale Psi Psi^T`` with ``Psi`` fixed by the poles."""
        return self.low_rank(self.basis(window))

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        psi = self.basis(window)
        return {"scale": psi @ psi.T}

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        pb, pf = self._poles_bounds()
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("poles", "poles", self.poles, pb, pf),  # type: ignore[arg-type]
        )
