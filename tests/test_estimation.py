"""Least squares and ReLS against independent forms (paper eq. 3-5, Remark 2)."""

import numpy as np
import pytest
import scipy.stats

import ffid
from ffid import (
    DC,
    OBF,
    SS,
    TC,
    KernelFIR,
    LagWindow,
    RegressionData,
    Ridge,
    TwoSided,
    ValidationError,
    fit_fir,
    regressor,
)

CASE1_POLES = [0.895 + 0.285j, 0.895 - 0.285j] * 2 + [1.054 + 0.153j, 1.054 - 0.153j] * 2


def _data(seed, n=150, n_ac=6, n_c=8, noise=0.1):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    theta0 = rng.standard_normal(w.n_theta) * 0.7 ** np.abs(w.lags)
    y = regressor(u, w) @ theta0 + noise * rng.standard_normal(n)
    return u, y, w, theta0


KERNELS = {
    "tc": TC(scale=2.0, decay=0.7),
    "dc": DC(scale=1.5, decay=0.8, corr=0.3),
    "ss": SS(scale=3.0, decay=0.75),
    "two-sided": TwoSided(causal=TC(1.0, 0.6), anticausal=DC(0.5, 0.7, -0.2)),
    "two-sided-tc": TwoSided(causal=TC(1.0, 0.6), anticausal=TC(0.5, 0.7)),
    "obf": OBF([0.6 + 0.3j, 0.6 - 0.3j, 1.5, 0.4], n_inf=2, scale=0.8),
    "sum": OBF([0.5], n_inf=1, scale=1.0) + TC(0.3, 0.5),
    "ridge": Ridge(0.4),
}


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_rels_primal_dual_factored_agree(name):
    u, y, w, _ = _data(2)
    kernel = KERNELS[name]
    s = 0.05
    phi = regressor(u, w)
    d = kernel.matrix(w)
    # eq. (5) with the identity of size n_theta (paper note 6)
    primal = np.linalg.solve(d @ phi.T @ phi + s * np.eye(w.n_theta), d @ phi.T @ y)
    # dual form
    big = phi @ d @ phi.T + s * np.eye(len(y))
    dual = d @ phi.T @ np.linalg.solve(big, y)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=kernel, noise_variance=s)
    scale = np.max(np.abs(dual))
    np.testing.assert_allclose(res.coef, dual, atol=1e-10 * scale, rtol=0)
    np.testing.assert_allclose(primal, dual, atol=1e-10 * scale, rtol=0)
    # posterior covariance (Remark 2): D - D Phi^T (Phi D Phi^T + s I)^-1 Phi D
    post = d - d @ phi.T @ np.linalg.solve(big, phi @ d)
    np.testing.assert_allclose(res.cov, post, atol=1e-10 * np.max(np.abs(d)), rtol=0)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_log_marginal_likelihood_equals_direct_gaussian(name, edges):
    u, y, w, _ = _data(3, n=90)
    kernel = KERNELS[name]
    s = 0.07
    data = RegressionData.from_signals(u, y, w, edges=edges)
    phi = regressor(u, w, edges=edges)
    target = y[np.arange(len(y))] if edges == "zero" else y[w.n_c : len(y) - w.n_ac]
    cov = phi @ kernel.matrix(w) @ phi.T + s * np.eye(phi.shape[0])
    direct = scipy.stats.multivariate_normal(mean=np.zeros(phi.shape[0]), cov=cov).logpdf(target)
    ours = ffid.log_marginal_likelihood(data, kernel, s)
    assert ours == pytest.approx(direct, rel=1e-8)
    res = ffid.estimate(data, kernel=kernel, noise_variance=s)
    assert res.log_marginal_likelihood == pytest.approx(direct, rel=1e-8)


def test_ls_matches_numpy_lstsq_and_noise_estimate():
    u, y, w, _ = _data(4, n=200)
    phi = regressor(u, w)
    ref, rss, *_ = np.linalg.lstsq(phi, y, rcond=None)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c)
    np.testing.assert_allclose(res.coef, ref, rtol=1e-10, atol=1e-12)
    assert res.cov is None and res.kernel is None and res.log_marginal_likelihood is None
    assert res.estimator == "ls"
    assert res.noise_variance == pytest.approx(rss[0] / (200 - w.n_theta), rel=1e-10)
    assert res.noise_variance_method == "ls-residuals"


def test_large_ridge_scale_tends_to_least_squares():
    u, y, w, _ = _data(5, n=200)
    ls = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c).coef
    errors = []
    for c in (1e0, 1e3, 1e6, 1e9):
        rels = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=Ridge(c), noise_variance=0.01).coef
        errors.append(np.max(np.abs(rels - ls)))
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-9


def test_noise_free_data_in_kernel_span_recovered():
    rng = np.random.default_rng(6)
    w = LagWindow(60, 60)
    kernel = OBF(CASE1_POLES, n_inf=1)
    psi = kernel.basis(w)
    theta0 = psi @ rng.standard_normal(psi.shape[1])
    u = rng.standard_normal(400)
    y = regressor(u, w) @ theta0
    res = fit_fir(u, y, n_ac=60, n_c=60, kernel=kernel, noise_variance=1e-14)
    assert np.max(np.abs(res.coef - theta0)) < 1e-8 * np.max(np.abs(theta0))


def test_several_records_equal_stacked_regression():
    rng = np.random.default_rng(7)
    w = LagWindow(3, 4)
    us = [rng.standard_normal(n) for n in (50, 70)]
    theta0 = rng.standard_normal(w.n_theta)
    ys = [regressor(u, w) @ theta0 + 0.1 * rng.standard_normal(u.size) for u in us]
    res = fit_fir(us, ys, n_ac=3, n_c=4, kernel=TC(1.0, 0.8), noise_variance=0.01)
    phi = np.vstack([regressor(u, w) for u in us])
    yy = np.concatenate(ys)
    d = TC(1.0, 0.8).matrix(w)
    dual = d @ phi.T @ np.linalg.solve(phi @ d @ phi.T + 0.01 * np.eye(yy.size), yy)
    np.testing.assert_allclose(res.coef, dual, atol=1e-10)
    assert res.n_records == 2 and res.n_samples == 120


def test_predict_and_frequency_response():
    u, y, w, _ = _data(8)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=TC(1.0, 0.7), noise_variance=0.01)
    np.testing.assert_allclose(res.predict(u), regressor(u, w) @ res.coef)
    om = np.linspace(0, np.pi, 7)
    direct = np.array([np.sum(res.coef * np.exp(-1j * x * w.lags)) for x in om])
    np.testing.assert_allclose(res.frequency_response(om), direct, atol=1e-12)
    # in Hz with fs
    np.testing.assert_allclose(res.frequency_response(om / (2 * np.pi) * 50.0, fs=50.0), direct, atol=1e-12)
    assert res.std.shape == (w.n_theta,)
    assert np.all(res.std >= 0)


def test_result_is_immutable():
    u, y, w, _ = _data(9)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=TC(), noise_variance=0.1)
    with pytest.raises(ValueError):
        res.coef[0] = 1.0
    with pytest.raises(AttributeError):
        res.noise_variance = 2.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        res.cov = None  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.cov[0, 0] = 1.0


@pytest.mark.parametrize("kernel", [TC(), KERNELS["two-sided"], KERNELS["obf"]], ids=["tc", "general", "obf"])
def test_covariance_is_formed_on_request_and_kept(kernel):
    """A fit does not form the covariance; the first access does, once; copies and pickles hold it."""
    import copy
    import pickle

    u, y, w, _ = _data(10)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=kernel, noise_variance=0.1)
    assert "cov" not in res.__dict__ and callable(res.cov_source)
    data = RegressionData.from_signals(u, y, w)
    ref = ffid.estimation.solvers.kernel_solve(data, kernel, 0.1).covariance()
    back = pickle.loads(pickle.dumps(res))
    assert isinstance(back.__dict__["cov"], np.ndarray) and isinstance(back.cov_source, np.ndarray)
    cov = res.cov
    assert cov is res.cov  # kept
    np.testing.assert_array_equal(cov, ref)
    np.testing.assert_array_equal(back.cov, ref)
    np.testing.assert_array_equal(copy.deepcopy(res).cov, ref)
    assert "cov" in res.__dict__


def test_to_dict_is_json_ready():
    import json

    u, y, w, _ = _data(10)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=OBF([0.5, 2.0], n_inf=1), noise_variance=0.1)
    text = json.dumps(res.to_dict())
    back = json.loads(text)
    assert back["lags"] == w.lags.tolist()
    assert back["kernel"]["name"] == "OBF"


def test_estimator_class_matches_function():
    u, y, w, _ = _data(11)
    est = KernelFIR(n_ac=w.n_ac, n_c=w.n_c, kernel=SS(1.0, 0.7), noise_variance=0.02)
    assert not hasattr(est, "coef_")
    assert est.fit(u, y) is est
    ref = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=SS(1.0, 0.7), noise_variance=0.02)
    np.testing.assert_array_equal(est.coef_, ref.coef)
    np.testing.assert_array_equal(est.predict(u), ref.predict(u))
    assert est.get_params()["n_c"] == w.n_c
    est.set_params(n_c=3)
    assert est.n_c == 3
    with pytest.raises(ValidationError, match="unknown parameter 'foo'"):
        est.set_params(foo=1)
    with pytest.raises(RuntimeError, match="not fitted"):
        KernelFIR(n_ac=1, n_c=1).predict(u)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(noise_variance=-1.0), ValidationError, "noise_variance must be a positive finite number; got -1"),
        (dict(noise_variance=np.nan), ValidationError, "noise_variance must be a positive finite number"),
        (dict(noise_variance="mle"), ValidationError, "noise_variance must be one of 'estimate'"),
        (dict(kernel="tc"), ValidationError, "kernel must be a ffid.kernels.Kernel, None or 'obf-auto'; got 'tc'"),
        (dict(kernel=3), TypeError, "kernel must be a ffid.kernels.Kernel, None or 'obf-auto'; got int"),
        (dict(n_c=-2), ValidationError, "n_c must be a non-negative integer; got -2"),
        (dict(n_ac=2.5), ValidationError, "n_ac must be a non-negative integer; got 2.5"),
    ],
)
def test_fit_bad_options(kwargs, exc, match):
    u, y, _, _ = _data(12)
    opts = dict(n_ac=3, n_c=3)
    opts.update(kwargs)
    with pytest.raises(exc, match=match):
        fit_fir(u, y, **opts)


def test_noise_estimate_needs_more_rows_than_coefficients():
    rng = np.random.default_rng(13)
    u, y = rng.standard_normal(20), rng.standard_normal(20)
    with pytest.raises(ValidationError, match="noise_variance='estimate' needs more regression rows"):
        fit_fir(u, y, n_ac=10, n_c=10, kernel=TC())
    # with a given noise variance ReLS works on short records
    res = fit_fir(u, y, n_ac=10, n_c=10, kernel=TC(), noise_variance=0.1)
    assert np.all(np.isfinite(res.coef))
    with pytest.raises(ValidationError, match="least squares needs at least n_theta=21"):
        fit_fir(u, y, n_ac=10, n_c=10, noise_variance=0.1)


def test_rank_deficient_least_squares_warns():
    u = np.ones(50)  # constant input, valid rows: all columns equal, only their sum is identifiable
    y = np.ones(50)
    with pytest.warns(ffid.NumericalWarning, match="rank deficient"):
        fit_fir(u, y, n_ac=1, n_c=1, edges="valid", noise_variance=1.0)
