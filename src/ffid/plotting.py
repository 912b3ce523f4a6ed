"""Figures: impulse responses with credible bands, Bode diagrams.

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
