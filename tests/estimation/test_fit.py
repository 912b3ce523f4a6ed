"""ReLS from signals and regression data: fit_fir, estimate, KernelFIR (paper eq. 4-5; ffid.estimation.fit)."""

import numpy as np
import pytest

import ffid
from ffid import OBF, SS, TC, KernelFIR, LagWindow, Ridge, ValidationError, fit_fir, regressor
from tests.common import U, Y
from tests.estimation.common import SCALES, fir_signals, rational_data, scaled_signals
from tests.kernels.cases import KERNELS


CASE1_POLES = [0.895 + 0.285j, 0.895 - 0.285j] * 2 + [1.054 + 0.153j, 1.054 - 0.153j] * 2


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_rels_primal_dual_factored_agree(name):
    u, y, w, _ = fir_signals(2)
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


def test_large_ridge_scale_tends_to_least_squares():
    u, y, w, _ = fir_signals(5, n=200)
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


def test_estimator_class_matches_function():
    u, y, w, _ = fir_signals(11)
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
        (dict(kernel="tc"), ValidationError, "kernel must be a ffid.kernels.Kernel, None, 'obf-auto' or 'auto'; got 'tc'"),
        (dict(kernel=3), TypeError, "kernel must be a ffid.kernels.Kernel, None, 'obf-auto' or 'auto'; got int"),
        (dict(n_c=-2), ValidationError, "n_c must be a non-negative integer; got -2"),
        (dict(n_ac=2.5), ValidationError, "n_ac must be a non-negative integer; got 2.5"),
    ],
)
def test_fit_bad_options(kwargs, exc, match):
    u, y, _, _ = fir_signals(12)
    opts = dict(n_ac=3, n_c=3)
    opts.update(kwargs)
    with pytest.raises(exc, match=match):
        fit_fir(u, y, **opts)


def test_rels_with_given_kernel_and_noise_scales_linearly():
    """With the kernel scale and noise variance scaled by a^2 the ReLS estimate scales by a exactly."""
    u, y = scaled_signals()
    base = fit_fir(u, y, n_ac=2, n_c=6, kernel=TC(scale=2.0, decay=0.5), noise_variance=0.01)
    for a in SCALES:
        res = fit_fir(u, a * y, n_ac=2, n_c=6, kernel=TC(scale=2.0 * a * a, decay=0.5), noise_variance=0.01 * a * a)
        np.testing.assert_allclose(res.coef, a * base.coef, rtol=1e-9, atol=0)


def test_estimation_with_a_pole_at_radius_09999_on_a_short_window():
    res = fit_fir(U, Y, n_ac=3, n_c=10, kernel=OBF([0.9999, 1 / 0.9999], n_inf=1), noise_variance=0.01)
    assert np.all(np.isfinite(res.coef)) and np.all(np.isfinite(res.cov))


def test_fit_fir_method_option_agrees():
    import ffid

    rng = np.random.default_rng(40)
    u = rng.standard_normal(800)
    y = np.convolve(u, [0.3, 1.0, -0.4])[1:801] + 0.05 * rng.standard_normal(800)
    a = ffid.fit_fir(u, y, n_ac=5, n_c=8, kernel=ffid.TC(), noise_variance=0.01, compression="qr")
    b = ffid.fit_fir(u, y, n_ac=5, n_c=8, kernel=ffid.TC(), noise_variance=0.01, compression="gram")
    np.testing.assert_allclose(b.coef, a.coef, rtol=1e-8, atol=1e-10)
    est = ffid.KernelFIR(n_ac=5, n_c=8, compression="gram").fit(u, y)
    assert est.get_params()["compression"] == "gram"


@pytest.fixture(scope="module")
def rational():
    # causal pair, anti-causal real pole, direct term
    num = np.poly([0.3, -0.5]) * 0.5
    den = np.poly([0.75 + 0.3j, 0.75 - 0.3j, 1.5]).real
    return rational_data(1, num, den)


def test_fit_fir_tune_and_estimator_class(rational):
    data, _ = rational
    rng = np.random.default_rng(3)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.0, 1.0, 0.5, 0.25])[:300] + 0.1 * rng.standard_normal(300)
    res = ffid.fit_fir(u, y, n_ac=3, n_c=10, kernel=TC(), tune="ml")
    assert res.tuning is not None and res.tuning.criterion == "ml"
    assert res.kernel == res.tuning.kernel and res.kernel != TC()
    assert res.log_marginal_likelihood == pytest.approx(res.tuning.value, rel=1e-12)
    est = ffid.KernelFIR(n_ac=3, n_c=10, kernel=TC(), tune="ml").fit(u, y)
    np.testing.assert_array_equal(est.coef_, res.coef)
    assert res.to_dict()["tuning"]["starts"][0]["converged"] in (True, False)
