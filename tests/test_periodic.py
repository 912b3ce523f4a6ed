"""Periodic excitation (ffid.periodic): the period from the data, averaging over periods, the
noise variance from the period-to-period variation."""

import numpy as np
import pytest
import scipy.signal

from ffid.periodic import detect_period, period_average
from ffid.util.validation import ValidationError


def multisine(period, harmonics, rng):
    """Random-phase multisine with the given harmonics of 1/period (exactly periodic)."""
    t = np.arange(period)
    phases = rng.uniform(0, 2 * np.pi, len(harmonics))
    return np.sum(np.cos(2 * np.pi * np.outer(t, harmonics) / period + phases), axis=1)


def _signal(kind, rng):
    if kind == "multisine":
        return multisine(128, np.arange(1, 20), rng)  # lowpass: strongly correlated neighbours
    if kind == "broadband multisine":
        return multisine(100, np.arange(1, 50), rng)
    return rng.standard_normal(97)  # periodic noise


@pytest.mark.parametrize("kind", ["multisine", "broadband multisine", "periodic noise"])
@pytest.mark.parametrize("n_periods, snr", [(2, None), (3, None), (8, None), (2, 10.0), (3, 2.0), (8, 2.0)])
def test_detect_period_of_periodic_signals(kind, n_periods, snr):
    for seed in range(5):
        rng = np.random.default_rng([seed, n_periods])
        one = _signal(kind, rng)
        x = np.tile(one, n_periods)
        if snr is not None:
            x = x + rng.standard_normal(x.size) * np.sqrt(one.var() / snr)
        found = detect_period(x)
        assert found is not None and found.period == one.size, (seed, found)
        assert found.n_periods == n_periods
        if snr is None:
            assert found.correlation == pytest.approx(1.0, abs=1e-12)
        else:
            # correlation about S / (S + N) = snr / (1 + snr), within the sampling error
            assert found.correlation == pytest.approx(snr / (1 + snr), abs=0.12)


def test_detect_period_with_an_offset_and_a_partial_last_period():
    rng = np.random.default_rng(4)
    x = 5.0 + np.tile(rng.standard_normal(60), 5)[:270]
    found = detect_period(x)
    assert found.period == 60 and found.n_periods == 4


def test_exact_period_preferred_to_a_near_one():
    """A sine of 10.5 samples repeats exactly after 21 and nearly (0.95) after 10 or 11."""
    found = detect_period(np.sin(2 * np.pi * np.arange(1000) / 10.5))
    assert found.period == 21 and found.correlation == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("kind", ["white", "ar1", "random walk", "chirp", "ramp", "one period"])
def test_detect_period_of_aperiodic_signals_is_none(kind):
    for seed in range(10):
        rng = np.random.default_rng(seed)
        x = {
            "white": lambda: rng.standard_normal(1000),
            "ar1": lambda: scipy.signal.lfilter([1.0], [1.0, -0.95], rng.standard_normal(2000)),
            "random walk": lambda: np.cumsum(rng.standard_normal(1000)),
            "chirp": lambda: np.cos(2 * np.pi * 50 * np.linspace(0, 1, 2000) ** 2 + rng.uniform(0, 6)),
            "ramp": lambda: np.arange(100.0) + rng.standard_normal(100) * 0.01,
            "one period": lambda: rng.standard_normal(300),  # less than two periods of anything
        }[kind]()
        assert detect_period(x) is None, seed


def test_detect_period_of_a_constant_is_none_and_bad_input_is_named():
    assert detect_period(np.ones(50)) is None
    x = np.tile(np.random.default_rng(0).standard_normal(20), 4)
    assert detect_period(x, max_period=15) is None  # the period is outside the range
    assert detect_period(x, min_period=25) is not None and detect_period(x, min_period=25).period == 40
    for kwargs, pattern in [({"min_period": 0}, "min_period must be an integer >= 1; got 0"),
                            ({"max_period": 1, "min_period": 2}, "max_period must be an integer >= min_period=2"),
                            ({"min_correlation": 1.5}, r"min_correlation must be a number in \(0, 1\]; got 1.5")]:
        with pytest.raises(ValidationError, match=pattern):
            detect_period(x, **kwargs)
    with pytest.raises(ValidationError, match="x"):
        detect_period([1.0, np.nan])


# ------------------------------------------------------------------ averaging


def test_period_average_is_the_mean_of_the_periods():
    rng = np.random.default_rng(1)
    u, y = rng.standard_normal(60), rng.standard_normal(60)
    avg = period_average(u, y, 20)
    pu, py = u.reshape(3, 20), y.reshape(3, 20)
    np.testing.assert_allclose(avg.u[0], (pu[0] + pu[1] + pu[2]) / 3, rtol=1e-15)
    np.testing.assert_allclose(avg.y[0], (py[0] + py[1] + py[2]) / 3, rtol=1e-15)
    # sample variance across periods, pooled over the time points: sum of the per-time variances / P
    var_t = np.var(py, axis=0, ddof=1)
    assert avg.noise_variance == pytest.approx(var_t.mean(), rel=1e-13)
    assert avg.dof == 40 and avg.n_periods == (3,) and avg.period == 20
    assert avg.noise_variance_of_mean == pytest.approx(var_t.mean() / 3, rel=1e-13)
    assert avg.input_variance == pytest.approx(np.var(pu, axis=0, ddof=1).mean(), rel=1e-13)


def test_period_noise_variance_does_not_depend_on_the_periodic_part():
    """The periodic (model) part of y drops out exactly: only the noise is left."""
    rng = np.random.default_rng(2)
    v = rng.standard_normal(400) * 0.3
    signal = np.tile(rng.standard_normal(50) * 100, 8)
    a = period_average(np.tile(np.ones(50), 8), v, 50)
    b = period_average(np.tile(np.ones(50), 8), signal + v, 50)
    assert b.noise_variance == pytest.approx(a.noise_variance, rel=1e-9)
    assert b.input_variance == 0.0


@pytest.mark.parametrize("noise", ["gauss", "uniform"])
def test_period_noise_variance_is_unbiased(noise):
    """Seeded Monte Carlo: the mean of hat sigma^2 over R runs is within 4 standard errors of
    sigma^2 (CLT; Var hat sigma^2 = 2 sigma^4 / dof for Gaussian noise, less for uniform)."""
    sigma2, period, m, runs = 0.7, 16, 3, 2000
    rng = np.random.default_rng(12)
    u = np.tile(rng.standard_normal(period), m)
    s = np.tile(rng.standard_normal(period), m)
    values = np.empty(runs)
    for r in range(runs):
        if noise == "gauss":
            v = rng.standard_normal(u.size) * np.sqrt(sigma2)
        else:
            v = rng.uniform(-1, 1, u.size) * np.sqrt(3 * sigma2)
        values[r] = period_average(u, s + v, period).noise_variance
    dof = period * (m - 1)
    se = sigma2 * np.sqrt(2.0 / dof / runs)
    assert abs(values.mean() - sigma2) < 4 * se
    # not a biased variant: dividing by P M (the maximum-likelihood form) is off by (M - 1) / M
    assert abs(values.mean() * (m - 1) / m - sigma2) > 4 * se


def test_averaging_divides_the_noise_variance_by_the_number_of_periods():
    """Seeded Monte Carlo: the noise left in the averaged period has variance sigma^2 / M
    (within 4 standard errors of the chi-square mean), and hat sigma^2 / M estimates it."""
    sigma2, period, m, runs = 2.0, 32, 5, 400
    rng = np.random.default_rng(13)
    s = rng.standard_normal(period)
    u = np.tile(rng.standard_normal(period), m)
    left, estimated = np.empty(runs), np.empty(runs)
    for r in range(runs):
        avg = period_average(u, np.tile(s, m) + rng.standard_normal(u.size) * np.sqrt(sigma2), period)
        left[r] = np.mean((avg.y[0] - s) ** 2)
        estimated[r] = avg.noise_variance_of_mean
    target = sigma2 / m
    assert abs(left.mean() - target) < 4 * target * np.sqrt(2.0 / (period * runs))
    assert abs(estimated.mean() - target) < 4 * target * np.sqrt(2.0 / (period * (m - 1) * runs))


def test_period_average_of_several_records_pools_the_variation():
    rng = np.random.default_rng(3)
    us = [rng.standard_normal(40), rng.standard_normal(60)]
    ys = [rng.standard_normal(40), rng.standard_normal(60)]
    avg = period_average(us, ys, 20)
    ss = sum(np.sum((y.reshape(-1, 20) - y.reshape(-1, 20).mean(axis=0)) ** 2) for y in ys)
    assert avg.n_periods == (2, 3) and avg.dof == 20 * 1 + 20 * 2
    assert avg.noise_variance == pytest.approx(ss / 60, rel=1e-13)
    with pytest.raises(ValidationError, match=r"same number of periods .*; got \[2, 3\]"):
        avg.noise_variance_of_mean
    one = period_average(np.ones(20), np.ones(20), 20)
    assert one.noise_variance is None and one.noise_variance_of_mean is None and one.dof == 0


@pytest.mark.parametrize("args, pattern", [
    ((np.ones(50), np.ones(50), 20), r"u must hold whole periods: its length 50 is not a multiple of period=20 "
                                     r"\(2 periods and 10 samples; trim the record to 40 samples"),
    ((np.ones(40), np.ones(20), 20), "u and y must have equal lengths; got 40 and 20"),
    ((np.ones(40), np.ones(40), 0), "period must be a positive integer"),
    ((np.ones(40), np.ones(40), 2.5), "period must be a positive integer"),
    (([np.ones(40)], [np.ones(40), np.ones(40)], 20), "u and y must hold the same number of records"),
])
def test_period_average_bad_input(args, pattern):
    with pytest.raises(ValidationError, match=pattern):
        period_average(*args)
