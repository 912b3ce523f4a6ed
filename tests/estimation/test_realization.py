"""Poles of an impulse response by realisation (ffid.estimation.realization)."""

import numpy as np
import pytest

from ffid.estimation.frf import fit_rational_frf
from ffid.estimation.realization import era_poles, hankel_singular_values, impulse_response_poles
from ffid.kernels import OBF
from ffid.regression import LagWindow
from ffid.systems import two_sided_impulse_response
from ffid.util.validation import ValidationError
from tests.estimation.common import ANTICAUSAL, CAUSAL, assert_same_poles, two_sided_system


def test_era_is_exact_for_a_sum_of_exponentials():
    p = np.array([0.9 * np.exp(0.4j), 0.9 * np.exp(-0.4j), -0.6, 0.3])
    c = np.array([1.0 - 0.5j, 1.0 + 0.5j, 0.7, -2.0])
    k = np.arange(60)
    g = np.real((c[None, :] * p[None, :] ** k[:, None]).sum(axis=1))
    assert_same_poles(era_poles(g, 4), p, 1e-10)
    sv = hankel_singular_values(g)
    assert np.all(sv[:4] > 1e-3 * sv[0]) and np.all(sv[4:] < 1e-12 * sv[0])


def test_impulse_route_recovers_the_poles_of_a_noise_free_two_sided_response():
    num, den = two_sided_system()
    window = LagWindow(200, 200)
    h = two_sided_impulse_response(num, den, n_ac=200, n_c=200)
    assert np.abs(h[window.lags < 0]).max() > 0.1 and np.abs(h[window.lags > 0]).max() > 0.1
    poles = impulse_response_poles(h, window, n_causal=3, n_anticausal=3)
    assert all(abs(p) < 1 for p in poles[:3]) and all(abs(p) > 1 for p in poles[3:])
    assert_same_poles(poles[:3], CAUSAL, 1e-6)
    assert_same_poles(poles[3:], ANTICAUSAL, 1e-6)
    # the result is a valid OBF pole set (conjugate pairs, off the circle)
    OBF(poles)


def test_extracted_poles_are_kept_inside_the_safe_radius():
    window = LagWindow(30, 60)
    coef = np.zeros(window.n_theta)
    coef[window.lags >= 1] = 1.03 ** np.arange(60)          # a causal "pole" at 1.03 (growing)
    coef[window.lags <= 0] = (1e-6 ** np.arange(31))[::-1]   # theta_0 = 1, theta_-1 = 1e-6: a pole near infinity
    poles = impulse_response_poles(coef, window, n_causal=1, n_anticausal=1, max_radius=0.95)
    assert poles[0] == pytest.approx(0.95)
    assert poles[1] == pytest.approx(1e3)                     # radius 1e-3, the floor
    with pytest.raises(ValidationError, match="max_radius"):
        impulse_response_poles(coef, window, n_causal=1, n_anticausal=1, max_radius=1.0)


def test_realisation_and_fit_reject_bad_input():
    g = 0.5 ** np.arange(10)
    with pytest.raises(ValidationError, match="order must be >= 1"):
        era_poles(g, 0)
    with pytest.raises(ValidationError, match="2\\*order \\+ 1"):
        era_poles(g, 5)
    with pytest.raises(ValidationError, match="numerical rank"):
        era_poles(g, 3)
    with pytest.raises(ValidationError, match="finite"):
        era_poles(np.r_[g, np.nan], 1)
    with pytest.raises(ValidationError, match="coef must have shape"):
        impulse_response_poles(g, LagWindow(2, 2), n_causal=1, n_anticausal=1)
    w = np.linspace(0, np.pi, 5)
    with pytest.raises(ValidationError, match="unknowns"):
        fit_rational_frf(w, np.ones(5), n_poles=5)
    with pytest.raises(ValidationError, match="n_poles must be >= 1"):
        fit_rational_frf(w, np.ones(5), n_poles=0)
    with pytest.raises(ValidationError, match="weights"):
        fit_rational_frf(w, np.ones(5), n_poles=1, weights=-np.ones(5))


def test_hankel_realisation_gives_era_poles_of_every_order_from_one_svd():
    from ffid.estimation.realization import HankelRealisation, era_poles

    rng = np.random.default_rng(11)
    k = np.arange(1, 81)
    g = 0.9**k * np.cos(0.4 * k) + 0.5 * (-0.6) ** k + 1e-3 * rng.standard_normal(k.size)
    real = HankelRealisation(g, hankel_length=60)
    for order in (1, 2, 3, 5):
        assert np.array_equal(real.poles(order), era_poles(g, order, hankel_length=60))
    with pytest.raises(ValidationError, match="order must be >= 1"):
        real.poles(0)
    with pytest.raises(ValidationError, match="at least 2\\*order \\+ 1"):
        real.poles(40)
    with pytest.raises(ValidationError, match="at least 3 samples"):
        HankelRealisation([1.0, 2.0])
