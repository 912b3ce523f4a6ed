"""Summaries and self-contained HTML reports of an estimated model.

* :func:`anticausal_share`, :func:`frequency_response_band` and
  :func:`model_summary` compute what ``ffid show`` prints;
* :func:`html_page` assembles one HTML page from :class:`Section` objects with
  figures embedded as base64 PNG (no external files, scripts or styles);
* :func:`fit_report` is the page of ``ffid report``: the data, the fitted
  model, its uncertainty, a residual analysis (and, with held-out data, the
  validation scores), its frequency response and the feedforward it gives on
  the data's reference;
* :func:`mimo_summary` and :func:`mimo_report` are the same for a model of several
  inputs and outputs (:class:`~ffid.estimation.mimo.MIMOResult`): a table per output
  row and the ``p x m`` grids of impulse responses and Bode magnitudes.

Compute and draw stay separate: the figures come from :mod:`ffid.plotting`.
"""

from __future__ import annotations

import base64
import html
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid._version import __version__
from ffid.estimation.results import FIRResult
from ffid.estimation.validation import compare
from ffid.frequency_band import frequency_band
from ffid.io.atomic import atomic_write_text
from ffid.kernels.text import kernel_text
from ffid.regression.window import row_times
from ffid.util.validation import ValidationError
from ffid.signals import apply_fir, fit_percent
from ffid.systems import dtft_matrix

__all__ = [
    "anticausal_share",
    "frequency_grid",
    "frequency_response_band",
    "calibration_text",
    "BAND_TEXT",
    "model_summary",
    "summary_figure",
    "fit_percent",
    "figure_png",
    "Section",
    "html_page",
    "fit_report",
    "write_report",
    "mimo_summary",
    "mimo_figures",
    "mimo_report",
]


# ------------------------------------------------------------------ numbers


def anticausal_share(lags: ArrayLike, coef: ArrayLike) -> float | None:
    """Energy of the response at lags ``k <= -1`` over its total energy.

    ``sum_{k<0} theta_k^2 / sum_k theta_k^2``; None for an all-zero response.
    """
    lags = np.asarray(lags)
    coef = np.asarray(coef, dtype=float)
    total = float(coef @ coef)
    if total == 0.0:
        return None
    pre = coef[lags <= -1]
    return float(pre @ pre) / total


def frequency_grid(n: int = 400, *, low: float = 1e-3) -> NDArray[np.float64]:
    """Logarithmic grid of ``n`` frequencies from ``low * pi`` to ``pi`` rad/sample."""
    return np.pi * np.logspace(np.log10(low), 0.0, n)


def frequency_response_band(
    lags: ArrayLike,
    coef: ArrayLike,
    cov: ArrayLike | None,
    w: ArrayLike,
) -> tuple[NDArray[np.complex128], NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """``F(e^{iw})`` and the posterior standard deviations of its magnitude and phase.

    Parameters
    ----------
    lags, coef : array_like
        The FIR model (lag order, docs/conventions.md).
    cov : array_like or None
        Posterior covariance of the coefficients; None gives no band.
    w : array_like
        Frequencies in rad/sample.

    Returns
    -------
    h : ndarray of complex
    mag_std, phase_std : ndarray or None
        First-order (delta-method) standard deviations of ``|F|`` and of
        ``arg F`` (rad): with ``a_k = e^{-iwk}``,
        ``d|F|/dtheta = Re(conj(F) a) / |F|`` and
        ``d arg F / dtheta = Im(conj(F) a) / |F|^2`` (infinite where ``F = 0``).

    See Also
    --------
    ffid.frequency_band.frequency_band : the exact band over the credible ellipse of ``F``,
        which stays meaningful where ``|F|`` is small (what the report draws).
    """
    if cov is None:
        return dtft_matrix(np.asarray(lags, dtype=float), w) @ np.asarray(coef, dtype=float), None, None
    fb = frequency_band(lags, coef, cov, w)
    return fb.response, fb.mag_std, fb.phase_std


def model_summary(
    result: FIRResult,
    *,
    std: NDArray[np.float64] | None = None,
    dt: float | None = None,
) -> dict[str, Any]:
    """JSON-ready summary of a model: window, kernel, noise, likelihood, shares, gains.

    `std` overrides ``result.std`` (a model read from a file without its covariance).
    """
    std = result.std if std is None else std
    coef = result.coef
    peak = int(np.argmax(np.abs(coef)))
    dc = complex(np.sum(coef))
    out: dict[str, Any] = {
        "n_ac": result.n_ac,
        "n_c": result.n_c,
        "n_theta": int(coef.size),
        "dt": dt,
        "estimator": result.estimator,
        "kernel": kernel_text(result.kernel),
        "noise_variance": result.noise_variance,
        "noise_variance_method": result.noise_variance_method,
        "log_marginal_likelihood": result.log_marginal_likelihood,
        "n_samples": result.n_samples,
        "n_records": result.n_records,
        "edges": result.edges,
        "period": result.period,
        "n_periods": result.n_periods,
        "anticausal_share": anticausal_share(result.lags, coef),
        "peak": {"lag": int(result.lags[peak]), "coef": float(coef[peak]),
                 "std": None if std is None else float(std[peak])},
        "dc_gain": dc.real,
        "dc_gain_std": None if result.cov is None else float(np.sqrt(max(np.sum(result.cov), 0.0))),
        "max_std": None if std is None else float(np.max(std)),
        "tuning": None,
    }
    if result.tuning is not None:
        out["tuning"] = result.tuning.to_dict(brief=True)
    search = result.pole_search
    out["pole_search"] = None if search is None else {**search.to_dict(brief=True), "text": str(search)}
    if result.selection is not None:
        out["selection"] = {**result.selection.to_dict(), "text": str(result.selection)}
    return out


# ------------------------------------------------------------------- pages


def summary_figure(result: Any, *, std: NDArray[np.float64] | None = None, dt: float | None = None,
                   title: str | None = None) -> Any:
    """The impulse response with its 2-sigma band over the Bode diagram with its band.

    The figure of ``FIRResult.plot()`` and ``ffid fit --plot``
    (:func:`ffid.plotting.plot_model_summary` on :func:`frequency_grid`, the frequency
    band by :func:`ffid.frequency_band.frequency_band` at the same 2 sigma). `result` has
    ``lags``, ``coef`` and ``cov`` (an :class:`~ffid.estimation.FIRResult` or a model read
    back from a file); `std` defaults to ``result.std``. With `dt` (s) the axes are in time
    and Hz.
    """
    from ffid.plotting import plot_model_summary

    std = getattr(result, "std", None) if std is None else std
    w = frequency_grid()
    h = (dtft_matrix(np.asarray(result.lags, dtype=float), w) @ np.asarray(result.coef, dtype=float)
         if result.cov is None else frequency_band(result.lags, result.coef, result.cov, w, band=2.0))
    freq, unit = (w, "rad/sample") if dt is None else (w / (2 * np.pi * dt), "Hz")
    return plot_model_summary(result.lags, result.coef, std, freq, h, dt=dt, unit=unit, title=title)


def figure_png(fig: Any, *, dpi: int = 100) -> bytes:
    """Render a matplotlib figure to PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


@dataclass(frozen=True)
class Section:
    """One section of a report page.

    Attributes
    ----------
    heading : str
    paragraphs : sequence of str
        Plain text (escaped).
    table : sequence of (str, str), optional
        Rows of a two-column key/value table (escaped).
    figures : sequence of (caption, png bytes)
    preformatted : str, optional
        Shown verbatim in a monospace block (escaped).
    grid : sequence of sequence of str, optional
        A table with a header: the first row gives the column names (escaped).
    """

    heading: str
    paragraphs: Sequence[str] = ()
    table: Sequence[tuple[str, str]] = ()
    figures: Sequence[tuple[str, bytes]] = field(default=(), repr=False)
    preformatted: str | None = None
    grid: Sequence[Sequence[str]] = ()


_CSS = """
body { font-family: sans-serif; max-width: 1000px; margin: 1.5em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .5em 0; } td, th { border: 1px solid #ddd; padding: .25em .6em; text-align: left; vertical-align: top; }
td:first-child { color: #555; white-space: nowrap; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #555; } pre { background: #f6f6f6; padding: .6em; overflow-x: auto; }
.meta { color: #666; font-size: .9em; }
"""


def html_page(title: str, sections: Iterable[Section], *, subtitle: str | None = None) -> str:
    """One self-contained HTML page: inline style, figures as ``data:`` PNG URIs, no scripts."""
    esc = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{esc(title)}</h1>",
        f'<p class="meta">{esc(subtitle or f"written by ffid {__version__}")}</p>',
    ]
    n_fig = 0
    for sec in sections:
        parts.append(f"<section><h2>{esc(sec.heading)}</h2>")
        parts.extend(f"<p>{esc(p)}</p>" for p in sec.paragraphs)
        if sec.table:
            parts.append("<table>")
            parts.extend(f"<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>" for k, v in sec.table)
            parts.append("</table>")
        if sec.grid:
            head, *body = sec.grid
            parts.append('<table class="grid">')
            parts.append("<tr>" + "".join(f"<th>{esc(v)}</th>" for v in head) + "</tr>")
            parts.extend("<tr>" + "".join(f"<td>{esc(v)}</td>" for v in row) + "</tr>" for row in body)
            parts.append("</table>")
        if sec.preformatted:
            parts.append(f"<pre>{esc(sec.preformatted)}</pre>")
        for caption, png in sec.figures:
            n_fig += 1
            parts.append(
                f'<figure><img id="fig{n_fig}" alt="{esc(caption)}" src="{_data_uri(png)}">'
                f"<figcaption>Figure {n_fig}. {esc(caption)}</figcaption></figure>"
            )
        parts.append("</section>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def _fmt(x: float | None, spec: str = ".6g") -> str:
    return "n/a" if x is None else format(x, spec)


def fit_report(
    result: FIRResult,
    *,
    u: Sequence[ArrayLike],
    y: Sequence[ArrayLike],
    reference: ArrayLike,
    dt: float | None = None,
    sources: Sequence[str] = (),
    columns: tuple[str, str] = ("u", "y"),
    reference_label: str = "reference",
    command: str | None = None,
    band: float = 2.0,
    validation: tuple[Sequence[ArrayLike], Sequence[ArrayLike], Sequence[str]] | None = None,
    max_lag: int = 25,
) -> str:
    """The HTML page of ``ffid report``.

    Parameters
    ----------
    result : FIRResult
        The model fitted on the records `u`, `y`.
    u, y : sequence of array_like
        The records (experiments) the model was fitted on.
    reference : array_like
        The reference the feedforward is computed from (``F(q) r``).
    dt : float, optional
        Sampling time in s (axes in s and Hz).
    sources : sequence of str
        Names of the data files, one per record.
    columns : (str, str)
        Names of the u and y columns (labels).
    command : str, optional
        The command line, shown at the top.
    band : float
        Width of the credible bands in posterior standard deviations.
    validation : (u records, y records, names), optional
        Held-out records: the page gets a validation section (fit %, R^2, measured
        against predicted), and the residual analysis is done on them instead of on the
        estimation records.
    max_lag : int
        Largest lag of the residual analysis.
    """
    u = [np.asarray(r, dtype=float) for r in u]
    y = [np.asarray(r, dtype=float) for r in y]
    names = list(sources) or [f"record {i}" for i in range(len(u))]
    std = result.std  # its first access forms the covariance
    fits = [fit_percent(yi[_rows(result, ui)], result.predict(ui)) for ui, yi in zip(u, y)]
    sections = [
        _data_section(u, y, names, columns, dt),
        _model_section(result, std, fits, dt, band),
        *([] if result.selection is None else [_selection_section(result)]),
        _uncertainty_section(result, std, u[0], y[0], f"{names[0]} (fit {_fmt(fits[0], '.2f')} %)", dt),
    ]
    if validation is not None:
        vu, vy, vnames = ([np.asarray(r, dtype=float) for r in validation[0]],
                          [np.asarray(r, dtype=float) for r in validation[1]], list(validation[2]))
        sections.append(_validation_section(result, vu, vy, vnames, dt))
        sections.append(_residual_section(result, vu, vy, f"the validation data ({', '.join(vnames)})", max_lag))
    else:
        sections.append(_residual_section(result, u, y, "the estimation data", max_lag))
    sections += [
        _frequency_section(result, dt, band),
        _feedforward_section(result, reference, reference_label, dt, band),
    ]
    subtitle = f"written by ffid {__version__}" + (f" — {command}" if command else "")
    return html_page("ffid report", sections, subtitle=subtitle)


def _rows(result: FIRResult, u: NDArray[np.float64]) -> NDArray[np.int64]:
    """The times of the regression rows of a record of length ``u.size``."""
    return row_times(u.size, result.window, result.edges)  # type: ignore[arg-type]


def _time_label(dt: float | None) -> str:
    return "sample t" if dt is None else "time [s]"


def _data_section(u: list[NDArray[np.float64]], y: list[NDArray[np.float64]], names: list[str],
                  columns: tuple[str, str], dt: float | None) -> Section:
    """The records: u and y of (at most) the first four, and their lengths."""
    from matplotlib.figure import Figure

    from ffid import plotting

    n_show = min(len(u), 4)
    fig = Figure(figsize=(8.0, 2.2 * n_show + 0.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(n_show, 1, squeeze=False)[:, 0])
    for i, ax in enumerate(axes):
        t = np.arange(u[i].size) * (1.0 if dt is None else dt)
        plotting.plot_signals(t, {f"u ({columns[0]})": u[i], f"y ({columns[1]})": y[i]}, ax=ax,
                              xlabel=_time_label(dt), ylabel="u, y (units of the data)", title=names[i])
    return Section("Data", paragraphs=[f"u = column {columns[0]!r}, y = column {columns[1]!r}; the model is "
                                       "y(t) = sum_k theta_k u(t - k) + v(t) (docs/conventions.md)."],
                   table=[(names[i], f"{u[i].size} samples") for i in range(len(u))],
                   figures=[("The data: u and y of each record"
                             + (f" (first {n_show} of {len(u)})." if len(u) > n_show else "."),
                             figure_png(fig))])


def _model_section(result: FIRResult, std: NDArray[np.float64] | None, fits: list[float], dt: float | None,
                   band: float) -> Section:
    """The fitted model's table and its impulse response with the credible band."""
    from ffid import plotting

    imp_fig = figure_png(plotting.plot_coefficients(result.lags, result.coef, std, dt=dt, band=band))
    return Section("Fitted model", table=_model_rows(result, fits, dt),
                   figures=[(f"Impulse response theta_k with its {band:g}-sigma credible band; negative lags "
                             "are anti-causal (preview).", imp_fig)])


def _model_rows(result: FIRResult, fits: list[float], dt: float | None) -> list[tuple[str, str]]:
    """The rows of the fitted model's table (:func:`model_summary` as text)."""
    summary = model_summary(result, dt=dt)
    rows = [
        ("lag window", f"k = -{result.n_ac} .. {result.n_c} ({summary['n_theta']} coefficients)"),
        ("kernel", summary["kernel"]),
        ("noise variance", f"{result.noise_variance:.6g} ({result.noise_variance_method})"),
        ("log marginal likelihood", _fmt(result.log_marginal_likelihood, ".10g")),
        ("regression rows", f"{result.n_samples} in {result.n_records} record(s), edges={result.edges!r}"
         + ("" if result.period is None else f", averaged over {result.n_periods} periods of {result.period} samples")),
        ("anti-causal share", _fmt(summary["anticausal_share"], ".4f") + "  (energy at lags k <= -1 over total)"),
        ("fit on the data", ", ".join(f"{_fmt(f, '.2f')} %" for f in fits)),
        ("DC gain F(1)", f"{summary['dc_gain']:.6g}" + (
            f" +- {summary['dc_gain_std']:.3g}" if summary["dc_gain_std"] is not None else "")),
        ("window check", str(result.window_check())),
    ]
    if dt is not None:
        rows.insert(1, ("sampling time", f"{dt:g} s"))
    if summary["tuning"] is not None:
        tu = summary["tuning"]
        criterion = {"ml": "log marginal likelihood", "gcv": "GCV", "cv": "cross-validation"}.get(
            tu["criterion"], tu["criterion"])
        rows.insert(3, ("tuning", f"{tu['criterion']}: {criterion} {tu['start_value']:.6g} -> {tu['value']:.6g} "
                                  f"over {tu['n_starts']} start(s)"
                                  + (f"; on a bound: {', '.join(tu['at_bounds'])}" if tu["at_bounds"] else "")))
    if summary["pole_search"] is not None:
        rows.insert(3, ("poles from data", summary["pole_search"]["text"]))
    return rows


def _selection_section(result: FIRResult) -> Section:
    """The table of ``kernel="auto"``: every candidate prior with its cross-validation score."""
    sel = result.selection
    how = "tuned on all rows" if sel.cv_tuning == "once" else "re-tuned on each training fold"
    text = (f"The prior was chosen by {sel.n_folds}-fold cross-validation ({sel.split} folds of the "
            f"{sel.n_samples} regression rows; hyperparameters {how}): {sel.chosen.name}, marked *. "
            "CV MSE is the mean squared prediction error on the held-out folds, CV fit % the same relative "
            "to the power of y (not centred). Criterion values (log marginal likelihood or GCV) compare "
            "tunings of one candidate only, never candidates.")
    return Section("Kernel selection (cross-validation)", paragraphs=[text], grid=sel.rows())


def _uncertainty_section(result: FIRResult, std: NDArray[np.float64] | None, u: NDArray[np.float64],
                         y: NDArray[np.float64], record: str, dt: float | None) -> Section:
    """The posterior standard deviations `std` (if any) and the residual on the first `record`."""
    from ffid import plotting

    figures = []
    if std is not None:
        figures.append(("Standard deviation of each coefficient (what the bands use).",
                        figure_png(plotting.plot_std(result.lags, std, dt=dt))))
    rows = _rows(result, u)
    resid = y[rows] - result.predict(u)
    tr = rows * (1.0 if dt is None else dt)
    figures.append((f"Residual y - F(q) u on {record}.",
                    figure_png(plotting.plot_signals(tr, {"residual": resid}, xlabel=_time_label(dt),
                                                     ylabel="residual y - F(q) u"))))
    paragraphs, table = calibration_text(result)
    return Section("Uncertainty", paragraphs=paragraphs, table=table, figures=figures)


#: What each kind of covariance (:attr:`FIRResult.band_method`) means, for a reader.
BAND_TEXT: dict[str | None, str] = {
    "posterior": ("the posterior of the prior as given (its hyperparameters were not tuned): if the prior is "
                  "wrong, so is the band; the prior check below tests it against the data"),
    "posterior+hyperparameters": ("the posterior given the tuned hyperparameters plus their own uncertainty "
                                  "(a Laplace approximation of the marginal likelihood around its optimum)"),
    "least-squares": "the covariance of the least-squares estimate, s (Phi^T Phi)^-1",
    None: "none (no covariance: a rank-deficient least-squares problem, or a model read without one)",
}


def calibration_text(result: FIRResult) -> tuple[list[str], list[tuple[str, str]]]:
    """What the bands of `result` hold and whether the data contradict its prior: paragraphs
    and table rows for a report (docs/uncertainty.md)."""
    paragraphs = [f"Bands: {BAND_TEXT.get(result.band_method, BAND_TEXT[None])} (docs/uncertainty.md)."]
    table: list[tuple[str, str]] = [("band", str(result.band_method))]
    hp = result.hyperparameter_uncertainty if result.cov_source is not None else None
    if hp is not None:
        for label, sd in zip(hp.labels, hp.std):
            table.append((f"sd of {label}", f"{sd:.3g} (tuner's coordinate)"))
        if hp.held:
            table.append(("held (on a bound)", ", ".join(hp.held)))
        if hp.n_treated:
            table.append(("directions treated", f"{hp.n_treated} (curvature not positive or capped)"))
    if result.kernel is None:
        return paragraphs, table
    try:
        check = result.prior_check(warn=False)
    except ValidationError as exc:
        paragraphs.append(f"Prior check: not done ({exc}).")
        return paragraphs, table
    paragraphs.append(f"Prior check: {check.message()}.")
    table.append(("prior-predictive fit", f"y' Sigma^-1 y = {check.fit_statistic:.1f} on {check.n_samples} rows, "
                                          f"p = {check.fit_pvalue:.3g}"))
    for name, z, pv in zip(check.alternatives, check.score_z, check.score_pvalues):
        table.append((f"score test: {name}", f"z = {z:.2f}, p = {pv:.3g}"))
    return paragraphs, table


def _validation_section(result: FIRResult, u: list[NDArray[np.float64]], y: list[NDArray[np.float64]],
                        names: list[str], dt: float | None) -> Section:
    """Scores on held-out records and the measured output against the predicted one."""
    from ffid import plotting

    table = compare({"model": result}, u, y)
    s = table.best.score
    rows = [("fit", f"{_fmt(s.fit_percent, '.2f')} %  (100 (1 - ||y - y_hat|| / ||y - mean y||))"),
            ("R^2", _fmt(s.r2, ".4f")), ("RMSE", f"{s.rmse:.4g}"),
            ("rows", f"{s.n_rows} in {s.n_records} record(s), edges={s.edges!r}")]
    fig = plotting.plot_compare(table, dt=dt)
    return Section("Validation", paragraphs=[f"The model scored on data it was not fitted on: {', '.join(names)} "
                                             "(docs/validation.md)."],
                   table=rows, figures=[(f"Measured y and the prediction F(q) u on {names[0]}.", figure_png(fig))])


def _residual_section(result: FIRResult, u: list[NDArray[np.float64]], y: list[NDArray[np.float64]],
                      where: str, max_lag: int) -> Section:
    """Whiteness of the residuals and their independence of u, with the two-panel figure."""
    from ffid import plotting

    try:
        ra = result.residual_analysis(u, y, max_lag=max_lag)
    except ValidationError as exc:  # e.g. a constant u, or fewer rows than lags: no tests to report
        return Section("Residual analysis", paragraphs=[f"Residuals on {where}: no analysis ({exc})."])
    pct = f"{100 * ra.level:g} %"
    rows = [("whiteness (Ljung-Box)", f"Q = {ra.ljung_box:.4g} over lags 1..{ra.max_lag}, p = {ra.ljung_box_p:.3g}: "
                                      f"{'white' if ra.white else 'not white'} at {pct}"),
            ("independence of u", f"S = {ra.independence:.4g} over lags -{ra.max_lag}..{ra.max_lag}, "
                                  f"p = {ra.independence_p:.3g}: "
                                  f"{'independent' if ra.independent else 'not independent'} at {pct}"),
            ("bound", f"+-{ra.bound:.3g} = {_z_text(ra.level)} / sqrt({ra.n_samples})")]
    fig = plotting.plot_residual_analysis(ra)
    return Section("Residual analysis",
                   paragraphs=[f"Residuals e = y - F(q) u on {where}. White residuals that are independent of the "
                               "input u (for an inverse model: the measured output of the loop) mean the model "
                               "has left nothing in the data that u explains (docs/validation.md)."],
                   table=rows, figures=[("Autocorrelation of the residuals and their cross-correlation with u, "
                                         f"with the {100 * (1 - ra.level):g} % bound.", figure_png(fig))])


def _z_text(level: float) -> str:
    from scipy import stats

    return f"{stats.norm.ppf(1 - level / 2):.3f}"


def _frequency_section(result: FIRResult, dt: float | None, band: float) -> Section:
    """The Bode diagram of F with its credible band (none for least squares)."""
    from ffid import plotting

    w = frequency_grid()
    freq = w if dt is None else w / (2 * np.pi * dt)
    unit = "rad/sample" if dt is None else "Hz"
    if result.cov is None:
        bode_fig = plotting.plot_bode_band(freq, result.frequency_response(w), unit=unit)
        caption = "Bode diagram of F. No band: the model has no covariance."
    else:
        bode_fig = plotting.plot_bode_band(freq, result.frequency_band(w, band=band), unit=unit)
        caption = (f"Bode diagram of F with its {band:g}-sigma band: at each frequency the range of |F| and of "
                   f"arg F over the {band:g}-sigma ellipse of the posterior of F(e^(iw)) in the complex plane. "
                   "Where the ellipse holds F = 0 the magnitude band reaches 0 (drawn at the axis floor) and "
                   "the phase is undetermined (hatched).")
    return Section("Frequency response", figures=[(caption, figure_png(bode_fig))])


def _feedforward_section(result: FIRResult, reference: ArrayLike, reference_label: str,
                         dt: float | None, band: float = 2.0) -> Section:
    """F(q) applied to the reference, with its pre-actuation and its band (when there is a covariance)."""
    from ffid import plotting

    ff = apply_fir(result, reference)
    std = ff.std
    ff_fig = figure_png(plotting.plot_feedforward(ff.t, ff.values, reference=np.asarray(reference, float), dt=dt,
                                                  std=std, band=band))
    caption = "Feedforward signal and the reference it comes from."
    if std is not None:
        caption += (f" The band is -/+{band:g} standard deviations of F(q) r at each sample, "
                    "sqrt(phi_t^T Cov phi_t) with phi_t the reference samples r(t - k) and Cov the covariance "
                    f"of the coefficients ({result.band_method}; largest std {_fmt(float(std.max()), '.3g')}).")
    else:
        caption += " No band: the model has no covariance."
    return Section("Feedforward on the reference",
                   paragraphs=[f"F(q) applied to {reference_label}, on the extended time axis "
                               f"t = -{result.n_ac} .. N-1+{result.n_c}: the shaded part is the pre-actuation "
                               "before the reference starts."],
                   figures=[(caption, ff_fig)])


def write_report(
    path: str | os.PathLike[str],
    page: str,
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """Write an HTML page atomically, refusing to overwrite any of `inputs`."""
    return atomic_write_text(path, page, inputs=inputs)


# ------------------------------------------------------------ several axes


def _row_label(result: Any, k: int) -> str:
    """Row `k` of ``result.rows``: output `k`, or the rotated output ``Y V[:, k]`` (full noise)."""
    return f"output {k}" if result.noise_covariance_method == "diagonal" else f"rotated output {k} (Y V[:, {k}])"


def mimo_summary(result: Any, *, std: NDArray[np.float64] | None = None, dt: float | None = None) -> dict[str, Any]:
    """JSON-ready summary of a model of several inputs and outputs: window, noise covariance,
    each output row's prior and likelihood, and each entry's peak, DC gain and anti-causal share.

    `result` is a :class:`~ffid.estimation.mimo.MIMOResult` (fitted, or read from a file);
    `std` (p, m, n_theta) overrides ``result.std`` (a model read without its covariances).
    """
    std = result.std if std is None else std
    coef = np.asarray(result.coef, dtype=float)
    p, m, n = coef.shape
    rows = []
    for k, row in enumerate(result.rows):
        tuning = getattr(row, "tuning", None)
        rows.append({"row": _row_label(result, k), "kernel": kernel_text(row.kernel),
                     "noise_variance": float(row.noise_variance), "noise_variance_method": row.noise_variance_method,
                     "log_marginal_likelihood": row.log_marginal_likelihood,
                     "tuning": None if tuning is None else tuning.to_dict(brief=True)})
    entries = []
    for i in range(p):
        for j in range(m):
            c = coef[i, j]
            peak = int(np.argmax(np.abs(c)))
            entries.append({"output": i, "input": j, "peak": {"lag": int(result.lags[peak]), "coef": float(c[peak]),
                                                             "std": None if std is None else float(std[i, j, peak])},
                            "dc_gain": float(np.sum(c)), "anticausal_share": anticausal_share(result.lags, c),
                            "max_std": None if std is None else float(np.max(std[i, j]))})
    search = getattr(result, "pole_search", None)
    return {
        "n_inputs": m, "n_outputs": p, "n_ac": result.n_ac, "n_c": result.n_c, "n_theta": n, "dt": dt,
        "estimator": result.rows[0].estimator,
        "noise_covariance": np.asarray(result.noise_covariance, dtype=float).tolist(),
        "noise_covariance_method": result.noise_covariance_method,
        "log_marginal_likelihood": result.log_marginal_likelihood,
        "n_samples": result.n_samples, "n_records": result.n_records, "edges": result.edges,
        "rows": rows, "entries": entries,
        "pole_search": None if search is None else {"poles": [[z.real, z.imag] for z in search.poles],
                                                    "n_inf": search.n_inf},
    }


def mimo_figures(result: Any, *, std: NDArray[np.float64] | None = None, dt: float | None = None,
                 band: float = 2.0, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
                 title: str | None = None) -> tuple[Any, Any]:
    """The ``p x m`` grids of impulse responses (with bands from `std`, default ``result.std``)
    and of Bode magnitudes (with bands where ``result.cov`` is known), on :func:`frequency_grid`."""
    from ffid.plotting import plot_bode_grid, plot_impulse_grid

    impulse = plot_impulse_grid(result, std=std, dt=dt, band=band, inputs=inputs, outputs=outputs, title=title)
    bode = plot_bode_grid(result, frequency_grid(), dt=dt, band=band, inputs=inputs, outputs=outputs, title=title)
    return impulse, bode


def mimo_report(
    result: Any,
    *,
    u: Sequence[ArrayLike],
    y: Sequence[ArrayLike],
    dt: float | None = None,
    sources: Sequence[str] = (),
    columns: tuple[Sequence[str], Sequence[str]] | None = None,
    command: str | None = None,
    band: float = 2.0,
) -> str:
    """The HTML page of ``ffid report`` for a model of several inputs and outputs.

    Parameters
    ----------
    result : MIMOResult
        The model fitted on the records `u` (each (N, m)) and `y` (each (N, p)).
    u, y : sequence of array_like
    dt : float, optional
    sources : sequence of str
        Names of the data files, one per record.
    columns : (input names, output names), optional
        Names of the u and y columns (labels of the grids).
    command : str, optional
    band : float
        Width of the credible bands in standard deviations.

    Notes
    -----
    The page has the model's table, a table per output row (kernel, noise variance, log
    marginal likelihood, tuning), a table per entry, the fit of each output on each record
    and the two grids (:func:`mimo_figures`). It has no residual analysis, validation,
    prior check or feedforward section (those of :func:`fit_report` are single-output).
    """
    ins, outs = (None, None) if columns is None else (list(columns[0]), list(columns[1]))
    u = [np.asarray(r, dtype=float) for r in u]
    y = [np.asarray(r, dtype=float) for r in y]
    names = list(sources) or [f"record {i}" for i in range(len(u))]
    summary = mimo_summary(result, dt=dt)
    p, m = summary["n_outputs"], summary["n_inputs"]
    out_names = outs or [f"y{i}" for i in range(p)]
    in_names = ins or [f"u{j}" for j in range(m)]
    fits = []
    for name, ui, yi in zip(names, u, y):
        rows = row_times(ui.shape[0], result.window, result.edges)
        pred = result.predict(ui)
        fits.append([name, *(_fmt(fit_percent(yi[rows, i], pred[:, i]), ".2f") for i in range(p))])
    table = [
        ("lag window", f"k = -{result.n_ac} .. {result.n_c} ({summary['n_theta']} coefficients per entry)"),
        ("inputs (columns)", f"{m}: {', '.join(in_names)}"),
        ("outputs (rows)", f"{p}: {', '.join(out_names)}"),
        ("noise covariance", f"{result.noise_covariance_method}: "
         + "; ".join(", ".join(f"{x:.4g}" for x in r) for r in summary["noise_covariance"])),
        ("log marginal likelihood", _fmt(summary["log_marginal_likelihood"], ".10g") + " (sum over the rows)"),
        ("regression rows", f"{result.n_samples} in {result.n_records} record(s), edges={result.edges!r}"),
    ]
    if dt is not None:
        table.insert(1, ("sampling time", f"{dt:g} s"))
    if summary["pole_search"] is not None:
        poles = ", ".join(f"{complex(a, b):.4g}" for a, b in summary["pole_search"]["poles"])
        table.append(("OBF poles shared by every entry", f"{poles} (n_inf {summary['pole_search']['n_inf']})"))
    row_grid = [["row", "kernel", "noise variance", "log marginal likelihood", "tuning"]]
    for r in summary["rows"]:
        tu = r["tuning"]
        tuned = "none" if tu is None else (f"{tu['criterion']} {tu['start_value']:.6g} -> {tu['value']:.6g}"
                                           + (f"; on a bound: {', '.join(tu['at_bounds'])}" if tu["at_bounds"] else ""))
        row_grid.append([r["row"], r["kernel"], f"{r['noise_variance']:.6g} ({r['noise_variance_method']})",
                         _fmt(r["log_marginal_likelihood"], ".10g"), tuned])
    entry_grid = [["entry", "peak lag", "peak", "DC gain", "anti-causal share", "largest std"]]
    for e in summary["entries"]:
        entry_grid.append([f"{in_names[e['input']]} -> {out_names[e['output']]}", str(e["peak"]["lag"]),
                           f"{e['peak']['coef']:.6g}", f"{e['dc_gain']:.6g}", _fmt(e["anticausal_share"], ".4f"),
                           _fmt(e["max_std"], ".3g")])
    impulse, bode = mimo_figures(result, dt=dt, band=band, inputs=in_names, outputs=out_names)
    sections = [
        Section("Fitted model", table=table),
        Section("Output rows", paragraphs=["Each row is one single-output estimate whose coefficients stack the "
                                           "row's filters (docs/mimo.md)."], grid=row_grid),
        Section("Entries F_ij", grid=entry_grid),
        Section("Fit on the data", paragraphs=["Output fit in % (100 (1 - ||y - y_hat|| / ||y - mean y||)) of "
                                               "each output on each record."],
                grid=[["record", *out_names], *fits]),
        Section("Impulse responses",
                figures=[(f"The {p} x {m} grid of impulse responses F_ij (input j in column j, output i in row i) "
                          f"with their {band:g}-sigma credible bands; negative lags are anti-causal (preview).",
                          figure_png(impulse))]),
        Section("Frequency responses",
                figures=[(f"Bode magnitudes |F_ij| with {band:g}-sigma bands (where the covariance is known).",
                          figure_png(bode))]),
    ]
    subtitle = f"written by ffid {__version__}" + (f" — {command}" if command else "")
    return html_page("ffid report (several axes)", sections, subtitle=subtitle)
