"""Figures that read: labels that do not collide, a colour and line style per estimator,
phase limits where the phase means something, and a label on every axis of the report.

The case studies are not run here (that takes minutes): the Case I figures are drawn from a
:class:`~ffid.cases.case1.Case1Study` assembled from cheap fits on the study's names; the
Case II figures are checked in ``tests/cases/test_case2.py`` on its study.
"""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba

from ffid import fit_fir
from ffid.cases.case1 import (
    CASE1_ESTIMATORS,
    TRUTH_LABEL,
    Case1Setup,
    Case1Study,
    case1_true_frequency_response,
    plot_case1_bode,
    plot_case1_fit,
    plot_case1_impulse,
)
from ffid.plotting import COLOURS, estimator_style, new_axes, plot_bode, wrap_phase_around
from tests.common import U, Y


def _boxes(extents):
    """The pairs of window extents (matplotlib Bbox) that overlap."""
    return [(i, j) for i in range(len(extents)) for j in range(i + 1, len(extents))
            if extents[i].overlaps(extents[j])]


def _renderer(fig):
    """Draw `fig` on an Agg canvas (as savefig does) and return its renderer."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def tick_label_overlaps(fig, ax, axis):
    """Pairs of tick labels of `axis` ("x" or "y") of `ax` whose drawn text extents intersect."""
    renderer = _renderer(fig)
    labels = [t for t in getattr(ax, f"get_{axis}ticklabels")() if t.get_text() and t.get_visible()]
    return _boxes([t.get_window_extent(renderer) for t in labels]), [t.get_text() for t in labels]


def _study(runs=5):
    """A Case I study with the seven estimators' names: cheap LS/ridge fits on a short record."""
    setup = Case1Setup(n_samples=300, n_ac=30, n_c=30)
    rng = np.random.default_rng(3)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.2, 1.0, -0.4])[1:301] + 0.1 * rng.standard_normal(300)
    examples = {name: [fit_fir(u, y, n_ac=30, n_c=30, noise_variance=0.01)] for name in CASE1_ESTIMATORS}
    fit = {name: 60 + 5 * i + rng.standard_normal(runs) for i, name in enumerate(CASE1_ESTIMATORS)}
    sq = {name: rng.random(runs) for name in CASE1_ESTIMATORS}
    return Case1Study(setup=setup, seed=0, theta0=np.zeros(61), sq_error=sq, fit=fit, examples=examples)


def test_the_overlap_check_finds_the_old_vertical_box_plot_labels_colliding():
    """The check itself can fail: seven long names under vertical boxes run into each other."""
    study = _study()
    fig, ax = new_axes(None, (7.0, 3.2))
    ax.boxplot(list(study.fit.values()), tick_labels=list(study.fit))
    overlaps, _ = tick_label_overlaps(fig, ax, "x")
    assert overlaps


def test_case1_box_plot_labels_do_not_overlap_and_are_the_full_names():
    study = _study()
    fig = plot_case1_fit(study)
    ax = fig.axes[0]
    overlaps, texts = tick_label_overlaps(fig, ax, "y")
    assert overlaps == []
    assert sorted(texts) == sorted(CASE1_ESTIMATORS)
    at = dict(zip(texts, ax.get_yticks()))
    assert max(at, key=at.get) == CASE1_ESTIMATORS[0]  # the first estimator at the top
    # and the labels stay inside the figure
    renderer = _renderer(fig)
    fig_box = fig.bbox
    for t in ax.get_yticklabels():
        ext = t.get_window_extent(renderer)
        assert ext.x0 >= fig_box.x0 - 1 and ext.x1 <= fig_box.x1 + 1
    # each box is coloured like the estimator's lines
    for i, box in enumerate(ax.patches):
        assert to_rgba(box.get_facecolor())[:3] == to_rgba(estimator_style(i)["color"])[:3]


def test_every_estimator_of_a_figure_has_its_own_colour_and_style():
    styles = [estimator_style(i) for i in range(len(COLOURS))]
    colours = [to_rgba(s["color"]) for s in styles]
    assert len(set(colours)) == len(COLOURS) >= 10
    assert to_rgba("black") not in colours and to_rgba("0.55") not in colours
    # neighbours also differ in line style; beyond the palette the style changes
    assert all(styles[i]["ls"] != styles[i + 1]["ls"] for i in range(len(styles) - 1))
    assert estimator_style(len(COLOURS)) != estimator_style(0)


def test_case1_figures_give_each_estimator_one_colour_across_figures():
    study = _study()
    impulse = plot_case1_impulse(study)
    bode = plot_case1_bode(study)
    in_fig4 = {}
    for ax in impulse.axes:
        for line in ax.lines:
            if line.get_label() in CASE1_ESTIMATORS:
                in_fig4[line.get_label()] = (to_rgba(line.get_color()), line.get_linestyle())
    in_fig5 = {line.get_label(): (to_rgba(line.get_color()), line.get_linestyle())
               for line in bode.axes[0].lines if line.get_label() in CASE1_ESTIMATORS}
    assert set(in_fig4) == set(in_fig5) == set(CASE1_ESTIMATORS)
    assert in_fig4 == in_fig5
    assert len({c for c, _ in in_fig5.values()}) == len(CASE1_ESTIMATORS)  # "LS" and "poles from data" differ


def test_wrap_phase_around_keeps_the_phase_within_half_a_turn_of_the_reference():
    ref = np.linspace(-300.0, 100.0, 9)
    phase = ref + np.array([0.0, 179.0, -179.0, 540.0, -1600.0, 360.0, 181.0, -181.0, 180.0])
    wrapped = wrap_phase_around(phase, ref)
    np.testing.assert_allclose(wrapped - ref, [0.0, 179.0, -179.0, 180.0, 200.0 - 360.0, 0.0, -179.0, 179.0, 180.0],
                               atol=1e-9)
    assert np.all(np.abs(np.mod(wrapped - phase, 360.0)) < 1e-9)  # only whole turns were removed


def test_case1_bode_phase_limits_stay_within_half_a_turn_of_the_truth():
    study = _study()
    fig = plot_case1_bode(study)
    ax_m, ax_p = fig.axes[:2]
    truth = next(line for line in ax_p.lines if line.get_label() == TRUTH_LABEL).get_ydata()
    lo, hi = ax_p.get_ylim()
    span = hi - lo
    assert lo >= truth.min() - 180.0 - 0.1 * span and hi <= truth.max() + 180.0 + 0.1 * span
    assert span < 720.0
    for line in ax_p.lines:
        assert np.all(np.abs(line.get_ydata() - truth) <= 180.0 + 1e-9)
    assert "within 180 deg" in fig.get_suptitle()
    # the magnitude axis is not stretched to the truth's -165 dB notch at Nyquist
    fs = 1.0 / study.setup.dt
    w = 2 * np.pi * np.logspace(-2, np.log10(fs / 2), 600) / fs
    db = 20 * np.log10(np.abs(case1_true_frequency_response(w, study.setup)))
    assert ax_m.get_ylim()[0] == pytest.approx(max(db.min(), db.max() - 100.0) - 5.0)
    # the phase is shaded from where the true magnitude is 40 dB below its peak
    (shade,) = ax_p.patches
    start = shade.get_x()
    f = np.logspace(-2, np.log10(fs / 2), 600)
    assert start == f[np.argmax(db < db.max() - 40.0)]
    assert np.all(db[f < start] >= db.max() - 40.0)


def test_plot_bode_refuses_an_unknown_phase_reference():
    with pytest.raises(ValueError, match="phase_around must be one of"):
        plot_bode(np.array([1.0, 2.0]), {"a": np.ones(2, complex)}, phase_around="b")


def test_every_panel_of_the_report_has_both_axis_labels(monkeypatch):
    """All figures of ``fit_report``, the feedforward panel with its band included."""
    import ffid.report as report

    figures = []
    real = report.figure_png

    def capture(fig, **kw):
        figures.append(fig)
        return real(fig, **kw)

    monkeypatch.setattr(report, "figure_png", capture)
    from ffid.kernels import TC

    res = fit_fir(U, Y, n_ac=2, n_c=5, kernel=TC(), noise_variance=0.01)
    report.fit_report(res, u=[U], y=[Y], reference=Y, dt=0.01, validation=([U], [Y], ["val"]), max_lag=8)
    assert len(figures) >= 7
    checked = 0
    for fig in figures:
        for ax in fig.axes:
            assert ax.get_ylabel(), f"no y label on a panel titled {ax.get_title()!r}"
            if ax.get_xlabel() == "":  # shared x: the label is on the lowest panel of the column
                assert any(o.get_xlabel() for o in fig.axes if o is not ax)
            checked += 1
    assert checked >= 9
