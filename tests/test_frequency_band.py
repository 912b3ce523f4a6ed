"""Frequency-response bands (ffid.frequency_band): the ranges of |z| and arg z over the ellipse."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from ffid import FrequencyBand, ValidationError, fit_fir, frequency_band
from ffid.frequency_band import response_covariance
from tests.common import U, Y
from tests.kernels.cases import KERNELS

#: A two-tap FIR at w = pi/2: F = theta_0 - i theta_1, so cov gives the covariance of (Re F, -Im F) directly.
LAGS2 = np.array([0, 1])
W2 = np.array([np.pi / 2])


def _two_by_two(mean, s_re, s_im, rho):
    """coef and cov of the two-tap FIR whose response at pi/2 has mean `mean` and the given covariance."""
    coef = np.array([mean.real, -mean.imag])
    c = rho * s_re * s_im
    return coef, np.array([[s_re**2, -c], [-c, s_im**2]])


def _random_case(rng, n=6):
    coef = rng.standard_normal(n) * rng.choice([0.01, 0.1, 1.0, 3.0])
    a = rng.standard_normal((n, n)) * rng.choice([0.01, 0.1, 0.5, 1.0, 2.0])
    return np.arange(-2, n - 2), coef, a @ a.T, rng.uniform(0.0, np.pi, 8)


def test_response_covariance_is_the_covariance_of_re_and_im():
    rng = np.random.default_rng(0)
    lags, coef, cov, w = _random_case(rng)
    s = response_covariance(lags, cov, w)
    a = np.exp(-1j * np.outer(w, lags))
    for j in range(w.size):
        m = np.stack([a[j].real, a[j].imag])
        np.testing.assert_allclose(s[j], m @ cov @ m.T, rtol=1e-12, atol=1e-14)


def test_a_circular_region_has_closed_form_edges():
    # S = sigma^2 I around F = r e^{i phi}: |z| in [r - b sigma, r + b sigma], arg offset +-asin(b sigma / r)
    r, phi, sigma, b = 2.0, 0.7, 0.3, 1.96
    coef, cov = _two_by_two(r * np.exp(1j * phi), sigma, sigma, 0.0)
    fb = frequency_band(LAGS2, coef, cov, W2, band=b)
    assert fb.mag_lower[0] == pytest.approx(r - b * sigma, rel=1e-13)
    assert fb.mag_upper[0] == pytest.approx(r + b * sigma, rel=1e-13)
    half = np.arcsin(b * sigma / r)
    assert fb.phase[0] == pytest.approx(phi)
    assert fb.phase_upper[0] - fb.phase[0] == pytest.approx(half, rel=1e-12)
    assert fb.phase_lower[0] - fb.phase[0] == pytest.approx(-half, rel=1e-12)
    assert not fb.phase_undetermined[0]


def test_edges_are_the_extremes_over_a_dense_boundary():
    # The boundary z(t) = F + b L (cos t, sin t) on a grid of n points: |z(t)| is Lipschitz with constant
    # a1 (the major semi-axis), so the grid's extremes are within a1 * pi / n of the true ones, and ours
    # must never be beaten by the grid. Phases: Lipschitz constant a1 / min|z|.
    rng = np.random.default_rng(1)
    n = 20000
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    checked = 0
    for _ in range(40):
        lags, coef, cov, w = _random_case(rng)
        fb = frequency_band(lags, coef, cov, w)
        for j in range(w.size):
            s = fb.covariance[j]
            a1 = fb.band * np.sqrt(np.linalg.eigvalsh(s).max())
            f = np.array([fb.response[j].real, fb.response[j].imag])
            z = f[:, None] + fb.band * np.linalg.cholesky(s) @ np.stack([np.cos(t), np.sin(t)])
            mag = np.hypot(*z)
            inside = f @ np.linalg.solve(s, f) <= fb.band**2
            assert fb.phase_undetermined[j] == inside
            bound, eps = a1 * np.pi / n, 1e-12 * a1
            assert fb.mag_upper[j] >= mag.max() - eps and fb.mag_upper[j] <= mag.max() + bound
            if inside:
                assert fb.mag_lower[j] == 0.0
                assert fb.phase_upper[j] - fb.phase_lower[j] == pytest.approx(2 * np.pi)
                continue
            assert fb.mag_lower[j] <= mag.min() + eps and fb.mag_lower[j] >= mag.min() - bound
            off = np.angle((z[0] + 1j * z[1]) * np.conj(fb.response[j]))
            pbound, peps = a1 / mag.min() * np.pi / n, 1e-9
            lo, hi = fb.phase_lower[j] - fb.phase[j], fb.phase_upper[j] - fb.phase[j]
            assert lo <= off.min() + peps and lo >= off.min() - pbound
            assert hi >= off.max() - peps and hi <= off.max() + pbound
            assert -np.pi < lo <= 0.0 <= hi < np.pi
            checked += 1
    assert checked > 50  # both kinds of frequencies were seen


@pytest.mark.parametrize("rho", [0.0, 0.6, -0.9])
def test_small_regions_reduce_to_the_delta_method(rho):
    mean = 1.5 * np.exp(-0.4j)
    coef, cov = _two_by_two(mean, 1.0, 2.0, rho)
    eps = 1e-6
    fb = frequency_band(LAGS2, coef, cov * eps**2, W2, band=1.96)
    # the first-order standard deviations: along F for |F|, across F over |F| for arg F
    g = np.array([mean.real, mean.imag]) / abs(mean)
    s = response_covariance(LAGS2, cov * eps**2, W2)[0]
    mag_std = np.sqrt(g @ s @ g)
    across = np.array([-g[1], g[0]])
    phase_std = np.sqrt(across @ s @ across) / abs(mean)
    assert fb.mag_std[0] == pytest.approx(mag_std, rel=1e-12)
    assert fb.phase_std[0] == pytest.approx(phase_std, rel=1e-12)
    for half in (fb.mag_upper[0] - abs(mean), abs(mean) - fb.mag_lower[0]):
        assert half == pytest.approx(1.96 * mag_std, rel=1e-4)
    for half in (fb.phase_upper[0] - fb.phase[0], fb.phase[0] - fb.phase_lower[0]):
        assert half == pytest.approx(1.96 * phase_std, rel=1e-4)


def _coverage(mean, s_re, s_im, rho, n_draws, seed, band=1.96):
    """Fractions of draws of F inside the magnitude, phase and complex bands, and below the magnitude band."""
    coef, cov = _two_by_two(mean, s_re, s_im, rho)
    fb = frequency_band(LAGS2, coef, cov, np.full(n_draws, W2[0]), band=band)
    theta = np.random.default_rng(seed).multivariate_normal(coef, cov, size=n_draws)
    z = theta[:, 0] - 1j * theta[:, 1]
    mag_in, phase_in, complex_in = fb.contains(z)
    return mag_in.mean(), phase_in.mean(), complex_in.mean(), np.mean(np.abs(z) < fb.mag_lower)


@pytest.mark.parametrize("s_re,s_im,rho", [(0.01, 0.01, 0.0), (0.1, 0.3, 0.0), (0.3, 0.1, 0.5),
                                           (0.5, 1.0, 0.0), (0.3, 0.5, -0.8), (1.0, 2.0, 0.3)])
def test_monte_carlo_coverage(s_re, s_im, rho):
    n, tol = 40000, 0.005  # binomial std of a 95 % fraction over 40000 draws: 0.0011
    mag, phase, cplx, below = _coverage(np.exp(0.3j), s_re, s_im, rho, n, seed=7)
    one_d = 2 * stats.norm.cdf(1.96) - 1  # 0.95
    # the ellipse holds 1 - exp(-b^2/2) of a 2-D Gaussian
    assert cplx == pytest.approx(1 - np.exp(-1.96**2 / 2), abs=tol)
    # each tangent from the origin bounds a half-plane of probability Phi(-b): phase coverage >= 1-D level
    assert phase >= one_d - tol
    # the lower magnitude edge is a supporting line too; the upper one holds at least the ellipse
    assert below <= stats.norm.cdf(-1.96) + tol
    assert mag >= cplx - tol
    if s_re == s_im == 0.01:  # the delta-method regime: a 1-D band
        assert mag == pytest.approx(one_d, abs=tol)


def test_origin_inside_gives_zero_magnitude_and_an_undetermined_phase():
    coef, cov = _two_by_two(0.1 + 0.05j, 0.5, 0.2, 0.3)
    fb = frequency_band(LAGS2, coef, cov, W2)
    assert fb.phase_undetermined[0] and fb.mag_lower[0] == 0.0
    assert fb.phase_upper[0] - fb.phase[0] == pytest.approx(np.pi)
    assert fb.phase[0] - fb.phase_lower[0] == pytest.approx(np.pi)
    mag_in, phase_in, complex_in = fb.contains(np.array([-0.3 + 0.0j]))
    assert phase_in[0] and complex_in[0] and mag_in[0]


def test_a_real_response_with_no_spread_across_it_has_a_zero_phase_band():
    # at w = 0 every a_k is 1: F is real, the ellipse a segment on the real axis
    lags = np.arange(-1, 2)
    fb = frequency_band(lags, np.array([0.5, 1.0, 0.5]), 0.01 * np.eye(3), np.array([0.0]))
    assert fb.phase_upper[0] == fb.phase_lower[0] == 0.0 and not fb.phase_undetermined[0]
    assert fb.mag_upper[0] - 2.0 == pytest.approx(1.96 * np.sqrt(0.03))
    assert 2.0 - fb.mag_lower[0] == pytest.approx(1.96 * np.sqrt(0.03))
    # a segment across the origin: the phase can flip sign
    flip = frequency_band(lags, np.array([0.05, 0.1, 0.05]), 0.01 * np.eye(3), np.array([0.0]))
    assert flip.phase_undetermined[0] and flip.mag_lower[0] == 0.0


def test_contains_checks_magnitude_phase_and_the_ellipse_separately():
    coef, cov = _two_by_two(2.0 + 0j, 0.1, 0.1, 0.0)
    fb = frequency_band(LAGS2, coef, cov, np.full(4, W2[0]), band=2.0)
    # inside; magnitude in but phase out; both in but outside the ellipse (a corner); magnitude out
    h = np.array([2.05 + 0.05j, 2.0 * np.exp(0.2j), 2.14 * np.exp(0.07j), 2.3 + 0j])
    mag_in, phase_in, complex_in = fb.contains(h)
    np.testing.assert_array_equal(mag_in, [True, True, True, False])
    np.testing.assert_array_equal(phase_in, [True, False, True, True])
    np.testing.assert_array_equal(complex_in, [True, False, False, False])


def test_result_method_hz_and_dict():
    res = fit_fir(U, Y, n_ac=2, n_c=5, kernel=KERNELS["tc"], noise_variance=0.01)
    fs = 50.0
    f = np.array([0.5, 2.0, 10.0])
    fb = res.frequency_band(f, fs=fs)
    direct = frequency_band(res.lags, res.coef, res.cov, 2 * np.pi * f / fs)
    np.testing.assert_allclose(fb.w, direct.w)
    np.testing.assert_allclose(fb.mag_upper, direct.mag_upper)
    np.testing.assert_allclose(fb.freq, f)
    np.testing.assert_allclose(fb.response, res.frequency_response(f, fs=fs))
    d = json.loads(json.dumps(fb.to_dict()))
    assert d["band"] == 1.96 and d["fs"] == fs and len(d["phase_undetermined"]) == 3
    assert isinstance(fb, FrequencyBand)
    ls = fit_fir(U, Y, n_ac=2, n_c=5)   # least squares has its covariance, so its band
    assert ls.frequency_band(f, fs=fs).mag_upper.shape == f.shape
    with pytest.raises(ValidationError, match="cov"):
        dataclasses.replace(ls, cov_source=None, band_method=None).frequency_band(f, fs=fs)  # no covariance


@pytest.mark.parametrize("kwargs,match", [
    ({"band": 0.0}, "band must be a positive finite number"),
    ({"band": float("nan")}, "band must be a positive finite number"),
    ({"fs": -1.0}, "fs must be a positive finite number"),
    ({"cov": None}, "cov must be a covariance matrix; got None"),
    ({"cov": np.eye(3)}, r"cov must be an \(2, 2\) matrix"),
    ({"cov": -np.eye(2)}, "cov must be positive semi-definite"),
    ({"coef": np.zeros(3)}, "coef must be 1-D with one value per lag"),
    ({"w": [[0.1, 0.2]]}, "w must be 1-D"),
    ({"w": [np.inf]}, "w must be finite"),
])
def test_bad_input_is_named(kwargs, match):
    args = {"lags": LAGS2, "coef": np.ones(2), "cov": np.eye(2), "w": W2} | kwargs
    with pytest.raises(ValidationError, match=match):
        frequency_band(args.pop("lags"), args.pop("coef"), args.pop("cov"), args.pop("w"), **args)


def test_contains_refuses_a_response_of_another_shape():
    fb = frequency_band(LAGS2, np.ones(2), np.eye(2), W2)
    with pytest.raises(ValidationError, match="h_true must have the shape"):
        fb.contains(np.ones(3))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), scale=st.sampled_from([1e-8, 1e-3, 0.1, 1.0, 10.0]),
       rank=st.integers(0, 4), band=st.sampled_from([0.5, 1.0, 1.96, 3.0]))
def test_band_invariants(seed, scale, rank, band):
    # any PSD covariance (rank 0 included): the band brackets the estimate, half-widths below pi
    rng = np.random.default_rng(seed)
    lags = np.arange(-2, 2)
    coef = rng.standard_normal(4)
    f = rng.standard_normal((4, rank)) * scale
    w = np.concatenate([[0.0, np.pi], rng.uniform(0, np.pi, 6)])
    fb = frequency_band(lags, coef, f @ f.T, w, band=band)
    mag = np.abs(fb.response)
    assert np.all(np.isfinite(fb.mag_upper)) and np.all(np.isfinite(fb.phase_lower))
    assert np.all(fb.mag_lower <= mag * (1 + 1e-12)) and np.all(mag <= fb.mag_upper * (1 + 1e-12))
    assert np.all(fb.mag_lower >= 0.0)
    lo, hi = fb.phase_lower - fb.phase, fb.phase_upper - fb.phase
    det = ~fb.phase_undetermined
    assert np.all(lo[det] <= 0.0) and np.all(hi[det] >= 0.0) and np.all(hi[det] - lo[det] < np.pi)
    assert np.all(fb.mag_lower[fb.phase_undetermined] == 0.0)
    mag_in, phase_in, _ = fb.contains(fb.response)
    assert mag_in.all() and phase_in.all()
    if rank == 0:  # no uncertainty: the band is the point F
        np.testing.assert_array_equal(fb.mag_upper, mag)
        assert np.all(hi[det] == 0.0) and np.all(lo[det] == 0.0)
