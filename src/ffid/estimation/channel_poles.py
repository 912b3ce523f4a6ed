"""OBF poles shared by every entry of a MIMO model, found from MIMO data.

The inverse of a square MIMO system ``P`` has its poles at the *transmission zeros* of ``P``,
the same for every entry ``F_ij``; its non-causal part comes from the zeros outside the unit
circle. :func:`find_shared_obf` finds one set of causal and anti-causal poles for all the
entries, by the MIMO version of the impulse route of :mod:`ffid.estimation.polesearch`:

1. a pilot estimate of every entry (two-sided TC per pair, tuned by marginal likelihood per
   output row);
2. the causal and the time-reversed anti-causal Markov parameters of all the entries, each
   side realised by ERA on its block Hankel matrix
   (:func:`~ffid.estimation.realization.block_era_poles`), so that the realisation has one
   state matrix, hence one set of poles, for the whole matrix of filters;
3. the order (poles on each side, poles at infinity) by a greedy search on a bounded grid,
   each candidate the OBF kernel of those poles on every pair with its scales tuned per
   output row, compared by BIC (the sum of the rows' log marginal likelihoods less
   ``(k/2) log N``, ``k`` counting the scales, the noise variances tuned and the poles);
4. the chosen candidate's poles tuned jointly for all rows, by maximising the sum of the
   rows' log marginal likelihoods (each row's scales re-tuned at every step) with L-BFGS-B.

Under diagonal noise the rows are independent given the poles, so the sum is the log marginal
likelihood of the whole record.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from ffid.estimation.realization import (HANKEL_LENGTH, MAX_RADIUS, MIN_RADIUS, as_max_radius, block_era_poles,
                                         block_hankel_singular_values, channel_parts, gap_order, numerical_rank,
                                         pole_locations)
from ffid.estimation.results import TuningResult
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import BoundaryWarning, ConvergenceWarning, tune_kernel
from ffid.kernels.blocks import block_kernel
from ffid.kernels.obf import OBF
from ffid.kernels.standard import TC
from ffid.kernels.twosided import TwoSided
from ffid.regression.compression import ChannelData
from ffid.util.progress import Progress
from ffid.util.validation import ValidationError, as_nonneg_int

__all__ = ["SharedPoleCandidate", "SharedPoleSearch", "find_shared_obf"]


@dataclass(frozen=True)
class SharedPoleCandidate:
    """One order of :func:`find_shared_obf`: its poles, and every row tuned on them."""

    order: tuple[int, int]
    n_inf: int
    poles: tuple[complex, ...]
    rows: tuple[TuningResult, ...] = field(repr=False)
    n_hyperparameters: int
    n_samples: int

    @property
    def log_marginal_likelihood(self) -> float:
        return float(sum(r.value for r in self.rows))

    @property
    def bic(self) -> float:
        return self.log_marginal_likelihood - 0.5 * self.n_hyperparameters * np.log(self.n_samples)

    def to_dict(self) -> dict[str, Any]:
        return {"order": list(self.order), "n_inf": self.n_inf,
                "poles": [[p.real, p.imag] for p in self.poles],
                "log_marginal_likelihood": self.log_marginal_likelihood, "bic": self.bic,
                "n_hyperparameters": self.n_hyperparameters}


@dataclass(frozen=True)
class SharedPoleSearch:
    """Outcome of :func:`find_shared_obf`.

    Attributes
    ----------
    candidates : tuple of SharedPoleCandidate
        Every order evaluated (poles from the realisation), best BIC first.
    poles : tuple of complex
        The chosen poles after the joint tuning (by location: causal inside, anti-causal outside).
    rows : tuple of TuningResult
        Each output row tuned on :attr:`poles` (its kernel, noise variance, log ML).
    refined : dict
        The joint pole tuning: ``log_marginal_likelihood`` before and after, ``n_evaluations``,
        ``converged`` and the optimiser's ``message``.
    pilot : dict
        The pilot: log marginal likelihood per row.
    hankel_singular_values : dict
        Normalised block Hankel singular values of each side of the pilot.
    """

    candidates: tuple[SharedPoleCandidate, ...]
    poles: tuple[complex, ...]
    n_inf: int
    rows: tuple[TuningResult, ...] = field(repr=False)
    refined: dict[str, Any]
    pilot: dict[str, Any]
    hankel_singular_values: dict[str, list[float]]

    @property
    def best(self) -> SharedPoleCandidate:
        return self.candidates[0]

    def to_dict(self) -> dict[str, Any]:
        return {"route": "impulse (block ERA)", "criterion": "bic",
                "poles": [[p.real, p.imag] for p in self.poles], "n_inf": self.n_inf,
                "refined": self.refined, "pilot": self.pilot,
                "hankel_singular_values": self.hankel_singular_values,
                "candidates": [c.to_dict() for c in self.candidates]}


def _quiet_tune(data: Any, kernel: Any, noise_variance: Any) -> TuningResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        warnings.simplefilter("ignore", ConvergenceWarning)
        return tune_kernel(data, kernel, criterion="ml", noise_variance=noise_variance)


def find_shared_obf(
    data: ChannelData,
    *,
    max_order: int = 4,
    max_n_inf: int = 2,
    per_pair: bool = False,
    noise_variance: Any = "auto",
    max_radius: float = MAX_RADIUS,
    hankel_length: int | None = HANKEL_LENGTH,
    refine: bool = True,
) -> SharedPoleSearch:
    """Find OBF poles shared by every entry of a MIMO model, and their order, from data.

    Parameters
    ----------
    data : ChannelData
    max_order : int
        Largest number of poles on each side, >= 1.
    max_n_inf : int
        Largest number of poles at infinity.
    per_pair : bool
        A scale per pair (True) or per output row (False) on the shared poles.
    noise_variance : float, "auto", "estimate", "tune", or a sequence of them (one per row)
        Per output row, as in :func:`ffid.estimation.tuning.tune_kernel`.
    max_radius : float
        Largest basis-parameter radius of a pole (``|p|`` causal, ``1/|p|`` anti-causal), < 1.
    hankel_length : int or None
        Samples of each side that enter the block Hankel matrices.
    refine : bool
        Tune the chosen poles jointly for all rows (step 4 of the module docstring).

    Returns
    -------
    SharedPoleSearch
    """
    if not isinstance(data, ChannelData):
        raise TypeError(f"data must be a ffid.regression.ChannelData; got {type(data).__name__}")
    max_order = as_nonneg_int(max_order, "max_order")
    if max_order < 1:
        raise ValidationError(f"max_order must be >= 1; got {max_order}")
    max_n_inf = as_nonneg_int(max_n_inf, "max_n_inf")
    max_radius = as_max_radius(max_radius)
    m, p, window = data.n_inputs, data.n_outputs, data.window
    rows = [data.output(i) for i in range(p)]
    if isinstance(noise_variance, (list, tuple, np.ndarray)):
        if len(noise_variance) != p:
            raise ValidationError(f"noise_variance must be one value or one per output ({p}); got {len(noise_variance)}")
        variances = list(noise_variance)
    else:
        variances = [noise_variance] * p

    # 1. the pilot
    pilot_kernel = block_kernel(TwoSided(causal=TC(), anticausal=TC()), m, per_pair=True)
    pilots = [_quiet_tune(r, pilot_kernel, s) for r, s in zip(rows, variances)]
    coef = np.stack([kernel_solve(r, t.kernel, t.noise_variance).coef for r, t in zip(rows, pilots)])
    causal, anti = channel_parts(coef.reshape(p, m, -1), window)
    sides = {"causal": causal, "anticausal": anti}
    sv = {k: block_hankel_singular_values(v, hankel_length=hankel_length) if v.shape[0] >= 3 else np.zeros(0)
          for k, v in sides.items()}
    hsv = {k: (v[: 2 * max_order + 2] / v[0]).tolist() if v.size and v[0] > 0 else [] for k, v in sv.items()}
    limits = [max(0, min(max_order, (v.shape[0] - 1) // 2, numerical_rank(sv[k]))) for k, v in sides.items()]

    @functools.cache
    def realised(n_causal: int, n_anticausal: int) -> tuple[complex, ...] | None:
        try:
            xc = block_era_poles(causal, n_causal, hankel_length=hankel_length) if n_causal else np.zeros(0, complex)
            xa = block_era_poles(anti, n_anticausal, hankel_length=hankel_length) if n_anticausal \
                else np.zeros(0, complex)
        except ValidationError:
            return None
        return pole_locations(xc, xa, max_radius)

    def tuned_rows(poles: Sequence[complex], n_inf: int) -> tuple[TuningResult, ...]:
        kernel = block_kernel(OBF(tuple(poles), n_inf=n_inf, poles_bounds="fixed"), m, per_pair=per_pair)
        return tuple(_quiet_tune(r, kernel, s) for r, s in zip(rows, variances))

    evaluated: dict[tuple[int, int, int], SharedPoleCandidate | None] = {}

    def candidate(point: tuple[int, int, int]) -> float:
        if point not in evaluated:
            nc, na, n_inf = point
            poles = realised(nc, na)
            if poles is None or (not poles and n_inf == 0):
                evaluated[point] = None
            else:
                tuned = tuned_rows(poles, n_inf)
                k = sum(sum(1 for h in t.kernel.hyperparameters if not h.fixed) + (t.noise_variance_method == "tuned")
                        for t in tuned) + len(poles)
                evaluated[point] = SharedPoleCandidate((nc, na), n_inf, tuple(poles), tuned, k, data.n_samples)
            progress.update(len(evaluated))
        c = evaluated[point]
        return -np.inf if c is None else c.bic

    upper = (limits[0], limits[1], max_n_inf)
    start = (gap_order(sv["causal"], limits[0]), gap_order(sv["anticausal"], limits[1]), 0)
    if not any(start) and max_n_inf >= 1:
        start = (0, 0, 1)
    steps = [(1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0), (0, 0, 1)]
    with Progress("shared-pole search", unit="candidate orders tuned", delay=2.0) as progress:
        point, value = start, candidate(start)
        while True:
            neighbours = []
            for step in steps:
                for sign in (1, -1):
                    q = tuple(a + sign * b for a, b in zip(point, step))
                    if all(0 <= a <= u for a, u in zip(q, upper)):
                        neighbours.append(q)
            scored = [(candidate(q), q) for q in neighbours]  # type: ignore[arg-type]
            best_value, best_point = max(scored, default=(-np.inf, point))
            if not best_value > value:
                break
            point, value = best_point, best_value  # type: ignore[assignment]
    ranked = sorted((c for c in evaluated.values() if c is not None), key=lambda c: -c.bic)
    if not ranked:
        raise ValidationError("no admissible candidate order: raise max_order or max_n_inf")
    best = ranked[0]
    poles, chosen_rows = best.poles, best.rows
    refined: dict[str, Any] = {"done": False}
    if refine and poles:
        poles, chosen_rows, refined = _refine(best, tuned_rows, max_radius)
    return SharedPoleSearch(tuple(ranked), tuple(poles), best.n_inf, tuple(chosen_rows), refined,
                            {"kernel": pilot_kernel.to_dict(),
                             "log_marginal_likelihood": [t.value for t in pilots]}, hsv)


def _split(poles: Sequence[complex]) -> list[tuple[str, complex]]:
    """The poles as tuning groups: ``("real", xi)`` or ``("pair", xi)`` (upper member), ``xi`` the
    basis parameter (``p`` causal, ``1/p`` anti-causal), with their side."""
    groups, i = [], 0
    poles = list(poles)
    while i < len(poles):
        z = poles[i]
        side = "c" if abs(z) < 1 else "a"
        xi = z if side == "c" else 1 / z
        if z.imag == 0:
            groups.append((side + "real", complex(xi.real)))
            i += 1
        else:
            groups.append((side + "pair", complex(xi.real, abs(xi.imag))))
            i += 2
    return groups


def _refine(best: SharedPoleCandidate, tuned_rows: Any, max_radius: float
            ) -> tuple[tuple[complex, ...], tuple[TuningResult, ...], dict[str, Any]]:
    """Tune the shared poles jointly: maximise the rows' summed log ML (scales re-tuned)."""
    groups = _split(best.poles)
    x0, bounds = [], []
    for kind, xi in groups:
        if kind.endswith("real"):
            x0.append(float(np.clip(xi.real, -max_radius, max_radius)))
            bounds.append((-max_radius, max_radius))
        else:
            x0 += [float(np.clip(abs(xi), MIN_RADIUS, max_radius)), float(np.clip(np.angle(xi), 1e-3, np.pi - 1e-3))]
            bounds += [(MIN_RADIUS, max_radius), (1e-3, np.pi - 1e-3)]

    def poles_of(x: NDArray[np.float64]) -> tuple[complex, ...]:
        out: list[complex] = []
        k = 0
        for kind, _ in groups:
            if kind.endswith("real"):
                xi = complex(x[k] if abs(x[k]) > MIN_RADIUS else np.copysign(MIN_RADIUS, x[k] or 1.0))
                k += 1
                pair = [xi]
            else:
                xi = x[k] * np.exp(1j * x[k + 1])
                k += 2
                pair = [complex(xi), complex(np.conj(xi))]
            out += pair if kind.startswith("c") else [1 / z for z in pair]
        causal = [z for z in out if abs(z) < 1]
        return tuple(causal + [z for z in out if abs(z) >= 1])

    cache: dict[bytes, tuple[float, tuple[TuningResult, ...]]] = {}

    def objective(x: NDArray[np.float64]) -> float:
        key = np.asarray(x, dtype=float).tobytes()
        if key not in cache:
            rows = tuned_rows(poles_of(x), best.n_inf)
            cache[key] = (-float(sum(r.value for r in rows)), rows)
        return cache[key][0]

    start = objective(np.array(x0))
    res = scipy.optimize.minimize(objective, np.array(x0), method="L-BFGS-B", bounds=bounds,
                                  options={"maxiter": 60, "eps": 1e-6})
    end = objective(res.x)
    if end > start:  # never worse than the realised poles
        return best.poles, best.rows, {"done": True, "log_marginal_likelihood_start": -start,
                                       "log_marginal_likelihood": -start, "n_evaluations": len(cache),
                                       "converged": bool(res.success), "message": str(res.message),
                                       "kept": "the realised poles (the tuning found no better)"}
    rows = cache[np.asarray(res.x, dtype=float).tobytes()][1]
    return poles_of(res.x), rows, {"done": True, "log_marginal_likelihood_start": -start,
                                   "log_marginal_likelihood": -end, "n_evaluations": len(cache),
                                   "converged": bool(res.success), "message": str(res.message)}
