"""fit_fir / KernelFIR / FIRResult.predict with edges="periodic" and period averaging."""

import numpy as np
import pytest

import ffid
from ffid.util.validation import ValidationError

N_AC, N_C, P, M = 3, 4, 48, 5


def _periodic_data(seed, sigma=0.1, m=M):
    rng = np.random.default_rng(seed)
    theta = rng.standard_normal(N_AC + N_C + 1)
    u = np.tile(rng.standard_normal(P), m)
    # steady state: y(t) = sum_k theta_k u(t - k) with u periodic (np.roll, independent of ffid)
    clean = sum(c * np.roll(u, k) for c, k in zip(theta, range(-N_AC, N_C + 1)))
    return theta, u, clean, clean + sigma * rng.standard_normal(u.size)


def test_least_squares_on_noise_free_periodic_data_is_exact_and_predict_reproduces_y():
    theta, u, clean, _ = _periodic_data(0)
    res = ffid.fit_fir(u, clean, n_ac=N_AC, n_c=N_C, edges="periodic", noise_variance=1.0)
    np.testing.assert_allclose(res.coef, theta, rtol=0, atol=1e-12)
    assert res.edges == "periodic" and res.n_samples == u.size and res.period is None
    np.testing.assert_allclose(res.predict(u), clean, rtol=0, atol=1e-11)
    # one period of the input gives the steady-state output over one period
    np.testing.assert_allclose(res.predict(u[:P]), clean[:P], rtol=0, atol=1e-11)
    # with zero edges, predict has the start-up transient that the periodic rows do not
    assert np.max(np.abs(res.predict(u, edges="zero")[:N_C] - clean[:N_C])) > 1e-3
    model = ffid.KernelFIR(n_ac=N_AC, n_c=N_C, edges="periodic", noise_variance=1.0).fit(u, clean)
    assert model.score(u, clean) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("compression", ["qr", "gram"])
def test_averaged_period_gives_the_estimate_of_all_periods(compression):
    """For a periodic input, Phi^T Phi of M periods is M times that of one, and Phi^T y is M times
    that of the averaged y: least squares on the average equals least squares on everything, and
    ReLS with noise variance sigma^2 / M on the average equals ReLS with sigma^2 on everything."""
    _, u, _, y = _periodic_data(1)
    full = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", noise_variance=1.0, compression=compression)
    avg = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", period=P, noise_variance=1.0,
                       compression=compression)
    np.testing.assert_allclose(avg.coef, full.coef, rtol=0, atol=1e-12)
    assert avg.period == P and avg.n_periods == M and avg.n_samples == P
    kern = ffid.TC(scale=2.0, decay=0.7)
    rels_full = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", kernel=kern, noise_variance=0.01)
    rels_avg = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", kernel=kern, period=P,
                            noise_variance=0.01 / M)
    np.testing.assert_allclose(rels_avg.coef, rels_full.coef, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rels_avg.cov, rels_full.cov, rtol=1e-9, atol=1e-15)


def test_noise_variance_from_the_periods():
    _, u, _, y = _periodic_data(2, sigma=0.2)
    res = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", period=P, noise_variance="periods")
    py = y.reshape(M, P)
    expected = np.sum((py - py.mean(axis=0)) ** 2) / (P * (M - 1)) / M
    assert res.noise_variance == pytest.approx(expected, rel=1e-12)
    assert res.noise_variance_method == "periods"
    assert res.to_dict()["period"] == P and res.to_dict()["n_periods"] == M
    tuned = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", period="auto", kernel=ffid.TC(),
                         tune="ml", noise_variance="periods")
    assert tuned.period == P and tuned.noise_variance == pytest.approx(expected, rel=1e-12)
    assert tuned.noise_variance_method == "periods" and tuned.tuning.noise_variance_method == "periods"


def test_several_records_of_periods():
    _, u1, _, y1 = _periodic_data(3)
    _, u2, _, y2 = _periodic_data(4)
    res = ffid.fit_fir([u1, u2], [y1, y2], n_ac=N_AC, n_c=N_C, edges="periodic", period=P,
                       noise_variance="periods")
    assert res.n_records == 2 and res.n_samples == 2 * P and res.n_periods == M
    with pytest.raises(ValidationError, match=r"same number of periods of 48 samples .*; got \[5, 3\]"):
        ffid.fit_fir([u1, u2[: 3 * P]], [y1, y2[: 3 * P]], n_ac=N_AC, n_c=N_C, edges="periodic", period=P)


def test_saved_periodic_model_round_trips(tmp_path):
    _, u, _, y = _periodic_data(5)
    res = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", period=P, kernel=ffid.TC(),
                       noise_variance="periods")
    back = ffid.load_model(ffid.save_model(res, tmp_path / "m.json")).result
    assert back.edges == "periodic" and back.noise_variance_method == "periods"
    np.testing.assert_array_equal(back.coef, res.coef)


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(period=P), r"period applies to edges='periodic' \(records of whole periods\); got edges='zero'"),
    (dict(edges="periodic", noise_variance="periods"), r"noise_variance='periods' needs period="),
    (dict(edges="periodic", period=50), r"u must hold whole periods: its length 240 is not a multiple of period=50"),
    (dict(edges="periodic", period=240, noise_variance="periods"), "needs at least 2 periods in each record"),
    (dict(edges="periodic", period="guess"), "period must be a positive integer, 'auto' or None; got 'guess'"),
    (dict(edges="periodic", period=-1), "period must be a positive integer"),
])
def test_bad_period_options_are_named(kwargs, pattern):
    _, u, _, y = _periodic_data(6)
    with pytest.raises(ValidationError, match=pattern):
        ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, **kwargs)


def test_auto_period_needs_a_periodic_input():
    rng = np.random.default_rng(7)
    u = rng.standard_normal(200)
    with pytest.raises(ValidationError, match="period='auto' found no period in u"):
        ffid.fit_fir(u, u, n_ac=1, n_c=1, edges="periodic", period="auto")


def test_noise_free_periods_refuse_the_period_noise_variance():
    _, u, clean, _ = _periodic_data(8)
    with pytest.raises(ValidationError, match="found no variation of y between the periods"):
        ffid.fit_fir(u, clean, n_ac=N_AC, n_c=N_C, edges="periodic", period=P, noise_variance="periods")


def test_window_longer_than_the_period_is_refused():
    _, u, _, y = _periodic_data(9)
    with pytest.raises(ValidationError, match=r"period must be at least n_ac \+ n_c \+ 1 = 50 samples \(a period at "
                                              r"least as long as the lag window\); got period=48"):
        ffid.fit_fir(u, y, n_ac=25, n_c=24, edges="periodic", period=P)
    with pytest.raises(ValidationError, match="u must have at least 241 samples for edges='periodic'"):
        ffid.fit_fir(u, y, n_ac=120, n_c=120, edges="periodic")
