"""OBF poles and order from data: the search, the obf-auto kernel, structure selection
(ffid.estimation.polesearch)."""

import json
import warnings

import numpy as np
import pytest

import ffid
from ffid.estimation import estimate
from ffid.estimation.frf import FRFEstimate, frf_estimate
from ffid.estimation.polesearch import SCREEN, find_obf_kernel, select_obf_structure
from ffid.estimation.tuning import BoundaryWarning
from ffid.kernels import OBF, TC
from ffid.regression import LagWindow
from ffid.util.validation import ValidationError
from tests.estimation.common import TRUE_POLES, assert_same_poles, noisy_data, rational_data, xi


@pytest.fixture(scope="module")
def searched():
    u, y, data, truth = noisy_data(5)
    out = {}
    for route in ("impulse", "frf"):
        frf = frf_estimate(u, y) if route == "frf" else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BoundaryWarning)
            out[route] = find_obf_kernel(data, frf=frf, max_order=3, max_n_inf=1)
            out[route, None] = find_obf_kernel(data, frf=frf, max_order=3, max_n_inf=1, screen=None)
    return u, y, data, truth, out


@pytest.mark.parametrize("route", ["impulse", "frf"])
@pytest.mark.parametrize("screen", [SCREEN, None])
def test_search_is_a_local_optimum_of_its_criterion_on_the_grid(searched, route, screen):
    *_, out = searched
    s = out[route] if screen else out[route, None]
    assert s.route == route and s.criterion == "bic"
    scores = [c.bic for c in s.candidates]
    assert scores == sorted(scores, reverse=True)
    best = s.best
    assert s.kernel is best.kernel and s.noise_variance == best.noise_variance
    # the greedy search ran on the screening criterion (screened) or on the tuned one (candidates)
    searched_on = s.screened if screen else s.candidates
    assert bool(s.screened) == bool(screen)
    if screen:
        # the orders tuned fully are the best screened ones, each at least as good tuned
        assert len(s.candidates) == min(screen, len(s.screened))
        top = {c.order + (c.n_inf,): c for c in s.screened[:screen]}
        assert {c.order + (c.n_inf,) for c in s.candidates} == set(top)
        for c in s.candidates:
            assert c.log_marginal_likelihood >= top[c.order + (c.n_inf,)].log_marginal_likelihood - 1e-6
            assert c.n_hyperparameters == top[c.order + (c.n_inf,)].n_hyperparameters
    top_point = searched_on[0]
    point = top_point.order + (top_point.n_inf,)
    seen = {c.order + (c.n_inf,) for c in searched_on}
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
    assert_same_poles(xi(imp.kernel.poles), xi(TRUE_POLES), 0.05)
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
    u, y, data, truth = noisy_data(3, n=300, window=LagWindow(20, 20))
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
    _u, _y, data, _ = noisy_data(4, n=300, window=LagWindow(20, 20))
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
    _u, _y, data, _ = noisy_data(1, n=200, window=LagWindow(10, 10))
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
    with pytest.raises(ValidationError, match="screen must be an integer >= 1 or None; got 0"):
        find_obf_kernel(data, screen=0)
    with pytest.raises(ValidationError, match="screen"):
        find_obf_kernel(data, screen=1.5)


def test_kernel_fir_passes_pole_route_through():
    u, y, _data, _ = noisy_data(2, n=200, window=LagWindow(10, 10))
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


def test_select_obf_structure_prefers_true_multiplicity():
    # double causal real pole 0.8, simple anti-causal real pole 1.5
    num = np.array([1.0, 0.0, 0.0])
    den = np.poly([0.8, 0.8, 1.5])
    data, _ = rational_data(2, num, den, noise=0.001)
    sel = select_obf_structure(data, [[0.8], [1.5]], multiplicities=(1, 2), n_inf=(0, 1), tune_poles=False)
    assert len(sel.candidates) == 8
    lmls = [c.log_marginal_likelihood for c in sel.candidates]
    assert lmls == sorted(lmls, reverse=True)
    assert sel.best.multiplicities[0] == 2
    assert sel.to_dict()["candidates"][0]["multiplicities"] == list(sel.best.multiplicities)
