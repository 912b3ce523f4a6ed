"""The tuned hyperparameters' share of the covariance, the least-squares covariance, the prior check."""

import pickle

import numpy as np
import pytest

import ffid
from ffid import LagWindow, RegressionData, regressor
from ffid.estimation import estimate, fit_fir, tune_kernel
from ffid.estimation.tuning import ml_coordinates
from ffid.estimation.uncertainty import (PriorWarning, hyperparameter_uncertainty, least_squares_covariance,
                                         prior_check)
from ffid.kernels import OBF, TC, Ridge, TwoSided
from ffid.util.validation import ValidationError

from tests.estimation.common import fir_signals, prior_data, rational_data


def _direct_log_ml(phi, y, d, s):
    """``log N(y; 0, Phi D Phi^T + s I)`` from the N x N covariance."""
    sigma = phi @ d @ phi.T + s * np.eye(y.size)
    sign, logdet = np.linalg.slogdet(sigma)
    assert sign > 0
    return -0.5 * (y @ np.linalg.solve(sigma, y) + logdet + y.size * np.log(2 * np.pi))


def _direct_estimate(phi, y, d, s):
    return d @ phi.T @ np.linalg.solve(phi @ d @ phi.T + s * np.eye(y.size), y)


def _direct_covariance(phi, d, s):
    return d - d @ phi.T @ np.linalg.solve(phi @ d @ phi.T + s * np.eye(phi.shape[0]), phi @ d)


def test_laplace_term_of_a_tuned_ridge_scale_matches_a_direct_computation():
    """One coordinate ``x = log lambda``: the curvature, the Jacobian and the sigma-point share
    (points ``x +- sqrt(3) sigma``, weights 1/6, 2/3, 1/6) from N x N densities, estimates and
    covariances."""
    u, y, w, _ = fir_signals(3, n=120, n_ac=3, n_c=5, noise=0.3)
    phi = regressor(u, w)
    data = RegressionData.from_signals(u, y, w)
    res = estimate(data, kernel=Ridge(scale=1.0), tune="ml", noise_variance=0.09)
    lam, s = res.kernel.scale, res.noise_variance
    eye = np.eye(w.n_theta)
    h = 1e-3
    f = [_direct_log_ml(phi, y, np.exp(np.log(lam) + k * h) * eye, s) for k in (-1, 0, 1)]
    curvature = -(f[2] - 2 * f[1] + f[0]) / h**2
    th = [_direct_estimate(phi, y, np.exp(np.log(lam) + k * h) * eye, s) for k in (-1, 1)]
    jac = (th[1] - th[0]) / (2 * h)
    hp = res.hyperparameter_uncertainty
    assert hp.labels == ("scale",) and hp.held == () and hp.definite and hp.n_treated == 0
    np.testing.assert_allclose(hp.curvature, [curvature], rtol=1e-4)
    np.testing.assert_allclose(hp.jacobian[:, 0], jac, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(hp.linear_term, np.outer(jac, jac) / curvature, rtol=1e-4, atol=1e-12)
    sd = 1.0 / np.sqrt(curvature)
    centre = _direct_estimate(phi, y, lam * eye, s)
    total = (2 / 3) * _direct_covariance(phi, lam * eye, s)
    for sign in (1.0, -1.0):
        d = np.exp(np.log(lam) + sign * np.sqrt(3.0) * sd) * eye
        dev = _direct_estimate(phi, y, d, s) - centre
        total += (_direct_covariance(phi, d, s) + np.outer(dev, dev)) / 6
    np.testing.assert_allclose(res.cov, total, rtol=1e-4, atol=1e-6 * np.max(np.abs(total)))
    np.testing.assert_allclose(res.cov, res.cov_conditional + hp.term, rtol=1e-12, atol=1e-15)
    assert res.band_method == "posterior+hyperparameters"


def test_the_ml_gradient_in_the_tuners_coordinates_is_that_of_the_direct_density():
    data, _ = prior_data(5, TwoSided(causal=TC(scale=1.0, decay=0.8), anticausal=TC(scale=0.5, decay=0.6)),
                         n=150, n_ac=4, n_c=6)
    kernel = TwoSided(causal=TC(scale=0.7, decay=0.75), anticausal=TC(scale=0.4, decay=0.5))
    x, labels, lower, upper, kernel_at, gradient, hessian = ml_coordinates(data, kernel, 0.05, tune_noise=True)
    assert hessian is None   # the triangular route has its exact Hessian only with the noise variance fixed
    assert labels[-1] == "noise_variance" and np.all(lower < x) and np.all(x < upper)
    g = gradient(x)
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = 1e-5
        up = ffid.estimation.log_marginal_likelihood(data, *kernel_at(x + e))
        dn = ffid.estimation.log_marginal_likelihood(data, *kernel_at(x - e))
        assert g[i] == pytest.approx((up - dn) / 2e-5, rel=1e-5, abs=1e-6), labels[i]


def test_the_exact_hessian_of_the_triangular_route_is_that_of_differences_of_the_gradient():
    data, _ = prior_data(5, TwoSided(causal=TC(scale=1.0, decay=0.8), anticausal=TC(scale=0.5, decay=0.6)),
                         n=150, n_ac=4, n_c=6)
    kernel = TwoSided(causal=TC(scale=0.7, decay=0.75), anticausal=TC(scale=0.4, decay=0.5))
    x, labels, _, _, _, gradient, hessian = ml_coordinates(data, kernel, 0.05)
    assert hessian is not None and "noise_variance" not in labels
    h = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = 1e-5
        h[:, i] = (gradient(x + e) - gradient(x - e)) / 2e-5
    np.testing.assert_allclose(hessian(x), h, rtol=1e-4, atol=1e-4 * np.max(np.abs(h)))


def test_a_fixed_kernel_keeps_the_posterior_of_its_prior():
    data, _ = prior_data(2, TC(scale=1.0, decay=0.8), n=200, n_ac=5, n_c=8)
    res = estimate(data, kernel=TC(scale=1.0, decay=0.8))
    assert res.hyperparameter_uncertainty is None and res.band_method == "posterior"
    np.testing.assert_array_equal(res.cov, res.cov_conditional)


def test_coordinates_on_a_bound_are_held():
    data, _ = prior_data(4, TC(scale=1.0, decay=0.8), n=200, n_ac=5, n_c=8)
    kernel = TC(scale=1.0, decay=0.5, decay_bounds=(0.05, 0.5))   # the optimum wants a slower decay
    with pytest.warns(ffid.estimation.BoundaryWarning):
        res = estimate(data, kernel=kernel, tune="ml")
    hp = res.hyperparameter_uncertainty
    assert "decay" in res.tuning.at_bounds
    assert hp.held == ("decay",) and hp.labels == ("scale",)


def test_a_saddle_direction_is_taken_by_magnitude_and_capped():
    """Direct call at a point that is not a maximum in the scale: the curvature there is
    negative, the covariance stays positive semi-definite and the direction is counted."""
    data, _ = prior_data(6, Ridge(scale=1.0), n=200, n_ac=3, n_c=4)
    hp = hyperparameter_uncertainty(data, Ridge(scale=1e4), 1.0, max_std=0.5)
    assert np.all(np.linalg.eigvalsh(hp.covariance) >= 0)
    assert hp.std[0] <= 0.5 + 1e-12
    assert hp.n_treated == int(np.sum((hp.curvature <= 0) | (np.abs(hp.curvature) < 4.0)))


def test_least_squares_has_the_covariance_of_its_estimate():
    u, y, w, _ = fir_signals(7, n=200, n_ac=3, n_c=4)
    res = fit_fir(u, y, n_ac=3, n_c=4)
    phi = regressor(u, w)
    np.testing.assert_allclose(res.cov, res.noise_variance * np.linalg.inv(phi.T @ phi), rtol=1e-9)
    assert res.band_method == "least-squares" and res.prior_check() is None


def test_least_squares_covariance_is_none_for_a_rank_deficient_regressor():
    w = LagWindow(1, 2)
    u = np.ones(40)   # a constant input: on the 'valid' rows every column of Phi is the same
    data = RegressionData.from_signals(u, np.ones(40), w, edges="valid")
    assert least_squares_covariance(data, 1.0) is None


def test_covariances_survive_pickling():
    data, _ = prior_data(8, TC(scale=1.0, decay=0.8), n=200, n_ac=4, n_c=6)
    res = estimate(data, kernel=TC(scale=0.5, decay=0.7), tune="ml")
    back = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(back.cov, res.cov)
    np.testing.assert_array_equal(back.cov_conditional, res.cov_conditional)
    assert back.hyperparameter_uncertainty.labels == res.hyperparameter_uncertainty.labels
    with pytest.raises(ValidationError, match="does not hold the data"):
        back.prior_check()


# ------------------------------------------------------------------ prior check


def test_the_score_statistic_is_the_derivative_of_the_direct_density():
    """``(m^T R m - tr(M R)) / 2 = d/dc log N(y; 0, Phi (D + c R) Phi^T + s I)`` at 0, and
    its standardisation ``z = U / sqrt(tr((M R)^2) / 2)``."""
    u, y, w, _ = fir_signals(9, n=120, n_ac=2, n_c=4, noise=0.3)
    phi = regressor(u, w)
    data = RegressionData.from_signals(u, y, w)
    kernel = TC(scale=0.5, decay=0.6)
    s = 0.09
    check = prior_check(data, kernel, s)
    d = kernel.matrix(w)
    sigma_inv = np.linalg.inv(phi @ d @ phi.T + s * np.eye(y.size))
    big = phi.T @ sigma_inv @ phi
    r = np.eye(w.n_theta)   # the first alternative: ridge
    h = 1e-6
    du = (_direct_log_ml(phi, y, d + h * r, s) - _direct_log_ml(phi, y, d - h * r, s)) / (2 * h)
    sd = np.sqrt(0.5 * np.trace(big @ r @ big @ r))
    assert check.alternatives[0] == "ridge"
    assert check.score_z[0] == pytest.approx(du / sd, rel=1e-5)
    assert check.fit_statistic == pytest.approx(y @ sigma_inv @ y, rel=1e-9)


def test_the_prior_check_rarely_rejects_a_true_prior_and_rejects_a_wrong_one():
    kernel = TwoSided(causal=TC(scale=1.0, decay=0.8), anticausal=TC(scale=0.3, decay=0.6))
    rejected = 0
    for seed in range(30):
        data, _ = prior_data(100 + seed, kernel, n=200, n_ac=6, n_c=10, noise=0.05)
        check = prior_check(data, kernel, 0.05, level=0.05)
        rejected += not check.consistent
    assert rejected <= 5   # level 0.05 (Bonferroni): expect at most ~1.5 of 30
    data, _ = prior_data(7, kernel, n=200, n_ac=6, n_c=10, noise=0.05)
    wrong = kernel.with_params(causal__scale=1e-3)
    check = prior_check(data, wrong, 0.05)
    assert not check.consistent and "ask for prior variance" in check.message()
    with pytest.warns(PriorWarning, match="contradict the prior"):
        check.warn()


def test_prior_check_of_results_and_its_arguments():
    data, _ = prior_data(10, TC(scale=1.0, decay=0.8), n=200, n_ac=4, n_c=6)
    res = estimate(data, kernel=TC(scale=1.0, decay=0.8))
    check = res.prior_check()
    assert check.consistent and set(check.to_dict()) >= {"consistent", "findings", "score_z"}
    with pytest.raises(ValidationError, match="level must be in"):
        prior_check(data, res.kernel, 1.0, level=1.5)
    with pytest.raises(TypeError, match="data must be a RegressionData"):
        prior_check(np.zeros(3), res.kernel, 1.0)


def test_hyperparameter_share_restores_coverage_of_a_tuned_low_rank_kernel():
    """A second-order system, an OBF kernel with one free pole pair started off the truth:
    the posterior given the tuned poles covers far fewer taps than 95 %; with the poles'
    uncertainty the band covers most of them (five seeded records pooled)."""
    num, den = [0.0, 0.1, 0.05], [1.0, -1.5, 0.7]
    inside, inside_conditional, total = 0, 0, 0
    for seed in range(5):
        data, theta0 = rational_data(20 + seed, num, den, n=300, n_ac=0, n_c=40, noise=0.01)
        kernel = OBF([0.72 + 0.4j, 0.72 - 0.4j], n_inf=1, poles_bounds=None)
        res = estimate(data, kernel=kernel, tune="ml")
        err = np.abs(res.coef - theta0)
        inside += int(np.sum(err <= 1.96 * res.std))
        inside_conditional += int(np.sum(err <= 1.96 * np.sqrt(np.diag(res.cov_conditional))))
        total += theta0.size
    assert inside / total > 0.85
    assert inside / total > inside_conditional / total + 0.1
