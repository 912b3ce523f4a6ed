"""Kernels (prior covariances) for non-causal FIR coefficients.

* :mod:`~ffid.kernels.base` -- :class:`Kernel`, :class:`Hyperparameter`, :class:`Sum`;
* :mod:`~ffid.kernels.factors` -- the factor forms a kernel states for the solvers
  (low rank, ``F diag(w) F^T``, upper triangular in the lag order, dense);
* :mod:`~ffid.kernels.basis` -- real orthonormal basis functions (paper eq. 6);
* :mod:`~ffid.kernels.obf` -- :class:`OBF`, the paper's non-causal kernel (eq. 7);
* :mod:`~ffid.kernels.standard` -- :class:`TC`, :class:`DC`, :class:`SS`, :class:`Ridge`;
* :mod:`~ffid.kernels.twosided` -- :class:`TwoSided`, separate causal and anti-causal blocks;
* :mod:`~ffid.kernels.blocks` -- :class:`Repeated`, :class:`BlockDiagonal`: the prior of one output
  row of a model with several inputs;
* :mod:`~ffid.kernels.serialize` -- kernels to and from JSON-ready data;
* :mod:`~ffid.kernels.text` -- kernels as a reader writes them (poles by side, scales, decays).

On a window with anti-causal lags, TC, DC and SS mean their two-sided version
(the same kernel on the causal lags and, independently, on the lags ``k <= 0``;
paper note 4 of ``docs/paper-notes.md``). Every kernel gives a factor
``L L^T = D``; estimators use only the factor, which is what makes singular
kernels safe.

May import :mod:`ffid.util` and :mod:`ffid.regression`.
"""

from ffid.kernels.base import Hyperparameter, Kernel, Sum
from ffid.kernels.blocks import BlockDiagonal, Repeated, block_kernel
from ffid.kernels.basis import basis_derivatives, orthonormal_basis, split_poles
from ffid.kernels.factors import Dense, Diagonalised, FactorForm, LowRank, UpperTriangular
from ffid.kernels.obf import OBF
from ffid.kernels.serialize import KERNELS, kernel_from_dict, kernel_to_dict
from ffid.kernels.standard import DC, SS, TC, Ridge
from ffid.kernels.text import kernel_text, poles_text
from ffid.kernels.twosided import TwoSided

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
    "Repeated",
    "BlockDiagonal",
    "block_kernel",
    "FactorForm",
    "LowRank",
    "Dense",
    "Diagonalised",
    "UpperTriangular",
    "orthonormal_basis",
    "basis_derivatives",
    "split_poles",
    "KERNELS",
    "kernel_to_dict",
    "kernel_from_dict",
    "kernel_text",
    "poles_text",
]
