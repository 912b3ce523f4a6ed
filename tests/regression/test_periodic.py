"""edges="periodic": the circular regressor, its Gram statistics, compression and folds."""

import numpy as np
import pytest

from ffid.regression import Folds, LagWindow, RegressionData, regressor, row_times
from ffid.regression.gram import regression_statistics
from ffid.regression.regressor import regression_block
from ffid.util.validation import ValidationError


def phi_by_roll(u, n_ac, n_c):
    """Column of lag k is u(t - k) modulo N, i.e. numpy.roll(u, k); independent of the library."""
    return np.column_stack([np.roll(u, k) for k in range(-n_ac, n_c + 1)])


@pytest.mark.parametrize("n, n_ac, n_c", [(8, 3, 4), (9, 0, 0), (13, 5, 0), (13, 0, 6), (40, 6, 3), (7, 3, 3)])
def test_circular_regressor_is_numpy_roll(n, n_ac, n_c):
    rng = np.random.default_rng(n + 10 * n_ac + 100 * n_c)
    u, y = rng.standard_normal(n), rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    phi = regressor(u, w, edges="periodic")
    np.testing.assert_array_equal(phi, phi_by_roll(u, n_ac, n_c))
    block = regression_block(u, y, w, "periodic")
    assert block.flags.f_contiguous
    np.testing.assert_array_equal(block, np.column_stack([phi_by_roll(u, n_ac, n_c), y]))
    assert row_times(n, w, "periodic").tolist() == list(range(n))


def test_periodic_rows_of_a_long_periodic_record_equal_the_zero_edge_rows_in_steady_state():
    """Inside a record of several periods, the periodic and zero-edge rows agree where neither
    needs a sample outside the record; the periodic ones also hold the wrapped edges."""
    rng = np.random.default_rng(3)
    period = rng.standard_normal(20)
    u = np.tile(period, 4)
    w = LagWindow(4, 5)
    phi_p = regressor(u, w, edges="periodic")
    np.testing.assert_array_equal(phi_p[5:-4], regressor(u, w, edges="valid"))
    # the first period's rows wrap around into the last period: they equal the second period's rows
    np.testing.assert_array_equal(phi_p[:20], phi_p[20:40])


@pytest.mark.parametrize("seed", range(6))
def test_gram_statistics_equal_the_formed_circular_regressor(seed):
    rng = np.random.default_rng(seed)
    n_ac, n_c = rng.integers(0, 8, size=2)
    w = LagWindow(int(n_ac), int(n_c))
    lengths = rng.integers(w.n_theta, w.n_theta + 60, size=rng.integers(1, 4))
    us = [rng.standard_normal(n) * rng.uniform(0.1, 10) + rng.uniform(-3, 3) for n in lengths]
    ys = [rng.standard_normal(n) * rng.uniform(0.1, 10) for n in lengths]
    g, c, yty, rows = regression_statistics(us, ys, w, edges="periodic")
    phis = [phi_by_roll(u, w.n_ac, w.n_c) for u in us]
    g0 = sum(p.T @ p for p in phis)
    c0 = sum(p.T @ y for p, y in zip(phis, ys))
    np.testing.assert_array_equal(g, g.T)
    np.testing.assert_allclose(g, g0, rtol=0, atol=1e-12 * np.abs(g0).max())
    scale = max(np.linalg.norm(u) * np.linalg.norm(y) for u, y in zip(us, ys))
    np.testing.assert_allclose(c, c0, rtol=0, atol=1e-12 * scale)
    assert yty == pytest.approx(sum(float(y @ y) for y in ys), rel=1e-14)
    assert rows == int(np.sum(lengths))


@pytest.mark.parametrize("compression", ["qr", "gram"])
def test_both_compressions_factor_the_circular_regressor(compression):
    rng = np.random.default_rng(11)
    w = LagWindow(3, 5)
    us = [rng.standard_normal(n) for n in (30, 17)]
    ys = [rng.standard_normal(n) for n in (30, 17)]
    data = RegressionData.from_signals(us, ys, w, edges="periodic", compression=compression)
    full = np.vstack([np.column_stack([phi_by_roll(u, 3, 5), y]) for u, y in zip(us, ys)])
    assert data.compression == compression and data.edges == "periodic"
    assert data.n_samples == 47
    np.testing.assert_allclose(data.R.T @ data.R, full.T @ full, rtol=1e-12, atol=1e-10)
    lstsq = np.linalg.lstsq(full[:, :-1], full[:, -1], rcond=None)
    assert data.rss_ls == pytest.approx(lstsq[1][0], rel=1e-9)


@pytest.mark.parametrize("compression", ["qr", "gram"])
def test_least_squares_is_exact_on_noise_free_periodic_data(compression):
    """A non-causal FIR in steady state on a periodic input: the periodic regression has no edge
    transient, so least squares recovers the coefficients to rounding (zero edges do not)."""
    from ffid.estimation import estimate

    rng = np.random.default_rng(5)
    n_ac, n_c, period = 4, 6, 64
    theta = rng.standard_normal(n_ac + n_c + 1)
    u_period = rng.standard_normal(period)
    u = np.tile(u_period, 5)
    y_full = np.convolve(u, theta)[n_ac: n_ac + u.size]  # y(t) = sum_k theta_k u(t - k), zero edges
    y_period = y_full[2 * period: 3 * period]                # a period in steady state
    w = LagWindow(n_ac, n_c)
    data = RegressionData.from_signals(u_period, y_period, w, edges="periodic", compression=compression)
    res = estimate(data, noise_variance=1.0)
    np.testing.assert_allclose(res.coef, theta, rtol=0, atol=1e-11)
    zero = estimate(RegressionData.from_signals(u_period, y_period, w, edges="zero"), noise_variance=1.0)
    assert np.max(np.abs(zero.coef - theta)) > 1e-3  # the zero-edge model sees a transient


def test_periodic_folds_are_blocks_of_the_circular_rows():
    rng = np.random.default_rng(2)
    u, y = rng.standard_normal(60), rng.standard_normal(60)
    w = LagWindow(2, 3)
    folds = Folds.from_signals(u, y, w, edges="periodic", n_folds=3)
    phi = phi_by_roll(u, 2, 3)
    theta = rng.standard_normal(w.n_theta)
    assert folds.n_rows == (20, 20, 20) and folds.edges == "periodic"
    for k in range(3):
        rows = slice(20 * k, 20 * (k + 1))
        e = y[rows] - phi[rows] @ theta
        assert folds.validation_error(k, theta) == pytest.approx(float(e @ e), rel=1e-12)
    np.testing.assert_allclose(folds.data.gram, phi.T @ phi, rtol=1e-10, atol=1e-10)


def test_periodic_record_must_be_as_long_as_the_window():
    with pytest.raises(ValidationError, match=r"u must have at least 8 samples for edges='periodic' "
                                              r"\(a period at least as long as the lag window\)"):
        RegressionData.from_signals(np.ones(7), np.ones(7), LagWindow(3, 4), edges="periodic")
    with pytest.raises(ValidationError, match="at least 8 samples"):
        regressor(np.ones(7), LagWindow(3, 4), edges="periodic")
