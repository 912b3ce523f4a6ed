"""The standard kernels of the field: TC, DC, SS (two-sided on a non-causal window) and Ridge.

TC (tuned/correlated), DC (diagonal/correlated) and SS (stable spline) are
defined on positive indices ``m = 1, 2, ...``; on a window with anti-causal
lags they mean their two-sided version (:class:`~ffid.kernels.twosided.TwoSided`
with the same kernel on both sides): the kernel on the causal lags ``k >= 1``
(index ``k``) and, independently, on the lags ``k <= 0`` (index ``1 - k``, so
the direct term belongs to the anti-causal block, as for the OBF kernel;
paper note 4).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ffid.kernels.base import Bounds, Hyperparameter, Kernel, as_scalar, check_bounds
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperTriangular, eig_factor
from ffid.kernels.twosided import TwoSided
from ffid.regression.window import LagWindow

__all__ = ["Ridge", "OneSided", "TC", "DC", "SS"]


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
        object.__setattr__(self, "scale", as_scalar(self.scale, "scale", (0.0, np.inf)))
        _ = self.hyperparameters

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return self.scale * np.eye(window.n_theta)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return np.sqrt(self.scale) * np.eye(window.n_theta)

    def factor_form(self, window: LagWindow) -> LowRank:
        """``sqrt(scale) I``, with ``D = scale I`` for scale-only tuning."""
        eye = np.eye(window.n_theta)
        return LowRank(np.sqrt(self.scale) * eye, scale_of="scale", unit=eye)

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        return {"scale": np.eye(window.n_theta)}

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        return (Hyperparameter("scale", "positive", self.scale, sb, sf),)


class OneSided(Kernel):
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
        return eig_factor(self.block(m))

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return TwoSided(self, self).matrix(window)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return TwoSided(self, self).factor(window)

    def factor_form(self, window: LagWindow) -> FactorForm:
        """As :meth:`TwoSided.factor_form` with this kernel on both sides; a
        :class:`~ffid.kernels.factors.Diagonalised` form names its gradients by this
        kernel's hyperparameters (the two sides share them)."""
        form = TwoSided(self, self).factor_form(window)
        if isinstance(form, Diagonalised):
            names = [h.name for h in self.hyperparameters]
            g = form.gradients
            return Diagonalised(form.weights, {n: g[f"anticausal__{n}"] + g[f"causal__{n}"] for n in names},
                                lambda: form.f, form.upper, ones=form.ones)
        return form

    def upper_generators(
        self, m: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64], NDArray[np.float64]] | None:
        """``(pre, rho, post)`` of an upper-triangular factor of ``block(m)`` (see
        :class:`~ffid.kernels.factors.UpperTriangular`), for indices `m` that rise or fall along the block; None
        where the kernel has no such closed form (the default)."""
        return None

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        both = TwoSided(self, self).matrix_gradient(window)
        names = [h.name for h in self.hyperparameters]
        return {n: both[f"anticausal__{n}"] + both[f"causal__{n}"] for n in names}


def max_index(m: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.maximum.outer(m, m)


@dataclass(frozen=True)
class ScaleDecay(OneSided):
    """A one-sided kernel with a scale and a decay rate (TC and SS)."""

    scale: float = 1.0
    decay: float = 0.9
    scale_bounds: Bounds = None
    decay_bounds: Bounds = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", as_scalar(self.scale, "scale", (0.0, np.inf)))
        object.__setattr__(self, "decay", as_scalar(self.decay, "decay", (0.0, 1.0)))
        _ = self.hyperparameters

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        sb, sf = check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        db, df = check_bounds(self.decay, self.decay_bounds, "decay", "unit")
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("decay", "unit", self.decay, db, df),
        )


@dataclass(frozen=True)
class TC(ScaleDecay):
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
        return self.scale * self.decay ** max_index(m)

    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        mx = max_index(m)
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
class DC(OneSided):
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
        object.__setattr__(self, "scale", as_scalar(self.scale, "scale", (0.0, np.inf)))
        object.__setattr__(self, "decay", as_scalar(self.decay, "decay", (0.0, 1.0)))
        object.__setattr__(self, "corr", as_scalar(self.corr, "corr", (-1.0, 1.0)))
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
        return UpperTriangular([(0, m.size, *gens)]).matrix()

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
        sb, sf = check_bounds(self.scale, self.scale_bounds, "scale", "positive")
        db, df = check_bounds(self.decay, self.decay_bounds, "decay", "unit")
        cb, cf = check_bounds(self.corr, self.corr_bounds, "corr", "correlation")
        return (
            Hyperparameter("scale", "positive", self.scale, sb, sf),
            Hyperparameter("decay", "unit", self.decay, db, df),
            Hyperparameter("corr", "correlation", self.corr, cb, cf),
        )


@dataclass(frozen=True)
class SS(ScaleDecay):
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
        mx = max_index(m)
        s = np.add.outer(m, m)
        return self.scale * (self.decay ** (s + mx) / 2.0 - self.decay ** (3.0 * mx) / 6.0)

    def block_gradient(self, m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        mx = max_index(m)
        e1 = np.add.outer(m, m) + mx
        e2 = 3.0 * mx
        lam = self.decay
        return {
            "scale": lam**e1 / 2.0 - lam**e2 / 6.0,
            "decay": self.scale * (e1 * lam ** (e1 - 1.0) / 2.0 - e2 * lam ** (e2 - 1.0) / 6.0),
        }
