"""Case II of the paper: feedforward for the printer stand-in (section VI-B, paper notes 10-11)."""

import json

import numpy as np
import pytest

from ffid.cases.case2 import (
    EXACT,
    LS,
    NO_FF,
    RELS_AUTO,
    RELS_OBF,
    RELS_TC,
    ZPETC_NAME,
    Case2Setup,
    Move,
    Task,
    case2_kernel,
    case2_markdown,
    default_case2_estimators,
    fourth_order_move,
    point_to_point,
    run_case2,
    write_case2,
)
from ffid.cases.printer import printer_loop

# --------------------------------------------------------------- references


def test_fourth_order_move_is_rest_to_rest_with_piecewise_constant_snap():
    dt = 1e-3
    t = np.arange(1200) * dt
    x = fourth_order_move(t, start=0.2, duration=0.8, displacement=3.0)
    assert np.all(x[t <= 0.2] == 0.0) and np.all(x[t >= 1.0] == 3.0)
    assert np.all(np.diff(x) >= -1e-15)                      # monotone
    # peak velocity 2 D / T (closed form of the profile)
    v = np.diff(x) / dt
    assert np.max(v) == pytest.approx(2 * 3.0 / 0.8, rel=1e-4)
    # the fourth difference is the sampled snap: constant on each of the 8 segments,
    # signs (+ - - + - + + -); the exact samples of a quartic polynomial piece give a
    # constant 4th difference away from the knots
    d4 = np.diff(x, 4) / dt**4
    tau = 0.1
    for j, sign in enumerate((1, -1, -1, 1, -1, 1, 1, -1)):
        lo, hi = 0.2 + j * tau, 0.2 + (j + 1) * tau
        seg = d4[(t[:-4] > lo + 0.005) & (t[:-4] + 4 * dt < hi - 0.005)]
        # snap level s = D / (8 tau^4) (final position 8 s tau^4); 1e-4: rounding of x / dt^4
        np.testing.assert_allclose(seg, sign * 3.0 / (8 * tau**4), rtol=1e-4)


def test_point_to_point_tasks_start_and_end_at_rest_at_zero():
    setup = Case2Setup()
    for task in setup.tasks:
        r = task.reference(setup.dt)
        assert r.size == task.n_samples
        start = int(round(task.motion_start / setup.dt))
        assert np.all(r[: start + 1] == 0.0)
        assert abs(r[-1]) < 1e-12 and np.all(np.abs(r[-setup.n_c:]) < 1e-12)
    assert setup.estimation_task.n_samples == 3000 and setup.estimation_task.motion_start == 1.0
    r2 = point_to_point(100, [Move(0.01, 0.02, 1.0)], dt=1e-3)
    assert r2[-1] == 1.0


def test_case2_kernel_has_the_poles_of_the_inverse():
    loop = printer_loop()
    k = case2_kernel(loop)
    assert k.n_inf == loop.relative_degree + 1 == 3
    np.testing.assert_allclose(np.sort_complex(np.asarray(k.poles)), np.sort_complex(loop.zeros), atol=1e-12)
    assert sum(abs(p) > 1 for p in k.poles) == 3


# ---------------------------------------------------------------- the study


@pytest.fixture(scope="module")
def study():
    """LS and ReLS-OBF at the paper's size (N = 3000, n_ac = n_c = 500); TC is in the slow test."""
    loop = printer_loop()
    return run_case2(seed=0, estimators=default_case2_estimators(loop, tc=False, auto=False))


def test_rels_obf_halves_the_tracking_error_of_ls_on_both_tasks(study):
    for task in study.tracking:
        ls = study.norm2(task, LS)
        obf = study.norm2(task, RELS_OBF)
        assert obf <= 0.5 * ls, (task, obf, ls)
        # and both beat no feedforward by far; the model-based references are better still
        assert obf < 0.05 * study.norm2(task, NO_FF)
        assert study.norm2(task, EXACT) < obf and study.norm2(task, ZPETC_NAME) < obf


def test_rels_obf_feedforward_acts_before_the_motion_starts(study):
    for task in study.tracking:
        pre = study.pre_actuation(task, RELS_OBF)
        ideal = study.pre_actuation(task, EXACT)
        full = study.tracking[task][RELS_OBF].r_ff
        assert np.max(np.abs(pre)) > 1e-6 * np.max(np.abs(full))      # non-zero, well above rounding
        # it anticipates in the direction of the ideal T^-1 r (both moves start positive)
        assert np.all(pre[-10:] > 0) and np.all(ideal[-10:] > 0)
        assert 0.05 < np.max(np.abs(pre)) / np.max(np.abs(ideal)) < 2.0
        assert np.all(study.pre_actuation(task, NO_FF) == 0.0)


def test_least_squares_survives_the_ill_conditioned_regressor(study):
    # paper note 11: cond(Phi) is huge for a smooth reference; QR still gives the LS fit
    assert study.condition_number > 1e12
    assert study.ls_noise_variance == pytest.approx(study.setup.noise_variance, rel=0.1)
    # LS fits the estimation task but extrapolates badly to the second task
    t1, t2 = study.setup.estimation_task.name, study.setup.validation_task.name
    assert study.norm2(t2, LS) > 5 * study.norm2(t1, LS)


def test_tuned_obf_kernel_keeps_its_poles(study):
    res = study.estimates[RELS_OBF]
    k0 = case2_kernel(study.loop)
    assert res.kernel.poles == k0.poles and res.kernel.n_inf == 3
    assert res.kernel.scale != k0.scale and res.tuning is not None


def test_table_and_files(study, tmp_path):
    md = case2_markdown(study)
    for name in (NO_FF, LS, RELS_OBF, ZPETC_NAME, EXACT):
        assert f"| {name} |" in md
    # kernels as text (poles by side, scale), not as raw dicts
    assert f"- {RELS_OBF}: kernel OBF(causal poles " in md and "anti-causal poles" in md
    assert "{'name'" not in md and "'fixed'" not in md
    d = study.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["summary"][study.setup.estimation_task.name][LS]["norm2"] == study.norm2(
        study.setup.estimation_task.name, LS)
    paths = write_case2(study, tmp_path / "case2")
    assert [p.name for p in paths] == ["fig6_tracking.png", "fig7_feedforward.png",
                                       "fig7_feedforward_second_task.png", "results.md", "results.json"]
    for p in paths:
        assert p.stat().st_size > 0
    assert json.loads(paths[-1].read_text())["study"] == "case2"


def _drawn(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def test_fig6_legends_cover_no_axes_and_styles_match_fig7(study):
    from ffid.cases.case2 import plot_case2_feedforward, plot_case2_tracking

    fig6 = plot_case2_tracking(study)
    renderer = _drawn(fig6)
    legends = [ax.get_legend() for ax in fig6.axes if ax.get_legend() is not None]
    error_legends = [lg for lg in legends if any("||e||_2" in t.get_text() for t in lg.get_texts())]
    assert len(error_legends) == len(study.tracking)  # one per column, listing every filter
    for lg in error_legends:
        box = lg.get_window_extent(renderer)
        for ax in fig6.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()
    fig7 = plot_case2_feedforward(study)
    style6 = {ln.get_label().split(": ||e||")[0]: (ln.get_color(), ln.get_linestyle())
              for ln in fig6.axes[len(study.tracking)].lines if "||e||" in ln.get_label()}
    style7 = {ln.get_label(): (ln.get_color(), ln.get_linestyle()) for ax in fig7.axes for ln in ax.lines
              if ln.get_label() in style6}
    assert style7 and all(style6[name] == style7[name] for name in style7)
    assert len({c for c, _ in style6.values()}) == len(style6)


def test_fig7_zoom_holds_every_trace_and_legends_are_outside(study):
    from ffid.cases.case2 import plot_case2_feedforward

    fig = plot_case2_feedforward(study)
    renderer = _drawn(fig)
    zoom = fig.axes[2]
    x0, x1 = zoom.get_xlim()
    y0, y1 = zoom.get_ylim()
    traces = [ln for ln in zoom.lines if ln.get_label() != "_child0" and len(ln.get_xdata()) > 2]
    assert len(traces) >= 2
    for ln in traces:
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        inside = y[(x >= x0) & (x <= x1)]
        assert inside.size and y0 <= inside.min() and inside.max() <= y1, ln.get_label()
    for ax in fig.axes:
        box = ax.get_legend().get_window_extent(renderer)
        assert not any(box.overlaps(other.get_window_extent(renderer)) for other in fig.axes)


def test_bad_setup():
    with pytest.raises(TypeError, match="setup must be a Case2Setup"):
        run_case2(setup={"n_ac": 3})
    with pytest.raises(ValueError, match="estimators must name at least one estimator"):
        run_case2(setup=Case2Setup(estimation_task=Task("t", 200, (Move(0.05, 0.05, 1.0), Move(0.12, 0.05, -1.0))),
                                   validation_task=Task("v", 200, (Move(0.05, 0.05, 1.0), Move(0.12, 0.05, -1.0))),
                                   n_ac=10, n_c=10, settle=10),
                  estimators={})


@pytest.mark.slow
def test_full_case2_with_tuned_tc():
    study = run_case2(seed=0)
    for task in study.tracking:
        ls = study.norm2(task, LS)
        assert study.norm2(task, RELS_OBF) <= 0.5 * ls
        assert study.norm2(task, RELS_TC) <= 0.5 * ls
        assert study.norm2(task, RELS_AUTO) <= 0.5 * ls   # no model knowledge (issue #8)
    auto = study.estimates[RELS_AUTO]
    assert auto.pole_search is not None and auto.pole_search.route == "impulse"
    assert np.any(study.pre_actuation(study.setup.estimation_task.name, RELS_AUTO) != 0)
    # the measured table of docs/printer.md, seed 0 (tolerance well below the LS/ReLS gap)
    t1, t2 = study.setup.estimation_task.name, study.setup.validation_task.name
    assert study.norm2(t1, RELS_OBF) == pytest.approx(0.0894, rel=0.05)
    assert study.norm2(t2, LS) > 10 * study.norm2(t2, RELS_OBF)
