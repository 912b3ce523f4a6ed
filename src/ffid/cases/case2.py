"""Case II of the paper: feedforward for a printer-like system (section VI-B).

The printer model of the paper is not public (paper note 10); the stand-in
of :mod:`ffid.cases.printer` (``docs/printer.md``) has its stated properties:
``T`` of 10th order, ``Ts = 1 ms``, unit DC gain, three zeros outside the unit
circle, an impulse response that starts negative.

The study follows the paper:

1. **Estimation data** (paper Fig. 2b): the closed loop tracks a smooth
   point-to-point reference ``r`` (N = 3000, a fourth-order profile: snap
   piecewise constant, rest to rest, out and back, the motion starting at
   ``t = 1 s`` so that there is room for pre-actuation); ``y = T r`` and the
   *measured* reference is contaminated by white noise of variance
   ``sigma^2 = 1e-3`` (:func:`ffid.feedforward.loop.closed_loop_experiment` with
   ``noise="reference"``).
2. **Estimates** of ``F ~ T^{-1}`` on ``n_ac = n_c = 500`` from the backward
   regression ``r = F(q) y + v``: least squares (eq. 3); ReLS (eq. 5) with
   the OBF kernel (eq. 7) at the poles of ``T^{-1}`` (the zeros of ``T``, with
   ``n_inf = d + 1`` poles at infinity for the relative degree ``d`` of ``T``),
   its scale tuned by marginal likelihood; ReLS with a two-sided TC kernel
   tuned by marginal likelihood; ReLS with the OBF kernel whose poles and
   order are found from the data (``kernel="obf-auto"``).
3. **Feedforward** (paper Fig. 1): each estimate is applied, noise-free, on the
   estimation task and on a second, different task (another point-to-point
   profile, different length, amplitude and speed), beside no feedforward,
   ZPETC from the true model and the exact stable inverse truncated to the
   same window; the table reports ``||e||_2`` over the whole simulated axis
   (from ``-n_ac`` to ``N - 1 + n_c`` plus settling samples).

The estimation data are drawn from ``numpy.random.default_rng([seed, 0])``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from ffid.io.atomic import atomic_savefig, atomic_write_json, atomic_write_text
from ffid.cases._common import Estimator, quiet
from ffid.util.validation import ValidationError, as_nonneg_int, as_positive_float
from ffid.util.progress import Progress
from ffid.cases.printer import PrinterParameters, printer_loop
from ffid.estimation import FIRResult, estimate
from ffid.signals import FeedforwardSignal, apply_fir
from ffid.feedforward.inversion import StableInverse, ZPETC, stable_inverse, zpetc
from ffid.kernels import OBF, TC, TwoSided
from ffid.kernels.text import kernel_text
from ffid.feedforward.loop import ClosedLoop, TrackingResult, closed_loop_experiment, simulate
from ffid.plotting import estimator_style, legend_outside
from ffid.regression import LagWindow, RegressionData

__all__ = [
    "Move",
    "Task",
    "Case2Setup",
    "Case2Study",
    "fourth_order_move",
    "point_to_point",
    "case2_kernel",
    "default_case2_estimators",
    "run_case2",
    "plot_case2_tracking",
    "plot_case2_feedforward",
    "case2_markdown",
    "write_case2",
    "CASE2_FILES",
]

#: The files :func:`write_case2` writes in its folder, in order (the CLI checks them before a run).
CASE2_FILES: tuple[str, ...] = ("fig6_tracking.png", "fig7_feedforward.png", "fig7_feedforward_second_task.png",
                                 "results.md", "results.json")


# ------------------------------------------------------------ references


def fourth_order_move(t: ArrayLike, *, start: float, duration: float, displacement: float) -> NDArray[np.float64]:
    """Rest-to-rest move of a fourth-order profile (snap piecewise constant).

    Parameters
    ----------
    t : array_like
        Times in s.
    start, duration : float
        The move starts at rest at `start` and is at rest again at
        ``start + duration``.
    displacement : float
        Position change over the move.

    Returns
    -------
    ndarray
        Position at `t` (0 before the move, `displacement` after it).

    Notes
    -----
    Eight equal segments of length ``tau = duration/8`` with snap
    ``s (+1, -1, -1, +1, -1, +1, +1, -1)`` -- the pattern
    ``(1 - D)(1 - D^2)(1 - D^4)`` of a unit box, ``D`` a delay by ``tau`` --
    so jerk, acceleration and velocity return to zero: jerk is a pair of
    opposite triangles per half, acceleration one positive and one negative
    bump, velocity one bump. In closed form,
    ``x(t) = s/24 sum_j c_j [(t - j tau)_+^4 - (t - (j+1) tau)_+^4]``,
    whose final value is ``8 s tau^4``; the snap level ``s`` is fixed by the
    displacement. The peak velocity is ``2 displacement / duration``.
    """
    t = np.asarray(t, dtype=float)
    start = float(start)
    duration = as_positive_float(duration, "duration")
    tau = duration / 8.0
    c = (1, -1, -1, 1, -1, 1, 1, -1)

    def shape(x: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros_like(x)
        for j, cj in enumerate(c):
            a = np.clip(x - j * tau, 0.0, None)
            b = np.clip(x - (j + 1) * tau, 0.0, None)
            out += cj * (a**4 - b**4) / 24.0
        return out

    final = float(shape(np.array([duration]))[0])
    x = shape(t - start) / final
    x[t - start >= duration] = 1.0           # exactly at rest after the move
    return float(displacement) * x


@dataclass(frozen=True)
class Move:
    """One rest-to-rest move: start time and duration in s, displacement."""

    start: float
    duration: float
    displacement: float


@dataclass(frozen=True)
class Task:
    """A point-to-point task: ``n_samples`` samples at ``dt`` with a sequence of moves.

    The moves should return the position to 0 before the end, so that the
    reference is at rest at zero at both ends (zero outside the record,
    ``docs/conventions.md``).
    """

    name: str
    n_samples: int
    moves: tuple[Move, ...]

    def reference(self, dt: float) -> NDArray[np.float64]:
        return point_to_point(self.n_samples, self.moves, dt=dt)

    @property
    def motion_start(self) -> float:
        """Time in s at which the first move starts."""
        return min(m.start for m in self.moves)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "n_samples": self.n_samples,
                "moves": [vars(m) for m in self.moves]}


def point_to_point(n_samples: int, moves: Sequence[Move], *, dt: float) -> NDArray[np.float64]:
    """A reference on ``t = 0..n_samples-1`` (times ``t dt``) made of successive moves."""
    n = as_nonneg_int(n_samples, "n_samples")
    dt = as_positive_float(dt, "dt")
    t = np.arange(n) * dt
    r = np.zeros(n)
    for m in moves:
        r += fourth_order_move(t, start=m.start, duration=m.duration, displacement=m.displacement)
    return r


#: The estimation task: out 10 mm in 0.5 s from t = 1 s, back in 0.5 s from 1.8 s.
TASK_ESTIMATION = Task("estimation task", 3000, (Move(1.0, 0.5, 10.0), Move(1.8, 0.5, -10.0)))
#: A different task: shorter record, smaller and faster moves.
TASK_VALIDATION = Task("second task", 2500, (Move(0.8, 0.3, 6.0), Move(1.4, 0.4, -6.0)))


# ------------------------------------------------------------------ setup


@dataclass(frozen=True)
class Case2Setup:
    """Settings of Case II (paper VI-B; paper notes 10-11)."""

    n_ac: int = 500
    n_c: int = 500
    noise_variance: float = 1e-3
    dt: float = 1e-3
    estimation_task: Task = TASK_ESTIMATION
    validation_task: Task = TASK_VALIDATION
    #: Samples simulated after ``N - 1 + n_c`` (settling of the loop).
    settle: int = 500
    printer: PrinterParameters = field(default_factory=PrinterParameters)

    @property
    def window(self) -> LagWindow:
        return LagWindow(self.n_ac, self.n_c)

    @property
    def tasks(self) -> tuple[Task, Task]:
        return (self.estimation_task, self.validation_task)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_ac": self.n_ac, "n_c": self.n_c, "noise_variance": self.noise_variance,
            "dt": self.dt, "settle": self.settle,
            "tasks": [t.to_dict() for t in self.tasks],
            "printer": self.printer.to_dict(),
        }


def case2_kernel(loop: ClosedLoop) -> OBF:
    """The paper's Case II kernel: eq. (7) at the poles of ``T^{-1}``.

    The poles of ``T^{-1}`` are the zeros of ``T`` (by location; paper note 2),
    plus ``n_inf = d + 1`` poles at infinity for the relative degree ``d`` of
    ``T`` (the direct term and ``d`` preview taps). The scale starts at 1 and
    is free, so ``tune="ml"`` tunes it (the poles are fixed).
    """
    return OBF(loop.zeros, n_inf=loop.relative_degree + 1, scale=1.0)



LS = "LS"
RELS_OBF = "ReLS, OBF at poles of T^-1 (ML scale)"
RELS_TC = "ReLS, two-sided TC (ML)"
RELS_AUTO = "ReLS, OBF poles from data (ML)"


def default_case2_estimators(loop: ClosedLoop, *, tc: bool = True, auto: bool = True) -> dict[str, Estimator]:
    """LS (eq. 3), ReLS with the OBF kernel at the poles of ``T^{-1}``, two-sided TC, OBF from data.

    All kernels are tuned by marginal likelihood (empirical Bayes); the OBF
    kernel tunes only its scale (its poles are fixed at the true ones, as in
    the paper), the TC kernel (if `tc`) its causal and anti-causal scales and
    decays. With `auto`, the OBF kernel with no model knowledge: poles, order
    and scale from the data (``kernel="obf-auto"``,
    :func:`ffid.estimation.polesearch.find_obf_kernel`). The noise variance comes from the
    least-squares residuals.
    """
    obf = case2_kernel(loop)
    out: dict[str, Estimator] = {
        LS: lambda data: estimate(data),
        RELS_OBF: lambda data: estimate(data, kernel=obf, tune="ml"),
    }
    if tc:
        two = TwoSided(causal=TC(), anticausal=TC())
        out[RELS_TC] = lambda data: estimate(data, kernel=two, tune="ml")
    if auto:
        out[RELS_AUTO] = quiet(lambda data: estimate(data, kernel="obf-auto"))
    return out



NO_FF = "no feedforward"
ZPETC_NAME = "ZPETC (true model)"
EXACT = "exact inverse, truncated"


# ------------------------------------------------------------------ study


@dataclass(frozen=True)
class Case2Study:
    """Results of Case II.

    Attributes
    ----------
    setup : Case2Setup
    seed : int
    loop : ClosedLoop
    estimates : dict of str to FIRResult
    inverse : StableInverse
        ``T^{-1}`` truncated to the window (the model-based ideal).
    zpetc : ZPETC
        On the same window.
    tracking : dict of task name to dict of filter name to TrackingResult
        Noise-free runs with each feedforward (and without).
    condition_number : float
        ``cond(Phi)`` of the estimation regressor (paper note 11).
    ls_noise_variance : float
        ``rss_LS / (N - n_theta)``, to compare with the true ``sigma^2``.
    """

    setup: Case2Setup
    seed: int
    loop: ClosedLoop = field(repr=False)
    estimates: Mapping[str, FIRResult] = field(repr=False)
    inverse: StableInverse = field(repr=False)
    zpetc: ZPETC = field(repr=False)
    tracking: Mapping[str, Mapping[str, TrackingResult]] = field(repr=False)
    condition_number: float
    ls_noise_variance: float

    @property
    def filters(self) -> list[str]:
        """Names in table order: no feedforward, the estimates, ZPETC, exact inverse."""
        return list(next(iter(self.tracking.values())))

    def norm2(self, task: str, name: str) -> float:
        """``||e||_2`` of filter `name` on `task`."""
        return self.tracking[task][name].norm2

    def summary(self) -> dict[str, dict[str, dict[str, float]]]:
        """``{task: {filter: {"norm2", "max_abs", "rms_motion"}}}``."""
        return {task: {name: res.measures() for name, res in runs.items()}
                for task, runs in self.tracking.items()}

    def pre_actuation(self, task: str, name: str, *, window: float = 0.05) -> NDArray[np.float64]:
        """Feedforward of `name` in the `window` seconds before the first move of `task` starts."""
        res = self.tracking[task][name]
        t_task = {t.name: t for t in self.setup.tasks}[task]
        start = int(round(t_task.motion_start / self.setup.dt))
        lo = start - int(round(window / self.setup.dt))
        return res.r_ff[(res.t >= lo) & (res.t < start)]

    def to_dict(self) -> dict[str, Any]:
        return {
            "study": "case2",
            "seed": self.seed,
            "setup": self.setup.to_dict(),
            "summary": self.summary(),
            "condition_number_phi": self.condition_number,
            "ls_noise_variance": self.ls_noise_variance,
            "kernels": {name: (None if r.kernel is None else r.kernel.to_dict())
                        for name, r in self.estimates.items()},
            "log_marginal_likelihood": {name: r.log_marginal_likelihood
                                        for name, r in self.estimates.items()},
            "inverse": {"omitted_energy": self.inverse.omitted_energy,
                        "relative_degree": self.inverse.relative_degree},
            "zpetc_preview": self.zpetc.preview,
            "T": {"num": self.loop.T[0].tolist(), "den": self.loop.T[1].tolist()},
        }


def run_case2(
    *,
    seed: int = 0,
    setup: Case2Setup | None = None,
    estimators: Mapping[str, Estimator] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Case2Study:
    """Run Case II: one closed-loop experiment, the estimates, feedforward on two tasks.

    Parameters
    ----------
    seed : int
        The estimation data use ``numpy.random.default_rng([seed, 0])``.
    setup : Case2Setup, optional
    estimators : mapping of name to callable, optional
        Each maps :class:`~ffid.regression.RegressionData` to a
        :class:`~ffid.estimation.FIRResult`. Default:
        :func:`default_case2_estimators` (LS, ReLS-OBF, ReLS-TC, ReLS-OBF from data).
    progress : callable(done, total), optional
        Called after each estimator.

    Returns
    -------
    Case2Study
    """
    seed = as_nonneg_int(seed, "seed")
    setup = Case2Setup() if setup is None else setup
    if not isinstance(setup, Case2Setup):
        raise TypeError(f"setup must be a Case2Setup; got {type(setup).__name__}")
    loop = printer_loop(setup.printer)
    estimators = default_case2_estimators(loop) if estimators is None else dict(estimators)
    if not estimators:
        raise ValidationError("estimators must name at least one estimator; got none")
    task1 = setup.estimation_task
    r1 = task1.reference(setup.dt)
    exp = closed_loop_experiment(loop, r1, noise="reference", noise_variance=setup.noise_variance,
                                 rng=np.random.default_rng([seed, 0]))
    data = RegressionData.from_signals(exp.y, exp.r_measured, setup.window)
    sv = np.linalg.svd(data.R_phi, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    results: dict[str, FIRResult] = {}
    with Progress("case2", total=len(estimators), unit="estimators") as tracker:
        for i, (name, fn) in enumerate(estimators.items()):
            results[name] = fn(data)
            tracker.advance()
            if progress is not None:
                progress(i + 1, len(estimators))
    num, den = loop.T
    inv = stable_inverse(num, den, n_ac=setup.n_ac, n_c=setup.n_c)
    zp = zpetc(num, den, n_ac=setup.n_ac, n_c=setup.n_c)
    filters: dict[str, Any] = {NO_FF: None, **results, ZPETC_NAME: zp, EXACT: inv}
    tracking: dict[str, dict[str, TrackingResult]] = {}
    for task in setup.tasks:
        r = task.reference(setup.dt)
        # Every run on the same axis (the longest window), so the norms compare like with like.
        pad = setup.n_ac
        tracking[task.name] = {
            name: _simulate_on_axis(loop, r, f, setup, pad) for name, f in filters.items()
        }
    dof = data.n_samples - setup.window.n_theta
    return Case2Study(
        setup=setup, seed=seed, loop=loop, estimates=results, inverse=inv, zpetc=zp,
        tracking=tracking, condition_number=cond, ls_noise_variance=float(data.rss_ls / dof),
    )


def _simulate_on_axis(loop: ClosedLoop, r: NDArray[np.float64], filt: Any, setup: Case2Setup,
                      pad: int) -> TrackingResult:
    """Simulate on ``t = -pad .. N-1+n_c+settle`` whatever the filter's own window."""
    n = r.size
    t = np.arange(-pad, n + setup.n_c + setup.settle, dtype=np.int64)
    if filt is None:
        values = np.zeros(t.size)
        values[(t >= 0) & (t < n)] = r
    else:
        values = apply_fir(filt, r).on(t)
    ff = FeedforwardSignal(t[: t.size - setup.settle], values[: t.size - setup.settle], n, pad, setup.n_c)
    return simulate(loop, r, feedforward=ff, settle=setup.settle)


# ------------------------------------------------------------ figures, files


def _styles(study: Case2Study) -> dict[str, dict[str, str]]:
    """Line colour and style of every filter, the same in Figures 6 and 7: no feedforward grey,
    the exact inverse black, the others :func:`ffid.plotting.estimator_style` in table order."""
    styles = {NO_FF: {"color": "0.55", "ls": "-"}, EXACT: {"color": "black", "ls": "--"}}
    others = [n for n in study.filters if n not in styles]
    styles.update({name: estimator_style(i) for i, name in enumerate(others)})
    return styles


def plot_case2_tracking(study: Case2Study, *, names: Sequence[str] | None = None) -> Figure:
    """Analogue of the paper's Fig. 6: reference and tracking error with each feedforward.

    One column per task; top: the reference; middle: ``e = r - y`` of every
    filter in `names` (``||e||_2`` in the legend); bottom: the same without
    least squares, whose error is an order of magnitude larger. "No
    feedforward" is left out by default (its error is larger still). The
    legend of each column is below it, where it covers no error trace.
    """
    names = [n for n in study.filters if n not in (NO_FF, EXACT)] if names is None else list(names)
    styles = _styles(study)
    fig = Figure(figsize=(11.0, 9.5), layout="constrained")
    axes = fig.subplots(3, len(study.tracking), sharex="col", squeeze=False)
    dt = study.setup.dt
    for j, (task, runs) in enumerate(study.tracking.items()):
        first = runs[next(iter(runs))]
        ax_r, ax_e, ax_z = axes[0, j], axes[1, j], axes[2, j]
        ax_r.plot(first.t * dt, first.r, color="black", lw=1.2, label="reference r")
        ax_r.set_title(task, fontsize=10)
        ax_r.set_ylabel("position [mm]")
        ax_r.legend(loc="upper right", fontsize=8)
        for name in names:
            res = runs[name]
            label = f"{name}: ||e||_2 = {res.norm2:.3g}"
            ax_e.plot(res.t * dt, res.e, lw=0.8, label=label, **styles[name])
            if name != LS:
                ax_z.plot(res.t * dt, res.e, lw=0.8, **styles[name])
        for ax in (ax_e, ax_z):
            ax.axhline(0.0, color="0.6", lw=0.4)
            ax.set_ylabel("tracking error e [mm]")
        ax_z.set_title("the same without LS", fontsize=9)
        ax_z.set_xlabel("time [s]")
        handles, labels = ax_e.get_legend_handles_labels()
        ax_z.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.3), borderaxespad=0.0,
                    fontsize=8)
        for ax in (ax_r, ax_e, ax_z):
            ax.grid(True, lw=0.3)
    fig.suptitle("Case II (printer stand-in): tracking with F(theta_hat) implemented, noise-free",
                 fontsize=10)
    return fig


def plot_case2_feedforward(study: Case2Study, *, task: str | None = None,
                           names: Sequence[str] | None = None, zoom: float = 0.03) -> Figure:
    """Analogue of the paper's Fig. 7: feedforward signals beside the ideal ``T^{-1} r``.

    Top: least squares (erratic) and the ideal on the extended axis (from
    ``-n_ac``, the pre-actuation window). Middle: the regularised estimates and
    the ideal. Bottom: the `zoom` seconds before the first move starts, where
    only the non-causal part of ``F`` acts: the feedforward is non-zero before
    the reference moves. The zoom's limits hold every trace drawn in it; the
    legends are right of the axes.
    """
    task = study.setup.estimation_task.name if task is None else task
    runs = study.tracking[task]
    names = [n for n in study.estimates] if names is None else list(names)
    t_task = {t.name: t for t in study.setup.tasks}[task]
    dt = study.setup.dt
    fig = Figure(figsize=(11.0, 8.0), layout="constrained")
    ax_ls, ax_rels, ax_zoom = fig.subplots(3, 1)
    ideal = runs[EXACT]
    start = t_task.motion_start
    styles = _styles(study)
    rels = [n for n in names if n != LS]
    for ax, group in ((ax_ls, [n for n in names if n == LS]), (ax_rels, rels), (ax_zoom, rels)):
        for name in group:
            res = runs[name]
            ax.plot(res.t * dt, res.r_ff, lw=0.9, label=name, **styles[name])
        ax.plot(ideal.t * dt, ideal.r_ff, color="black", lw=1.0, ls="--", label="ideal T^-1 r (truncated)")
        ax.axvline(start, color="0.5", lw=0.8, ls=":")
        ax.grid(True, lw=0.3)
        ax.set_ylabel("r_tilde [mm]")
        legend_outside(ax, fontsize=7)
    ax_ls.set_title(f"{task}: feedforward signals r_tilde = F(theta_hat) r "
                    f"(pre-actuation window from {-study.setup.n_ac * dt:g} s)", fontsize=10)
    lo, hi = start - zoom, start + 0.1 * zoom
    ax_zoom.set_xlim(lo, hi)
    traces = [(runs[n].t * dt, runs[n].r_ff) for n in rels] + [(ideal.t * dt, ideal.r_ff)]
    ax_zoom.set_ylim(*_limits(traces, lo - dt, hi + dt))  # one sample beyond: the segments that leave the axes
    ax_zoom.set_title(f"the {1e3 * zoom:g} ms before the motion starts at t = {start:g} s: "
                      "pre-actuation", fontsize=9)
    ax_zoom.set_xlabel("time [s]")
    return fig


def _limits(traces: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]], lo: float,
            hi: float) -> tuple[float, float]:
    """y limits that hold every trace's samples with ``lo <= x <= hi``, with a 5 % margin."""
    inside = [y[(x >= lo) & (x <= hi)] for x, y in traces]
    values = np.concatenate([v for v in inside if v.size] or [np.zeros(1)])
    bottom, top = float(values.min()), float(values.max())
    pad = 0.05 * (top - bottom) if top > bottom else max(abs(top), 1.0) * 0.05
    return bottom - pad, top + pad


def case2_markdown(study: Case2Study) -> str:
    """The Case II results table in Markdown."""
    s = study.setup
    tasks = list(study.tracking)
    lines = [
        "# Case II: feedforward for a printer-like system (paper section VI-B)",
        "",
        f"Printer stand-in (docs/printer.md): T of order {study.loop.order}, relative degree "
        f"{study.loop.relative_degree}, {int(np.sum(np.abs(study.loop.zeros) > 1))} zeros outside "
        f"the unit circle, Ts = {s.dt} s. Estimation data: {s.estimation_task.n_samples} samples, "
        f"y = T r, measured r with white noise of variance {s.noise_variance:g} "
        f"(seed {study.seed}: default_rng([seed, 0])); n_ac = {s.n_ac}, n_c = {s.n_c}.",
        "",
        f"cond(Phi) = {study.condition_number:.3g}; least squares by QR: residual variance "
        f"{study.ls_noise_variance:.4g} (true {s.noise_variance:g}).",
        "",
        "||e||_2 with e = r - y over the whole simulated axis (from -n_ac to N-1+n_c plus "
        f"{s.settle} settling samples), noise-free feedforward runs:",
        "",
        "| feedforward | " + " | ".join(tasks) + " | ratio to LS (" + tasks[0] + ") | ratio to LS (" + tasks[1] + ") |",
        "|---|" + "---:|" * (2 * len(tasks)),
    ]
    ls = {task: study.tracking[task][LS].norm2 if LS in study.tracking[task] else None for task in tasks}
    for name in study.filters:
        vals = [study.tracking[task][name].norm2 for task in tasks]
        ratios = [f"{v / ls[t]:.3g}" if ls[t] else "" for v, t in zip(vals, tasks)]
        lines.append(f"| {name} | " + " | ".join(f"{v:.4g}" for v in vals) + " | " + " | ".join(ratios) + " |")
    lines.append("")
    for name, res in study.estimates.items():
        if res.kernel is not None:
            lines.append(f"- {name}: kernel {kernel_text(res.kernel)}")
    lines.append("")
    return "\n".join(lines)


def write_case2(study: Case2Study, out: str | os.PathLike[str]) -> list[Path]:
    """Write the Figures 6 and 7 analogues and the results table.

    Returns the paths written in `out`, those of :data:`CASE2_FILES`:
    ``fig6_tracking.png``, ``fig7_feedforward.png``,
    ``fig7_feedforward_second_task.png``, ``results.md``, ``results.json``.
    Each is written atomically (:mod:`ffid.io.atomic`);
    :func:`ffid.io.atomic.check_output_path` on ``out / name`` tells
    beforehand whether they can be.
    """
    out = Path(out)
    tracking, feedforward, second, markdown, results = (out / name for name in CASE2_FILES)
    return [
        atomic_savefig(plot_case2_tracking(study), tracking),
        atomic_savefig(plot_case2_feedforward(study), feedforward),
        atomic_savefig(plot_case2_feedforward(study, task=study.setup.validation_task.name), second),
        atomic_write_text(markdown, case2_markdown(study)),
        atomic_write_json(results, study.to_dict()),
    ]
