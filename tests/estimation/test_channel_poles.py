"""Poles shared by every entry of a MIMO model: block ERA and the shared-pole search."""

import numpy as np
import pytest

import ffid
from ffid import LagWindow, ValidationError
from ffid.estimation.channel_poles import find_shared_obf
from ffid.estimation.realization import block_era_poles, block_hankel_singular_values, channel_parts
from ffid.regression import regressor
from ffid.regression.compression import ChannelData
from ffid.regression.records import ChannelRecords


def _state_space_markov(n_samples=60, seed=0):
    rng = np.random.default_rng(seed)
    a = np.zeros((3, 3))
    a[0, 0] = 0.8
    a[1:, 1:] = [[0.5, 0.3], [-0.3, 0.5]]
    b, c = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    return np.stack([c @ np.linalg.matrix_power(a, k) @ b for k in range(n_samples)])


def test_block_era_is_exact_for_a_state_space_sequence():
    g = _state_space_markov()
    poles = np.sort_complex(block_era_poles(g, 3))
    np.testing.assert_allclose(poles, [0.5 - 0.3j, 0.5 + 0.3j, 0.8], atol=1e-10)
    sv = block_hankel_singular_values(g)
    assert sv[2] > 1e-3 * sv[0] and sv[3] < 1e-12 * sv[0]  # McMillan degree 3


def test_block_era_of_one_channel_is_the_siso_era():
    g = _state_space_markov()[:, :1, :1]
    np.testing.assert_allclose(np.sort_complex(block_era_poles(g, 3)),
                               np.sort_complex(ffid.estimation.era_poles(g[:, 0, 0], 3)), atol=1e-9)


def test_block_era_errors():
    with pytest.raises(ValidationError, match=r"markov must be a finite array of shape \(L, p, m\)"):
        block_era_poles(np.zeros(10), 1)
    with pytest.raises(ValidationError, match="numerical rank below order=4"):
        block_era_poles(_state_space_markov(), 4)


def test_channel_parts_split_the_sides():
    w = LagWindow(2, 3)
    coef = np.arange(2 * 2 * w.n_theta, dtype=float).reshape(2, 2, w.n_theta)
    causal, anti = channel_parts(coef, w)
    np.testing.assert_array_equal(causal[:, 1, 0], coef[1, 0, 3:])
    np.testing.assert_array_equal(anti[:, 0, 1], coef[0, 1, 2::-1])


def _two_sided_data(seed=3, n=600, snr_std=0.3):
    """2 x 2 inverse with one causal pole (0.8) and one anti-causal pole (1.5) shared by all entries."""
    rng = np.random.default_rng(seed)
    w = LagWindow(30, 30)
    c, d = rng.standard_normal((2, 2)), rng.standard_normal((2, 2))
    lags = w.lags
    true = (c[:, :, None] * np.where(lags >= 1, 0.8 ** np.maximum(lags - 1, 0), 0.0)
            + d[:, :, None] * np.where(lags <= 0, (1 / 1.5) ** np.maximum(-lags, 0), 0.0))
    u = rng.standard_normal((n, 2))
    y = np.stack([sum(regressor(u[:, j], w) @ true[i, j] for j in range(2)) for i in range(2)], axis=1)
    y += snr_std * y.std() * rng.standard_normal(y.shape)
    return u, y, w, true


def test_the_shared_poles_are_found_from_mimo_data():
    u, y, w, true = _two_sided_data()
    data = ChannelData.from_records(ChannelRecords.from_signals(u, y), w)
    search = find_shared_obf(data)
    poles = np.array(search.poles)
    assert search.best.order == (1, 1)
    causal, anti = poles[np.abs(poles) < 1], poles[np.abs(poles) > 1]
    np.testing.assert_allclose(causal, [0.8], atol=0.02)
    np.testing.assert_allclose(anti, [1.5], atol=0.1)
    assert search.refined["log_marginal_likelihood"] >= search.refined["log_marginal_likelihood_start"]
    assert [c.bic for c in search.candidates] == sorted((c.bic for c in search.candidates), reverse=True)


def test_obf_auto_through_fit_fir_beats_least_squares():
    u, y, w, true = _two_sided_data()
    res = ffid.fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel="obf-auto")
    ls = ffid.fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c)
    assert ffid.coefficient_fit(res.coef, true) > ffid.coefficient_fit(ls.coef, true) + 5
    assert res.pole_search is not None and res.to_dict()["pole_search"]["poles"]
    assert all(isinstance(k, ffid.Repeated) and isinstance(k.kernel, ffid.OBF) for k in res.kernels)
    assert all(k.kernel.poles == res.kernels[0].kernel.poles for k in res.kernels)  # shared by the rows


def test_obf_auto_with_a_full_noise_covariance_runs_on_the_rotated_rows():
    u, y, w, true = _two_sided_data(n=500)
    res = ffid.fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel="obf-auto", noise_covariance="full")
    assert res.noise_covariance_method == "full-ls-residuals"
    assert ffid.coefficient_fit(res.coef, true) > 80
