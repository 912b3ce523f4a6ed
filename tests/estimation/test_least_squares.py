"""Least squares by the orthogonal factorisation (paper eq. 3, note 11; ffid.estimation.least_squares)."""

import warnings

import numpy as np
import pytest

import ffid
from ffid import LagWindow, TC, fit_fir, regressor
from tests.estimation.common import SCALES, fir_signals, scaled_signals


def test_ls_matches_numpy_lstsq_and_noise_estimate():
    u, y, w, _ = fir_signals(4, n=200)
    phi = regressor(u, w)
    ref, rss, *_ = np.linalg.lstsq(phi, y, rcond=None)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c)
    np.testing.assert_allclose(res.coef, ref, rtol=1e-10, atol=1e-12)
    assert res.kernel is None and res.log_marginal_likelihood is None
    np.testing.assert_allclose(res.cov, res.noise_variance * np.linalg.inv(phi.T @ phi), rtol=1e-8)
    assert res.estimator == "ls"
    assert res.noise_variance == pytest.approx(rss[0] / (200 - w.n_theta), rel=1e-10)
    assert res.noise_variance_method == "ls-residuals"


def test_rank_deficient_least_squares_warns():
    u = np.ones(50)  # constant input, valid rows: all columns equal, only their sum is identifiable
    y = np.ones(50)
    with pytest.warns(ffid.NumericalWarning, match="rank deficient"):
        fit_fir(u, y, n_ac=1, n_c=1, edges="valid", noise_variance=1.0)


def test_constant_input_warns_for_least_squares_and_is_fine_for_rels():
    """A constant u makes the valid-row columns collinear.

    Least squares cannot separate the lags: it warns (NumericalWarning) and
    returns the minimum-norm solution, whose sum of taps is still right (the
    DC gain is what a constant input identifies). ReLS separates the lags
    through the prior, without a warning. With edges="zero" the edge
    transients identify every lag (a step experiment), so no warning at all.
    """
    u = np.full(200, 2.0)
    y = 1.5 * u + 0.01 * np.random.default_rng(1).standard_normal(200)
    with pytest.warns(ffid.NumericalWarning, match="rank deficient"):
        ls = fit_fir(u, y, n_ac=1, n_c=2, edges="valid", noise_variance=0.01)
    assert ls.coef.sum() == pytest.approx(1.5, abs=1e-2)
    rels = fit_fir(u, y, n_ac=1, n_c=2, edges="valid", kernel=TC(), noise_variance=0.01)
    assert np.all(np.isfinite(rels.coef)) and rels.coef.sum() == pytest.approx(1.5, abs=1e-2)
    step = fit_fir(u, y, n_ac=1, n_c=2, edges="zero")
    assert np.all(np.isfinite(step.coef))


def test_badly_conditioned_regressor_of_a_smooth_reference():
    """A smooth reference makes Phi nearly rank deficient (cond ~1e11 here).

    Least squares by the orthogonal factorisation still gives the minimal
    residual to a relative 1e-8 (the coefficients themselves are not
    determined to that accuracy, as expected); ReLS is accurate and well posed.
    """
    t = np.arange(600)
    r = np.sin(np.pi * t / 600) ** 4  # a smooth point-to-point profile
    taps = np.array([0.2, 1.0, -0.3, 0.1, 0.05])  # lags -1..3
    y = np.convolve(r, taps)[1:601] + 1e-6 * np.random.default_rng(3).standard_normal(600)
    window = LagWindow(6, 12)
    phi = ffid.regressor(r, window)
    assert np.linalg.cond(phi) > 1e8
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ffid.NumericalWarning)  # may warn of rank deficiency: allowed
        ls = fit_fir(r, y, n_ac=6, n_c=12, noise_variance=1e-12)
    best = np.linalg.lstsq(phi, y, rcond=None)[0]
    rss_best = np.sum((y - phi @ best) ** 2)
    rss_ls = np.sum((y - phi @ ls.coef) ** 2)
    assert rss_ls <= rss_best * (1 + 1e-6) + 1e-24
    rels = fit_fir(r, y, n_ac=6, n_c=12, kernel=TC(scale=1.0, decay=0.7), noise_variance=1e-12)
    assert np.all(np.isfinite(rels.coef)) and np.all(np.isfinite(rels.cov))
    assert np.sum((y - phi @ rels.coef) ** 2) < 10 * rss_best + 1e-9
    assert np.abs(phi @ rels.coef - phi @ np.r_[np.zeros(5), taps, np.zeros(9)]).max() < 1e-4


@pytest.mark.parametrize("a", SCALES)
def test_least_squares_scales_with_the_signals(a):
    u, y = scaled_signals()
    base = fit_fir(u, y, n_ac=2, n_c=6)
    np.testing.assert_allclose(fit_fir(u, a * y, n_ac=2, n_c=6).coef, a * base.coef, rtol=1e-10, atol=0)
    np.testing.assert_allclose(fit_fir(a * u, y, n_ac=2, n_c=6).coef, base.coef / a, rtol=1e-10, atol=0)
    assert fit_fir(u, a * y, n_ac=2, n_c=6).noise_variance == pytest.approx(a * a * base.noise_variance, rel=1e-10)
