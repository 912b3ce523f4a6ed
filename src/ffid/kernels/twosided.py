"""Block-diagonal non-causal kernels from a causal and an anti-causal one-sided kernel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ffid.kernels.base import Hyperparameter, Kernel, prefixed, split_prefixed
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperBlock, UpperTriangular
from ffid.regression.window import LagWindow
from ffid.util.validation import ValidationError

__all__ = ["TwoSided"]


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

    def _upper(self, window: LagWindow) -> UpperTriangular | None:
        m_ac, m_c = self._indices(window)
        out: list[UpperBlock] = []
        for lo, part, m in ((0, self.anticausal, m_ac), (m_ac.size, self.causal, m_c)):
            if m.size == 0:
                continue
            gens = part.upper_generators(m)  # type: ignore[attr-defined]
            if gens is None:
                return None
            out.append((lo, lo + m.size, *gens))
        return UpperTriangular(out)

    def factor_form(self, window: LagWindow) -> FactorForm:
        """:class:`~ffid.kernels.factors.Diagonalised` when both sides are TC (weights by
        ``sorted_weights``, with the upper-triangular form for fits); else
        :class:`~ffid.kernels.factors.UpperTriangular` when both sides have upper generators
        (TC, DC); else :class:`~ffid.kernels.factors.LowRank` of the block factors."""
        upper = self._upper(window)
        if hasattr(self.anticausal, "sorted_weights") and hasattr(self.causal, "sorted_weights"):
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

            def make_f() -> NDArray[np.float64]:
                f = np.zeros((n_theta, n_theta))
                f[:n, :n] = self.anticausal.block_weights(m_ac)[0]  # type: ignore[attr-defined]
                f[n:, n:] = self.causal.block_weights(m_c)[0]  # type: ignore[attr-defined]
                return f

            # F[order[k], j] = [k <= j] in each side's block (TC.block_weights)
            rows = np.concatenate([np.argsort(m_ac, kind="stable"), n + np.argsort(m_c, kind="stable")])
            spans = tuple(sp for sp in ((0, n), (n, n_theta)) if sp[1] > sp[0])
            return Diagonalised(w, dw, make_f, upper, ones=(rows, spans))
        if upper is not None:
            return upper
        return LowRank(self.factor(window))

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
        return prefixed("anticausal", self.anticausal) + prefixed("causal", self.causal)

    def _replace(self, values: dict[str, Any]) -> "TwoSided":
        parts = split_prefixed(values, ("anticausal", "causal"))
        return TwoSided(
            causal=self.causal.with_params(**parts["causal"]),
            anticausal=self.anticausal.with_params(**parts["anticausal"]),
        )

    @property
    def name(self) -> str:
        return f"TwoSided({self.anticausal.name}, {self.causal.name})"
