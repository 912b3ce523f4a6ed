"""Kernel poles from data (ffid.polefit): realisation, FRF fit, order search, the obf-auto kernel."""

import json
import warnings

import numpy as np
import pytest

import ffid
from ffid.util.validation import ValidationError
from ffid.estimation import estimate
from ffid.kernels import OBF, TC
from ffid.estimation.frf import FRFEstimate, fit_rational_frf, frf_estimate
from ffid.estimation.realization import era_poles, hankel_singular_values, impulse_response_poles
from ffid.estimation.polesearch import find_obf_kernel
from ffid.regression import LagWindow, RegressionData
from ffid.systems import frequency_response, two_sided_impulse_response
from ffid.estimation.tuning import BoundaryWarning

#: A rational two-sided system: causal pair and real pole, anti-causal pair (by location) and real pole.
CAUSAL = np.array([0.8 + 0.3j, 0.8 - 0.3j, 0.5])
ANTICAUSAL = np.array([1.25 + 0.4j, 1.25 - 0.4j, -1.6])
TRUE_POLES = np.concatenate([CAUSAL, ANTICAUSAL])


def _system(numerator_degree: int = 4):
    den = np.real(np.poly(TRUE_POLES))
    num = np.array([1.0, -0.4, 0.3, 0.2, -0.1, 0.05, 0.3, 0.2])[: numerator_degree + 1]
    return num, den


def _sorted(p):
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag, p.real))]


def _xi(p):
    """Basis parameters: ``p`` inside the unit circle, ``1/p`` outside."""
    p = np.asarray(p, dtype=complex)
    return np.where(np.abs(p) < 1, p, 1 / p)


def _assert_same_poles(found, truth, tol):
    found, truth = _sorted(found), _sorted(truth)
    assert found.shape == truth.shape
    np.testing.assert_allclose(found, truth, rtol=0, atol=tol)


# --------------------------------------------------------------- realisation


def test_era_is_exact_for_a_sum_of_exponentials():
    p = np.array([0.9 * np.exp(0.4j), 0.9 * np.exp(-0.4j), -0.6, 0.3])
    c = np.array([1.0 - 0.5j, 1.0 + 0.5j, 0.7, -2.0])
    k = np.arange(60)
    g = np.real((c[None, :] * p[None, :] ** k[:, None]).sum(axis=1))
    _assert_same_poles(era_poles(g, 4), p, 1e-10)
    sv = hankel_singular_values(g)
    assert np.all(sv[:4] > 1e-3 * sv[0]) and np.all(sv[4:] < 1e-12 * sv[0])


def test_impulse_route_recovers_the_poles_of_a_noise_free_two_sided_response():
    num, den = _system()
    window = LagWindow(200, 200)
    h = two_sided_impulse_response(num, den, n_ac=200, n_c=200)
    assert np.abs(h[window.lags < 0]).max() > 0.1 and np.abs(h[window.lags > 0]).max() > 0.1
    poles = impulse_response_poles(h, window, n_causal=3, n_anticausal=3)
    assert all(abs(p) < 1 for p in poles[:3]) and all(abs(p) > 1 for p in poles[3:])
    _assert_same_poles(poles[:3], CAUSAL, 1e-6)
    _assert_same_poles(poles[3:], ANTICAUSAL, 1e-6)
    # the result is a valid OBF pole set (conjugate pairs, off the circle)
    OBF(poles)


def test_frf_route_recovers_the_poles_of_a_noise_free_frequency_response():
    w = np.linspace(0.0, np.pi, 300)
    for degree, preview in ((4, 0), (7, 1)):  # strictly proper, and improper by one (a preview tap)
        num, den = _system(degree)
        f = frequency_response(num, den, w)
        poles = fit_rational_frf(w, f, n_poles=6, n_preview=preview)
        _assert_same_poles(poles, TRUE_POLES, 1e-6)
        assert all(abs(p) < 1 for p in poles[:3]) and all(abs(p) > 1 for p in poles[3:])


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


# ---------------------------------------------------------------------- FRF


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


# -------------------------------------------------------------------- search


def _noisy_data(seed: int, n: int = 600, window: LagWindow = LagWindow(40, 40), sigma: float = 0.1):
    """A record of the fast-decaying system of this module, white input, noise of std `sigma`."""
    num, den = _system()
    h = two_sided_impulse_response(num, den, n_ac=200, n_c=200)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = np.convolve(u, h)[200 : 200 + n] + sigma * rng.standard_normal(n)
    truth = h[200 - window.n_ac : 201 + window.n_c]
    return u, y, RegressionData.from_signals(u, y, window), truth


@pytest.fixture(scope="module")
def searched():
    u, y, data, truth = _noisy_data(5)
    out = {}
    for route in ("impulse", "frf"):
        frf = frf_estimate(u, y) if route == "frf" else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BoundaryWarning)
            out[route] = find_obf_kernel(data, frf=frf, max_order=3, max_n_inf=1)
    return u, y, data, truth, out


@pytest.mark.parametrize("route", ["impulse", "frf"])
def test_search_is_a_local_optimum_of_its_criterion_on_the_grid(searched, route):
    *_, out = searched
    s = out[route]
    assert s.route == route and s.criterion == "bic"
    scores = [c.bic for c in s.candidates]
    assert scores == sorted(scores, reverse=True)
    best = s.best
    assert s.kernel is best.kernel and s.noise_variance == best.noise_variance
    point = best.order + (best.n_inf,)
    seen = {c.order + (c.n_inf,) for c in s.candidates}
    # every admissible neighbour of the optimum was evaluated (the greedy search stops only there)
    steps = [(1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0), (0, 0, 1)] if route == "impulse" else [(1, 0), (2, 0), (0, 1)]
    upper = (3, 3, 1) if route == "impulse" else (6, 1)
    lower = (0, 0, 0) if route == "impulse" else (1, 0)
    for st in steps:
        for sign in (1, -1):
            q = tuple(a + sign * b for a, b in zip(point, st))
            if all(lo <= v <= hi for v, lo, hi in zip(q, lower, upper)) and (any(q[:-1]) or q[-1]):
                assert q in seen
    # BIC is log ML less half a log N per tuned hyperparameter
    assert best.bic == pytest.approx(best.log_marginal_likelihood - 0.5 * best.n_hyperparameters * np.log(600))
    assert best.n_hyperparameters == 1 + len(best.kernel.poles)
    # causal poles inside, anti-causal ones outside, a valid OBF set
    assert all(abs(abs(p) - 1) > 1e-3 for p in best.kernel.poles)
    json.dumps(s.to_dict())
    json.dumps(s.to_dict(brief=True))
    with pytest.warns(DeprecationWarning):
        assert s.summary() == s.to_dict(brief=True)
    with pytest.warns(DeprecationWarning):
        assert s.describe() == str(s)


def test_search_finds_the_true_order_and_poles_near_the_truth(searched):
    *_, out = searched
    imp = out["impulse"]
    assert imp.best.order == (3, 3) and imp.best.n_inf == 0
    assert imp.hankel_singular_values is not None and len(imp.hankel_singular_values["causal"]) > 4
    _assert_same_poles(_xi(imp.kernel.poles), _xi(TRUE_POLES), 0.05)
    # The FRF route on 600 samples (7 Welch segments) is the weaker one here: it ends at a
    # lower likelihood (measured: 5 poles + n_inf 1, log ML 453 against 495; coefficient
    # error 0.035 against 0.014 for the impulse route and 0.041 for least squares).
    frf = out["frf"]
    assert frf.best.log_marginal_likelihood <= imp.best.log_marginal_likelihood + 1e-6
    data, truth = searched[2], searched[3]
    err = {name: np.linalg.norm(estimate(data, kernel=s.kernel, noise_variance=s.noise_variance).coef - truth)
           for name, s in out.items()}
    assert err["impulse"] < err["frf"] < np.linalg.norm(estimate(data).coef - truth)


def test_obf_auto_estimate_equals_reLS_with_the_found_kernel():
    u, y, data, truth = _noisy_data(3, n=300, window=LagWindow(20, 20))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = estimate(data, kernel="obf-auto")
        res_frf = ffid.fit_fir(u, y, n_ac=20, n_c=20, kernel="obf-auto", pole_route="frf")
    search = res.pole_search
    ref = estimate(data, kernel=search.kernel, noise_variance=search.noise_variance)
    np.testing.assert_allclose(res.coef, ref.coef, rtol=0, atol=1e-12 * np.abs(ref.coef).max())
    assert res.kernel == search.kernel and res.tuning is search.best.tuning
    assert res.log_marginal_likelihood == pytest.approx(search.best.log_marginal_likelihood, rel=1e-9)
    assert res_frf.pole_search.route == "frf"
    # the OBF kernel from data beats the pilot TC kernel on these data
    tc = estimate(data, kernel=TC(), tune="ml")
    assert np.linalg.norm(res.coef - truth) < np.linalg.norm(tc.coef - truth)
    d = res.to_dict()
    assert d["pole_search"]["route"] == "impulse"
    json.dumps(d)


def test_search_is_reproducible_and_ml_criterion_orders_by_likelihood():
    _u, _y, data, _ = _noisy_data(4, n=300, window=LagWindow(20, 20))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        first, again = (find_obf_kernel(data, max_order=2, max_n_inf=1) for _ in range(2))
        ml = find_obf_kernel(data, criterion="ml", max_order=2, max_n_inf=1)
    assert [c.log_marginal_likelihood for c in again.candidates] == [c.log_marginal_likelihood
                                                                     for c in first.candidates]
    values = [c.log_marginal_likelihood for c in ml.candidates]
    assert values == sorted(values, reverse=True) and ml.criterion == "ml"
    # without the penalty the search can only end at the same or a higher likelihood
    assert ml.best.log_marginal_likelihood >= first.best.log_marginal_likelihood - 1e-9


def test_obf_auto_and_search_reject_bad_options():
    _u, _y, data, _ = _noisy_data(1, n=200, window=LagWindow(10, 10))
    with pytest.raises(ValidationError, match="tuned by marginal likelihood"):
        estimate(data, kernel="obf-auto", tune="gcv")
    with pytest.raises(ValidationError, match="obf-auto"):
        estimate(data, kernel="obf")
    with pytest.raises(ValidationError, match="pole_route applies"):
        ffid.fit_fir(np.ones(50), np.ones(50), n_ac=1, n_c=1, pole_route="frf")
    with pytest.raises(ValidationError, match="pole_route"):
        ffid.fit_fir(np.ones(50), np.ones(50), n_ac=1, n_c=1, kernel="obf-auto", pole_route="fft")
    with pytest.raises(ValidationError, match="frf applies"):
        estimate(data, kernel=TC(), frf=FRFEstimate(np.zeros(1), np.zeros(1, complex), np.zeros(1), 8, 1))
    with pytest.raises(TypeError, match="FRFEstimate"):
        find_obf_kernel(data, frf=np.ones(3))
    with pytest.raises(ValidationError, match="start must have 3 entries"):
        find_obf_kernel(data, start=(1, 1))
    with pytest.raises(ValidationError, match="outside the search bounds"):
        find_obf_kernel(data, start=(9, 1, 0))
    with pytest.raises(ValidationError, match="max_order must be >= 1"):
        find_obf_kernel(data, max_order=0)
    with pytest.raises(ValidationError, match="criterion"):
        find_obf_kernel(data, criterion="aic")


def test_kernel_fir_passes_pole_route_through():
    u, y, _data, _ = _noisy_data(2, n=200, window=LagWindow(10, 10))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        m = ffid.KernelFIR(n_ac=10, n_c=10, kernel="obf-auto", pole_route="frf").fit(u, y)
    assert m.get_params()["pole_route"] == "frf"
    assert m.result_.pole_search.route == "frf" and isinstance(m.kernel_, OBF)


def test_search_on_a_one_sided_window_finds_the_anticausal_pole():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(400)
    h = 0.6 ** np.arange(30)                       # y(t) = sum_k 0.6^k u(t + k): pole at 1/0.6, anti-causal
    y = np.convolve(u[::-1], h)[:400][::-1] + 0.05 * rng.standard_normal(400)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = ffid.fit_fir(u, y, n_ac=30, n_c=0, kernel="obf-auto")
    assert res.pole_search.best.order == (0, 1) and res.pole_search.best.n_inf == 0
    assert res.kernel.poles[0] == pytest.approx(1 / 0.6, rel=1e-2)


def test_search_on_a_short_fir_stays_within_the_numerical_rank():
    # y(t) = u(t) + 0.5 u(t-1): the pilot's sides have Hankel rank ~1; every order tried is realisable
    rng = np.random.default_rng(0)
    u = rng.standard_normal(300)
    y = u + 0.5 * np.r_[0.0, u[:-1]] + 0.01 * rng.standard_normal(300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = ffid.fit_fir(u, y, n_ac=10, n_c=10, kernel="obf-auto")
    np.testing.assert_allclose(res.coef[res.lags == 0], 1.0, atol=0.01)
    np.testing.assert_allclose(res.coef[res.lags == 1], 0.5, atol=0.01)
    assert np.abs(res.coef[(res.lags < 0) | (res.lags > 1)]).max() < 0.01
