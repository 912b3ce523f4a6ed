"""The MIMO case study: the two-axis stand-in (``docs/twoaxis.md``), ``ffid reproduce mimo``.

One closed-loop identification experiment on the coupled two-axis stand-in
(:func:`ffid.cases.twoaxis.twoaxis_experiment`: ``N = 1000``, 201 taps per pair, noise in
the measured reference at a signal-to-noise ratio of about 6), the inverse ``T^{-1}``
estimated as a 2 x 2 matrix of non-causal FIR filters by

* least squares on the stacked regressor;
* ReLS with two-sided TC per pair, tuned by marginal likelihood per output row;
* ReLS with an OBF kernel whose poles, shared by all four entries, are found from the data
  (``kernel="obf-auto"``: block-Hankel ERA of a pilot, order by BIC, joint pole tuning);

against the exact stable inverse on the same window, scored by the coefficient fit (all pairs
stacked).

Feedforward needs the inverse accurate where the references have their energy (low
frequencies), which white excitation at this noise level does not give: its estimates, good
in coefficient norm (92 %), have DC-gain errors of tens of percent and track worse than no
feedforward (measured; ``results.md``). So, as Case II does, the feedforward filters come from
a second experiment on the machine's own task: the loop run on the estimation task with
output noise (:data:`TASK_NOISE_VARIANCE`), the same three estimators fitted to it
(``u`` = measured outputs, ``y`` = the references), each used as serial feedforward on both
tasks of :func:`ffid.cases.twoaxis.twoaxis_tasks`, with the tracking error of each axis.
Figures: the 2 x 2 grid of impulse responses with their 2-sigma bands (white-excitation
experiment) and the tracking errors (task experiment).
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure

from ffid.cases.twoaxis import (TwoAxisExperiment, TwoAxisParameters, twoaxis_experiment, twoaxis_inverse,
                                twoaxis_loop, twoaxis_tasks)
from ffid.estimation.fit import fit_fir
from ffid.estimation.mimo import MIMOResult, coefficient_fit
from ffid.estimation.tuning import BoundaryWarning, ConvergenceWarning
from ffid.feedforward.loop import MIMOTrackingResult, simulate
from ffid.io.atomic import atomic_savefig, atomic_write_json, atomic_write_text
from ffid.kernels.standard import TC
from ffid.kernels.text import kernel_text
from ffid.kernels.twosided import TwoSided

__all__ = ["MIMO_FILES", "MIMOStudy", "run_mimo", "write_mimo", "mimo_markdown", "plot_mimo_impulse_grid",
           "plot_mimo_tracking"]

LS = "LS"
RELS_TC = "ReLS, two-sided TC per pair (ML)"
RELS_OBF = "ReLS, OBF poles shared, from data (ML)"
EXACT = "exact inverse, truncated"
NO_FF = "no feedforward"

#: Variance (mm^2) of the white output noise of the task experiment (an encoder noise of 10 um rms).
TASK_NOISE_VARIANCE = 1e-4
#: Samples the task experiment records after the task ends (the loop settling).
TASK_SETTLE = 300

#: The files :func:`write_mimo` writes.
MIMO_FILES = ("fig_mimo_impulse.png", "fig_mimo_tracking.png", "results.md", "results.json")

_STYLES = {LS: dict(color="0.55", lw=0.8), RELS_TC: dict(color="C0", lw=1.2), RELS_OBF: dict(color="C3", lw=1.2),
           EXACT: dict(color="k", lw=1.0, ls="--"), NO_FF: dict(color="C7", lw=0.8, ls=":")}


@dataclass(frozen=True)
class MIMOStudy:
    """Results of the MIMO case study.

    Attributes
    ----------
    seed : int
    experiment : TwoAxisExperiment
    estimates : dict of str to MIMOResult
        Fitted to the white-excitation experiment (coefficient fits).
    seconds : dict of str to float
        Wall time of each fit (white-excitation experiment).
    tracking : dict of task name to dict of filter name to MIMOTrackingResult
        Noise-free runs with each feedforward (the task experiment's estimates, the exact
        inverse) and without.
    exact : MIMOStableInverse
    task_estimates : dict of str to MIMOResult
        Fitted to the task experiment (the feedforward filters of :attr:`tracking`).
    """

    seed: int
    experiment: TwoAxisExperiment = field(repr=False)
    estimates: Mapping[str, MIMOResult] = field(repr=False)
    seconds: Mapping[str, float]
    tracking: Mapping[str, Mapping[str, MIMOTrackingResult]] = field(repr=False)
    exact: Any = field(repr=False)
    task_estimates: Mapping[str, MIMOResult] = field(default_factory=dict, repr=False)

    def coefficient_fits(self) -> dict[str, float]:
        """Coefficient fit (%) of each estimate against the true ``T^{-1}`` on the window."""
        out = {name: coefficient_fit(r.coef, self.experiment.theta) for name, r in self.estimates.items()}
        out[EXACT] = coefficient_fit(self.exact.coef, self.experiment.theta)
        return out

    def task_coefficient_fits(self) -> dict[str, float]:
        """Coefficient fit (%) of the task experiment's estimates."""
        return {name: coefficient_fit(r.coef, self.experiment.theta) for name, r in self.task_estimates.items()}

    def summary(self) -> dict[str, Any]:
        """Coefficient fits and ``||e_i||_2`` per task, filter and axis."""
        return {"coefficient_fit": self.coefficient_fits(),
                "coefficient_fit_task_experiment": self.task_coefficient_fits(),
                "tracking_norm2": {task: {name: res.norm2.tolist() for name, res in runs.items()}
                                   for task, runs in self.tracking.items()},
                "seconds": dict(self.seconds)}

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"study": "mimo", "seed": self.seed, "summary": self.summary()}
        out["estimates"] = {name: {"kernels": [None if k is None else k.to_dict() for k in r.kernels],
                                   "noise_covariance": r.noise_covariance.tolist(),
                                   "log_marginal_likelihood": r.log_marginal_likelihood,
                                   "pole_search": None if r.pole_search is None else r.pole_search.to_dict()}
                            for name, r in self.estimates.items()}
        out["true_poles_of_inverse"] = [[z.real, z.imag] for z in np.asarray(self.exact.poles, dtype=complex)
                                        if abs(z) > 1e-8]
        return out


def run_mimo(*, seed: int = 0, params: TwoAxisParameters | None = None) -> MIMOStudy:
    """Run the study (about a minute on a 2-core machine, most of it ``obf-auto``)."""
    ex = twoaxis_experiment(seed, params=params)
    window = dict(n_ac=ex.n_ac, n_c=ex.n_c)
    options = {
        LS: {},
        RELS_TC: dict(kernel=TwoSided(causal=TC(), anticausal=TC()), tune="ml", per_pair=True),
        RELS_OBF: dict(kernel="obf-auto"),
    }
    estimates, seconds = {}, {}
    with warnings.catch_warnings():  # the study reports bounds and convergence from the results
        warnings.simplefilter("ignore", BoundaryWarning)
        warnings.simplefilter("ignore", ConvergenceWarning)
        for name, kw in options.items():
            t0 = time.perf_counter()
            estimates[name] = fit_fir(ex.y, ex.r_measured, **window, **kw)
            seconds[name] = time.perf_counter() - t0
    exact = twoaxis_inverse(params, **window)
    loop = twoaxis_loop(params)
    tasks = twoaxis_tasks(params)
    # the task experiment: the loop on the estimation task, output noise, no feedforward
    run = simulate(loop, tasks["estimation task"], settle=TASK_SETTLE, noise_variance=TASK_NOISE_VARIANCE,
                   rng=np.random.default_rng([seed, 1]))
    task_estimates = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        warnings.simplefilter("ignore", ConvergenceWarning)
        for name, kw in options.items():
            task_estimates[name] = fit_fir(run.y, run.r, **window, **kw)
    filters = {NO_FF: None, **task_estimates, EXACT: exact}
    tracking = {task: {name: simulate(loop, r, feedforward=f, settle=TASK_SETTLE) for name, f in filters.items()}
                for task, r in tasks.items()}
    return MIMOStudy(seed, ex, estimates, seconds, tracking, exact, task_estimates)


def plot_mimo_impulse_grid(study: MIMOStudy, *, lags: int = 40) -> Figure:
    """The 2 x 2 grid of ``F_ij``: the true inverse and each estimate with its 2-sigma band
    (lags ``-lags..lags``)."""
    ex = study.experiment
    keep = np.abs(ex.lags) <= lags
    k = ex.lags[keep]
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for i in range(2):
        for j in range(2):
            ax = axes[i, j]
            for name in (RELS_TC, RELS_OBF, LS):
                res = study.estimates[name]
                c = res.coef[i, j][keep]
                ax.plot(k, c, label=name, **_STYLES[name])
                std = res.std
                if std is not None and name != LS:
                    s = std[i, j][keep]
                    ax.fill_between(k, c - 2 * s, c + 2 * s, color=_STYLES[name]["color"], alpha=0.18, lw=0)
            ax.plot(k, ex.theta[i, j][keep], label="true T^-1", color="k", lw=1.0, ls="--")
            ax.axvline(0, color="0.8", lw=0.6)
            ax.set_title(f"F[{i},{j}]: axis {j} output -> axis {i} reference", fontsize=9)
            ax.grid(alpha=0.3)
            if i == 1:
                ax.set_xlabel("lag k (negative: preview)")
    axes[0, 0].set_ylabel("coefficient")
    axes[1, 0].set_ylabel("coefficient")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle(f"Two-axis stand-in: impulse responses of the inverse with 2-sigma bands (seed {study.seed})")
    return fig


def plot_mimo_tracking(study: MIMOStudy) -> Figure:
    """Tracking error of each axis on each task, per feedforward."""
    tasks = list(study.tracking)
    fig = Figure(figsize=(10, 3.2 * len(tasks)), layout="constrained")
    axes = fig.subplots(len(tasks), 2, squeeze=False)
    for row, task in enumerate(tasks):
        for axis in range(2):
            ax = axes[row, axis]
            for name, res in study.tracking[task].items():
                if name == NO_FF:
                    continue
                ax.plot(res.t * 1e-3, res.e[:, axis], label=name, **_STYLES[name])
            ax.set_title(f"{task}, axis {axis}: tracking error", fontsize=9)
            ax.set_ylabel("e [mm]")
            ax.grid(alpha=0.3)
            ax.set_xlabel("t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle("Two-axis stand-in: tracking with each feedforward (no feedforward: see results.md)")
    return fig


def mimo_markdown(study: MIMOStudy) -> str:
    """The results table: coefficient fit, time, tracking error per axis and task."""
    fits = study.coefficient_fits()
    lines = [f"# MIMO case study: the two-axis stand-in (seed {study.seed})", "",
             "Identification: N = 1000, n_ac = n_c = 100 (201 taps per pair), noise variance "
             f"{study.experiment.noise_variance:g} on each measured reference (docs/twoaxis.md).", "",
             "| estimate | coefficient fit (%) | fit time (s) |", "|---|---|---|"]
    for name, value in fits.items():
        t = study.seconds.get(name)
        lines.append(f"| {name} | {value:.2f} | {'' if t is None else f'{t:.2f}'} |")
    lines += ["", "## Feedforward from the task experiment", "",
              f"The loop run on the estimation task with white output noise of variance {TASK_NOISE_VARIANCE:g} mm^2, "
              "the same estimators fitted to it (coefficient fit of those estimates: "
              + ", ".join(f"{name} {v:.1f} %" for name, v in study.task_coefficient_fits().items())
              + "). Tracking error ||e_i||_2 (mm) with each as serial feedforward, noise-free runs:", ""]
    for task, runs in study.tracking.items():
        lines += [f"### {task}", "", "| feedforward | axis 0 | axis 1 |", "|---|---|---|"]
        for name, res in runs.items():
            e = res.norm2
            lines.append(f"| {name} | {e[0]:.4g} | {e[1]:.4g} |")
        lines.append("")
    lines.append("Priors:")
    for name, res in study.estimates.items():
        for i, k in enumerate(res.kernels):
            if k is not None:
                lines.append(f"- {name}, output {i}: {kernel_text(k)}")
    obf = study.estimates[RELS_OBF].pole_search
    if obf is not None:
        lines.append("")
        lines.append("Shared poles from data: " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in obf.poles)
                     + f" (order {obf.best.order}, n_inf {obf.n_inf}); true poles of T^-1: "
                     + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in np.asarray(study.exact.poles, dtype=complex)
                                 if abs(z) > 1e-8))
    lines.append("")
    return "\n".join(lines)


def write_mimo(study: MIMOStudy, out: str | os.PathLike[str]) -> list[Path]:
    """Write :data:`MIMO_FILES` in `out` (atomically); returns the paths."""
    out = Path(out)
    grid, tracking, markdown, results = (out / name for name in MIMO_FILES)
    return [atomic_savefig(plot_mimo_impulse_grid(study), grid), atomic_savefig(plot_mimo_tracking(study), tracking),
            atomic_write_text(markdown, mimo_markdown(study)), atomic_write_json(results, study.to_dict())]
