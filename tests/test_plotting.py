"""Figures (ffid.plotting): what is drawn is the data, on the axes the docstrings name."""

import numpy as np
import pytest

from ffid import fit_fir
from ffid.plotting import (
    plot_bode,
    plot_bode_band,
    plot_coefficients,
    plot_feedforward,
    plot_impulse_response,
    plot_model_summary,
    plot_std,
)
from tests.common import U, Y
from tests.kernels.cases import KERNELS


def _band_limits(collection):
    """Lowest and highest ordinate of a fill_between region."""
    y = np.concatenate([p.vertices[:, 1] for p in collection.get_paths()])
    return y.min(), y.max()


@pytest.mark.parametrize("dt", [None, 0.01])
def test_impulse_response_draws_the_coefficients_with_their_band(dt):
    res = fit_fir(U, Y, n_ac=2, n_c=5, kernel=KERNELS["tc"], noise_variance=0.01)
    truth = np.zeros(res.lags.size)
    fig = plot_impulse_response(res, dt=dt, truth=truth, band=3.0)
    ax = fig.axes[0]
    estimate, true = ax.lines[0], ax.lines[1]
    np.testing.assert_array_equal(estimate.get_xdata(), res.lags * (1.0 if dt is None else dt))
    np.testing.assert_array_equal(estimate.get_ydata(), res.coef)
    np.testing.assert_array_equal(true.get_ydata(), truth)
    low, high = _band_limits(ax.collections[0])
    assert low == pytest.approx(np.min(res.coef - 3.0 * res.std))
    assert high == pytest.approx(np.max(res.coef + 3.0 * res.std))
    assert ax.get_xlabel() == ("lag k" if dt is None else "time [s]")
    # least squares has the band of its covariance; band=0 draws none
    ls_fit = fit_fir(U, Y, n_ac=2, n_c=5)
    low, high = _band_limits(plot_impulse_response(ls_fit, band=2.0).axes[0].collections[0])
    assert high == pytest.approx(np.max(ls_fit.coef + 2.0 * ls_fit.std))
    assert len(plot_impulse_response(ls_fit, band=0).axes[0].collections) == 0


def test_bode_of_a_delay_is_zero_db_and_a_linear_phase():
    f = np.linspace(0.5, 20.0, 40)
    w = 2 * np.pi * f / 50.0
    fig = plot_bode(f, {"delay 3": np.exp(-3j * w), "gain 10": np.full(f.size, 10.0 + 0j)})
    ax_m, ax_p = fig.axes
    np.testing.assert_allclose(ax_m.lines[0].get_ydata(), 0.0, atol=1e-12)
    np.testing.assert_allclose(ax_m.lines[1].get_ydata(), 20.0, rtol=1e-14)
    np.testing.assert_allclose(ax_p.lines[0].get_ydata(), np.degrees(-3 * w), rtol=1e-12)  # unwrapped
    assert ax_p.get_xlabel() == "frequency [Hz]" and ax_m.get_ylabel() == "magnitude [dB]"
    assert [t.get_text() for t in ax_m.get_legend().get_texts()] == ["delay 3", "gain 10"]


def test_first_order_bode_band_puts_a_zero_lower_edge_at_the_axis_floor():
    f = np.array([1.0, 2.0, 4.0])
    h = np.array([1.0, 0.1, 0.01]) + 0j
    fig = plot_bode_band(f, h, mag_std=np.array([0.1, 1.0, 0.0]), phase_std=np.full(3, 0.01), band=2.0)
    ax_m, ax_p = fig.axes
    low, high = _band_limits(ax_m.collections[0])
    # |F| - 2 std is negative at 2 Hz: the band reaches 0, drawn at the bottom of the axis, which lies
    # a little (6 dB here) below the lowest |F|
    assert low == pytest.approx(ax_m.get_ylim()[0]) and low == pytest.approx(-40.0 - 6.0)
    assert high == pytest.approx(20 * np.log10(0.1 + 2 * 1.0))
    assert "holds |F| = 0" in ax_m.get_legend().get_texts()[-1].get_text()
    low, high = _band_limits(ax_p.collections[0])
    assert high - low == pytest.approx(2 * np.degrees(0.02))  # a real response: zero phase


def test_bode_band_of_a_frequency_band_hatches_the_undetermined_phase():
    from ffid import ValidationError, frequency_band

    # F = e^{-iw} (1 + cos w) vanishes at w = pi: there the band holds F = 0
    w = np.linspace(0.01, np.pi, 60)
    fb = frequency_band(np.arange(3), np.array([0.5, 1.0, 0.5]), 1e-3 * np.eye(3), w)
    assert fb.phase_undetermined.any() and not fb.phase_undetermined.all()
    fig = plot_bode_band(w, fb, unit="rad/sample")
    ax_m, ax_p = fig.axes
    low, high = _band_limits(ax_m.collections[0])
    assert low == pytest.approx(ax_m.get_ylim()[0])  # the zero lower edge is the axis floor
    assert high == pytest.approx(20 * np.log10(fb.mag_upper.max()))
    texts = [t.get_text() for t in ax_p.get_legend().get_texts()]
    assert texts == ["phase undetermined (band holds F = 0)"]
    hatched = [p for p in ax_p.patches if p.get_hatch()]
    assert hatched and min(p.get_x() for p in hatched) > w[~fb.phase_undetermined].max() - 0.1
    # the phase axis is scaled to where the phase is determined, not to the +-180 degrees of the rest
    known = ~fb.phase_undetermined
    lo, hi = ax_p.get_ylim()
    assert lo <= np.degrees(fb.phase_lower[known]).min() and hi >= np.degrees(fb.phase_upper[known]).max()
    assert hi - lo < np.ptp(np.degrees(np.r_[fb.phase_lower, fb.phase_upper]))
    with pytest.raises(ValidationError, match="must not be given with a FrequencyBand"):
        plot_bode_band(w, fb, band=2.0)


def test_coefficients_shade_the_anticausal_lags_and_std_starts_at_zero():
    lags = np.arange(-3, 5)
    coef = 0.5 ** np.abs(lags)
    ax = plot_coefficients(lags, coef, 0.1 * coef, dt=0.1).axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), 0.1 * lags)
    assert ax.get_xlabel() == "time k*dt [s]"
    assert "anti-causal (preview)" in [t.get_text() for t in ax.get_legend().get_texts()]
    causal = plot_coefficients(np.arange(0, 5), coef[:5]).axes[0]
    assert "anti-causal (preview)" not in [t.get_text() for t in causal.get_legend().get_texts()]
    std_ax = plot_std(lags, 0.1 * coef).axes[0]
    assert std_ax.get_ylim()[0] == 0.0
    np.testing.assert_array_equal(std_ax.lines[0].get_ydata(), 0.1 * coef)


def test_feedforward_shades_the_pre_actuation_and_draws_the_reference():
    t = np.arange(-4, 12)
    ff = np.sin(t / 3.0)
    ax = plot_feedforward(t, ff, reference=np.ones(8)).axes[0]
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), ff)
    np.testing.assert_array_equal(ax.lines[1].get_xdata(), np.arange(8))
    assert "pre-actuation (t < 0)" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_model_summary_is_three_axes_with_a_title():
    lags = np.arange(-2, 4)
    fig = plot_model_summary(lags, np.ones(6), None, np.array([1.0, 2.0]), np.array([1.0, 0.5j]), title="model")
    assert len(fig.axes) == 3 and fig.get_suptitle() == "model"


def test_plot_compare_draws_the_measured_output_and_each_prediction():
    from ffid import compare
    from ffid.plotting import plot_compare

    ls = fit_fir(U, Y, n_ac=2, n_c=5)
    valid = fit_fir(U, Y, n_ac=2, n_c=5, kernel=KERNELS["tc"], noise_variance=0.01, edges="valid")
    table = compare({"ls": ls, "tc valid": valid}, U, Y)
    fig = plot_compare(table, dt=0.01)
    ax = fig.axes[0]
    measured, *models = ax.lines
    np.testing.assert_array_equal(measured.get_ydata(), Y)
    np.testing.assert_allclose(measured.get_xdata(), np.arange(Y.size) * 0.01)
    by_label = {line.get_label().split(":")[0]: line for line in models}
    np.testing.assert_array_equal(by_label["ls"].get_ydata(), ls.predict(U))
    np.testing.assert_array_equal(by_label["tc valid"].get_ydata(), valid.predict(U))
    np.testing.assert_allclose(by_label["tc valid"].get_xdata(), np.arange(5, Y.size - 2) * 0.01)
    assert f"{table['ls'].score.fit_percent:.1f} %" in by_label["ls"].get_label()
    with pytest.raises(ValueError, match="record must be"):
        plot_compare(table, record=1)


def test_plot_residual_analysis_draws_both_correlations_with_the_bound():
    from ffid.plotting import plot_residual_analysis

    res = fit_fir(U, Y, n_ac=2, n_c=5)
    ra = res.residual_analysis(U, Y, max_lag=8)
    fig = plot_residual_analysis(ra, title="resid")
    ax_a, ax_c = fig.axes
    np.testing.assert_array_equal(ax_a.lines[0].get_ydata(), ra.autocorrelation)
    np.testing.assert_array_equal(ax_c.lines[0].get_xdata(), np.arange(-8, 9))
    np.testing.assert_array_equal(ax_c.lines[0].get_ydata(), ra.cross_correlation)
    for ax in (ax_a, ax_c):
        band = ax.patches[0]  # axhspan: a rectangle from -bound to +bound in data ordinates
        assert band.get_y() == pytest.approx(-ra.bound)
        assert band.get_y() + band.get_height() == pytest.approx(ra.bound)
    assert "Ljung-Box" in ax_a.get_title()
