"""Welch frequency-response estimates and rational fits of them (ffid.estimation.frf)."""

import numpy as np
import pytest

from ffid.estimation.frf import fit_rational_frf, frf_estimate
from ffid.systems import frequency_response
from ffid.util.validation import ValidationError
from tests.estimation.common import TRUE_POLES, assert_same_poles, two_sided_system


def test_frf_route_recovers_the_poles_of_a_noise_free_frequency_response():
    w = np.linspace(0.0, np.pi, 300)
    for degree, preview in ((4, 0), (7, 1)):  # strictly proper, and improper by one (a preview tap)
        num, den = two_sided_system(degree)
        f = frequency_response(num, den, w)
        poles = fit_rational_frf(w, f, n_poles=6, n_preview=preview)
        assert_same_poles(poles, TRUE_POLES, 1e-6)
        assert all(abs(p) < 1 for p in poles[:3]) and all(abs(p) > 1 for p in poles[3:])


def test_frf_estimate_of_a_noise_free_fir_matches_its_response_with_unit_coherence():
    rng = np.random.default_rng(11)
    u = rng.standard_normal(20000)
    taps = np.array([0.5, 1.0, -0.3])                         # lags -1, 0, 1: y(t) = 0.5 u(t+1) + u(t) - 0.3 u(t-1)
    y = np.convolve(u, taps)[1 : 1 + u.size]
    est = frf_estimate(u, y, nperseg=512)
    truth = 0.5 * np.exp(1j * est.w) + 1.0 - 0.3 * np.exp(-1j * est.w)
    np.testing.assert_allclose(est.response, truth, atol=2e-2)
    assert np.median(est.coherence) > 0.99 and est.nperseg == 512
    # two records: the segment counts add up
    two = frf_estimate([u[:10000], u[10000:]], [y[:10000], y[10000:]], nperseg=512)
    assert two.n_segments == 2 * (1 + (10000 - 512) // 256)
    np.testing.assert_allclose(two.response, truth, atol=2e-2)
    assert np.all(two.weights() >= 0)


def test_frf_estimate_rejects_bad_input():
    u = np.ones(100)
    with pytest.raises(ValidationError, match="nperseg"):
        frf_estimate(u, u, nperseg=200)
    with pytest.raises(ValidationError, match="equal lengths"):
        frf_estimate(u, u[:50])
    with pytest.raises(ValidationError, match="number of records"):
        frf_estimate([u, u], [u])
    with pytest.raises(ValidationError, match="no power"):
        frf_estimate(np.zeros(100), u)
