"""Validation on data: scores, comparisons, residual analysis and the window check.

Scores are checked against scikit-learn's metrics and a direct computation; the
correlations against numpy's ``correlate`` and an explicit double loop; the tests'
false-alarm rates on white noise against a binomial bound, and their power on
coloured residuals and on an input effect outside the window.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import signal, stats

import ffid
from ffid import TC, KernelFIR, ValidationError, fit_fir
from ffid.estimation.validation import (Comparison, Score, WindowWarning, autocorrelation, compare,
                                        cross_correlation, independence_test, ljung_box, residual_analysis, score,
                                        window_check)

THETA = np.array([0.3, 1.0, 0.5, -0.2, 0.1])  # lags -1..3


def _data(seed: int, n: int = 400, noise: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = np.convolve(u, THETA)[1: n + 1] + noise * rng.standard_normal(n)
    return u, y


def _rejections(p_values: list[float], level: float) -> int:
    return int(np.sum(np.asarray(p_values) < level))


def _binomial_limit(n: int, level: float) -> int:
    """Largest count of false alarms that a correct test exceeds with probability below 1e-3."""
    return int(stats.binom.isf(1e-3, n, level))


# ------------------------------------------------------------------ scores


def test_score_matches_scikit_learn_and_the_definitions():
    metrics = pytest.importorskip("sklearn.metrics")
    u, y = _data(0)
    u2, y2 = _data(1)
    res = fit_fir(u, y, n_ac=1, n_c=3, kernel=TC(1.0, 0.7), noise_variance=0.01)
    s = res.score(u2, y2)
    y_hat = res.predict(u2)
    assert isinstance(s, Score) and s.n_rows == 400 and s.n_records == 1 and s.edges == "zero"
    assert s.r2 == pytest.approx(metrics.r2_score(y2, y_hat), rel=1e-12)
    assert s.rmse == pytest.approx(math.sqrt(metrics.mean_squared_error(y2, y_hat)), rel=1e-12)
    fit = 100 * (1 - np.linalg.norm(y2 - y_hat) / np.linalg.norm(y2 - y2.mean()))
    assert s.fit_percent == pytest.approx(fit, rel=1e-12)
    assert s.fit_percent == pytest.approx(100 * (1 - math.sqrt(1 - s.r2)), rel=1e-12)
    assert s == score(res, u2, y2)
    assert "fit" in str(s) and s.to_dict()["n_rows"] == 400


def test_score_of_several_records_stacks_their_rows():
    u, y = _data(0)
    (ua, ya), (ub, yb) = _data(2, n=150), _data(3, n=220)
    res = fit_fir(u, y, n_ac=1, n_c=3, edges="valid")
    s = res.score([ua, ub], [ya, yb])
    ra, rb = ya[3: 150 - 1], yb[3: 220 - 1]  # rows t = n_c .. N-1-n_ac
    yy = np.concatenate([ra, rb])
    yh = np.concatenate([res.predict(ua), res.predict(ub)])
    assert s.n_rows == yy.size == 146 + 216 and s.n_records == 2 and s.edges == "valid"
    assert s.r2 == pytest.approx(1 - np.sum((yy - yh) ** 2) / np.sum((yy - yy.mean()) ** 2), rel=1e-12)
    # edges can be overridden: all N rows with zero edges
    z = res.score(ua, ya, edges="zero")
    assert z.n_rows == 150 and z.edges == "zero"


def test_kernelfir_score_is_the_r2_of_the_shared_score():
    u, y = _data(0)
    u2, y2 = _data(1)
    est = KernelFIR(n_ac=1, n_c=3, kernel=TC(1.0, 0.7), noise_variance=0.01).fit(u, y)
    assert est.score(u2, y2) == est.result_.score(u2, y2).r2


def test_a_fitted_kernelfir_is_scored_and_compared_as_its_result():
    u, y = _data(0)
    est = KernelFIR(n_ac=1, n_c=3, kernel=TC(1.0, 0.7), noise_variance=0.01).fit(u, y)
    assert score(est, u, y) == est.result_.score(u, y)
    assert compare([est], u, y).names == ("TC",)
    with pytest.raises(TypeError, match="fitted KernelFIR"):
        score(KernelFIR(n_ac=1, n_c=3), u, y)


def test_residual_analysis_of_an_exact_fit_is_refused_by_name():
    u = np.random.default_rng(4).standard_normal(100)
    res = fit_fir(u, 0.0 * u, n_ac=1, n_c=1, noise_variance=1.0)
    with pytest.raises(ValidationError, match="residuals y - F.q. u are constant"):
        res.residual_analysis(u, 0.0 * u, max_lag=5)
    with pytest.raises(ValidationError, match="u must not be constant"):
        res.residual_analysis(np.ones(100), u, max_lag=5)


def test_score_of_a_constant_output_has_no_fit():
    u, y = _data(0)
    res = fit_fir(u, y, n_ac=1, n_c=3)
    s = res.score(u, np.full_like(y, 2.0))
    assert s.fit_percent is None and s.r2 is None and s.rmse > 0


@pytest.mark.parametrize("call, exc, match", [
    (lambda r: r.score(np.ones(10), np.ones(9)), ValidationError, "equal lengths"),
    (lambda r: r.score(np.ones(3), np.ones(3), edges="valid"), ValidationError, "at least 5 samples"),
    (lambda r: r.score(np.ones(10), np.ones(10), edges="both"), ValidationError, "edges"),
    (lambda r: r.score([np.ones(10)], [np.ones(10), np.ones(10)]), ValidationError, "same number of records"),
    (lambda r: score(np.ones(5), np.ones(10), np.ones(10)), TypeError, "model must be a FIRResult"),
    (lambda r: r.score(np.array([1.0, np.nan, 2.0]), np.ones(3)), ValidationError, "finite"),
])
def test_score_bad_input(call, exc, match):
    res = fit_fir(*_data(0), n_ac=1, n_c=3)
    with pytest.raises(exc, match=match):
        call(res)


# -------------------------------------------------------------- comparison


def test_compare_orders_models_best_first_and_prints_a_table():
    u, y = _data(0, noise=0.5)
    u2, y2 = _data(1, noise=0.5)
    good = fit_fir(u, y, n_ac=1, n_c=3)
    wide = fit_fir(u, y, n_ac=20, n_c=20)
    bad = fit_fir(u, y, n_ac=0, n_c=0)
    table = compare({"wide": wide, "bad": bad, "good": good}, u2, y2)
    assert isinstance(table, Comparison)
    fits = [r.score.fit_percent for r in table.rows]
    assert fits == sorted(fits, reverse=True)
    assert table.best.name == "good" and table.names[-1] == "bad"
    assert table["wide"].score == wide.score(u2, y2)
    assert table["good"].log_marginal_likelihood is None and table["good"].description == "least squares"
    text = str(table).splitlines()
    assert text[0].split()[:2] == ["model", "fit"] and text[2].startswith("good")
    md = table.to_markdown().splitlines()
    assert md[0].startswith("| model |") and len(md) == 2 + 3 and md[2].startswith("| good |")
    assert [m["name"] for m in table.to_dict()["models"]] == list(table.names)
    np.testing.assert_array_equal(table.predictions["bad"][0], bad.predict(u2))
    np.testing.assert_array_equal(table.y[0], y2)


def test_compare_names_a_list_of_models():
    u, y = _data(0)
    ls = fit_fir(u, y, n_ac=1, n_c=3)
    tc = fit_fir(u, y, n_ac=1, n_c=3, kernel=TC(1.0, 0.7), noise_variance=0.01)
    tc2 = fit_fir(u, y, n_ac=1, n_c=3, kernel=TC(1.0, 0.3), noise_variance=0.01)
    table = ffid.compare([ls, tc, tc2], u, y)
    assert set(table.names) == {"LS", "TC (1)", "TC (2)"}
    assert table["TC (1)"].log_marginal_likelihood == tc.log_marginal_likelihood
    assert set(compare([ls, tc], u, y, names=["a", "b"]).names) == {"a", "b"}
    with pytest.raises(ValidationError, match="one name per model"):
        compare([ls, tc], u, y, names=["a"])
    with pytest.raises(ValidationError, match="distinct"):
        compare([ls, tc], u, y, names=["a", "a"])
    with pytest.raises(ValidationError, match="names must not be given"):
        compare({"a": ls}, u, y, names=["a"])
    with pytest.raises(ValidationError, match="at least one model"):
        compare([], u, y)
    with pytest.raises(TypeError, match="models must be"):
        compare(ls, u, y)


# ------------------------------------------------------- correlations, tests


def test_autocorrelation_matches_numpy_correlate():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(300) + 0.3
    r = autocorrelation(x, 10)
    xc = x - x.mean()
    full = np.correlate(xc, xc, mode="full")[xc.size - 1:]
    np.testing.assert_allclose(r, full[:11] / full[0], rtol=1e-12)
    # two records: sums pooled, centred by the common mean
    a, b = x[:120], x[120:]
    m = x.mean()
    num = [np.sum((a[k:] - m) * (a[:a.size - k] - m)) + np.sum((b[k:] - m) * (b[:b.size - k] - m)) for k in range(4)]
    np.testing.assert_allclose(autocorrelation([a, b], 3), np.array(num) / np.sum((x - m) ** 2), rtol=1e-12)


def test_cross_correlation_matches_a_double_loop():
    rng = np.random.default_rng(8)
    n = 200
    u = rng.standard_normal(n)
    e = np.roll(u, 3) + rng.standard_normal(n)  # e(t) ~ u(t - 3)
    r = cross_correlation(e, u, 5)
    ec, uc = e - e.mean(), u - u.mean()
    ref = []
    for k in range(-5, 6):
        ref.append(sum(ec[t] * uc[t - k] for t in range(n) if 0 <= t - k < n) / n)
    ref = np.array(ref) / math.sqrt(np.mean(ec ** 2) * np.mean(uc ** 2))
    np.testing.assert_allclose(r, ref, rtol=1e-12)
    assert int(np.argmax(r)) == 5 + 3  # the peak is at lag k = 3: e(t) with u(t - 3)


def test_ljung_box_and_independence_by_their_formulas():
    rng = np.random.default_rng(9)
    e = rng.standard_normal(500)
    r = autocorrelation(e, 8)
    q, p, dof = ljung_box(r, 500)
    ref = 500 * 502 * sum(r[k] ** 2 / (500 - k) for k in range(1, 9))
    assert q == pytest.approx(ref, rel=1e-12) and dof == 8 and p == pytest.approx(stats.chi2.sf(ref, 8))
    r_eu = cross_correlation(e, rng.standard_normal(500), 4)
    s, p, dof = independence_test(r_eu, np.r_[1.0, np.zeros(8)], 500)  # white input: T = I
    assert s == pytest.approx(500 * np.sum(r_eu ** 2), rel=1e-12) and dof == 9
    with pytest.raises(ValidationError, match="max_lag < n"):
        ljung_box(r, 5)
    with pytest.raises(ValidationError, match="r_uu must hold"):
        independence_test(r_eu, np.ones(3), 500)


def test_false_alarm_rates_on_white_residuals_stay_within_a_binomial_bound():
    """200 seeds, 1 % level: white residuals independent of a coloured input."""
    level, runs = 0.01, 200
    lb, ind = [], []
    for seed in range(runs):
        rng = np.random.default_rng([11, seed])
        e = rng.standard_normal(600)
        u = signal.lfilter([1.0], [1.0, -0.8], rng.standard_normal(600))  # coloured input
        lb.append(ljung_box(autocorrelation(e, 20), 600)[1])
        ind.append(independence_test(cross_correlation(e, u, 10), autocorrelation(u, 20), 600)[1])
    limit = _binomial_limit(runs, level)
    assert _rejections(lb, level) <= limit
    assert _rejections(ind, level) <= limit


def test_residual_analysis_of_a_correct_model_rarely_rejects():
    """The whole route (fit, then residuals on fresh data): 200 seeds at 1 %."""
    level, runs, white = 0.01, 200, []
    for seed in range(runs):
        u, y = _data(100 + seed, n=800)
        u2, y2 = _data(10_000 + seed, n=800)
        ra = fit_fir(u, y, n_ac=1, n_c=3).residual_analysis(u2, y2, max_lag=20, level=level)
        white.append(ra.ljung_box_p)
    assert _rejections(white, level) <= _binomial_limit(runs, level)


def test_residual_analysis_detects_coloured_residuals_and_an_unmodelled_input_lag():
    for seed in range(20):
        rng = np.random.default_rng([12, seed])
        u = rng.standard_normal(600)
        v = signal.lfilter([1.0], [1.0, -0.5], 0.2 * rng.standard_normal(600))  # AR(1) noise
        y = np.convolve(u, THETA)[1:601] + v
        ra = fit_fir(u, y, n_ac=1, n_c=3).residual_analysis(u, y)
        assert not ra.white and ra.ljung_box_p < 1e-6
        # an effect at lag 8, outside the window -1..3, white noise
        y8 = np.convolve(u, THETA)[1:601] + 0.5 * np.r_[np.zeros(8), u[:-8]] + 0.1 * rng.standard_normal(600)
        r8 = fit_fir(u, y8, n_ac=1, n_c=3).residual_analysis(u, y8, max_lag=10)
        assert not r8.independent
        assert int(r8.cross_lags[np.argmax(np.abs(r8.cross_correlation))]) == 8


def test_residual_analysis_fields_and_summary():
    u, y = _data(0)
    res = fit_fir(u, y, n_ac=1, n_c=3)
    ra = res.residual_analysis(u, y, max_lag=10)
    assert ra.to_dict() == residual_analysis(res, u, y, max_lag=10).to_dict()
    np.testing.assert_allclose(ra.residuals[0], y - res.predict(u))
    assert ra.lags.tolist() == list(range(11)) and ra.cross_lags.tolist() == list(range(-10, 11))
    assert ra.autocorrelation[0] == pytest.approx(1.0)
    assert ra.bound == pytest.approx(stats.norm.ppf(0.995) / math.sqrt(400)) and ra.n_samples == 400
    assert ra.bound == pytest.approx(2.576 / 20, rel=1e-3)
    # least squares: residuals orthogonal to u(t - k) for k in the window (zero edges); after
    # centring the correlation there is only the product of the means, far inside the bound
    inside = np.abs(ra.cross_correlation[10 - 1: 10 + 4])
    assert np.max(inside) < 0.01 * ra.bound < np.max(np.abs(ra.cross_correlation))
    text = ra.summary()
    assert "Ljung-Box" in text and ("white" in text) and len(text.splitlines()) == 2
    assert ra.to_dict()["white"] == ra.white
    valid = fit_fir(u, y, n_ac=1, n_c=3, edges="valid").residual_analysis(u, y, max_lag=5)
    assert valid.n_samples == 396 and valid.times[0].tolist() == list(range(3, 399))


@pytest.mark.parametrize("kwargs, match", [
    ({"max_lag": 0}, "max_lag must be an integer >= 1"),
    ({"max_lag": -1}, "max_lag"),
    ({"max_lag": 300}, "below half the number of residuals"),
    ({"level": 1.5}, r"level must be in \(0, 1\)"),
    ({"level": 0.0}, "level"),
])
def test_residual_analysis_bad_input(kwargs, match):
    u, y = _data(0)
    with pytest.raises(ValidationError, match=match):
        fit_fir(u, y, n_ac=1, n_c=3).residual_analysis(u, y, **kwargs)


# ------------------------------------------------------------- window check


class _Model:
    def __init__(self, coef, n_ac, std=None):
        self.coef = np.asarray(coef, dtype=float)
        self.lags = np.arange(-n_ac, self.coef.size - n_ac)
        self.std = None if std is None else np.asarray(std, dtype=float)


def test_window_check_shares_by_their_definition():
    coef = np.zeros(41)  # lags -20..20: outer 10 % = 2 lags per side
    coef[20] = 3.0
    coef[0], coef[1] = 0.5, 0.25    # lags -20, -19
    coef[-1] = 0.1                  # lag 20
    total = float(coef @ coef)
    wc = window_check(_Model(coef, 20))
    assert wc.anticausal_lags == wc.causal_lags == 2 and not wc.used_band
    assert wc.anticausal_share == pytest.approx((0.25 + 0.0625) / total)
    assert wc.causal_share == pytest.approx(0.01 / total)
    assert not wc.anticausal_decayed and wc.causal_decayed and not wc.ok
    assert (wc.suggested_n_ac, wc.suggested_n_c) == (40, 20)
    assert "try n_ac=40, n_c=20" in str(wc)
    # with a band: lag -20 is within 2 std and does not count
    std = np.full(41, 0.1)
    std[0] = 0.3
    wb = window_check(_Model(coef, 20, std))
    assert wb.used_band and wb.anticausal_significant == 1
    assert wb.anticausal_share == pytest.approx(0.0625 / total)
    assert wb.causal_significant == 0 and wb.causal_share == 0.0
    with pytest.warns(WindowWarning, match="not decayed"):
        wc.warn()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        window_check(_Model(coef, 20), threshold=0.5).warn()  # decayed: silent


def test_window_check_without_a_side_and_bad_input():
    wc = window_check(_Model([1.0, 0.5, 0.2], 0))
    assert wc.anticausal_share is None and wc.anticausal_lags == 0 and wc.anticausal_decayed
    assert wc.causal_lags == 1 and wc.causal_share == pytest.approx(0.04 / 1.29)
    assert "anti-causal: no lags" in str(wc)
    with pytest.raises(ValidationError, match=r"fraction must be in \(0, 1\]"):
        window_check(_Model([1.0], 0), fraction=2.0)
    with pytest.raises(ValidationError, match="n_std"):
        window_check(_Model([1.0], 0), n_std=-1)
    with pytest.raises(ValidationError, match="threshold"):
        window_check(_Model([1.0], 0), threshold=0)
    with pytest.raises(ValidationError, match="std must have the shape"):
        window_check(_Model([1.0, 2.0], 0), std=[1.0])


def test_window_check_of_estimates_with_a_short_and_a_long_window():
    rng = np.random.default_rng(3)
    n = 1000
    u = rng.standard_normal(n)
    taps = 0.9 ** np.arange(1, 121)    # slow causal decay, lags 1..120
    y = np.convolve(u, np.r_[0.0, taps])[:n] + 0.05 * rng.standard_normal(n)
    short = fit_fir(u, y, n_ac=5, n_c=10, kernel=TC(1.0, 0.9), noise_variance=0.0025)
    long = fit_fir(u, y, n_ac=5, n_c=120, kernel=TC(1.0, 0.9), noise_variance=0.0025)
    ws, wl = short.window_check(), long.window_check()
    assert not ws.causal_decayed and ws.suggested_n_c == 20
    assert ws.anticausal_decayed and ws.suggested_n_ac == 5
    assert wl.ok and wl.used_band
    assert wl == window_check(long)
