"""Figures: impulse responses with credible bands, Bode diagrams, validation.

Compute and plot are separate: these functions take results that were already
computed and draw them. They use :class:`matplotlib.figure.Figure` directly
(no pyplot state, no display needed) and return the figure; pass ``ax`` to draw
into an existing axes.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ffid.estimation.results import FIRResult
from ffid.estimation.validation import Comparison, ResidualAnalysis
from ffid.frequency_band import FrequencyBand, frequency_band
from ffid.systems import dtft_matrix
from ffid.util.validation import ValidationError

__all__ = [
    "plot_impulse_response",
    "plot_bode",
    "plot_coefficients",
    "plot_std",
    "plot_bode_band",
    "plot_signals",
    "plot_feedforward",
    "plot_model_summary",
    "plot_compare",
    "plot_residual_analysis",
    "plot_tracking",
    "plot_impulse_grid",
    "plot_bode_grid",
    "COLOURS",
    "LINESTYLES",
    "estimator_style",
    "wrap_phase_around",
    "legend_outside",
]

#: Colours of the estimators, in order: the paper's LS red and ReLS blue first, then eight
#: more, all distinct from each other and from black (the truth) and grey (no feedforward).
COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown",
           "tab:pink", "tab:olive", "tab:cyan", "navy")

#: Line styles cycled with the colours, so that curves that coincide stay told apart.
LINESTYLES = ("-", "--", "-.", ":")


def estimator_style(i: int) -> dict[str, str]:
    """Colour and line style of the `i`-th estimator of a figure: ``{"color": ..., "ls": ...}``.

    The same index gives the same style in every figure, so an estimator listed in
    the same place looks the same in all of a study's figures. Estimators
    ``0..len(COLOURS) - 1`` have distinct colours (and neighbouring ones distinct
    line styles); beyond that the colours repeat with another line style.
    """
    i = int(i)
    return {"color": COLOURS[i % len(COLOURS)],
            "ls": LINESTYLES[(i + i // len(COLOURS)) % len(LINESTYLES)]}


def wrap_phase_around(phase: NDArray[np.float64], reference: NDArray[np.float64]) -> NDArray[np.float64]:
    """`phase` (degrees) shifted by whole turns into ``(reference - 180, reference + 180]``.

    The phase of a response is defined only modulo 360 degrees; unwrapping an
    estimate through a noisy band where its magnitude is tiny can add many turns
    that say nothing about the fit. Wrapping each estimate around the true phase
    keeps the comparison where it is meaningful: the difference to the truth.
    """
    phase = np.asarray(phase, dtype=float)
    reference = np.asarray(reference, dtype=float)
    return reference - np.mod(reference - phase + 180.0, 360.0) + 180.0


def legend_outside(ax: Axes, *, fontsize: float = 8, where: str = "right") -> None:
    """A legend outside the axes (``where="right"`` or ``"below"``), so that it covers no data.

    The figure should use the constrained layout (as every figure here does), which
    makes room for it.
    """
    if where == "right":
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=fontsize)
    elif where == "below":
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), borderaxespad=0.0, fontsize=fontsize,
                  ncols=1)
    else:
        raise ValueError(f"where must be 'right' or 'below'; got {where!r}")


def new_axes(ax: Axes | None, figsize: tuple[float, float] = (7.0, 3.5)) -> tuple[Figure, Axes]:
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
    fig, ax = new_axes(ax)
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
    styles: Mapping[str, Mapping[str, Any]] | None = None,
    unit: str = "Hz",
    phase_around: str | None = None,
    legend: str = "inside",
) -> Figure:
    """Magnitude (dB) and phase (deg) of several frequency responses on one grid.

    Parameters
    ----------
    freq : ndarray
    responses : mapping of str to ndarray
        Label to complex response on `freq`.
    axes : pair of Axes, optional
    colors : mapping of str to colour, optional
        Colours by label; the others take :func:`estimator_style` by position.
    styles : mapping of str to mapping, optional
        Line keywords by label (``{"color": ..., "ls": ...}``); over `colors`.
    unit : str
    phase_around : str, optional
        The label of a reference response (the truth). Its phase is unwrapped;
        every other phase is wrapped into the 360 degrees centred on it
        (:func:`wrap_phase_around`), so that an estimate's phase cannot run off
        by whole turns where its magnitude is too small to carry a phase. Without
        it every phase is unwrapped.
    legend : {"inside", "right"}
        Where the magnitude axes' legend goes: its best corner, or right of it.
    """
    if phase_around is not None and phase_around not in responses:
        raise ValueError(f"phase_around must be one of the labels {list(responses)}; got {phase_around!r}")
    if axes is None:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    else:
        ax_m, ax_p = axes
        fig = ax_m.figure  # type: ignore[assignment]
    reference = None if phase_around is None else np.degrees(np.unwrap(np.angle(responses[phase_around])))
    for i, (name, h) in enumerate(responses.items()):
        kw: dict[str, Any] = dict(estimator_style(i))
        if colors and name in colors:
            kw = {"color": colors[name], "ls": "-"}
        kw.update((styles or {}).get(name, {}))
        phase = np.degrees(np.unwrap(np.angle(h)))
        if reference is not None and name != phase_around:
            phase = wrap_phase_around(phase, reference)
        ax_m.semilogx(freq, 20 * np.log10(np.maximum(np.abs(h), 1e-300)), lw=1.0, label=name, **kw)
        ax_p.semilogx(freq, phase, lw=1.0, label=name, **kw)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel(f"frequency [{unit}]")
    if legend == "right":
        legend_outside(ax_m)
    else:
        ax_m.legend(fontsize=8)
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    return fig


# ------------------------------------------------------------------ generic figures
# These take plain arrays (so they also serve models read back from a model file,
# whose covariance may not be stored) and return the figure.


def _xaxis(lags_or_t: NDArray[np.float64], dt: float | None) -> tuple[NDArray[np.float64], str]:
    x = np.asarray(lags_or_t, dtype=float)
    return (x, "") if dt is None else (x * dt, " [s]")


def plot_coefficients(
    lags: NDArray[np.int64],
    coef: NDArray[np.float64],
    std: NDArray[np.float64] | None = None,
    *,
    ax: Axes | None = None,
    dt: float | None = None,
    band: float = 2.0,
    label: str = "estimate",
    color: str = "tab:blue",
) -> Figure:
    """Impulse response ``theta_k`` against lag (or time ``k * dt``) with a ``band``-sigma band.

    Like :func:`plot_impulse_response`, from arrays: `std` may be given
    without a covariance. The anti-causal lags ``k <= -1`` are shaded.
    """
    fig, ax = new_axes(ax)
    x, unit = _xaxis(lags, dt)
    if np.any(np.asarray(lags) < 0):
        ax.axvspan(x[0], (-1 if dt is None else -dt), color="0.93", lw=0, label="anti-causal (preview)")
    if band and std is not None:
        ax.fill_between(x, coef - band * std, coef + band * std, color=color, alpha=0.3, lw=0,
                        label=f"{band:g}-sigma band")
    ax.plot(x, coef, color=color, lw=1.0, label=label)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.axhline(0.0, color="0.6", lw=0.4)
    ax.set_xlabel(("lag k" if dt is None else "time k*dt") + unit)
    ax.set_ylabel("theta_k")
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_std(
    lags: NDArray[np.int64],
    std: NDArray[np.float64],
    *,
    ax: Axes | None = None,
    dt: float | None = None,
    color: str = "tab:blue",
) -> Figure:
    """Posterior standard deviation of each coefficient against lag (or time)."""
    fig, ax = new_axes(ax)
    x, unit = _xaxis(lags, dt)
    ax.plot(x, std, color=color, lw=1.0)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel(("lag k" if dt is None else "time k*dt") + unit)
    ax.set_ylabel("posterior std of theta_k")
    ax.set_ylim(bottom=0.0)
    return fig


def plot_bode_band(
    freq: NDArray[np.float64],
    h: NDArray[np.complex128] | FrequencyBand,
    *,
    mag_std: NDArray[np.float64] | None = None,
    phase_std: NDArray[np.float64] | None = None,
    band: float | None = None,
    axes: Sequence[Axes] | None = None,
    unit: str = "Hz",
    label: str = "F",
    color: str = "tab:blue",
) -> Figure:
    """Bode diagram of one response with its credible band on magnitude and phase.

    Parameters
    ----------
    freq : ndarray
        Abscissa, in `unit`.
    h : ndarray of complex or FrequencyBand
        The response, or the response with its band
        (:func:`ffid.frequency_band.frequency_band`, :meth:`FIRResult.frequency_band`):
        the exact range of ``|F|`` and ``arg F`` over the band's ellipse. Then
        `mag_std`, `phase_std` and `band` must not be given.
    mag_std, phase_std : ndarray, optional
        First-order standard deviations of ``|F|`` (linear units) and of the phase (rad),
        for a band ``|F| +- band * mag_std``, ``arg F +- band * phase_std`` (default
        ``band`` 2).

    Notes
    -----
    A lower magnitude edge of 0 (the band holds ``F = 0``) is drawn at the bottom of the
    magnitude axis, which is set a little below the lowest ``|F|`` of the estimate (at most
    40 dB below its lowest value where the phase is determined: a zero of the estimate does
    not stretch the axis). The
    phase band is drawn around the unwrapped phase of the estimate; where the phase is
    undetermined (the band holds ``F = 0``, or a first-order half-width of 180 degrees or
    more) it is hatched instead, and the phase axis is scaled to the frequencies where the
    phase is determined.
    """
    if axes is None:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    else:
        ax_m, ax_p = axes
        fig = ax_m.figure  # type: ignore[assignment]
    freq = np.asarray(freq, dtype=float)
    if isinstance(h, FrequencyBand):
        if mag_std is not None or phase_std is not None or band is not None:
            raise ValidationError("mag_std, phase_std and band must not be given with a FrequencyBand h; "
                                  "the band carries its own")
        region = (h.mag_lower, h.mag_upper, h.phase_lower, h.phase_upper, h.phase_undetermined, h.band)
        h = h.response
    else:
        region = _first_order_region(np.asarray(h), mag_std, phase_std, 2.0 if band is None else band)
    if np.shape(h) != freq.shape:
        raise ValidationError(f"h must have one value per frequency ({freq.size}); got shape {np.shape(h)}")
    mag = np.abs(h)
    tiny = 1e-300
    mag_db = 20 * np.log10(np.maximum(mag, tiny))
    phase = np.degrees(np.unwrap(np.angle(h)))
    ax_m.semilogx(freq, mag_db, color=color, lw=1.0, label=label)
    ax_p.semilogx(freq, phase, color=color, lw=1.0)
    if region is not None:
        _draw_band(ax_m, ax_p, freq, mag_db, phase, *region, color=color)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel(f"frequency [{unit}]")
    ax_m.legend(fontsize=8)
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    return fig


def _first_order_region(
    h: NDArray[np.complex128], mag_std: NDArray[np.float64] | None, phase_std: NDArray[np.float64] | None,
    band: float,
) -> tuple[NDArray[np.float64], ...] | None:
    """The first-order band as magnitude and phase edges (phase half-widths capped at 180 deg)."""
    if not band or mag_std is None or phase_std is None:
        return None
    mag = np.abs(h)
    phase = np.unwrap(np.angle(h))
    half = band * np.asarray(phase_std, dtype=float)
    undetermined = half >= np.pi
    half = np.minimum(half, np.pi)
    return (np.maximum(mag - band * np.asarray(mag_std), 0.0), mag + band * np.asarray(mag_std),
            phase - half, phase + half, undetermined, band)


def _draw_band(ax_m: Axes, ax_p: Axes, freq: NDArray[np.float64], mag_db: NDArray[np.float64],
               phase_deg: NDArray[np.float64], mag_lo: NDArray[np.float64], mag_hi: NDArray[np.float64],
               ph_lo: NDArray[np.float64], ph_hi: NDArray[np.float64], undetermined: NDArray[np.bool_],
               band: float, *, color: str) -> None:
    """Shade a magnitude band (0 at the axis floor) and a phase band (hatched where undetermined)."""
    known = ~np.asarray(undetermined, dtype=bool)
    hi_db = 20 * np.log10(np.maximum(mag_hi, 1e-300))
    top = hi_db.max()
    # the visible range: down to the lowest |F| of the estimate, but at most 40 dB below its lowest
    # value where the phase is determined (elsewhere |F| may dip to any depth; the band's edge is 0)
    finite = mag_db[np.isfinite(mag_db) & (mag_db > -6000.0)]
    low = finite.min() if finite.size else top - 40.0
    if known.any():
        low = max(low, mag_db[known].min() - 40.0)
    floor = low - max(6.0, 0.1 * (top - low))
    with np.errstate(divide="ignore"):
        lo_db = np.maximum(20 * np.log10(mag_lo), floor)
    reaches_zero = bool(np.any(mag_lo <= 0))
    ax_m.fill_between(freq, lo_db, hi_db, color=color, alpha=0.3, lw=0,
                      label=f"{band:g}-sigma band" + (" (floor: holds |F| = 0)" if reaches_zero else ""))
    ax_m.set_ylim(floor, top + max(3.0, 0.05 * (top - floor)))
    ph_lo_deg, ph_hi_deg = np.degrees(ph_lo), np.degrees(ph_hi)
    ax_p.fill_between(freq, ph_lo_deg, ph_hi_deg, where=known, color=color, alpha=0.3, lw=0)
    if not known.all():
        edges = _cell_edges(freq)
        gaps = np.flatnonzero(np.diff(np.concatenate([[0], (~known).astype(int), [0]])))
        for i, (start, stop) in enumerate(zip(gaps[::2], gaps[1::2])):
            ax_p.axvspan(edges[start], edges[stop], facecolor="none", edgecolor=color, alpha=0.4, hatch="///",
                         lw=0, label="phase undetermined (band holds F = 0)" if i == 0 else None)
        ax_p.legend(fontsize=8)
    # scale the phase axis to the runs of at least two determined frequencies (a lone point, such as a
    # real response at w = pi after an undetermined stretch, would stretch it by the unwrapping alone)
    runs = np.flatnonzero(np.diff(np.concatenate([[0], known.astype(int), [0]])))
    scale = np.zeros_like(known)
    for start, stop in zip(runs[::2], runs[1::2]):
        scale[start:stop] = stop - start >= 2
    if not scale.any():
        scale = known
    if scale.any():
        lo = min(ph_lo_deg[scale].min(), phase_deg[scale].min())
        hi = max(ph_hi_deg[scale].max(), phase_deg[scale].max())
        pad = max(5.0, 0.05 * (hi - lo))
        ax_p.set_ylim(lo - pad, hi + pad)


def _cell_edges(freq: NDArray[np.float64]) -> NDArray[np.float64]:
    """Boundaries between neighbouring frequencies (geometric means on a positive axis), one more than `freq`."""
    if freq.size == 1:
        return np.array([freq[0], freq[0]])
    positive = bool(np.all(freq > 0))
    x = np.log(freq) if positive else freq
    mid = (x[1:] + x[:-1]) / 2
    edges = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])
    return np.exp(edges) if positive else edges


def plot_signals(
    t: NDArray[np.float64],
    signals: Mapping[str, NDArray[np.float64]],
    *,
    ax: Axes | None = None,
    xlabel: str = "sample t",
    ylabel: str = "",
    title: str | None = None,
) -> Figure:
    """Several signals on one time axis."""
    fig, ax = new_axes(ax)
    for i, (name, x) in enumerate(signals.items()):
        ax.plot(t, x, color=COLOURS[i % len(COLOURS)] if i else "black", lw=0.8, label=name)
    ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_feedforward(
    t: NDArray[np.int64],
    ff: NDArray[np.float64],
    *,
    reference: NDArray[np.float64] | None = None,
    ax: Axes | None = None,
    dt: float | None = None,
    std: NDArray[np.float64] | None = None,
    band: float = 2.0,
) -> Figure:
    """A feedforward signal on its extended time axis; the pre-actuation (``t < 0``) is shaded.

    `reference`, drawn on ``t = 0..N-1`` if given, is the signal the
    feedforward was computed from. With `std` (``FeedforwardSignal.std``), the
    band ``ff -/+ band * std`` is drawn.
    """
    fig, ax = new_axes(ax)
    x, unit = _xaxis(t, dt)
    if t[0] < 0:
        ax.axvspan(x[0], 0.0, color="0.9", lw=0, label="pre-actuation (t < 0)")
    if band and std is not None:
        ax.fill_between(x, ff - band * std, ff + band * std, color="tab:blue", alpha=0.3, lw=0,
                        label=f"{band:g}-sigma band")
    ax.plot(x, ff, color="tab:blue", lw=0.9, label="feedforward F(q) r")
    if reference is not None:
        xr, _ = _xaxis(np.arange(len(reference)), dt)
        ax.plot(xr, reference, color="black", lw=0.7, alpha=0.6, label="reference r")
    ax.set_xlabel(("sample t" if dt is None else "time") + unit)
    ax.set_ylabel("feedforward F(q) r, reference r")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_model_summary(
    lags: NDArray[np.int64],
    coef: NDArray[np.float64],
    std: NDArray[np.float64] | None,
    freq: NDArray[np.float64],
    h: NDArray[np.complex128] | FrequencyBand,
    *,
    mag_std: NDArray[np.float64] | None = None,
    phase_std: NDArray[np.float64] | None = None,
    dt: float | None = None,
    unit: str = "Hz",
    title: str | None = None,
) -> Figure:
    """Impulse response with its band above a Bode diagram with its band (one figure).

    `h` is the response or a :class:`~ffid.frequency_band.FrequencyBand` (see
    :func:`plot_bode_band`).
    """
    fig = Figure(figsize=(7.5, 8.0), layout="constrained")
    ax_i, ax_m, ax_p = fig.subplots(3, 1, height_ratios=[1.2, 1, 1])
    plot_coefficients(lags, coef, std, ax=ax_i, dt=dt)
    ax_p.sharex(ax_m)
    plot_bode_band(freq, h, mag_std=mag_std, phase_std=phase_std, axes=(ax_m, ax_p), unit=unit)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_compare(
    comparison: Comparison,
    *,
    record: int = 0,
    dt: float | None = None,
    ax: Axes | None = None,
    max_models: int = 6,
) -> Figure:
    """Measured output and each model's prediction on one record (MATLAB's ``compare``).

    Parameters
    ----------
    comparison : Comparison
        From :func:`ffid.compare`; the models are drawn best first, each labelled with
        its fit in percent on all the records compared.
    record : int
        Which record to draw (default the first).
    dt : float, optional
        Sampling time; the axis is then time in s.
    ax : Axes, optional
    max_models : int
        Draw at most this many models (the best ones).
    """
    if not (isinstance(record, (int, np.integer)) and 0 <= record < len(comparison.y)):
        raise ValueError(f"record must be an integer in 0..{len(comparison.y) - 1}; got {record!r}")
    fig, ax = new_axes(ax, figsize=(8.0, 3.5))
    x, unit = _xaxis(comparison.times[record], dt)
    ax.plot(x, comparison.y[record], color="black", lw=0.9, label="measured y")
    for i, row in enumerate(comparison.rows[:max_models]):
        pred = comparison.predictions[row.name][record]
        x_i, _ = _xaxis(comparison.prediction_times[row.name][record], dt)  # its edge convention's rows
        fit = "n/a" if row.score.fit_percent is None else f"{row.score.fit_percent:.1f} %"
        ax.plot(x_i, pred, color=COLOURS[i % len(COLOURS)], lw=0.8, alpha=0.85, label=f"{row.name}: fit {fit}")
    ax.set_xlabel(("sample t" if dt is None else "time") + unit)
    ax.set_ylabel("y")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_residual_analysis(analysis: ResidualAnalysis, *, title: str | None = None) -> Figure:
    """Two panels (MATLAB's ``resid``): the residuals' autocorrelation at lags ``0..M`` and their
    cross-correlation with the input at ``-M..M``, each with the confidence bound
    ``+-analysis.bound`` shaded; the titles give the tests' p-values."""
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax_a, ax_c = fig.subplots(2, 1)
    pct = f"{100 * (1 - analysis.level):g} %"
    for ax, lags, r in ((ax_a, analysis.lags, analysis.autocorrelation),
                        (ax_c, analysis.cross_lags, analysis.cross_correlation)):
        ax.axhspan(-analysis.bound, analysis.bound, color="tab:blue", alpha=0.15, lw=0, label=f"{pct} bound")
        ax.vlines(lags, 0.0, r, color="black", lw=1.0)
        ax.plot(lags, r, "o", color="black", ms=3)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=8)
    ax_a.set_xlabel("lag k")
    ax_a.set_ylabel("r_ee(k)")
    ax_a.set_title(f"autocorrelation of the residuals: Ljung-Box p = {analysis.ljung_box_p:.3g} "
                   f"({'white' if analysis.white else 'not white'})", fontsize=9)
    ax_c.set_xlabel("lag k (e(t) with u(t - k))")
    ax_c.set_ylabel("r_eu(k)")
    ax_c.set_title(f"cross-correlation with the input: p = {analysis.independence_p:.3g} "
                   f"({'independent' if analysis.independent else 'not independent'})", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_tracking(result: Any, *, dt: float | None = None, title: str | None = None) -> Figure:
    """A closed-loop run (``TrackingResult.plot()``): reference and output above, the error below.

    `result` is a :class:`ffid.feedforward.TrackingResult`; the samples before the
    reference starts (``t < 0``, pre-actuation) are shaded.
    """
    fig = Figure(figsize=(8.0, 5.0), layout="constrained")
    ax_y, ax_e = fig.subplots(2, 1, sharex=True)
    x, unit = _xaxis(result.t, dt)
    for ax in (ax_y, ax_e):
        if result.t[0] < 0:
            ax.axvspan(x[0], 0.0, color="0.93", lw=0, label="pre-actuation (t < 0)" if ax is ax_y else None)
        ax.grid(True, lw=0.3)
    ax_y.plot(x, result.r, color="black", lw=1.0, label="reference r")
    ax_y.plot(x, result.y, lw=0.9, label="output y", **estimator_style(1))
    ax_y.plot(x, result.r_ff, lw=0.8, alpha=0.8, label="feedforward r_tilde", **estimator_style(2))
    ax_e.plot(x, result.e, color="tab:red", lw=0.9, label=f"e = r - y: ||e||_2 = {result.norm2:.3g}")
    ax_e.axhline(0.0, color="0.6", lw=0.4)
    ax_y.set_ylabel("r, y, r_tilde")
    ax_e.set_ylabel("tracking error e")
    ax_e.set_xlabel(("sample t" if dt is None else "time") + unit)
    legend_outside(ax_y)
    legend_outside(ax_e)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ------------------------------------------------------------ several axes


def _grid_labels(result: Any, inputs: Sequence[str] | None, outputs: Sequence[str] | None
                 ) -> tuple[list[str], list[str]]:
    p, m = np.shape(result.coef)[:2]
    ins = [f"u{j}" for j in range(m)] if inputs is None else [str(n) for n in inputs]
    outs = [f"y{i}" for i in range(p)] if outputs is None else [str(n) for n in outputs]
    if len(ins) != m or len(outs) != p:
        raise ValidationError(f"inputs and outputs must name the {m} inputs and {p} outputs; got {len(ins)} and "
                              f"{len(outs)} names")
    return ins, outs


def _grid(p: int, m: int, *, width: float = 3.2, height: float = 2.2) -> tuple[Figure, NDArray[Any]]:
    fig = Figure(figsize=(0.6 + width * m, 0.5 + height * p), layout="constrained")
    axes = np.asarray(fig.subplots(p, m, squeeze=False, sharex=True))
    return fig, axes


def _label_grid(fig: Figure, axes: NDArray[Any], ins: Sequence[str], outs: Sequence[str], xlabel: str, ylabel: str,
                title: str | None, legend: str) -> Figure:
    """Titles ``input -> output`` on every cell, axis labels on the outer cells, one legend."""
    p, m = axes.shape
    for i in range(p):
        for j in range(m):
            axes[i, j].set_title(f"{ins[j]} -> {outs[i]}", fontsize=9)
        axes[i, 0].set_ylabel(ylabel)
    for j in range(m):
        axes[p - 1, j].set_xlabel(xlabel)
    axes[0, 0].legend(loc=legend, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_impulse_grid(
    result: Any,
    *,
    std: NDArray[np.float64] | None = None,
    dt: float | None = None,
    band: float = 2.0,
    truth: NDArray[np.float64] | None = None,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """The ``p x m`` grid of impulse responses of a MIMO model, each with its ``band``-sigma band.

    Parameters
    ----------
    result : MIMOResult
        Or anything with ``lags`` and ``coef`` of shape (p, m, n_theta) (a model read from a file).
    std : ndarray, shape (p, m, n_theta), optional
        Standard deviations of the coefficients (default ``result.std``; none: no bands).
    dt : float, optional
        Sampling time; the axes are then time ``k * dt`` in s.
    band : float
        Width of the bands in standard deviations (0: none).
    truth : ndarray, shape (p, m, n_theta), optional
        True coefficients, drawn in black.
    inputs, outputs : sequence of str, optional
        Names of the inputs (columns) and outputs (rows) of the grid.
    title : str, optional

    Returns
    -------
    Figure
        Row ``i``, column ``j``: ``F_ij``, the filter from input ``j`` to output ``i``.
    """
    coef = np.asarray(result.coef, dtype=float)
    if coef.ndim != 3:
        raise ValidationError(f"result.coef must have shape (p, m, n_theta); got {coef.shape}")
    std = getattr(result, "std", None) if std is None else np.asarray(std, dtype=float)
    if std is not None and np.shape(std) != coef.shape:
        raise ValidationError(f"std must have the shape of result.coef {coef.shape}; got {np.shape(std)}")
    if truth is not None and np.shape(truth) != coef.shape:
        raise ValidationError(f"truth must have the shape of result.coef {coef.shape}; got {np.shape(truth)}")
    ins, outs = _grid_labels(result, inputs, outputs)
    p, m, _ = coef.shape
    fig, axes = _grid(p, m)
    x = np.asarray(result.lags) * (1.0 if dt is None else dt)
    for i in range(p):
        for j in range(m):
            ax = axes[i, j]
            if band and std is not None:
                ax.fill_between(x, coef[i, j] - band * std[i, j], coef[i, j] + band * std[i, j],
                                color="tab:blue", alpha=0.25, lw=0, label=f"{band:g}-sigma band")
            ax.plot(x, coef[i, j], color="tab:blue", lw=1.0, label="estimate")
            if truth is not None:
                ax.plot(x, truth[i, j], color="black", lw=1.0, label="true")
            ax.axvline(0.0, color="0.6", lw=0.6)
    return _label_grid(fig, axes, ins, outs, "lag k" if dt is None else "time [s]", "theta_k", title, "upper right")


def plot_bode_grid(
    result: Any,
    w: NDArray[np.float64],
    *,
    dt: float | None = None,
    band: float = 2.0,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """The ``p x m`` grid of Bode magnitudes ``|F_ij(e^{iw})|`` in dB, with ``band``-sigma bands
    where ``result.cov`` is known (:func:`ffid.frequency_band.frequency_band` on each entry's
    block of the covariance).

    Parameters
    ----------
    result : MIMOResult
        Or anything with ``lags``, ``coef`` (p, m, n_theta) and ``cov`` (p, m n, m n) or None.
    w : ndarray
        Frequencies in rad/sample (the axis is in Hz with `dt`).
    dt : float, optional
    band : float
        Half-width of the bands in standard deviations (0: none).
    inputs, outputs : sequence of str, optional
    title : str, optional
    """
    coef = np.asarray(result.coef, dtype=float)
    if coef.ndim != 3:
        raise ValidationError(f"result.coef must have shape (p, m, n_theta); got {coef.shape}")
    w = np.asarray(w, dtype=float)
    ins, outs = _grid_labels(result, inputs, outputs)
    p, m, n = coef.shape
    cov = getattr(result, "cov", None)
    fig, axes = _grid(p, m)
    freq = w if dt is None else w / (2 * np.pi * dt)
    floor = np.finfo(float).tiny
    for i in range(p):
        for j in range(m):
            ax = axes[i, j]
            if band and cov is not None:
                block = np.asarray(cov[i])[j * n:(j + 1) * n, j * n:(j + 1) * n]
                fb = frequency_band(result.lags, coef[i, j], block, w, band=band)
                h = fb.response
                ax.fill_between(freq, 20 * np.log10(np.maximum(fb.mag_lower, floor)),
                                20 * np.log10(np.maximum(fb.mag_upper, floor)),
                                color="tab:blue", alpha=0.25, lw=0, label=f"{band:g}-sigma band")
            else:
                h = dtft_matrix(np.asarray(result.lags, dtype=float), w) @ coef[i, j]
            ax.semilogx(freq, 20 * np.log10(np.maximum(np.abs(h), floor)), color="tab:blue", lw=1.0,
                        label="estimate")
    xlabel = "frequency [rad/sample]" if dt is None else "frequency [Hz]"
    return _label_grid(fig, axes, ins, outs, xlabel, "magnitude [dB]", title, "lower left")
