"""The predicted tracking-error band of closed-loop simulations (TrackingResult.e_std)."""

import pickle

import numpy as np
import pytest

import ffid
from ffid.feedforward import apply_fir
from ffid.feedforward.loop import closed_loop, simulate
from ffid.kernels import TC
from tests.common import U, Y

# T = -0.3 (z - 1.5)/(z^2 - 0.8 z + 0.45), as in test_loop.py
PLANT = ([-0.3, 0.45], [1.0, -0.5, 0.0])
CONTROLLER = ([1.0], [1.0])


class _Filter:
    """A non-causal FIR with a covariance of its coefficients."""

    def __init__(self, coef, n_ac, cov=None):
        self.coef = np.asarray(coef, dtype=float)
        self.lags = np.arange(-n_ac, self.coef.size - n_ac)
        self.cov = cov


def _case(seed, n_ac=2, n_c=3, rank=4):
    rng = np.random.default_rng(seed)
    n = n_ac + n_c + 1
    a = rng.standard_normal((n, rank)) * 0.3
    coef = rng.standard_normal(n)
    r = np.concatenate([np.zeros(3), np.sin(np.linspace(0, np.pi, 20)) ** 2, np.ones(4)])
    return _Filter(coef, n_ac, a @ a.T), r


@pytest.mark.parametrize("settle, rank", [(0, 6), (7, 6), (5, 2)])
def test_equals_the_linear_map_formed_by_simulating_unit_coefficients(settle, rank):
    filt, r = _case([4, settle, rank], rank=rank)
    loop = closed_loop(PLANT, CONTROLLER)
    res = simulate(loop, r, feedforward=filt, settle=settle)
    n_ac = -int(filt.lags[0])
    zero = simulate(loop, r, feedforward=_Filter(np.zeros(filt.coef.size), n_ac), settle=settle).e
    # column k: how e moves when theta moves along the unit vector k (e is affine in theta)
    cols = [simulate(loop, r, feedforward=_Filter(np.eye(filt.coef.size)[k], n_ac), settle=settle).e - zero
            for k in range(filt.coef.size)]
    m = np.column_stack(cols)
    np.testing.assert_allclose(zero + m @ filt.coef, res.e, atol=1e-12)  # affine indeed
    want = np.sqrt(np.clip(np.diag(m @ filt.cov @ m.T), 0.0, None))
    assert res.e_std.shape == res.t.shape
    np.testing.assert_allclose(res.e_std, want, rtol=1e-9, atol=1e-12 * want.max())
    ff = apply_fir(filt, r)
    np.testing.assert_allclose(res.r_ff_std, ff.std_on(res.t), rtol=1e-12)
    assert np.all(res.r_ff_std[res.t > r.size - 1 + filt.lags[-1]] == 0.0)  # nothing after the tail


def test_monte_carlo_draws_of_theta_have_that_spread():
    filt, r = _case(9)
    loop = closed_loop(PLANT, CONTROLLER)
    res = simulate(loop, r, feedforward=filt, settle=4)
    rng = np.random.default_rng(19)
    thetas = rng.multivariate_normal(filt.coef, filt.cov, size=3000, method="eigh")
    n_ac = -int(filt.lags[0])
    draws = np.array([simulate(loop, r, feedforward=_Filter(th, n_ac), settle=4).e for th in thetas])
    np.testing.assert_allclose(draws.mean(axis=0), res.e, atol=4 * res.e_std.max() / np.sqrt(3000))
    np.testing.assert_allclose(draws.std(axis=0), res.e_std, rtol=0.07, atol=1e-9)


def test_the_disturbance_does_not_change_the_band():
    filt, r = _case(2)
    loop = closed_loop(PLANT, CONTROLLER)
    quiet = simulate(loop, r, feedforward=filt)
    noisy = simulate(loop, r, feedforward=filt, noise_variance=0.1, rng=3)
    assert not np.allclose(quiet.e, noisy.e)
    np.testing.assert_array_equal(noisy.e_std, quiet.e_std)
    lo, hi = noisy.e_band(2.0)
    np.testing.assert_allclose(hi - lo, 4.0 * quiet.e_std, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(0.5 * (hi + lo), noisy.e, rtol=1e-12, atol=1e-12)


def test_a_fitted_result_gives_measures_dict_and_pickle():
    res = ffid.fit_fir(U, Y, n_ac=2, n_c=4, kernel=TC(scale=1.0, decay=0.6), noise_variance=0.01)
    loop = closed_loop(PLANT, CONTROLLER)
    run = simulate(loop, np.linspace(0.0, 1.0, 30), feedforward=res, settle=3)
    std = run.e_std
    assert std is not None and std.max() > 0
    m = run.measures()
    assert m["e_std_max"] == pytest.approx(std.max(), rel=1e-12)
    assert m["e_std_rms_motion"] == pytest.approx(np.sqrt(np.mean(std[run.motion] ** 2)), rel=1e-12)
    d = run.to_dict()
    assert d["e_std"] == std.tolist() and d["measures"] == m
    back = pickle.loads(pickle.dumps(run))
    np.testing.assert_array_equal(back.e_std, std)
    np.testing.assert_array_equal(back.r_ff_std, run.r_ff_std)


def test_no_band_without_a_covariance():
    loop = closed_loop(PLANT, CONTROLLER)
    r = np.ones(12)
    import dataclasses

    # a model without a covariance (as read from a file saved without it)
    ls = dataclasses.replace(ffid.fit_fir(U, Y, n_ac=1, n_c=2), cov_source=None, band_method=None)
    filt, _ = _case(1)
    for run in (simulate(loop, r), simulate(loop, r, feedforward=ls),
                simulate(loop, r, feedforward=apply_fir(filt, r))):  # a precomputed signal: no band
        assert run.e_std is None and run.r_ff_std is None
        assert "e_std" not in run.to_dict() and set(run.measures()) == {"norm2", "max_abs", "rms_motion"}
        with pytest.raises(ValueError, match="the tracking error has no band: the feedforward filter has no covariance"):
            run.e_band()
    with pytest.raises(ValueError, match="band must be a positive finite number; got 0"):
        simulate(loop, r, feedforward=filt).e_band(0)
