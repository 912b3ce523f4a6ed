"""The marginal likelihood, its gradient and GCV against independent computations (ffid.estimation.evidence)."""

import numpy as np
import pytest
import scipy.stats

import ffid
from ffid import RegressionData, regressor
from ffid import TC
from ffid.estimation.solvers import factored_solve
from tests.estimation.common import fir_data, fir_signals
from tests.kernels.cases import KERNELS, cases, regular


@pytest.mark.parametrize("name", [c.id for c in cases(where=regular)])
def test_gradient_matches_central_differences(name):
    """(Kernels singular on purpose are left out: a scale 14 decades below the other part's
    moves log p by less than its rounding over any step that differences can take.)"""
    data, *_ = fir_data(1)
    kernel = KERNELS[name]
    s = 0.09
    value, grad = ffid.log_marginal_likelihood(data, kernel, s, gradient=True)
    assert value == pytest.approx(ffid.log_marginal_likelihood(data, kernel, s), rel=1e-14)
    params = kernel.get_params()
    scalar = [h.name for h in kernel.hyperparameters if h.kind != "poles"]
    assert set(grad) == set(scalar) | {"noise_variance"}
    for hp in scalar:
        h = 1e-6 * abs(params[hp])
        up = ffid.log_marginal_likelihood(data, kernel.with_params(**{hp: params[hp] + h}), s)
        down = ffid.log_marginal_likelihood(data, kernel.with_params(**{hp: params[hp] - h}), s)
        fd = (up - down) / (2 * h)
        assert grad[hp] == pytest.approx(fd, rel=1e-5, abs=1e-6), hp
    h = 1e-6 * s
    fd = (ffid.log_marginal_likelihood(data, kernel, s + h) - ffid.log_marginal_likelihood(data, kernel, s - h)) / (2 * h)
    assert grad["noise_variance"] == pytest.approx(fd, rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("name", ["tc", "obf-mixed", "two-sided-tc-dc"])
def test_gradient_against_direct_gaussian(name):
    """d/dh log N(y; 0, Sigma) = 1/2 tr((a a^T - Sigma^-1) dSigma) computed with N x N matrices."""
    data, u, y, w = fir_data(2, n=80)
    kernel = KERNELS[name]
    s = 0.2
    phi = regressor(u, w)
    sigma = phi @ kernel.matrix(w) @ phi.T + s * np.eye(len(y))
    inv = np.linalg.inv(sigma)
    a = inv @ y
    _, grad = ffid.log_marginal_likelihood(data, kernel, s, gradient=True)
    for hp, dd in kernel.matrix_gradient(w).items():
        ds = phi @ dd @ phi.T
        direct = 0.5 * (a @ ds @ a - np.trace(inv @ ds))
        assert grad[hp] == pytest.approx(direct, rel=1e-8, abs=1e-10)
    direct_s = 0.5 * (a @ a - np.trace(inv))
    assert grad["noise_variance"] == pytest.approx(direct_s, rel=1e-8)
    ref = scipy.stats.multivariate_normal(np.zeros(len(y)), sigma).logpdf(y)
    assert ffid.log_marginal_likelihood(data, kernel, s) == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize("name", ["tc", "obf-mixed", "ss", "sum-obf-tc"])
def test_gcv_matches_explicit_hat_matrix(name):
    data, u, y, w = fir_data(3, n=70)
    kernel = KERNELS[name]
    s = 0.15
    phi = regressor(u, w)
    d = kernel.matrix(w)
    # hat matrix of ReLS: H = Phi D Phi^T (Phi D Phi^T + s I)^-1
    k = phi @ d @ phi.T
    hat = k @ np.linalg.inv(k + s * np.eye(len(y)))
    resid = y - hat @ y
    n = len(y)
    ref = n * (resid @ resid) / (n - np.trace(hat)) ** 2
    assert ffid.gcv(data, kernel, s) == pytest.approx(ref, rel=1e-9)
    sol = factored_solve(data, kernel.factor(w), s)
    assert sol.dof() == pytest.approx(np.trace(hat), rel=1e-9)


def test_bad_arguments():
    data, *_ = fir_data(5)
    with pytest.raises(TypeError, match="kernel must be a ffid.kernels.Kernel; got NoneType"):
        ffid.log_marginal_likelihood(data, None, 0.1)
    with pytest.raises(ffid.ValidationError, match="noise_variance must be a positive finite number; got 0"):
        ffid.log_marginal_likelihood(data, TC(), 0.0)
    with pytest.raises(ffid.ValidationError, match="noise_variance must be a positive finite number"):
        ffid.gcv(data, TC(), -1.0)


def test_factor_gradient_equals_the_matrix_gradient_of_l_lh():
    """d log p / dh for D_h = L_h L^T + L L_h^T: the product route (one pass over R_phi)
    against m^T D_h m - tr(M D_h) with dense n x n matrices."""
    from ffid.estimation.evidence import factor_gradient, kernel_gradient

    data, *_ = fir_data(11)
    rng = np.random.default_rng(12)
    n = data.window.n_theta
    factor = rng.standard_normal((n, 4)) * 0.5
    sol = factored_solve(data, factor, 0.15)
    d_factors = {"a": rng.standard_normal((n, 4)), "b": factor / 3.0}
    got = factor_gradient(sol, d_factors)
    ref = kernel_gradient(sol, {k: v @ factor.T + factor @ v.T for k, v in d_factors.items()})
    for k in d_factors:
        assert got[k] == pytest.approx(ref[k], rel=1e-10)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_log_marginal_likelihood_equals_direct_gaussian(name, edges):
    u, y, w, _ = fir_signals(3, n=90)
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
