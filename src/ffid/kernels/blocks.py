"""Kernels for several inputs: a block-diagonal prior over the filters of one output row.

With ``m`` inputs, one output row of a MIMO model stacks the coefficients of its ``m``
filters, ``theta = [theta_1; ...; theta_m]`` (input ``j``'s lags ``-n_ac..n_c`` in block
``j``), and a prior with independent filters has the block-diagonal kernel
``D = blkdiag(D_1, ..., D_m)``:

* :class:`Repeated` -- the same kernel, with the same hyperparameters, on every block
  (hyperparameters shared by the pairs of the row);
* :class:`BlockDiagonal` -- a kernel of its own per block, each with its own
  hyperparameters, named ``b0__scale``, ``b1__scale``, ... (hyperparameters per pair).

Both keep the structure of their blocks' factors (:mod:`ffid.kernels.factors`): blocks of
the form ``F diag(w) F^T`` (TC) stay :class:`~ffid.kernels.factors.Diagonalised`,
upper-triangular factors stay :class:`~ffid.kernels.factors.UpperTriangular`, low-rank factors
(OBF) stay :class:`~ffid.kernels.factors.LowRank` (with one scale when it is shared), so the
solvers and tuners take the same routes as for one input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ffid.kernels.base import Hyperparameter, Kernel, prefixed, split_prefixed
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperTriangular
from ffid.regression.window import LagWindow
from ffid.util.validation import ValidationError, as_nonneg_int

__all__ = ["BlockDiagonal", "Repeated", "block_kernel"]


def _positive(value: Any, name: str) -> int:
    n = as_nonneg_int(value, name)
    if n < 1:
        raise ValidationError(f"{name} must be an integer >= 1; got {value!r}")
    return n


def _upper(parts: Sequence[UpperTriangular | None], sizes: Sequence[int]) -> UpperTriangular | None:
    if any(p is None for p in parts):
        return None
    blocks, offset = [], 0
    for part, size in zip(parts, sizes):
        assert part is not None
        blocks += [(lo + offset, hi + offset, pre, rho, post) for lo, hi, pre, rho, post in part.blocks]
        offset += size
    return UpperTriangular(blocks)


def _combine(forms: Sequence[FactorForm], kernels: Sequence[Kernel], window: LagWindow,
             gradient_names: Sequence[dict[str, str]]) -> FactorForm:
    """The factor form of ``blkdiag`` of `forms`; ``gradient_names[j]`` maps block ``j``'s
    hyperparameter names to the composite's (several blocks may map to one name: shared)."""
    n = window.n_theta
    sizes = [n] * len(forms)
    if all(isinstance(f, Diagonalised) for f in forms):
        diag = [f for f in forms if isinstance(f, Diagonalised)]
        names = sorted({new for g in gradient_names for new in g.values()})
        grads = {}
        for name in names:
            grads[name] = np.concatenate([
                sum((f.gradients[old] for old, new in g.items() if new == name and old in f.gradients),
                    np.zeros(n))
                for f, g in zip(diag, gradient_names)])
        ones = None
        if all(f.ones is not None for f in diag):  # the blocks' row orders and spans, offset
            ones = (np.concatenate([f.ones[0] + j * n for j, f in enumerate(diag)]),  # type: ignore[index]
                    tuple((lo + j * n, hi + j * n) for j, f in enumerate(diag) for lo, hi in f.ones[1]))  # type: ignore[index]
        return Diagonalised(np.concatenate([f.weights for f in diag]), grads,
                            lambda: scipy.linalg.block_diag(*[f.f for f in diag]),
                            upper=_upper([f.upper for f in diag], sizes), ones=ones)
    uppers = [f if isinstance(f, UpperTriangular) else f.upper if isinstance(f, Diagonalised) else None
              for f in forms]
    if all(u is not None for u in uppers):  # upper-triangular factors (DC, TC and DC mixed)
        upper = _upper(uppers, sizes)
        assert upper is not None
        return upper
    if all(isinstance(f, LowRank) for f in forms):
        low = [f for f in forms if isinstance(f, LowRank)]
        factor = scipy.linalg.block_diag(*[f.factor for f in low])
        shared = {f.scale_of and gradient_names[j].get(f.scale_of) for j, f in enumerate(low)}
        if len(shared) == 1 and None not in shared and all(f.unit is not None for f in low):
            return LowRank(factor, scale_of=shared.pop(),
                           unit=scipy.linalg.block_diag(*[f.unit for f in low]))  # type: ignore[misc]
        return LowRank(factor)
    # different structures: the blocks' own factors, side by side
    return LowRank(scipy.linalg.block_diag(*[f.matrix() for f in forms]))


@dataclass(frozen=True)
class Repeated(Kernel):
    """``D = blkdiag(D, ..., D)``: `kernel` on each of `n_blocks` inputs, hyperparameters shared.

    Parameters
    ----------
    kernel : Kernel
        The prior of every filter of the row.
    n_blocks : int
        Number of inputs ``m``.
    """

    kernel: Kernel
    n_blocks: int

    def __post_init__(self) -> None:
        if not isinstance(self.kernel, Kernel):
            raise TypeError(f"kernel must be a Kernel; got {type(self.kernel).__name__}")
        object.__setattr__(self, "n_blocks", _positive(self.n_blocks, "n_blocks"))

    @property
    def blocks(self) -> tuple[Kernel, ...]:
        return (self.kernel,) * self.n_blocks

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return scipy.linalg.block_diag(*[self.kernel.matrix(window)] * self.n_blocks)

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return scipy.linalg.block_diag(*[self.kernel.factor(window)] * self.n_blocks)

    def factor_form(self, window: LagWindow) -> FactorForm:
        form = self.kernel.factor_form(window)
        same = {h.name: h.name for h in self.kernel.hyperparameters}
        return _combine([form] * self.n_blocks, self.blocks, window, [same] * self.n_blocks)

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        return {name: scipy.linalg.block_diag(*[g] * self.n_blocks)
                for name, g in self.kernel.matrix_gradient(window).items()}

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        return self.kernel.hyperparameters

    def _replace(self, values: dict[str, Any]) -> "Repeated":
        return Repeated(self.kernel.with_params(**values), self.n_blocks)

    @property
    def name(self) -> str:
        return f"{self.kernel.name} x{self.n_blocks}"


@dataclass(frozen=True)
class BlockDiagonal(Kernel):
    """``D = blkdiag(D_1, ..., D_m)``: a kernel per input, each with its own hyperparameters
    (named ``b{j}__{name}``).

    Parameters
    ----------
    blocks : sequence of Kernel
        The prior of the filter from each input, in input order.
    """

    blocks: tuple[Kernel, ...]

    def __post_init__(self) -> None:
        blocks = tuple(self.blocks) if isinstance(self.blocks, (list, tuple)) else None
        if not blocks:
            raise ValidationError(f"blocks must be a non-empty sequence of kernels; got {self.blocks!r}")
        for j, k in enumerate(blocks):
            if not isinstance(k, Kernel):
                raise TypeError(f"blocks[{j}] must be a Kernel; got {type(k).__name__}")
        object.__setattr__(self, "blocks", blocks)

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    def _prefixes(self) -> tuple[str, ...]:
        return tuple(f"b{j}" for j in range(self.n_blocks))

    def matrix(self, window: LagWindow) -> NDArray[np.float64]:
        return scipy.linalg.block_diag(*[k.matrix(window) for k in self.blocks])

    def factor(self, window: LagWindow) -> NDArray[np.float64]:
        return scipy.linalg.block_diag(*[k.factor(window) for k in self.blocks])

    def factor_form(self, window: LagWindow) -> FactorForm:
        names = [{h.name: f"{p}__{h.name}" for h in k.hyperparameters}
                 for p, k in zip(self._prefixes(), self.blocks)]
        return _combine([k.factor_form(window) for k in self.blocks], self.blocks, window, names)

    def matrix_gradient(self, window: LagWindow) -> dict[str, NDArray[np.float64]]:
        n = window.n_theta
        out = {}
        for j, (p, k) in enumerate(zip(self._prefixes(), self.blocks)):
            for name, g in k.matrix_gradient(window).items():
                full = np.zeros((n * self.n_blocks, n * self.n_blocks))
                full[j * n:(j + 1) * n, j * n:(j + 1) * n] = g
                out[f"{p}__{name}"] = full
        return out

    @property
    def hyperparameters(self) -> tuple[Hyperparameter, ...]:
        return sum((prefixed(p, k) for p, k in zip(self._prefixes(), self.blocks)), ())

    def _replace(self, values: dict[str, Any]) -> "BlockDiagonal":
        parts = split_prefixed(values, self._prefixes())
        return BlockDiagonal(tuple(k.with_params(**parts[p]) for p, k in zip(self._prefixes(), self.blocks)))

    @property
    def name(self) -> str:
        names = {k.name for k in self.blocks}
        return f"blkdiag({', '.join(k.name for k in self.blocks)})" if len(names) > 1 else \
            f"blkdiag({self.blocks[0].name} x{self.n_blocks}, per pair)"


def block_kernel(kernel: Kernel, n_inputs: int, *, per_pair: bool = False) -> Kernel:
    """The prior of one output row with `n_inputs` inputs from a kernel given once: `kernel`
    itself for one input, else :class:`Repeated` (hyperparameters shared by the pairs) or, with
    ``per_pair=True``, :class:`BlockDiagonal` of copies (hyperparameters per pair). A
    :class:`Repeated` or :class:`BlockDiagonal` with `n_inputs` blocks is returned as it is."""
    n_inputs = _positive(n_inputs, "n_inputs")
    if isinstance(kernel, (Repeated, BlockDiagonal)):
        if kernel.n_blocks != n_inputs:
            raise ValidationError(
                f"kernel has {kernel.n_blocks} blocks but the data have {n_inputs} inputs")
        return kernel
    if n_inputs == 1:
        return kernel
    return BlockDiagonal((kernel,) * n_inputs) if per_pair else Repeated(kernel, n_inputs)
