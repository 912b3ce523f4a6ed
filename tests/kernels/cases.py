"""The one registry of kernel cases: every kernel the tests use is registered here, once.

Each :class:`Case` names a kernel, the factor form it states on a window
(:meth:`ffid.kernels.Kernel.factor_form`) and the solve routes
:func:`ffid.estimation.solvers.choose_route` must give for it: for a fit at fixed
hyperparameters and for ML tuning of its free hyperparameters. The contract
(``tests/kernels/test_contract.py``) runs every case; other test modules take
their kernels from here by id (:func:`kernels`, :func:`kernel_params`), so that
no test module keeps a kernel table of its own. A case is added for a regime
(underflow, fixed or explicit bounds, free poles, ...), not for new values.

Also here: the windows of the contract, a strategy that draws a registered
kernel with its hyperparameters redrawn in their domains (for the hypothesis
tests), and :class:`ExplicitKernel`, a kernel given by its matrix (the
:class:`~ffid.kernels.factors.Dense` form; not a registered kernel class, so
not part of the registry's serialisation contract).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import strategies as st

from ffid.kernels import DC, OBF, SS, TC, BlockDiagonal, Kernel, Repeated, Ridge, Sum, TwoSided
from ffid.kernels.factors import Diagonalised, FactorForm, LowRank, UpperTriangular
from ffid.kernels.standard import OneSided
from ffid.regression import LagWindow


def pair(r: float, angle: float) -> list[complex]:
    """A complex-conjugate pair of radius `r`, upper member first."""
    p = r * np.exp(1j * angle)
    return [complex(p), complex(np.conj(p))]


# Causal pair + anti-causal pair + real causal and anti-causal poles (with 2 poles at infinity).
OBF_POLES = pair(0.8, 0.4) + pair(1.3, 0.3) + [0.5, -1.6]
#: Two causal and three anti-causal poles (by location), pairs and a real one.
OBF_POLES_5 = (0.6 + 0.3j, 0.6 - 0.3j, 1.5, 1.2 + 0.4j, 1.2 - 0.4j)


@dataclass(frozen=True)
class Case:
    """A registered kernel, the factor form it states and its solve routes.

    Attributes
    ----------
    id : str
    kernel : Kernel
    form : type
        The :mod:`ffid.kernels.factors` class of ``kernel.factor_form(window)``.
    fit_route : str
        ``choose_route(form)`` (a fit at fixed hyperparameters; GCV tuning too).
    ml_route : str
        ``choose_route(form, criterion="ml", free=...)`` with the kernel's free
        hyperparameters (and the noise variance, tuned or not).
    note : str
        The regime the case is registered for.
    singular : bool
        Numerically singular on purpose (directions without prior variance, or a part
        many decades below another): derivatives by finite differences cannot resolve it.
    """

    id: str
    kernel: Kernel
    form: type[FactorForm]
    fit_route: str
    ml_route: str
    note: str = ""
    singular: bool = False

    @property
    def free(self) -> list[str]:
        """Names of the free (tunable) hyperparameters."""
        return [h.name for h in self.kernel.hyperparameters if not h.fixed]

    @property
    def scalar_names(self) -> list[str]:
        """Names of the scalar hyperparameters (all but poles), fixed ones included."""
        return [h.name for h in self.kernel.hyperparameters if h.kind != "poles"]


_SCALED = (LowRank, "low-rank", "low-rank-scale")
_OBF_FREE_POLES = (LowRank, "low-rank", "low-rank")
_TC = (Diagonalised, "upper", "triangular")
_UPPER = (UpperTriangular, "upper", "upper")
_LOW_RANK = (LowRank, "low-rank", "low-rank")

_CASES = [
    Case("obf-mixed", OBF(OBF_POLES, n_inf=2, scale=1.7), *_SCALED,
         "causal and anti-causal pairs and real poles, two at infinity"),
    Case("obf-real", OBF(poles=[0.6, -0.3, 2.5], scale=0.4), *_SCALED, "real poles only"),
    Case("obf-inf-only", OBF(n_inf=3, scale=2.0), *_SCALED, "poles at infinity only"),
    Case("obf-free-poles", OBF(poles=pair(0.7, 1.0) + [1.25], n_inf=1, poles_bounds=(0.1, 0.95)),
         *_OBF_FREE_POLES, "poles tuned within given bounds"),
    Case("obf-poles-default-bounds", OBF(OBF_POLES_5, scale=2.0, scale_bounds=(1e-3, 1e3), poles_bounds=None),
         *_OBF_FREE_POLES, "poles tuned within the default bounds; an explicit scale interval"),
    Case("obf-near-rational", OBF([0.6 + 0.3j, 0.6 - 0.3j, 1.6], n_inf=1, scale=0.1, poles_bounds=(0.05, 0.99)),
         *_OBF_FREE_POLES, "start of pole tuning near the rational system of the tuning tests"),
    Case("tc", TC(scale=1.0, decay=0.9), *_TC, "the standard TC kernel"),
    Case("tc-fixed", TC(scale=1.0, decay=0.7, scale_bounds="fixed", decay_bounds="fixed"), *_TC,
         "every hyperparameter fixed"),
    Case("tc-tiny-decay", TC(scale=1.0, decay=1e-4), *_TC, "decay^m underflows past a few lags", True),
    Case("dc-negative-corr", DC(scale=0.5, decay=0.7, corr=-0.6), *_UPPER, "negative correlation"),
    Case("dc-positive-corr", DC(scale=1.5, decay=0.95, corr=0.9), *_UPPER, "slow decay, high correlation"),
    Case("dc-underflow", DC(1.0, 0.01, 0.3), *_UPPER, "decay^m underflows far from lag 0"),
    Case("dc-near-singular", DC(scale=1.0, decay=0.999, corr=0.99999), *_UPPER, "numerically rank deficient", True),
    Case("ss", SS(scale=3.0, decay=0.85), *_LOW_RANK, "no closed-form factor (eigendecomposition)"),
    Case("ss-bounded", SS(decay=0.85, scale_bounds=(0.01, 100.0)), *_LOW_RANK, "an explicit scale interval"),
    Case("ridge", Ridge(scale=0.3), *_SCALED, "D = scale I"),
    Case("two-sided-tc", TwoSided(causal=TC(2.0, 0.8), anticausal=TC(0.3, 0.6)), *_TC,
         "different TC kernels on the two sides"),
    Case("two-sided-tc-underflow", TwoSided(causal=TC(1.0, 0.01), anticausal=TC(0.5, 0.005)), *_TC,
         "weights that underflow to zero far from lag 0 (decay**m < 1e-308 for m > ~150)"),
    Case("two-sided-dc", TwoSided(causal=DC(1.5, 0.8, 0.6), anticausal=DC(0.5, 0.7, -0.4)), *_UPPER,
         "DC on both sides, correlations of both signs"),
    Case("two-sided-tc-dc", TwoSided(causal=TC(1.0, 0.6), anticausal=DC(2.0, 0.8, -0.3)), *_UPPER,
         "a TC/DC mixture"),
    Case("two-sided-tc-dc-high-corr", TwoSided(causal=TC(1.0, 0.9), anticausal=DC(0.5, 0.9, 0.95)), *_UPPER,
         "a TC/DC mixture with correlation near one"),
    Case("two-sided-tc-ss", TwoSided(causal=TC(decay=0.7), anticausal=SS(decay=0.6)), *_LOW_RANK,
         "a side without closed-form factor: the block factors, low rank"),
    Case("sum-rank-one-twice", Sum(OBF([0.5]), OBF([0.5])), *_LOW_RANK, "exactly rank one twice over", True),
    Case("sum-ridge-tiny-obf", Ridge(1.0) + OBF([0.7, 1.3], n_inf=1, scale=1e-14), *_LOW_RANK,
         "a part fourteen decades below the other", True),
    Case("sum-obf-tc", OBF(pair(0.8, 0.5), n_inf=1) + TC(0.5, 0.9), *_LOW_RANK, "a sum: [L1 L2]"),
    Case("sum-ridge-obf", Ridge(0.1) + OBF(OBF_POLES_5[:3], n_inf=2), *_LOW_RANK, "a sum with a ridge part"),
    Case("repeated-tc", Repeated(TC(scale=1.5, decay=0.8), 2), *_TC,
         "one output row of two inputs, TC hyperparameters shared by the pairs"),
    Case("block-tc-per-pair", BlockDiagonal((TC(1.0, 0.9), TC(0.4, 0.6), TC(2.0, 0.7))), *_TC,
         "three inputs, TC hyperparameters per pair"),
    Case("repeated-dc", Repeated(DC(1.0, 0.8, 0.5), 2), *_UPPER, "shared DC: the upper-triangular factors stacked"),
    Case("repeated-obf", Repeated(OBF(pair(0.8, 0.4) + [1.4], n_inf=1, scale=0.7), 2), *_SCALED,
         "shared OBF poles and scale: one scale for the row (a low-rank factor with B fixed)"),
    Case("block-obf-per-pair", BlockDiagonal((OBF([0.6, 1.3], scale=0.5), OBF([0.6, 1.3], scale=2.0))),
         *_LOW_RANK, "shared OBF poles, a scale per pair"),
    Case("block-tc-dc", BlockDiagonal((TC(1.0, 0.8), DC(0.5, 0.7, 0.3))), *_UPPER,
         "TC and DC per input: their upper-triangular factors stacked"),
    Case("block-obf-tc", BlockDiagonal((OBF([0.6, 1.3], scale=0.5), TC(1.0, 0.8))), *_LOW_RANK,
         "different factor structures per input: the blocks' factors side by side, low rank"),
]

#: Every registered case by id.
CASES: dict[str, Case] = {c.id: c for c in _CASES}
assert len(CASES) == len(_CASES), "case ids must be unique"
#: Every registered kernel of one input by case id (block kernels: CASES, cases(blocks=True)).
KERNELS: dict[str, Kernel] = {c.id: c.kernel for c in _CASES if not hasattr(c.kernel, "n_blocks")}

#: The windows of the contract: one-sided, direct term only, both sides.
WINDOWS = {
    "causal_only": LagWindow(0, 6),
    "anticausal_only": LagWindow(5, 0),
    "direct_only": LagWindow(0, 0),
    "both": LagWindow(4, 7),
    "both_long": LagWindow(12, 15),
}

window_params = pytest.mark.parametrize("window", list(WINDOWS.values()), ids=list(WINDOWS))


def assert_symmetric_psd(d: np.ndarray) -> None:
    assert np.all(np.isfinite(d))
    scale = max(np.abs(d).max(), np.finfo(float).tiny)
    assert np.abs(d - d.T).max() <= 1e-14 * scale
    w = np.linalg.eigvalsh(d)
    assert w.min() >= -1e-12 * max(w.max(), 0.0)


def blocks(window: LagWindow) -> tuple[np.ndarray, np.ndarray]:
    return window.anticausal, window.causal


def is_block(case: Case) -> bool:
    """The kernel is the prior of a row of several inputs (ffid.kernels.Repeated, BlockDiagonal):
    its matrix is n_blocks * n_theta square, so it fits only data of that many inputs."""
    return hasattr(case.kernel, "n_blocks")


def cases(*ids: str, where=None, blocks: bool = False) -> list[Case]:
    """The cases named by `ids` (every case when none is named), those that satisfy `where`;
    block kernels (:func:`is_block`) only with ``blocks=True`` (the tests of one-input data
    leave them out)."""
    chosen = [CASES[i] for i in ids] if ids else [c for c in CASES.values() if blocks or not is_block(c)]
    return [c for c in chosen if where is None or where(c)]


def kernels(*ids: str, where=None, blocks: bool = False) -> list[Kernel]:
    return [c.kernel for c in cases(*ids, where=where, blocks=blocks)]


def case_params(*ids: str, where=None, name: str = "case", blocks: bool = False):
    """``pytest.mark.parametrize`` over the cases (ids as test ids)."""
    chosen = cases(*ids, where=where, blocks=blocks)
    return pytest.mark.parametrize(name, chosen, ids=[c.id for c in chosen])


def kernel_params(*ids: str, where=None, name: str = "kernel", blocks: bool = False):
    """``pytest.mark.parametrize`` over the cases' kernels (case ids as test ids)."""
    chosen = cases(*ids, where=where, blocks=blocks)
    return pytest.mark.parametrize(name, [c.kernel for c in chosen], ids=[c.id for c in chosen])


def one_sided(case: Case) -> bool:
    """The kernel is one-sided (TC, DC, SS: the same kernel on both sides of a window)."""
    return isinstance(case.kernel, OneSided)


def regular(case: Case) -> bool:
    """Not singular on purpose (see :attr:`Case.singular`)."""
    return not case.singular


def has_upper(case: Case) -> bool:
    """The kernel has an upper-triangular factor in the lag order (its own form, or a Diagonalised one's)."""
    return case.form is UpperTriangular or (case.form is Diagonalised and case.fit_route == "upper")


# ------------------------------------------------------------------ hypothesis

#: Ranges of redrawn hyperparameters by kind (inside every default bound).
RANGES = {"positive": (1e-3, 1e3), "unit": (0.05, 0.99), "correlation": (-0.95, 0.95)}


@st.composite
def _redrawn_poles(draw, poles: tuple[complex, ...], bounds: tuple[float, float], fixed: bool):
    """Poles of the same structure as `poles` (sides, real or paired), radii of the basis
    parameters redrawn in (0.1, 0.85) (within `bounds` when the poles are free)."""
    lo, hi = (0.1, 0.85) if fixed else (max(0.1, bounds[0]), min(0.85, bounds[1]))
    out: list[complex] = []
    i = 0
    while i < len(poles):
        p = poles[i]
        r = draw(st.floats(lo, hi))
        radius = r if abs(p) < 1 else 1.0 / r
        if p.imag == 0.0:
            out.append(complex(np.sign(p.real) * radius))
            i += 1
        else:
            out += pair(radius, draw(st.floats(0.1, np.pi - 0.1)))
            i += 2
    return out


@st.composite
def redrawn_kernels(draw, ranges: dict | None = None, where=None):
    """A registered kernel with every hyperparameter redrawn in its domain, inside its bounds
    (scales with room to be multiplied by up to 10 either way)."""
    ranges = {**RANGES, **(ranges or {})}
    case = draw(st.sampled_from(cases(where=where)))
    values = {}
    for h in case.kernel.hyperparameters:
        if h.kind == "poles":
            if len(h.value):
                values[h.name] = draw(_redrawn_poles(tuple(h.value), h.bounds, h.fixed))
            continue
        lo, hi = ranges[h.kind]
        if not h.fixed:
            lo, hi = max(lo, h.bounds[0]), min(hi, h.bounds[1])
            if h.kind == "positive":  # room to scale by 10 (and round) either way inside the bounds
                lo, hi = max(lo, 20 * h.bounds[0]), min(hi, h.bounds[1] / 20)
        values[h.name] = draw(st.floats(lo, hi))
    return case.kernel.with_params(**values)


# ------------------------------------------------------------------ a kernel given by its matrix


class ExplicitKernel(Kernel):
    """A kernel given by its matrix (for singular, non-PSD and dense-route cases)."""

    def __init__(self, d):
        self.d = np.asarray(d, dtype=float)

    def matrix(self, window):
        return self.d

    @property
    def hyperparameters(self):
        return ()
