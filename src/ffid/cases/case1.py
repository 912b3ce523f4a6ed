"""Case I of the paper: identification of a non-causal fourth-order inverse system.

Case I (paper section VI-A, with paper note 1): a fourth-order non-causal
inverse system

.. math:: T^{-1}(s) = \\prod_{i=1}^{2} \\frac{\\omega_i^2}{s^2 + 2\\zeta_i\\omega_i s + \\omega_i^2},

``omega_1 = 2 pi * 1 rad/s``, ``omega_2 = -2 pi * 0.5 rad/s`` (the negative
natural frequency puts that pair in the right half plane), ``zeta = (0.1,
0.2)``, zero-order hold at ``Ts = 0.05 s``. Data ``r = T^{-1}(q) y - v`` with
white ``y`` (variance 1) and white ``v`` (variance 0.3), ``N = 1000``; models on
``n_ac = n_c = 200``.

The simulation treats ``y`` as a finite record (zero outside ``t = 0..N-1``)
and applies the full bounded two-sided response of ``T^{-1}`` to it, tails
beyond the model window included; so the zero-edge regression of
:mod:`ffid.regression` is exact up to the truncation of ``theta0`` to the
window, which is the bias the paper's comparison contains as well.

Each Monte Carlo run ``i`` draws from ``numpy.random.default_rng([seed, i])``,
so a run's data do not depend on how many runs are made or in which order.
"""

from __future__ import annotations

import collections
import functools
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ffid.cases._common import Estimator, quiet
from ffid.estimation import FIRResult, estimate, select_obf_structure
from ffid.io.atomic import atomic_savefig, atomic_write_json, atomic_write_text
from ffid.kernels import OBF, TC
from ffid.montecarlo import monte_carlo
from ffid.plotting import estimator_style, new_axes, plot_bode
from ffid.regression import LagWindow, RegressionData
from ffid.signals import fit_percent as coefficient_fit
from ffid.systems import c2d_zoh, frequency_response, two_sided_impulse_response

__all__ = [
    "CASE1_KERNEL_POLES",
    "Case1Setup",
    "Case1Study",
    "case1_inverse_system",
    "case1_kernel",
    "fit_percent",
    "run_case1",
    "plot_case1_impulse",
    "plot_case1_bode",
    "plot_case1_fit",
    "case1_markdown",
    "bound_descriptions",
    "write_case1",
    "CASE1_FILES",
]

#: The files :func:`write_case1` writes in its folder, in order (the CLI checks them before a run).
_MPL = tuple(int(p) for p in matplotlib.__version__.split(".")[:2])

#: Figure 5 shades the phase where the true magnitude is more than this many dB below its peak.
PHASE_FLOOR_DB = 40.0

#: The label of the true response in the figures.
TRUTH_LABEL = "true T^-1"

CASE1_FILES: tuple[str, ...] = ("fig4_impulse.png", "fig5_bode.png", "fit_boxplot.png", "results.md", "results.json")

#: The paper's Case I kernel poles, by location: {0.895 +- 0.285i} x 2 causal and
#: {1.054 +- 0.153i} x 2 anti-causal (paper notes 1-2).
CASE1_KERNEL_POLES: tuple[complex, ...] = (
    0.895 + 0.285j, 0.895 - 0.285j, 0.895 + 0.285j, 0.895 - 0.285j,
    1.054 + 0.153j, 1.054 - 0.153j, 1.054 + 0.153j, 1.054 - 0.153j,
)


def case1_inverse_system(
    *, dt: float = 0.05, damping_factor: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discrete ``T^{-1}(z)`` of Case I, as (num, den) in descending powers of z.

    Parameters
    ----------
    dt : float
        Sampling time in s (0.05 s: paper note 1).
    damping_factor : float
        Multiplies both damping ratios; 2 gives the poles the paper's kernel
        uses (0.895 +- 0.285i, 1.054 +- 0.153i).
    """
    num = np.array([1.0])
    den = np.array([1.0])
    for omega, zeta in ((2 * np.pi * 1.0, 0.1), (-2 * np.pi * 0.5, 0.2)):
        z = zeta * damping_factor
        num = np.polymul(num, [omega**2])
        den = np.polymul(den, [1.0, 2 * z * omega, omega**2])
    return c2d_zoh(num, den, dt)


def case1_kernel(*, scale: float = 1.0) -> OBF:
    """The paper's Case I kernel: eq. (7) on :data:`CASE1_KERNEL_POLES`."""
    return OBF(CASE1_KERNEL_POLES, scale=scale)


@dataclass(frozen=True)
class Case1Setup:
    """Settings of Case I (paper VI-A with paper notes 1 and 8)."""

    n_samples: int = 1000
    n_ac: int = 200
    n_c: int = 200
    noise_variance: float = 0.3
    input_variance: float = 1.0
    dt: float = 0.05
    #: Half-length of the two-sided response used to simulate (tails beyond it are < 1e-25).
    sim_half_length: int = 2000

    @property
    def window(self) -> LagWindow:
        return LagWindow(self.n_ac, self.n_c)


def _true_response(setup: Case1Setup) -> NDArray[np.float64]:
    num, den = case1_inverse_system(dt=setup.dt)
    h = setup.sim_half_length
    return two_sided_impulse_response(num, den, n_ac=h, n_c=h)


def simulate_case1(rng: np.random.Generator, setup: Case1Setup, h_long: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One data set ``(y, r)`` of Case I: ``r = T^{-1}(q) y - v``."""
    n = setup.n_samples
    y = np.sqrt(setup.input_variance) * rng.standard_normal(n)
    v = np.sqrt(setup.noise_variance) * rng.standard_normal(n)
    half = setup.sim_half_length
    r = np.convolve(y, h_long)[half : half + n] - v
    return y, r


def fit_percent(estimate_: NDArray[np.float64], truth: NDArray[np.float64]) -> float | None:
    """Deprecated: ``ffid.signals.fit_percent(truth, estimate_, centred=False)``, the fit
    ``100 (1 - ||theta_hat - theta0|| / ||theta0||)``."""
    warnings.warn("ffid.cases.case1.fit_percent(estimate, truth) is deprecated; use "
                  "ffid.signals.fit_percent(truth, estimate, centred=False)", DeprecationWarning, stacklevel=2)
    return coefficient_fit(truth, estimate_, centred=False)


def _structure_selected(data: RegressionData) -> FIRResult:
    """OBF kernel whose pair multiplicities (1 or 2) and poles are chosen by marginal likelihood."""
    causal, anticausal = CASE1_KERNEL_POLES[:2], CASE1_KERNEL_POLES[4:6]
    sel = select_obf_structure(data, [causal, anticausal], multiplicities=(1, 2))
    best = sel.best
    return estimate(data, kernel=best.kernel, noise_variance=best.noise_variance)


#: Names of the estimators of the Case I study, in table order.
CASE1_ESTIMATORS = (
    "LS",
    "ReLS, paper OBF kernel",
    "ReLS, two-sided TC (ML)",
    "ReLS, OBF paper poles x2 tuned (ML)",
    "ReLS, OBF paper poles x1 tuned (ML)",
    "ReLS, OBF multiplicity+poles (ML)",
    "ReLS, OBF poles from data (ML)",
)


def default_case1_estimators(*, tuned: bool = True) -> dict[str, Estimator]:
    """The estimators of the Case I study.

    LS (eq. 3) and ReLS with the paper's kernel (eq. 5, 7) with the noise
    variance from the LS residuals; with `tuned`, also ReLS with a two-sided
    TC kernel tuned by marginal likelihood; the OBF kernel with its scale and
    poles tuned by marginal likelihood from the paper's poles, once with the
    paper's doubled set (each repeated pair starts identical and, under the
    symmetric optimiser, stays a double pair) and once with each pair once;
    and the OBF kernel whose pair multiplicities (once or twice) are
    chosen by marginal likelihood, each candidate with its poles tuned
    (:func:`ffid.estimation.polesearch.select_obf_structure`; copies start identical: starting
    them apart, ``separate_repeats=0.02``, gave lower fits in a 20-run probe: median 90.5 against 91.5);
    and the OBF kernel with no pole knowledge at all: poles and order found
    from the data (``kernel="obf-auto"``, :func:`ffid.estimation.polesearch.find_obf_kernel`,
    impulse route).
    """
    kernel = case1_kernel()
    out: dict[str, Estimator] = {
        "LS": lambda data: estimate(data),
        "ReLS, paper OBF kernel": lambda data: estimate(data, kernel=kernel),
    }
    if tuned:
        tc = TC(scale=1.0, decay=0.9)
        obf2 = OBF(CASE1_KERNEL_POLES, poles_bounds=None)
        obf1 = OBF(CASE1_KERNEL_POLES[:2] + CASE1_KERNEL_POLES[4:6], poles_bounds=None)
        out["ReLS, two-sided TC (ML)"] = quiet(lambda data: estimate(data, kernel=tc, tune="ml"))
        out["ReLS, OBF paper poles x2 tuned (ML)"] = quiet(lambda data: estimate(data, kernel=obf2, tune="ml"))
        out["ReLS, OBF paper poles x1 tuned (ML)"] = quiet(lambda data: estimate(data, kernel=obf1, tune="ml"))
        out["ReLS, OBF multiplicity+poles (ML)"] = quiet(_structure_selected)
        out["ReLS, OBF poles from data (ML)"] = quiet(lambda data: estimate(data, kernel="obf-auto"))
    return out


@dataclass(frozen=True)
class Case1Study:
    """Results of a Case I Monte Carlo study.

    Attributes
    ----------
    setup : Case1Setup
    seed : int
    theta0 : ndarray
        True two-sided impulse response of ``T^{-1}`` on the window.
    sq_error : dict of str to ndarray
        ``||theta_hat - theta0||^2`` per run, by estimator.
    fit : dict of str to ndarray
        fit% per run, by estimator.
    examples : dict of str to list of FIRResult
        Estimates of the first few runs (for figures).
    seconds : dict of str to float
        Mean wall time per run, by estimator.
    at_bounds : dict of str to int
        Runs whose tuning ended on a hyperparameter bound, by estimator.
    bounds_hit : dict of str to dict of str to int
        By estimator, which hyperparameter sat on which bound, in words, and in
        how many runs.
    """

    setup: Case1Setup
    seed: int
    theta0: NDArray[np.float64]
    sq_error: Mapping[str, NDArray[np.float64]]
    fit: Mapping[str, NDArray[np.float64]]
    examples: Mapping[str, list[FIRResult]] = field(repr=False)
    seconds: Mapping[str, float] = field(default_factory=dict)
    at_bounds: Mapping[str, int] = field(default_factory=dict)
    bounds_hit: Mapping[str, Mapping[str, int]] = field(default_factory=dict)

    @property
    def runs(self) -> int:
        return len(next(iter(self.fit.values())))

    def summary(self) -> dict[str, dict[str, float]]:
        """Mean and median of the squared error and of fit% per estimator."""
        out = {}
        for name in self.fit:
            out[name] = {
                "mean_sq_error": float(np.mean(self.sq_error[name])),
                "median_sq_error": float(np.median(self.sq_error[name])),
                "mean_fit_percent": float(np.mean(self.fit[name])),
                "median_fit_percent": float(np.median(self.fit[name])),
                "seconds_per_run": float(self.seconds.get(name, 0.0)),
                "runs_ending_on_a_bound": int(self.at_bounds.get(name, 0)),
            }
        return out

    def to_dict(self) -> dict:
        """JSON-ready results: setup, seed, summary and per-run figures."""
        return {
            "study": "case1",
            "seed": self.seed,
            "runs": self.runs,
            "setup": {k: getattr(self.setup, k) for k in self.setup.__dataclass_fields__},
            "summary": self.summary(),
            "per_run": {
                name: {"sq_error": self.sq_error[name].tolist(), "fit_percent": self.fit[name].tolist()}
                for name in self.fit
            },
            "kernels": {
                name: (None if not res or res[0].kernel is None else res[0].kernel.to_dict())
                for name, res in self.examples.items()
            },
            "bounds_hit": {name: dict(hits) for name, hits in self.bounds_hit.items()},
        }


def run_case1(
    *,
    runs: int = 200,
    seed: int = 0,
    setup: Case1Setup | None = None,
    estimators: Mapping[str, Estimator] | None = None,
    n_examples: int = 10,
    jobs: int = 1,
    scheduler: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> Case1Study:
    """Monte Carlo study of Case I.

    Parameters
    ----------
    runs : int
        Number of Monte Carlo runs (the paper's figures show one data set;
        the issue's regression tests use 200).
    seed : int
        Run ``i`` uses ``numpy.random.default_rng([seed, i])``.
    setup : Case1Setup, optional
    estimators : mapping of name to callable, optional
        Each maps :class:`~ffid.regression.RegressionData` to a
        :class:`~ffid.estimation.FIRResult`. Default:
        :func:`default_case1_estimators` (LS, the paper's kernel, and the
        kernels tuned by marginal likelihood).
    n_examples : int
        How many runs' estimates to keep for figures.
    jobs : int
        Worker processes (:func:`ffid.montecarlo.monte_carlo`); the numbers do
        not depend on it.
    scheduler : str or distributed.Client, optional
        Run the runs on a Dask cluster (:func:`ffid.montecarlo.monte_carlo`);
        the numbers are the same as without it.
    progress : callable(done, total), optional
        Called after each run. Progress lines (runs done, elapsed time, time
        left) go to the ``ffid.progress`` logger either way
        (:mod:`ffid.util.progress`).
    """
    setup = Case1Setup() if setup is None else setup
    estimators = default_case1_estimators() if estimators is None else dict(estimators)
    h_long = _true_response(setup)
    half = setup.sim_half_length
    theta0 = h_long[half - setup.n_ac : half + setup.n_c + 1]
    task = functools.partial(_case1_run, setup=setup, estimators=estimators, h_long=h_long,
                             theta0=theta0, n_examples=n_examples)
    rows = monte_carlo(task, runs, seed=seed, jobs=jobs, scheduler=scheduler, progress=progress, label="case1")
    names = list(estimators)
    sq = {name: np.array([row[name][0] for row in rows]) for name in names}
    fit = {name: np.array([row[name][1] for row in rows]) for name in names}
    seconds = {name: float(np.mean([row[name][2] for row in rows])) for name in names}
    at_bounds = {name: int(sum(bool(row[name][3]) for row in rows)) for name in names}
    bounds_hit = {name: dict(collections.Counter(what for row in rows for what in row[name][3])) for name in names}
    examples = {name: [row[name][4] for row in rows[:n_examples]] for name in names}
    return Case1Study(setup=setup, seed=seed, theta0=theta0, sq_error=sq, fit=fit, examples=examples,
                      seconds=seconds, at_bounds=at_bounds, bounds_hit=bounds_hit)


def _case1_run(
    i: int,
    rng: np.random.Generator,
    *,
    setup: Case1Setup,
    estimators: Mapping[str, Estimator],
    h_long: NDArray[np.float64],
    theta0: NDArray[np.float64],
    n_examples: int,
) -> dict[str, tuple[float, float, float, tuple[str, ...], FIRResult | None]]:
    """One Monte Carlo run: (squared error, fit%, seconds, the bounds the tuning ended on, result if kept)."""
    y, r = simulate_case1(rng, setup, h_long)
    data = RegressionData.from_signals(y, r, setup.window)
    out = {}
    for name, fn in estimators.items():
        t0 = time.perf_counter()
        res = fn(data)
        elapsed = time.perf_counter() - t0
        on_bound = bound_descriptions(res)
        out[name] = (float(np.sum((res.coef - theta0) ** 2)), coefficient_fit(theta0, res.coef, centred=False), elapsed,
                     on_bound, res if i < n_examples else None)
    return out


def bound_descriptions(result: FIRResult) -> tuple[str, ...]:
    """The hyperparameters a tuned `result` has on a bound of its search range, in words.

    One text per coordinate of :attr:`ffid.estimation.TuningResult.at_bounds`, such as
    ``"anti-causal pole radius |xi| at its upper bound 0.999, next to the unit circle"`` (OBF poles are tuned by their
    basis parameter ``xi = p`` causal, ``1/conj(p)`` anti-causal, ``|xi| < 1``: at 0.999 a pole
    sits next to the unit circle) or ``"decay at its upper bound 1"``. Empty for an untuned result.
    """
    if result.tuning is None or not result.tuning.at_bounds or result.kernel is None:
        return ()
    hps = {h.name: h for h in result.kernel.hyperparameters}
    out = []
    for label in result.tuning.at_bounds:
        name = label.split("[", 1)[0].split(" ", 1)[0]
        side = "anti-causal" if "(anticausal)" in label else "causal"
        h = hps.get(name)
        if h is not None and h.kind == "poles" and ".radius" in label:
            lo, hi = h.bounds
            poles = np.asarray(h.value, dtype=complex)
            radii = np.abs(poles[np.abs(poles) < 1]) if side == "causal" else 1 / np.abs(poles[np.abs(poles) > 1])
            upper = radii.size and float(radii.max()) >= hi - 1e-6 * max(hi - lo, 1.0)
            out.append(f"{side} pole radius |xi| at its upper bound {hi:g}, next to the unit circle"
                       if upper else f"{side} pole radius |xi| at its lower bound {lo:g}")
        elif h is not None and h.kind == "poles":
            out.append(f"{side} pole pair angle at its bound (next to the real axis)")
        elif h is not None:
            lo, hi = h.bounds
            which, bound = ("upper", hi) if abs(h.value - hi) <= abs(h.value - lo) else ("lower", lo)
            out.append(f"{name} at its {which} bound {bound:g}")
        else:
            out.append(f"{label.replace('_', ' ')} at a bound of its range")
    return tuple(out)


def case1_true_frequency_response(w: NDArray[np.float64], setup: Case1Setup | None = None) -> NDArray[np.complex128]:
    """``T^{-1}(e^{i w})`` of Case I at `w` rad/sample."""
    setup = Case1Setup() if setup is None else setup
    num, den = case1_inverse_system(dt=setup.dt)
    return frequency_response(num, den, w)


# -------------------------------------------------------------- figures and files


def plot_case1_impulse(study: Case1Study) -> Figure:
    """Analogue of the paper's Fig. 4: estimates of every kept run against the truth."""
    names = list(study.examples)
    fig = Figure(figsize=(8.0, 2.6 * len(names)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True, sharey=True))
    dt = study.setup.dt
    lags = study.setup.window.lags
    for i, (ax, name) in enumerate(zip(axes, names)):
        style = estimator_style(i)
        for j, res in enumerate(study.examples[name]):
            ax.plot(lags * dt, res.coef, lw=0.7, alpha=0.6, label=name if j == 0 else None, **style)
        ax.plot(lags * dt, study.theta0, color="black", lw=1.3, label=TRUTH_LABEL)
        med = float(np.median(study.fit[name]))
        ax.set_title(f"{name}: median fit {med:.1f} % over {study.runs} runs", fontsize=9)
        ax.axvline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel("theta_k")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time k*Ts [s]  (negative: anti-causal)")
    return fig


def plot_case1_bode(study: Case1Study) -> Figure:
    """Analogue of the paper's Fig. 5: ``T^{-1}`` and the first run's estimates.

    The phase of each estimate is drawn within 180 degrees of the true phase
    (:func:`ffid.plotting.wrap_phase_around`): above about 2 Hz the true
    magnitude falls below -40 dB and the estimates' phases are noise, which
    unwrapped run off by several turns and squash the useful part.
    """
    fs = 1.0 / study.setup.dt
    freq = np.logspace(-2, np.log10(fs / 2), 600)
    w = 2 * np.pi * freq / fs
    responses = {TRUTH_LABEL: case1_true_frequency_response(w, study.setup)}
    styles = {TRUTH_LABEL: {"color": "black", "ls": "-"}}
    for i, (name, res) in enumerate(study.examples.items()):
        responses[name] = res[0].frequency_response(w)
        styles[name] = estimator_style(i)
    fig = Figure(figsize=(9.5, 5.5), layout="constrained")
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    plot_bode(freq, responses, axes=(ax_m, ax_p), styles=styles, phase_around=TRUTH_LABEL, legend="right")
    truth_db = 20 * np.log10(np.abs(responses[TRUTH_LABEL]))
    ax_m.set_ylim(bottom=max(float(truth_db.min()), float(truth_db.max()) - 100.0) - 5.0)
    low = truth_db < truth_db.max() - PHASE_FLOOR_DB
    if low.any():  # where the true magnitude is small, an estimate's phase is mostly noise: shade it
        ax_p.axvspan(freq[np.argmax(low)], freq[-1], color="0.92", lw=0, zorder=0,
                     label=f"|T^-1| more than {PHASE_FLOOR_DB:g} dB below its peak")
        ax_p.legend(loc="lower left", fontsize=8, handles=[ax_p.patches[-1]])
    fig.suptitle("Case I: frequency response of the first Monte Carlo run "
                 "(estimates' phase wrapped to within 180 deg of the true phase)", fontsize=10)
    return fig


def plot_case1_fit(study: Case1Study) -> Figure:
    """Box plot of fit% per estimator over the Monte Carlo runs.

    Horizontal, so that the estimators' names are read in full on the y axis,
    first estimator at the top, each box in the estimator's colour of
    Figures 4 and 5 (:func:`ffid.plotting.estimator_style`).
    """
    names = list(study.fit)
    fig, ax = new_axes(None, (8.0, 0.45 * len(names) + 1.4))
    positions = np.arange(len(names), 0, -1)
    horizontal = {"orientation": "horizontal"} if _MPL >= (3, 10) else {"vert": False}
    parts = ax.boxplot([study.fit[n] for n in names], positions=positions, tick_labels=names, **horizontal, patch_artist=True, widths=0.6,
                       medianprops={"color": "black", "lw": 1.2})
    for i, box in enumerate(parts["boxes"]):
        box.set_facecolor(estimator_style(i)["color"])
        box.set_alpha(0.55)
    ax.set_xlabel("fit [%]  (100 (1 - ||theta_hat - theta0|| / ||theta0||))")
    ax.set_title(f"Case I: fit over {study.runs} runs (seed {study.seed})", fontsize=10)
    ax.grid(True, axis="x", lw=0.3)
    return fig


def case1_markdown(study: Case1Study) -> str:
    """The Case I results table in Markdown."""
    s = study.setup
    lines = [
        "# Case I: non-causal fourth-order inverse system (paper section VI-A)",
        "",
        f"Ts = {s.dt} s, N = {s.n_samples}, n_ac = {s.n_ac}, n_c = {s.n_c}, "
        f"sigma^2 = {s.noise_variance}, sigma_y^2 = {s.input_variance}; "
        f"{study.runs} Monte Carlo runs, seed {study.seed} (run i uses default_rng([seed, i])).",
        "",
        "Squared error = ||theta_hat - theta0||_2^2 and "
        "fit% = 100 (1 - ||theta_hat - theta0||_2 / ||theta0||_2), theta0 the true response on the window.",
        "",
        "| estimator | mean sq. error | median sq. error | mean fit % | median fit % | s / run | runs on a bound |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, row in study.summary().items():
        lines.append(
            f"| {name} | {row['mean_sq_error']:.4g} | {row['median_sq_error']:.4g} | "
            f"{row['mean_fit_percent']:.2f} | {row['median_fit_percent']:.2f} | "
            f"{row['seconds_per_run']:.3f} | {row['runs_ending_on_a_bound']} |"
        )
    lines.append("")
    lines.append("Runs on a bound: runs whose tuned optimum has a hyperparameter on a bound of the range the "
                 "tuner searches (it then warns with a BoundaryWarning): the likelihood still rises towards "
                 "the bound, so the estimate is limited by the range rather than by the data.")
    hits = {name: h for name, h in study.bounds_hit.items() if h}
    for name, found in hits.items():
        what = "; ".join(f"{text} ({n} run{'s' if n != 1 else ''})" for text, n in found.items())
        lines.append(f"- {name}: {study.at_bounds.get(name, 0)} of {study.runs} runs: {what}.")
    if not hits:
        lines.append("None here.")
    lines.append("")
    return "\n".join(lines)


def write_case1(study: Case1Study, out: str | os.PathLike[str]) -> list[Path]:
    """Write Figures 4 and 5 analogues, a fit box plot, and the results table.

    Returns the paths written in `out`, those of :data:`CASE1_FILES`:
    ``fig4_impulse.png``, ``fig5_bode.png``, ``fit_boxplot.png``,
    ``results.md``, ``results.json``. Each is written atomically
    (:mod:`ffid.io.atomic`); :func:`ffid.io.atomic.check_output_path` on
    ``out / name`` tells beforehand whether they can be.
    """
    out = Path(out)
    impulse, bode, boxplot, markdown, results = (out / name for name in CASE1_FILES)
    return [
        atomic_savefig(plot_case1_impulse(study), impulse),
        atomic_savefig(plot_case1_bode(study), bode),
        atomic_savefig(plot_case1_fit(study), boxplot),
        atomic_write_text(markdown, case1_markdown(study)),
        atomic_write_json(results, study.to_dict()),
    ]
