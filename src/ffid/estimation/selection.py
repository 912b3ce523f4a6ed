"""Choosing the prior by cross-validated prediction error (``kernel="auto"``).

Marginal likelihoods of different kernel families are not comparable as a
measure of how well a model predicts: on measured data they can rank the
candidates almost backwards (a structured prior that fits the data's
correlation well may still predict worse than plain ridge). So
:func:`select_kernel` fits every candidate prior on all rows (least squares,
Ridge, two-sided TC and DC, each tuned by marginal likelihood and by GCV; the
OBF kernel of the pole search, ``"obf-auto"``; and sums of that OBF kernel
with Ridge or TC) and ranks them by the prediction error on held-out rows,
with the folds of :class:`ffid.regression.folds.Folds`:

    ``CV(c) = sum_k ||y_k - Phi_k theta_c^{(-k)}||^2 / sum_k N_k``,

``theta_c^{(-k)}`` being candidate ``c``'s estimate from every fold but ``k``.
The candidate with the smallest ``CV(c)`` wins (ties, within a relative
:data:`TIE_RTOL`, go to the earlier one in the list, the simpler one in the
default order: a sum whose added part was tuned to nothing ties with its OBF part); its all-rows estimate is the
result. Tuning criteria are compared only within a candidate, never across.

Two ways to get ``theta_c^{(-k)}`` (``cv_tuning``):

* ``"once"`` (default): the hyperparameters (and noise variance) tuned on all
  rows, one ReLS solve per fold. Cheap (a solve costs a fraction of a tuning),
  slightly optimistic, since the held-out rows took part in the tuning;
* ``"per-fold"``: the hyperparameters re-tuned on each training fold, by the
  candidate's criterion, warm-started from the all-rows optimum (the OBF
  kernel's poles and scale re-tuned, its order kept). Honest, and about
  ``n_folds`` tunings more per candidate.

On the CD-player arm (four estimation/validation splits, ``docs/selection.md``,
``benchmarks/selection.py``) both chose models with the same validation fit, the
per-fold one at 0.9-2.2 times the time, so the cheap one is the default.

Candidates that fail (no poles found, a tuning or solve error, too few rows
in a training fold) are recorded with the reason and left out of the ranking.
Warnings raised while fitting a candidate are recorded with it (not
issued); those of the chosen candidate are issued again by :func:`ffid.estimation.fit.estimate`.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Sequence

import numpy as np

from ffid.estimation.least_squares import ls_solution
from ffid.estimation.noise import resolve_noise_variance
from ffid.estimation.polesearch import find_obf_kernel
from ffid.estimation.results import PoleSearch, TuningResult
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import tune_kernel
from ffid.kernels.base import Kernel, Sum
from ffid.kernels.obf import OBF
from ffid.kernels.standard import DC, TC, Ridge
from ffid.kernels.twosided import TwoSided
from ffid.regression.compression import RegressionData
from ffid.regression.folds import Folds
from ffid.util.blas import blas_threads
from ffid.util.validation import ValidationError, as_choice, as_nonneg_int, as_rng

__all__ = [
    "AUTO",
    "CANDIDATES",
    "DEFAULT_CANDIDATES",
    "CV_TUNINGS",
    "CandidateScore",
    "KernelSelection",
    "SelectedFit",
    "select_kernel",
]

#: The kernel name that asks for the prior chosen by cross-validation.
AUTO = "auto"
#: Every candidate name :func:`select_kernel` knows, in the default order (simplest first).
CANDIDATES: tuple[str, ...] = (
    "ls",
    "ridge-ml",
    "ridge-gcv",
    "tc-ml",
    "tc-gcv",
    "dc-ml",
    "dc-gcv",
    "obf-auto",
    "obf+ridge-ml",
    "obf+tc-ml",
)
#: The candidates of ``kernel="auto"`` unless told otherwise: all of :data:`CANDIDATES`.
DEFAULT_CANDIDATES: tuple[str, ...] = CANDIDATES
CV_TUNINGS: tuple[str, ...] = ("once", "per-fold")
#: CV errors within this relative distance of the smallest are ties; the earliest candidate wins.
TIE_RTOL = 1e-6

CVTuning = Literal["once", "per-fold"]


@dataclass(frozen=True)
class CandidateScore:
    """One row of the selection table.

    Attributes
    ----------
    name : str
        Candidate name (:data:`CANDIDATES`).
    kernel : Kernel or None
        The kernel tuned on all rows (None for least squares or a failed candidate).
    criterion : {"ml", "gcv"} or None
        How its hyperparameters were tuned (None for least squares).
    criterion_value : float or None
        The tuned log marginal likelihood (``"ml"``) or GCV (``"gcv"``) on all rows. Not
        comparable across candidates.
    noise_variance : float or None
        The noise variance of the all-rows fit.
    cv_mse : float or None
        Mean squared prediction error on the held-out folds, ``sum_k ||y_k - Phi_k theta^{(-k)}||^2 / N``.
    cv_fit : float or None
        The same as a fit in percent, ``100 (1 - sqrt(sum_k ||e_k||^2 / sum_k ||y_k||^2))``
        (relative to ``||y||``, not centred: folds keep only their triangular factor).
    seconds : float
        Wall time of the candidate: all-rows fit and cross-validation.
    cv_seconds : float
        The part of `seconds` spent on the fold estimates (the cost of cross-validation).
    chosen : bool
    error : str or None
        Why the candidate failed (then the scores are None).
    notes : tuple of str
        Warnings raised while fitting it.
    """

    name: str
    kernel: Kernel | None
    criterion: str | None
    criterion_value: float | None
    noise_variance: float | None
    cv_mse: float | None
    cv_fit: float | None
    seconds: float
    cv_seconds: float = 0.0
    chosen: bool = False
    error: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def failed(self) -> bool:
        return self.error is not None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready row."""
        return {
            "name": self.name,
            "kernel": None if self.kernel is None else self.kernel.to_dict(),
            "criterion": self.criterion,
            "criterion_value": _finite(self.criterion_value),
            "noise_variance": _finite(self.noise_variance),
            "cv_mse": _finite(self.cv_mse),
            "cv_fit": _finite(self.cv_fit),
            "seconds": float(self.seconds),
            "cv_seconds": float(self.cv_seconds),
            "chosen": self.chosen,
            "error": self.error,
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class KernelSelection:
    """Outcome of :func:`select_kernel`: every candidate with its cross-validation score.

    Attributes
    ----------
    candidates : tuple of CandidateScore
        In the order they were given; exactly one has ``chosen=True``.
    split : {"blocked", "records"}
    n_folds : int
    cv_tuning : {"once", "per-fold"}
    n_samples : int
        Regression rows, all folds.
    """

    candidates: tuple[CandidateScore, ...]
    split: str
    n_folds: int
    cv_tuning: str
    n_samples: int

    @property
    def chosen(self) -> CandidateScore:
        return next(c for c in self.candidates if c.chosen)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.candidates)

    def __getitem__(self, name: str) -> CandidateScore:
        for c in self.candidates:
            if c.name == name:
                return c
        raise KeyError(f"no candidate named {name!r}; the candidates are {list(self.names)}")

    def rows(self) -> list[list[str]]:
        """The table as strings: one header row, then one row per candidate."""
        out = [["", "candidate", "kernel", "tuned by", "criterion value", "CV MSE", "CV fit %", "time s",
                "of it CV s"]]
        for c in self.candidates:
            kernel = "least squares" if c.name == "ls" else ("-" if c.kernel is None else c.kernel.name)
            if c.failed:
                out.append([" ", c.name, kernel, c.criterion or "-", f"failed: {c.error}", "", "", f"{c.seconds:.2f}",
                            ""])
                continue
            value = "-" if c.criterion_value is None else f"{c.criterion_value:.6g}"
            out.append(["*" if c.chosen else " ", c.name, kernel, c.criterion or "-", value,
                        f"{c.cv_mse:.6g}", f"{c.cv_fit:.2f}", f"{c.seconds:.2f}", f"{c.cv_seconds:.2f}"])
        return out

    def __str__(self) -> str:
        rows = self.rows()
        widths = [max(len(r[i]) for r in rows if not r[4].startswith("failed") or i < 4) for i in range(len(rows[0]))]
        lines = [f"kernel chosen by {self.n_folds}-fold cross-validation ({self.split} folds, "
                 f"hyperparameters tuned {'on all rows' if self.cv_tuning == 'once' else 'per fold'}, "
                 f"{self.n_samples} rows): {self.chosen.name}"]
        for r in rows:
            if r[4].startswith("failed"):
                lines.append("  ".join(v.ljust(w) for v, w in zip(r[:4], widths)) + "  " + r[4])
            else:
                lines.append("  ".join(v.ljust(w) if i < 4 else v.rjust(w) for i, (v, w) in enumerate(zip(r, widths))))
        return "\n".join(line.rstrip() for line in lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (model files store it under ``selection``)."""
        return {
            "chosen": self.chosen.name,
            "split": self.split,
            "n_folds": self.n_folds,
            "cv_tuning": self.cv_tuning,
            "n_samples": self.n_samples,
            "candidates": [c.to_dict() for c in self.candidates],
        }


@dataclass(frozen=True)
class SelectedFit:
    """What :func:`select_kernel` returns: the table and the chosen candidate's all-rows fit.

    Attributes
    ----------
    selection : KernelSelection
    kernel : Kernel or None
        The chosen kernel (None: least squares won).
    noise_variance : float
    noise_variance_method : str
    tuning : TuningResult or None
    pole_search : PoleSearch or None
    warnings : tuple of warnings.WarningMessage
        Those raised while fitting the chosen candidate.
    """

    selection: KernelSelection
    kernel: Kernel | None
    noise_variance: float
    noise_variance_method: str
    tuning: TuningResult | None
    pole_search: PoleSearch | None
    warnings: tuple[Any, ...] = field(default=(), repr=False)


@dataclass
class _Fit:
    """A candidate fitted on all rows."""

    kernel: Kernel | None
    criterion: str | None
    noise_variance: float
    noise_variance_method: str
    tuning: TuningResult | None = None
    pole_search: PoleSearch | None = None


class _Context:
    """What the candidates share: the data, the options, and the pole search (run at most once)."""

    def __init__(self, data: RegressionData, noise_variance: Any, n_restarts: int, seeds: dict[str, int]) -> None:
        self.data = data
        self.noise_variance = noise_variance
        self.n_restarts = n_restarts
        self.seeds = seeds
        self._search: PoleSearch | Exception | None = None
        self._fits: dict[str, _Fit | Exception] = {}

    def fit(self, name: str) -> _Fit:
        """Candidate `name` fitted on all rows, once: a candidate that starts from another's
        optimum (:data:`_WARM_STARTS`) fits that one first if it has not run, so that every
        candidate's fit is the same whatever the list holds (its time and warnings then count
        with the first candidate that needed it)."""
        if name not in self._fits:
            try:
                self._fits[name] = _FITTERS[name](self)
            except Exception as exc:  # recorded by every candidate that needs it
                self._fits[name] = exc
        out = self._fits[name]
        if isinstance(out, Exception):
            raise out
        return out

    def start(self, name: str, default: Kernel) -> Kernel:
        """The start of candidate `name`'s tuning: the optimum of the candidate it is warm-started
        from (mapped to its family), or `default` where it has none or that one failed."""
        if name not in _WARM_STARTS:
            return default
        source, convert = _WARM_STARTS[name]
        try:
            kernel = self.fit(source).kernel
        except (ValidationError, ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError):
            return default
        return default if kernel is None else convert(kernel)

    def tuned(self, name: str, kernel: Kernel, criterion: str) -> _Fit:
        kernel = self.start(name, kernel)
        t = tune_kernel(self.data, kernel, criterion=criterion, noise_variance=self.noise_variance,  # type: ignore[arg-type]
                        n_restarts=self.n_restarts, rng=self.seeds[name])
        return _Fit(t.kernel, criterion, t.noise_variance, t.noise_variance_method, tuning=t)

    def search(self) -> PoleSearch:
        if self._search is None:
            try:
                self._search = find_obf_kernel(self.data, noise_variance=self.noise_variance,
                                               n_restarts=self.n_restarts, rng=self.seeds["obf-auto"])
            except Exception as exc:  # recorded by every candidate that needs it
                self._search = exc
        if isinstance(self._search, Exception):
            raise self._search
        return self._search


def _two_sided(part: Callable[[], Kernel]) -> TwoSided:
    return TwoSided(causal=part(), anticausal=part())


def _fixed_poles(kernel: OBF) -> OBF:
    """The OBF kernel of the pole search with its poles fixed (its scale stays free)."""
    return OBF(kernel.poles, n_inf=kernel.n_inf, scale=kernel.scale, poles_bounds="fixed")


def _fit_ls(ctx: _Context) -> _Fit:
    nv = resolve_noise_variance(ctx.data, "estimate" if ctx.noise_variance == "tune" else ctx.noise_variance)
    return _Fit(None, None, nv.value, nv.method)


def _fit_obf_auto(ctx: _Context) -> _Fit:
    search = ctx.search()
    t = search.best.tuning
    return _Fit(t.kernel, "ml", t.noise_variance, t.noise_variance_method, tuning=t, pole_search=search)


def _fit_obf_sum(name: str, other: Callable[[], Kernel]) -> Callable[[_Context], _Fit]:
    """A candidate ``OBF + other``: the OBF kernel of the pole search (poles fixed) plus `other`."""
    def fit(ctx: _Context) -> _Fit:
        obf = _fixed_poles(ctx.search().kernel)
        return ctx.tuned(name, Sum(obf, other()), "ml")

    return fit


def _dc_from_tc(kernel: Kernel) -> Kernel:
    """The two-sided DC kernel equal to a two-sided TC kernel: ``c lambda^max(i,j) =
    c lambda^((i+j)/2) (sqrt lambda)^|i-j|``, i.e. DC with ``corr = sqrt(decay)``."""
    assert isinstance(kernel, TwoSided)
    sides = {side: getattr(kernel, side) for side in ("causal", "anticausal")}
    return TwoSided(**{side: DC(scale=k.scale, decay=k.decay, corr=math.sqrt(k.decay))  # type: ignore[attr-defined]
                       for side, k in sides.items()})


def _same(kernel: Kernel) -> Kernel:
    return kernel


#: Candidates whose tuning starts from another candidate's optimum (and how it is mapped):
#: the GCV optimum is near the ML optimum of the same prior, and DC contains TC. On the printer
#: stand-in at Case II size (1001 taps) two-sided TC by GCV took 1170 evaluations (115 s) from the
#: default start and 95 (8 s) from the TC-ML optimum, to a GCV within 0.06 % of the other.
_WARM_STARTS: dict[str, tuple[str, Callable[[Kernel], Kernel]]] = {
    "ridge-gcv": ("ridge-ml", _same),
    "tc-gcv": ("tc-ml", _same),
    "dc-ml": ("tc-ml", _dc_from_tc),
    "dc-gcv": ("dc-ml", _same),
}


_FITTERS: dict[str, Callable[[_Context], _Fit]] = {
    "ls": _fit_ls,
    "ridge-ml": lambda ctx: ctx.tuned("ridge-ml", Ridge(), "ml"),
    "ridge-gcv": lambda ctx: ctx.tuned("ridge-gcv", Ridge(), "gcv"),
    "tc-ml": lambda ctx: ctx.tuned("tc-ml", _two_sided(TC), "ml"),
    "tc-gcv": lambda ctx: ctx.tuned("tc-gcv", _two_sided(TC), "gcv"),
    "dc-ml": lambda ctx: ctx.tuned("dc-ml", _two_sided(DC), "ml"),
    "dc-gcv": lambda ctx: ctx.tuned("dc-gcv", _two_sided(DC), "gcv"),
    "obf-auto": _fit_obf_auto,
    "obf+ridge-ml": _fit_obf_sum("obf+ridge-ml", Ridge),
    "obf+tc-ml": _fit_obf_sum("obf+tc-ml", lambda: _two_sided(TC)),
}


def _fold_estimate(ctx: _Context, fit: _Fit, train: RegressionData, cv_tuning: str, seed: int) -> np.ndarray:
    """The candidate's estimate on one training fold."""
    if fit.kernel is None:
        return ls_solution(train)
    kernel, s = fit.kernel, fit.noise_variance
    if cv_tuning == "per-fold":
        assert fit.criterion is not None
        noise = s if fit.noise_variance_method == "given" else ctx.noise_variance
        t = tune_kernel(train, kernel, criterion=fit.criterion, noise_variance=noise,  # type: ignore[arg-type]
                        n_restarts=0, rng=seed)
        kernel, s = t.kernel, t.noise_variance
    return kernel_solve(train, kernel, s).coef


def _cross_validate(ctx: _Context, folds: Folds, fit: _Fit, cv_tuning: str, seed: int) -> float:
    """``sum_k ||y_k - Phi_k theta^{(-k)}||^2``."""
    total = 0.0
    for k in range(folds.n_folds):
        theta = _fold_estimate(ctx, fit, folds.training(k), cv_tuning, seed)
        if not np.all(np.isfinite(theta)):
            raise ValidationError(f"the estimate on training fold {k} is not finite")
        total += folds.validation_error(k, theta)
    return total


def _as_candidates(candidates: Any) -> tuple[str, ...]:
    if isinstance(candidates, str):
        candidates = [c.strip() for c in candidates.split(",") if c.strip()]
    try:
        names = tuple(candidates)
    except TypeError:
        raise TypeError(f"candidates must be a sequence of names; got {type(candidates).__name__}") from None
    if not names:
        raise ValidationError(f"candidates must name at least one of {list(CANDIDATES)}; got none")
    for n in names:
        if not isinstance(n, str) or n not in _FITTERS:
            raise ValidationError(f"candidates must be names from {list(CANDIDATES)}; got {n!r}")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ValidationError(f"candidates must not repeat a name; got {dup!r} twice")
    return names


def select_kernel(
    data: RegressionData,
    folds: Folds,
    *,
    candidates: Sequence[str] | str = DEFAULT_CANDIDATES,
    cv_tuning: CVTuning = "once",
    noise_variance: float | Literal["estimate", "tune"] = "estimate",
    n_restarts: int = 0,
    rng: np.random.Generator | int | None = None,
) -> SelectedFit:
    """Fit every candidate prior and choose by cross-validated prediction error.

    Parameters
    ----------
    data : RegressionData
        All rows (the candidates are tuned and the winner is fitted on them).
    folds : Folds
        The same rows split into folds (:meth:`ffid.regression.folds.Folds.from_records`),
        on the same window and edges.
    candidates : sequence of str, or a comma-separated str
        Names from :data:`CANDIDATES` (default all): ``"ls"`` (least squares),
        ``"ridge-ml"``, ``"ridge-gcv"``, ``"tc-ml"``, ``"tc-gcv"``, ``"dc-ml"``,
        ``"dc-gcv"`` (two-sided TC and DC, each side its own hyperparameters;
        ``-ml`` by marginal likelihood, ``-gcv`` by GCV), ``"obf-auto"`` (OBF
        poles and order found from the data,
        :func:`ffid.estimation.polesearch.find_obf_kernel`), ``"obf+ridge-ml"``
        and ``"obf+tc-ml"`` (that OBF kernel, poles fixed, plus Ridge or
        two-sided TC, all scales tuned by marginal likelihood; the pole search
        runs once for all three).
    cv_tuning : {"once", "per-fold"}
        Hyperparameters of the fold estimates: those tuned on all rows, or
        re-tuned on each training fold from them (module docstring).
    noise_variance : float, "estimate" or "tune"
        As in :func:`ffid.estimation.tuning.tune_kernel`; a GCV candidate
        with ``"tune"`` fails (GCV cannot tune it), least squares uses the
        residual estimate.
    n_restarts : int
        Extra random starts of every tuning.
    rng : numpy.random.Generator, int or None
        Seed; each candidate draws from its own generator, so its result
        does not depend on which other candidates are listed.

    Returns
    -------
    SelectedFit
        The selection table and the chosen candidate's all-rows fit.
    """
    if not isinstance(data, RegressionData):
        raise TypeError(f"data must be a RegressionData; got {type(data).__name__}")
    if not isinstance(folds, Folds):
        raise TypeError(f"folds must be a ffid.regression.folds.Folds; got {type(folds).__name__}")
    if folds.window != data.window or folds.edges != data.edges:
        raise ValidationError(
            f"folds must be of the data's window and edges (-{data.window.n_ac}..{data.window.n_c}, "
            f"{data.edges!r}); got -{folds.window.n_ac}..{folds.window.n_c}, {folds.edges!r}"
        )
    names = _as_candidates(candidates)
    cv_tuning = as_choice(cv_tuning, "cv_tuning", CV_TUNINGS)  # type: ignore[assignment]
    n_restarts = as_nonneg_int(n_restarts, "n_restarts")
    gen = as_rng(rng)
    # one seed per known name, drawn in a fixed order: a candidate's draws do not depend on the list
    seeds = dict(zip(CANDIDATES, (int(s) for s in gen.integers(0, 2**63 - 1, size=len(CANDIDATES)))))
    ctx = _Context(data, noise_variance, n_restarts, seeds)
    y_power = sum(float(r[:, -1] @ r[:, -1]) for r in folds.factors)  # sum_k ||y_k||^2
    rows: list[CandidateScore] = []
    fits: dict[str, tuple[_Fit, tuple[Any, ...]]] = {}
    for name in names:
        start = time.perf_counter()
        # one BLAS thread, as tuning runs: the fold solves then do not depend on the thread count
        with warnings.catch_warnings(record=True) as caught, blas_threads("solve"):
            warnings.simplefilter("always")
            fitted = start
            try:
                fit = ctx.fit(name)
                fitted = time.perf_counter()
                sse = _cross_validate(ctx, folds, fit, cv_tuning, seeds[name])
                error = None
            except (ValidationError, ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
                fit, sse, error = None, math.nan, f"{type(exc).__name__}: {exc}"
        end = time.perf_counter()
        seconds, cv_seconds = end - start, (end - fitted if fitted > start else 0.0)
        notes = tuple(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
        if fit is None:
            rows.append(CandidateScore(name, None, _criterion_of(name), None, None, None, None, seconds,
                                       cv_seconds, error=error, notes=notes))
            continue
        fits[name] = (fit, tuple(caught))
        value = None if fit.tuning is None else float(fit.tuning.value)
        fit_pct = 100.0 * (1.0 - math.sqrt(sse / y_power)) if y_power > 0 else math.nan
        rows.append(CandidateScore(name, fit.kernel, fit.criterion, value, fit.noise_variance,
                                   sse / folds.n_samples, fit_pct, seconds, cv_seconds, notes=notes))
    scored = [i for i, r in enumerate(rows) if not r.failed and np.isfinite(r.cv_mse)]  # type: ignore[arg-type]
    if not scored:
        reasons = "; ".join(f"{r.name}: {r.error}" for r in rows)
        raise ValidationError(f"kernel='auto': every candidate failed ({reasons})")
    lowest = min(rows[i].cv_mse for i in scored)  # type: ignore[type-var]
    best = next(i for i in scored if rows[i].cv_mse <= lowest * (1.0 + TIE_RTOL))  # type: ignore[operator]
    rows[best] = _chosen(rows[best])
    selection = KernelSelection(tuple(rows), folds.split, folds.n_folds, cv_tuning, folds.n_samples)
    fit, caught = fits[rows[best].name]
    return SelectedFit(selection, fit.kernel, fit.noise_variance, fit.noise_variance_method, fit.tuning,
                       fit.pole_search, caught)


def _finite(value: float | None) -> float | None:
    """A float for JSON: None for None or a non-finite value (JSON has no NaN)."""
    return None if value is None or not math.isfinite(value) else float(value)


def _chosen(row: CandidateScore) -> CandidateScore:
    return dataclasses.replace(row, chosen=True)


def _criterion_of(name: str) -> str | None:
    if name == "ls":
        return None
    return "gcv" if name.endswith("-gcv") else "ml"
