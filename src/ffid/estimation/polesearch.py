"""The OBF kernel without a model of the machine: its poles and order from data.

The paper's kernel (eq. 6-7) needs the poles of ``T^{-1}``. This module finds
them from a record of ``(u, y)`` alone, by one of two routes, and chooses the
model order by marginal likelihood:

``"impulse"`` (default)
    A pilot estimate of the two-sided response with a kernel that needs no
    poles (TC on each side, each with its own scale and decay, tuned by
    marginal likelihood). Its causal part
    ``theta_1, theta_2, ...`` and its time-reversed anti-causal part
    ``theta_0, theta_-1, ...`` (paper note 4: the anti-causal functions hold the
    direct term) are each realised by the Ho–Kalman / eigensystem realisation
    algorithm (:func:`~ffid.estimation.realization.era_poles`). The anti-causal eigenvalues ``xi`` are the
    basis parameters of eq. (6); the poles by location are ``1/xi`` (paper
    note 2).
``"frf"``
    A non-parametric frequency response ``F(e^{iw})`` from Welch spectra with
    its coherence (:func:`~ffid.estimation.frf.frf_estimate`, the paper's
    "inexpensive FRF measurement") and a rational fit to it by
    Sanathanan–Koerner iterations (:func:`~ffid.estimation.frf.fit_rational_frf`). Roots of the denominator inside the unit circle
    are causal poles, those outside anti-causal ones. It needs excitation over
    the band of interest: on white-noise data (Case I) both routes end at the
    same kernels, but on the smooth motion reference of Case II, which gives
    coherence only at low frequencies, the FRF route's kernel tracks much
    worse than the impulse route's (``benchmarks/pole_routes.py``).

:func:`find_obf_kernel` then searches the orders (pole counts on each side, or
in all for the FRF route, and the number of poles at infinity) greedily on a
bounded grid. From the order the Hankel singular values suggest it evaluates
every neighbour (each order coordinate moved by 1 or 2 — one real pole or one
pair — and ``n_inf`` by 1), each the OBF kernel of the extracted poles with its
poles and scale tuned by marginal likelihood
(:func:`ffid.estimation.tuning.tune_kernel`); it moves to the best neighbour
if that raises the criterion, and stops when none does. An order whose
realisation fails (a side of numerical rank below it) is skipped. Every
candidate it evaluated is kept with its likelihood.

By default (``screen=2``) the search evaluates each order cheaply, at its extracted poles
with only the scale tuned (one SVD of ``R_phi Psi``), and only the two best orders by that
screening criterion are then tuned fully (poles and scale, from the screened scale); the
chosen order is the best of those (``docs/tuning.md`` has the cost and the choices before
and after on Case I, Case II and the printer stand-in). ``screen=None`` tunes every order
the search visits.

The orders are compared by BIC by default: the tuned log marginal likelihood
less ``(k/2) log N`` for ``k`` tuned hyperparameters. Maximising the
likelihood over the poles makes every extra pole look a little better: on
Case I (6 runs, ``benchmarks/pole_routes.py --criterion ml``) the plain
likelihood chose 5 to 8 poles by margins of 1-2 nats and lower fits (median
86.8 %) where the penalised one kept the true 4 (median 91.3 % on 20 runs).

:func:`select_obf_structure` chooses, for given pole groups, how often each
repeats (and how many poles at infinity) by marginal likelihood.

Extracted poles are kept inside safe radius bounds: a basis parameter whose
radius exceeds `max_radius` (noise can put a causal eigenvalue outside the
unit circle) is pulled in to `max_radius` along its angle, and one smaller than
``1e-3`` (an anti-causal pole that would lie near infinity) out to ``1e-3``.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import logging
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Literal, Sequence

import numpy as np
from numpy.typing import NDArray

from ffid.estimation.frf import FRFEstimate, fit_rational_frf
from ffid.estimation.realization import (
    HANKEL_LENGTH,
    MAX_RADIUS,
    HankelRealisation,
    as_max_radius,
    gap_order,
    hankel_singular_values,
    numerical_rank,
    pole_locations,
    two_sided_parts,
)
from ffid.estimation.results import PoleCandidate, PoleSearch, StructureCandidate, StructureSelection, TuningResult
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import RADIUS_FLOOR, BoundaryWarning, ConvergenceWarning, normalisation_kept, tune_kernel
from ffid.kernels.base import Kernel
from ffid.kernels.obf import OBF
from ffid.kernels.standard import TC
from ffid.kernels.twosided import TwoSided
from ffid.regression.compression import RegressionData
from ffid.util.blas import one_blas_thread
from ffid.util.progress import Progress
from ffid.util.validation import ValidationError, as_choice, as_nonneg_int, as_poles, as_rng

__all__ = ["SCREEN", "find_obf_kernel", "select_obf_structure"]

log = logging.getLogger(__name__)


Route = Literal["impulse", "frf"]


def _n_free(kernel: Kernel) -> int:
    """Free real hyperparameters of a kernel: one per scalar, one per pole (a pair has two coordinates)."""
    return sum(len(h.value) if h.kind == "poles" else 1  # type: ignore[arg-type]
               for h in kernel.hyperparameters if not h.fixed)


#: Seconds a search runs before it writes progress lines (ffid.util.progress): short searches stay quiet.
_PROGRESS_DELAY = 2.0
#: Default number of orders :func:`find_obf_kernel` tunes fully after screening.
SCREEN = 2


def find_obf_kernel(
    data: RegressionData,
    *,
    frf: FRFEstimate | None = None,
    max_order: int = 4,
    max_n_inf: int = 2,
    criterion: Literal["bic", "ml"] = "bic",
    start: Sequence[int] | None = None,
    pilot: Kernel | None = None,
    noise_variance: float | Literal["auto", "estimate", "tune"] = "auto",
    max_radius: float = MAX_RADIUS,
    hankel_length: int | None = HANKEL_LENGTH,
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    screen: int | None = SCREEN,
) -> PoleSearch:
    """Find OBF poles and the model order from data; tune them by marginal likelihood.

    Parameters
    ----------
    data : RegressionData
    frf : FRFEstimate, optional
        Given: the ``"frf"`` route (poles from a rational fit to it, see
        :func:`frf_estimate`). None: the ``"impulse"`` route (poles from a
        pilot estimate of the two-sided response).
    max_order : int
        Largest number of poles on each side, >= 1 (the FRF route, which does
        not choose the sides, allows ``2 * max_order`` in all).
    max_n_inf : int
        Largest number of poles at infinity.
    criterion : {"bic", "ml"}
        How candidate orders are compared: ``"bic"`` (default), the tuned log
        marginal likelihood less ``(k/2) log N`` for ``k`` tuned
        hyperparameters (:attr:`PoleCandidate.bic`); ``"ml"``, the tuned log
        marginal likelihood alone, which favours extra poles (measured: see
        the module docstring).
    start : sequence of int, optional
        Starting order: ``(n_causal, n_anticausal, n_inf)`` (impulse) or
        ``(n_poles, n_inf)`` (FRF). Default: the Hankel-singular-value gap of
        each side of the pilot and ``n_inf = 0`` (impulse); ``(2, 0)`` (FRF).
    pilot : Kernel, optional
        Kernel of the pilot estimate (impulse route), tuned by marginal
        likelihood; default ``TwoSided(causal=TC(), anticausal=TC())`` (each side its
        own scale and decay).
    noise_variance : float, "auto", "estimate" or "tune"
        As in :func:`ffid.estimation.tuning.tune_kernel` (used for the pilot and every candidate).
    max_radius : float
        Largest basis-parameter radius of an extracted pole, < 1.
    hankel_length : int or None
        Samples of each side used by the realisation (impulse route).
    n_restarts : int
        Extra random starts of each candidate's tuning (:func:`ffid.estimation.tuning.tune_kernel`).
    rng : numpy.random.Generator, int or None
        Seed for the restarts.
    screen : int or None
        How many orders are tuned fully (default :data:`SCREEN`). The greedy search then
        runs on the criterion of each order at its extracted poles with only the scale
        (and the noise variance where it is tuned) tuned, one SVD per order, and the
        `screen` best orders by it are tuned fully (poles free, starting from the scale of
        their screening); the chosen order is the best of those. None: every order the
        search visits is tuned fully (slower; the search before screening).

    Returns
    -------
    PoleSearch
        ``.kernel`` is the chosen OBF kernel (poles and scale tuned);
        ``.candidates`` lists every order tuned fully with its likelihood,
        ``.screened`` every order screened.

    Notes
    -----
    The search is greedy on the bounded grid (its moves are in the module
    docstring). An order whose realisation fails is skipped. The screening criterion
    penalises an order by the hyperparameters of its full tuning, so that BIC compares
    like with like.
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    if frf is not None and not isinstance(frf, FRFEstimate):
        raise TypeError(f"frf must be an FRFEstimate (see ffid.estimation.frf.frf_estimate); got {type(frf).__name__}")
    settings = _SearchSettings.checked(max_order=max_order, max_n_inf=max_n_inf, criterion=criterion,
                                       noise_variance=noise_variance, max_radius=max_radius,
                                       hankel_length=hankel_length, n_restarts=n_restarts, rng=rng)
    if screen is not None:
        screen = as_nonneg_int(screen, "screen")
        if screen < 1:
            raise ValidationError(f"screen must be an integer >= 1 or None; got {screen}")
    # one BLAS thread for the whole search, as in tuning: the pilot's Hankel SVDs (200 x 200)
    # took 1-3 s on two threads of a loaded 2-core machine, against tens of ms on one
    with one_blas_thread(), normalisation_kept(data):
        return _search(data, frf, pilot, settings, start, screen)


def _search(data: RegressionData, frf: FRFEstimate | None, pilot: Kernel | None, settings: _SearchSettings,
            start: Sequence[int] | None, screen: int | None) -> PoleSearch:
    """:func:`find_obf_kernel` after its validation."""
    route = _impulse_route(data, pilot, settings) if frf is None else _frf_route(frf, settings)
    begin = _start_point(start, route)
    candidates = _Candidates(data, route, settings, screened=screen is not None)
    # progress lines when the search takes long (the number of candidates is not known beforehand)
    unit = "candidate orders screened" if screen is not None else "candidate orders tuned"
    with Progress("obf-auto pole search", unit=unit, delay=_PROGRESS_DELAY) as progress:
        def score(point: tuple[int, ...]) -> float:
            value = candidates.score(point)
            progress.update(len(candidates.evaluated))
            return value

        _greedy_search(score, tuple(begin), route.lower, route.upper, route.steps)
    ranked = candidates.ranked()
    screened: tuple[PoleCandidate, ...] = ()
    if screen is not None:
        screened = tuple(ranked)
        ranked = sorted((candidates.tuned_fully(c) for c in screened[:screen]),
                        key=lambda c: -c.score(settings.criterion))
    best = ranked[0]
    _warn_on_bounds(f"the OBF kernel found from data (order {best.order}, n_inf={best.n_inf})", best.at_bounds,
                    stacklevel=4)  # _search, find_obf_kernel, its caller
    return PoleSearch(route.name, settings.criterion, tuple(ranked), tuple(begin), route.pilot_info, route.hsv,
                      screened)


@dataclass(frozen=True)
class _SearchSettings:
    """The validated options of :func:`find_obf_kernel` that its routes and candidates share."""

    criterion: Literal["bic", "ml"]
    max_order: int
    max_n_inf: int
    noise_variance: float | Literal["auto", "estimate", "tune"]
    max_radius: float
    hankel_length: int | None
    n_restarts: int
    gen: np.random.Generator

    @classmethod
    def checked(cls, *, max_order: int, max_n_inf: int, criterion: str,
                noise_variance: float | Literal["auto", "estimate", "tune"], max_radius: float,
                hankel_length: int | None, n_restarts: int,
                rng: np.random.Generator | int | None) -> _SearchSettings:
        max_order = as_nonneg_int(max_order, "max_order")
        if max_order < 1:
            raise ValidationError(f"max_order must be >= 1; got {max_order}")
        max_n_inf = as_nonneg_int(max_n_inf, "max_n_inf")
        criterion = as_choice(criterion, "criterion", ("bic", "ml"))
        max_radius = as_max_radius(max_radius)
        n_restarts = as_nonneg_int(n_restarts, "n_restarts")
        return cls(criterion, max_order, max_n_inf, noise_variance,  # type: ignore[arg-type]
                   max_radius, hankel_length, n_restarts, as_rng(rng))


def _tuned_quietly(data: RegressionData, kernel: Kernel, noise_variance: float | Literal["auto", "estimate", "tune"],
                   n_restarts: int, gen: np.random.Generator) -> TuningResult:
    """:func:`tune_kernel` by marginal likelihood, its :class:`BoundaryWarning` silenced.

    The searches tune many candidates; a bound is reported once, for the
    chosen one only (:func:`_warn_on_bounds`).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        warnings.simplefilter("ignore", ConvergenceWarning)  # candidates explore; their records keep it
        return tune_kernel(data, kernel, criterion="ml", noise_variance=noise_variance,
                           n_restarts=n_restarts, rng=gen)


def _warn_on_bounds(chosen: str, at_bounds: Sequence[str], stacklevel: int = 3) -> None:
    """The :class:`BoundaryWarning` for the `chosen` candidate, pointing at the search's caller
    (`stacklevel` frames up from here)."""
    if at_bounds:
        warnings.warn(f"{chosen} ended on a bound for {', '.join(at_bounds)}", BoundaryWarning,
                      stacklevel=stacklevel)


# ------------------------------------------------------------- pole routes


@dataclass(frozen=True)
class _Route:
    """What the order search of :func:`find_obf_kernel` needs of a pole route.

    A point of the search grid is the order coordinates followed by ``n_inf``.

    Attributes
    ----------
    name : {"impulse", "frf"}
    lower, upper : list of int
        Bounds of the grid.
    default_start : list of int
        The point the search starts from when no `start` is given.
    steps : list of tuple of int
        The moves to a neighbouring point (each taken in both directions).
    poles_of : callable
        ``poles_of(order, n_inf)``: the poles extracted for an order (by
        location), computed once per order; raises :class:`ValidationError`
        where the order cannot be realised.
    pilot_info : dict
        What the poles are extracted from (:attr:`PoleSearch.pilot`).
    hsv : dict or None
        The normalised Hankel singular values of each side of the pilot
        (impulse route).
    """

    name: Route
    lower: list[int]
    upper: list[int]
    default_start: list[int]
    steps: list[tuple[int, ...]]
    poles_of: Callable[[tuple[int, ...], int], tuple[complex, ...]]
    pilot_info: dict[str, Any]
    hsv: dict[str, list[float]] | None = None


def _impulse_route(data: RegressionData, pilot: Kernel | None, settings: _SearchSettings) -> _Route:
    """The impulse route: a pilot fit, and the ERA poles of each side of it per order."""
    pilot = TwoSided(causal=TC(), anticausal=TC()) if pilot is None else pilot
    if not isinstance(pilot, Kernel):
        raise TypeError(f"pilot must be a ffid.kernels.Kernel; got {type(pilot).__name__}")
    window, max_order, hankel_length = data.window, settings.max_order, settings.hankel_length
    pilot_tuning = _tuned_quietly(data, pilot, settings.noise_variance, settings.n_restarts, settings.gen)
    pilot_coef = kernel_solve(data, pilot_tuning.kernel, pilot_tuning.noise_variance).coef  # no covariance needed
    causal, anti = two_sided_parts(pilot_coef, window)
    sides = {"causal": causal, "anticausal": anti}
    sv = {k: (hankel_singular_values(v, hankel_length=hankel_length) if v.size >= 3 else np.zeros(0))
          for k, v in sides.items()}
    hsv = {k: (v[: 2 * max_order + 2] / v[0]).tolist() if v.size and v[0] > 0 else [] for k, v in sv.items()}
    # orders up to the numerical rank of each side, so that every order on the grid is realisable
    limits = [max(0, min(max_order, (v.size - 1) // 2, numerical_rank(sv[k]))) for k, v in sides.items()]

    # one Hankel SVD per side for all orders (impulse_response_poles would compute it per order)
    eras = {k: HankelRealisation(v, hankel_length=hankel_length) for k, v in sides.items() if v.size >= 3}

    def side_poles(side: str, order: int) -> NDArray[np.complex128]:
        if not order:
            return np.zeros(0, complex)
        if side not in eras:
            raise ValidationError(f"the {side} side of the pilot has {sides[side].size} taps; too few for order {order}")
        return eras[side].poles(order)

    @functools.cache
    def realised(n_causal: int, n_anticausal: int) -> tuple[complex, ...]:
        return pole_locations(side_poles("causal", n_causal), side_poles("anticausal", n_anticausal),
                              settings.max_radius)

    return _Route(
        "impulse", [0, 0, 0], limits + [settings.max_n_inf],
        [gap_order(sv["causal"], limits[0]), gap_order(sv["anticausal"], limits[1]), 0],
        [(1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0), (0, 0, 1)],
        lambda order, n_inf: realised(*order),  # the poles at infinity do not enter the realisation
        {"kernel": pilot_tuning.kernel.to_dict(), "log_marginal_likelihood": pilot_tuning.value},
        hsv,
    )


def _frf_route(frf: FRFEstimate, settings: _SearchSettings) -> _Route:
    """The FRF route: the poles of a rational fit to the FRF per number of poles.

    ``n_inf`` poles at infinity are fitted as ``n_inf - 1`` preview taps.
    """
    pilot_info = {"frf": frf.to_dict()}
    weights = frf.weights()

    @functools.cache
    def fitted(n_poles: int, n_preview: int) -> tuple[complex, ...]:
        return fit_rational_frf(frf.w, frf.response, n_poles=n_poles, n_preview=n_preview,
                                weights=weights, max_radius=settings.max_radius)

    return _Route(
        "frf", [1, 0], [2 * settings.max_order, settings.max_n_inf], [min(2, settings.max_order), 0],
        [(1, 0), (2, 0), (0, 1)], lambda order, n_inf: fitted(order[0], max(n_inf - 1, 0)), pilot_info,
    )


# ------------------------------------------------------------ order search


def _start_point(start: Sequence[int] | None, route: _Route) -> list[int]:
    """The validated starting point; with no poles at all, the direct term instead (``n_inf = 1``)."""
    if start is None:
        begin = list(route.default_start)
    else:
        begin = [as_nonneg_int(v, "start") for v in start]
        if len(begin) != len(route.lower):
            raise ValidationError(f"start must have {len(route.lower)} entries for the {route.name} route; "
                                  f"got {len(begin)}")
    if not all(lo <= b <= hi for b, lo, hi in zip(begin, route.lower, route.upper)):
        raise ValidationError(f"start {tuple(begin)} lies outside the search bounds "
                              f"{tuple(route.lower)}..{tuple(route.upper)}")
    if not any(begin) and route.upper[-1] >= 1:
        begin[-1] = 1
    return begin


class _Candidates:
    """The candidate orders of a pole search, each evaluated once: poles extracted, OBF kernel
    tuned (with `screened`, only its scale: the poles stay where they were extracted)."""

    def __init__(self, data: RegressionData, route: _Route, settings: _SearchSettings, *,
                 screened: bool = False) -> None:
        self.data, self.route, self.settings = data, route, settings
        self.screened = screened
        #: every point evaluated; None where it is not admissible
        self.evaluated: dict[tuple[int, ...], PoleCandidate | None] = {}

    def score(self, point: tuple[int, ...]) -> float:
        """The criterion of the candidate at `point`; ``-inf`` where there is none."""
        if point not in self.evaluated:
            self.evaluated[point] = self._candidate(point)
        cand = self.evaluated[point]
        return -np.inf if cand is None else cand.score(self.settings.criterion)

    def ranked(self) -> list[PoleCandidate]:
        """The admissible candidates, best criterion first."""
        cands = [c for c in self.evaluated.values() if c is not None]
        if not cands:
            raise ValidationError("no admissible candidate order: raise max_order or max_n_inf")
        cands.sort(key=lambda c: -c.score(self.settings.criterion))
        return cands

    def _candidate(self, point: tuple[int, ...]) -> PoleCandidate | None:
        order, n_inf = point[:-1], point[-1]
        name, settings = self.route.name, self.settings
        try:
            poles: tuple[complex, ...] | None = self.route.poles_of(order, n_inf)
        except ValidationError as exc:  # e.g. a side of lower numerical rank than the order
            log.debug("pole search (%s): order %s skipped: %s", name, tuple(order), exc)
            poles = None
        if poles is None or (not poles and n_inf == 0):
            return None
        kernel = OBF(poles, n_inf=n_inf, poles_bounds=None if poles else "fixed")
        return self._tuned(tuple(order), n_inf, poles, kernel, fixed_poles=self.screened)

    def _tuned(self, order: tuple[int, ...], n_inf: int, poles: tuple[complex, ...], kernel: OBF, *,
               fixed_poles: bool) -> PoleCandidate:
        """`kernel` tuned (with `fixed_poles`, only its scale), as the candidate of `order`;
        its BIC counts the hyperparameters of `kernel` as given (poles free)."""
        settings = self.settings
        t0 = time.perf_counter()
        tuned = dataclasses.replace(kernel, poles_bounds="fixed") if fixed_poles else kernel
        res = _tuned_quietly(self.data, tuned, settings.noise_variance, settings.n_restarts, settings.gen)
        n_hyper = _n_free(kernel) + (res.noise_variance_method == "tuned")  # "tune", or "auto" that tuned it
        cand = PoleCandidate(order, n_inf, poles, res.kernel,  # type: ignore[arg-type]
                             res.noise_variance, res.value, n_hyper, self.data.n_samples, res)
        log.debug("pole search (%s): order %s, n_inf %d%s: log ML %.6g, BIC %.6g (%.2f s)", self.route.name,
                  order, n_inf, " (screened)" if fixed_poles else "", res.value, cand.bic, time.perf_counter() - t0)
        return cand

    def tuned_fully(self, screened: PoleCandidate) -> PoleCandidate:
        """The screened candidate with its poles tuned too, from the scale of its screening."""
        if not screened.initial_poles:  # only poles at infinity: nothing more to tune
            return screened
        kernel = OBF(screened.initial_poles, n_inf=screened.n_inf, scale=screened.kernel.scale, poles_bounds=None)
        return self._tuned(screened.order, screened.n_inf, screened.initial_poles, kernel, fixed_poles=False)


def _greedy_search(evaluate: Callable[[tuple[int, ...]], float], start: tuple[int, ...],
                   lower: Sequence[int], upper: Sequence[int],
                   steps: Sequence[tuple[int, ...]]) -> tuple[tuple[int, ...], float]:
    """Greedy ascent of `evaluate` on the integer grid ``lower <= point <= upper``.

    Evaluates every neighbour of the current point (:func:`_neighbours`) and
    moves to the best one while that raises the value by more than a relative
    ``1e-9``. Returns the last point and its value.
    """
    current = start
    value = evaluate(current)
    while True:
        scored = [(evaluate(p), p) for p in _neighbours(current, lower, upper, steps)]
        if not scored:
            break
        best_value, best_point = max(scored, key=lambda t: t[0])
        if not best_value > value + 1e-9 * max(1.0, abs(value)):
            break
        value, current = best_value, best_point
    return current, value


def _neighbours(point: tuple[int, ...], lower: Sequence[int], upper: Sequence[int],
                steps: Sequence[tuple[int, ...]]) -> list[tuple[int, ...]]:
    """`point` moved by each step forwards and backwards, those within the bounds, in that order."""
    moves = []
    for step in steps:
        for sign in (1, -1):
            p = tuple(c + sign * s for c, s in zip(point, step))
            if all(lo <= v <= hi for v, lo, hi in zip(p, lower, upper)) and p != point:
                moves.append(p)
    return moves


# --------------------------------------------------------- given pole groups


def select_obf_structure(
    data: RegressionData,
    pole_groups: Sequence[Sequence[complex]],
    *,
    multiplicities: Sequence[int] = (1, 2),
    n_inf: Sequence[int] = (0,),
    scale: float = 1.0,
    tune_poles: bool = True,
    separate_repeats: float = 0.0,
    noise_variance: float | Literal["auto", "estimate", "tune"] = "auto",
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
) -> StructureSelection:
    """Choose how often each pole group repeats, and ``n_inf``, by marginal likelihood.

    Every combination of a multiplicity per group (from `multiplicities`) and
    an ``n_inf`` (from `n_inf`) is built as an :class:`~ffid.kernels.OBF`
    kernel, tuned by marginal likelihood (its scale, and its poles when
    `tune_poles`), and scored by its log marginal likelihood.

    Parameters
    ----------
    data : RegressionData
    pole_groups : sequence of pole sets
        Each group is a conjugate pair (``[p, conj(p)]``) or a real pole
        (``[p]``), given by location.
    multiplicities : sequence of int
        Candidate repetition counts per group (each >= 1).
    n_inf : sequence of int
        Candidate numbers of poles at infinity.
    scale : float
        Starting kernel scale.
    tune_poles : bool
        Tune the poles (each copy separately) as well as the scale.
    separate_repeats : float
        Repeated copies of a group start identical, and a symmetric optimiser
        keeps them identical (a repeated pole). A positive value starts copy
        ``j`` with its radius ``|xi|`` moved by ``j * separate_repeats`` (toward
        the origin), so that the copies can move apart.
    noise_variance, n_restarts, rng
        As in :func:`tune_kernel`.
    """
    groups = _as_pole_groups(pole_groups)
    mults = [as_nonneg_int(m, "multiplicities") for m in multiplicities]
    if not mults or min(mults) < 1:
        raise ValidationError(f"multiplicities must be integers >= 1; got {list(multiplicities)}")
    infs = [as_nonneg_int(k, "n_inf") for k in n_inf]
    if not infs:
        raise ValidationError("n_inf must list at least one candidate; got none")
    gen = as_rng(rng)
    candidates = []
    structures = list(_structures(groups, mults, infs, separate_repeats))
    with Progress("OBF structure selection", total=len(structures), unit="structures tuned",
                  delay=_PROGRESS_DELAY) as progress, normalisation_kept(data):
        for combo, poles, k_inf in structures:
            kernel = OBF(tuple(poles), n_inf=k_inf, scale=scale,
                         poles_bounds=None if tune_poles and poles else "fixed")
            res = _tuned_quietly(data, kernel, noise_variance, n_restarts, gen)
            candidates.append(StructureCandidate(tuple(combo), k_inf, res.kernel, res.noise_variance,
                                                 res.value, res.at_bounds))
            progress.advance()
    if not candidates:
        raise ValidationError("no candidate structure: give pole groups or an n_inf candidate >= 1")
    candidates.sort(key=lambda c: -c.log_marginal_likelihood)
    best = candidates[0]
    _warn_on_bounds(f"the chosen OBF structure (multiplicities {best.multiplicities}, n_inf={best.n_inf})",
                    best.at_bounds)
    return StructureSelection(tuple(candidates))


def _as_pole_groups(pole_groups: Sequence[Sequence[complex]]) -> list[NDArray[np.complex128]]:
    """The validated groups: each one conjugate pair or one real pole."""
    groups = [as_poles(g, f"pole_groups[{i}]") for i, g in enumerate(pole_groups)]
    for i, g in enumerate(groups):
        if not (g.size == 1 or (g.size == 2 and g[0].imag != 0)):
            raise ValidationError(
                f"pole_groups[{i}] must be one conjugate pair or one real pole; got {g.tolist()}"
            )
    return groups


def _structures(groups: Sequence[NDArray[np.complex128]], mults: Sequence[int], infs: Sequence[int],
                separate_repeats: float) -> Iterator[tuple[tuple[int, ...], list[complex], int]]:
    """Every ``(multiplicity per group, poles, n_inf)`` with at least one basis function.

    Copy ``j`` of a group has its radius moved by ``j * separate_repeats`` (:func:`_moved`).
    """
    for combo in itertools.product(mults, repeat=len(groups)):
        poles: list[complex] = []
        for g, k in zip(groups, combo):
            for j in range(k):
                poles.extend(_moved(g, j * separate_repeats))
        for k_inf in infs:
            if not poles and k_inf == 0:
                continue
            yield combo, poles, k_inf


def _moved(group: NDArray[np.complex128], delta: float) -> list[complex]:
    """The group with its basis-parameter radius moved toward the origin by `delta`."""
    if delta == 0.0:
        return [complex(p) for p in group]
    out = []
    for p in group:
        causal = abs(p) < 1
        xi = p if causal else 1.0 / np.conj(p)
        r = max(abs(xi) - delta, RADIUS_FLOOR)
        xi = r * np.exp(1j * np.angle(xi))
        out.append(complex(xi if causal else 1.0 / np.conj(xi)))
    return out
