"""Figures: impulse responses with credible bands, Bode diagrams, case-study panels.

Compute and plot are separate: these functions take results that were already
computed and draw them. They use :class:`matplotlib.figure.Figure` directly
(no pyplot state, no display needed) and return the figure; pass ``ax`` to draw
into an existing axes.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ffid.estimation import FIRResult

__all__ = [
    "plot_impulse_response",
    "plot_bode",
    "plot_case1_impulse",
    "plot_case1_bode",
    "plot_case1_fit",
]

#: Colours of the paper's figures: truth black, LS red, ReLS blue; more estimators after.
COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown")


def _axes(ax: Axes | None, figsize: tuple[float, float] = (7.0, 3.5)) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def plot_impulse_response(
    result: FIRResult,
    *,
    ax: Axes | None = None,
    dt: float | None = None,
    truth: NDArray[np.float64] | None = None,
    band: float = 2.0,
    label: str = "estimate",
    color: str = "tab:blue",
) -> Figure:
    """Estimated coefficients against lag (or time), with a ``band``-sigma credible band.

    Parameters
    ----------
    result : FIRResult
    ax : Axes, optional
    dt : float, optional
        Sampling time; the axis is then time ``k * dt`` in s.
    truth : ndarray, optional
        True response on the same lags, drawn in black.
    band : float
        Width of the band in posterior standard deviations (0: none).
    """
    fig, ax = _axes(ax)
    x = result.lags * (1.0 if dt is None else dt)
    if band and result.std is not None:
        ax.fill_between(x, result.coef - band * result.std, result.coef + band * result.std,
                        color=color, alpha=0.25, lw=0, label=f"{band:g}-sigma band")
    ax.plot(x, result.coef, color=color, lw=1.0, label=label)
    if truth is not None:
        ax.plot(x, truth, color="black", lw=1.2, label="true")
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("lag k" if dt is None else "time [s]")
    ax.set_ylabel("theta_k")
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_bode(
    freq: NDArray[np.float64],
    responses: Mapping[str, NDArray[np.complex128]],
    *,
    axes: Sequence[Axes] | None = None,
    colors: Mapping[str, str] | None = None,
    unit: str = "Hz",
) -> Figure:
    """Magnitude (dB) and phase (deg) of several frequency responses on one grid."""
    if axes is None:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    else:
        ax_m, ax_p = axes
        fig = ax_m.figure  # type: ignore[assignment]
    for i, (name, h) in enumerate(responses.items()):
        c = (colors or {}).get(name, COLOURS[i % len(COLOURS)])
        ax_m.semilogx(freq, 20 * np.log10(np.maximum(np.abs(h), 1e-300)), color=c, lw=1.0, label=name)
        ax_p.semilogx(freq, np.degrees(np.unwrap(np.angle(h))), color=c, lw=1.0, label=name)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel(f"frequency [{unit}]")
    ax_m.legend(fontsize=8)
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    return fig


def plot_case1_impulse(study) -> Figure:  # noqa: ANN001 - Case1Study, imported lazily
    """Analogue of the paper's Fig. 4: estimates of every kept run against the truth."""
    names = list(study.examples)
    fig = Figure(figsize=(8.0, 2.6 * len(names)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True, sharey=True))
    dt = study.setup.dt
    lags = study.setup.window.lags
    for i, (ax, name) in enumerate(zip(axes, names)):
        c = COLOURS[i % len(COLOURS)]
        for j, res in enumerate(study.examples[name]):
            ax.plot(lags * dt, res.coef, color=c, lw=0.6, alpha=0.5, label=name if j == 0 else None)
        ax.plot(lags * dt, study.theta0, color="black", lw=1.3, label="true T^-1")
        med = float(np.median(study.fit[name]))
        ax.set_title(f"{name}: median fit {med:.1f} % over {study.runs} runs", fontsize=9)
        ax.axvline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel("theta_k")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time k*Ts [s]  (negative: anti-causal)")
    return fig


def plot_case1_bode(study, true_response) -> Figure:  # noqa: ANN001
    """Analogue of the paper's Fig. 5: ``T^{-1}`` and the first run's estimates."""
    fs = 1.0 / study.setup.dt
    freq = np.logspace(-2, np.log10(fs / 2), 600)
    w = 2 * np.pi * freq / fs
    responses = {"true T^-1": true_response(w)}
    colors = {"true T^-1": "black"}
    for i, (name, res) in enumerate(study.examples.items()):
        responses[name] = res[0].frequency_response(w)
        colors[name] = COLOURS[i % len(COLOURS)]
    fig = plot_bode(freq, responses, colors=colors)
    fig.suptitle("Case I: frequency response of the first Monte Carlo run", fontsize=10)
    return fig


def plot_case1_fit(study) -> Figure:  # noqa: ANN001
    """Box plot of fit% per estimator over the Monte Carlo runs."""
    fig, ax = _axes(None, (7.0, 3.2))
    names = list(study.fit)
    ax.boxplot([study.fit[n] for n in names], tick_labels=names, vert=True)
    ax.set_ylabel("fit [%]")
    ax.set_title(f"Case I: fit over {study.runs} runs (seed {study.seed})", fontsize=10)
    ax.grid(True, axis="y", lw=0.3)
    return fig
