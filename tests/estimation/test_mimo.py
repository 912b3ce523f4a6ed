"""Estimation of a matrix of non-causal FIR filters (fit_fir with signals of several columns)
against independent computations on the stacked regressor."""

import numpy as np
import pytest
import scipy.linalg
import scipy.stats

import ffid
from ffid import LagWindow, ValidationError, fit_fir
from ffid.estimation.mimo import MIMOResult, coefficient_fit
from ffid.kernels import DC, OBF, TC, BlockDiagonal, Repeated
from ffid.regression import regressor
from ffid.systems import fir_frequency_response

W = LagWindow(3, 6)
RNG = np.random.default_rng(2026)
N, M, P = 150, 2, 3
U = RNG.standard_normal((N, M))
TRUE = RNG.standard_normal((P, M, W.n_theta)) * 0.8 ** np.abs(W.lags)
PHI = np.hstack([regressor(U[:, j], W) for j in range(M)])
Y = PHI @ TRUE.reshape(P, -1).T + 0.2 * RNG.standard_normal((N, P))


def _fit(**kw):
    return fit_fir(U, Y, n_ac=W.n_ac, n_c=W.n_c, **kw)


def test_least_squares_equals_lstsq_on_the_stacked_regressor():
    res = _fit()
    assert isinstance(res, MIMOResult) and res.coef.shape == (P, M, W.n_theta)
    want = np.linalg.lstsq(PHI, Y, rcond=None)[0].T.reshape(P, M, -1)
    np.testing.assert_allclose(res.coef, want, rtol=0, atol=1e-12)
    e = Y - PHI @ want.reshape(P, -1).T
    s = np.sum(e**2, axis=0) / (N - M * W.n_theta)
    np.testing.assert_allclose(np.diag(res.noise_covariance), s, rtol=1e-10)
    # LS covariance s_i (Phi^T Phi)^-1 per row
    np.testing.assert_allclose(res.cov[1], s[1] * np.linalg.inv(PHI.T @ PHI), rtol=1e-8)


@pytest.mark.parametrize("kernel", [Repeated(TC(2.0, 0.7), M), BlockDiagonal((TC(1.0, 0.8), DC(0.5, 0.6, 0.3))),
                                    BlockDiagonal((OBF([0.7, 1.4], scale=0.5), TC(1.0, 0.8)))],
                         ids=["repeated-tc", "tc-dc", "obf-tc"])
def test_rels_and_marginal_likelihood_equal_the_closed_forms(kernel):
    s = 0.05
    res = _fit(kernel=kernel, noise_variance=s)
    d = kernel.matrix(W)
    total = 0.0
    for i in range(P):
        cov_y = PHI @ d @ PHI.T + s * np.eye(N)
        dual = d @ PHI.T @ np.linalg.solve(cov_y, Y[:, i])  # dual form of ReLS (paper eq. 5)
        np.testing.assert_allclose(res.coef[i].ravel(), dual, rtol=1e-8, atol=1e-10)
        post = d - d @ PHI.T @ np.linalg.solve(cov_y, PHI @ d)
        np.testing.assert_allclose(res.cov[i], post, rtol=1e-7, atol=1e-10)
        ml = scipy.stats.multivariate_normal(np.zeros(N), cov_y).logpdf(Y[:, i])
        np.testing.assert_allclose(res.rows[i].log_marginal_likelihood, ml, rtol=1e-10)
        total += ml
    np.testing.assert_allclose(res.log_marginal_likelihood, total, rtol=1e-10)


def test_a_full_noise_covariance_is_the_joint_gaussian_posterior():
    """Rotated rows against the joint (p m n)-dimensional posterior with noise Sigma (x) I_N and
    the prior sum_k v_k v_k^T (x) D_k that the rotation implies."""
    a = RNG.standard_normal((P, P))
    sigma = a @ a.T / P + 0.05 * np.eye(P)
    kernel = Repeated(TC(1.5, 0.75), M)
    res = _fit(kernel=kernel, noise_covariance=sigma)
    assert res.noise_covariance_method == "full-given"
    lam, v = np.linalg.eigh(sigma)
    np.testing.assert_allclose(np.abs(res.rotation), np.abs(v), rtol=1e-12)
    d = kernel.matrix(W)
    prior = sum(np.kron(np.outer(v[:, k], v[:, k]), d) for k in range(P))   # the same D on every rotated row
    big_phi = np.kron(np.eye(P), PHI)
    cov_y = big_phi @ prior @ big_phi.T + np.kron(sigma, np.eye(N))
    vec_y = Y.T.ravel()
    mean = prior @ big_phi.T @ np.linalg.solve(cov_y, vec_y)
    np.testing.assert_allclose(res.coef.reshape(-1), mean, rtol=1e-7, atol=1e-10)
    ml = scipy.stats.multivariate_normal(np.zeros(N * P), cov_y).logpdf(vec_y)
    np.testing.assert_allclose(res.log_marginal_likelihood, ml, rtol=1e-9)
    post = prior - prior @ big_phi.T @ np.linalg.solve(cov_y, big_phi @ prior)
    n = M * W.n_theta
    np.testing.assert_allclose(res.cov[2], post[2 * n:, 2 * n:], rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(res.cross_cov(0, 2), post[:n, 2 * n:], rtol=1e-6, atol=1e-10)


def test_full_noise_from_least_squares_residuals():
    res = _fit(kernel=TC(), tune="ml", noise_covariance="full")
    ls = np.linalg.lstsq(PHI, Y, rcond=None)[0]
    e = Y - PHI @ ls
    np.testing.assert_allclose(res.noise_covariance, e.T @ e / (N - M * W.n_theta), rtol=1e-9)
    assert res.noise_covariance_method == "full-ls-residuals"


def test_one_input_and_one_output_as_columns_give_the_siso_numbers():
    u, y = U[:, :1], Y[:, :1]
    for kw in (dict(), dict(kernel=TC(), tune="ml"), dict(kernel=OBF([0.6, 1.5]), tune="ml")):
        siso = fit_fir(u[:, 0], y[:, 0], n_ac=W.n_ac, n_c=W.n_c, **kw)
        mimo = fit_fir(u, y, n_ac=W.n_ac, n_c=W.n_c, **kw)
        np.testing.assert_array_equal(mimo.coef[0, 0], siso.coef)
        np.testing.assert_array_equal(mimo.std[0, 0], siso.std)
        assert mimo.noise_covariance[0, 0] == siso.noise_variance


def test_tuned_rows_per_pair_and_shared():
    shared = _fit(kernel=TC(), tune="ml")
    per_pair = _fit(kernel=TC(), tune="ml", per_pair=True)
    assert all(isinstance(k, Repeated) for k in shared.kernels)
    assert all(isinstance(k, BlockDiagonal) for k in per_pair.kernels)
    assert all(t.converged for t in shared.tuning + per_pair.tuning)
    # per-pair hyperparameters can only raise the maximised evidence of each row
    for a, b in zip(shared.rows, per_pair.rows):
        assert b.log_marginal_likelihood >= a.log_marginal_likelihood - 1e-6
    assert coefficient_fit(shared.coef, TRUE) > coefficient_fit(_fit().coef, TRUE)


def test_predict_frequency_response_std_and_entry():
    res = _fit(kernel=TC(), tune="ml")
    want = PHI @ res.coef.reshape(P, -1).T
    np.testing.assert_allclose(res.predict(U), want, rtol=1e-12, atol=1e-12)
    w = np.array([0.0, 0.3, 1.2])
    fr = res.frequency_response(w)
    assert fr.shape == (3, P, M)
    np.testing.assert_allclose(fr[:, 2, 1], fir_frequency_response(res.coef[2, 1], res.lags, w), rtol=1e-14)
    assert res.std.shape == (P, M, W.n_theta)
    np.testing.assert_allclose(res.std[1, 0], np.sqrt(np.diag(res.cov[1]))[: W.n_theta], rtol=1e-14)
    e = res.entry(1, 0)
    np.testing.assert_array_equal(e.coef, res.coef[1, 0])
    d = res.to_dict()
    assert d["n_inputs"] == M and d["n_outputs"] == P and len(d["rows"]) == P


def test_coefficient_fit():
    assert coefficient_fit(TRUE, TRUE) == 100.0
    assert coefficient_fit(np.zeros_like(TRUE), TRUE) == 0.0
    with pytest.raises(ValidationError, match="same shape"):
        coefficient_fit(TRUE[0], TRUE)


@pytest.mark.parametrize("kw, match", [
    (dict(kernel="auto"), r"kernel='auto' applies to one input and one output today"),
    (dict(noise_covariance="block"), r"noise_covariance must be one of"),
    (dict(noise_covariance=np.eye(2)), r"noise_covariance must be a finite \(3, 3\) matrix; got shape \(2, 2\)"),
    (dict(noise_covariance=-np.eye(3)), "noise_covariance must be positive definite"),
    (dict(noise_covariance="full", noise_variance=0.1), "noise_variance applies to noise_covariance='diagonal'"),
    (dict(period=10, edges="periodic"), "period applies to one input and one output"),
    (dict(per_pair="yes"), "per_pair must be True or False"),
])
def test_bad_options_with_several_channels(kw, match):
    with pytest.raises(ValidationError, match=match):
        _fit(**kw)


def test_several_channel_options_are_refused_for_one_dimensional_signals():
    with pytest.raises(ValidationError, match="noise_covariance applies to several outputs"):
        fit_fir(U[:, 0], Y[:, 0], n_ac=2, n_c=2, noise_covariance="full")
    with pytest.raises(ValidationError, match="per_pair applies to several inputs"):
        fit_fir(U[:, 0], Y[:, 0], n_ac=2, n_c=2, per_pair=True)


def test_a_kernel_with_the_wrong_number_of_blocks_is_refused():
    from ffid.regression import RegressionData
    data = RegressionData.from_signals(U[:, 0], Y[:, 0], W)
    with pytest.raises(ValidationError, match=r"kernel must have one block per input: the data have 1 input\(s\)"):
        ffid.estimate(data, kernel=Repeated(TC(), 2), noise_variance=0.1)


def test_prior_check_and_hyperparameter_share_per_row():
    res = _fit(kernel=TC(), tune="ml")
    checks = res.prior_check(warn=False)
    assert len(checks) == P and all(0 <= c.fit_pvalue <= 1 for c in checks)
    assert all(r.band_method == "posterior+hyperparameters" for r in res.rows)
    # the hyperparameter share is added to each row's covariance
    for i, r in enumerate(res.rows):
        np.testing.assert_allclose(res.cov[i], r.cov_conditional + r.hyperparameter_uncertainty.term, rtol=1e-12)
    assert _fit().prior_check() is None


@pytest.mark.parametrize("edges", ["zero", "valid", "periodic"])
def test_several_records_stack_their_rows(edges):
    parts = [slice(0, 80), slice(80, N)]
    us, ys = [U[s] for s in parts], [Y[s] for s in parts]
    res = fit_fir(us, ys, n_ac=W.n_ac, n_c=W.n_c, edges=edges, compression="gram")
    phi, target = [], []
    for u, y in zip(us, ys):
        rows = np.arange(u.shape[0]) if edges != "valid" else np.arange(W.n_c, u.shape[0] - W.n_ac)
        phi.append(np.hstack([regressor(u[:, j], W, edges=edges) for j in range(M)]))
        target.append(y[rows])
    want = np.linalg.lstsq(np.vstack(phi), np.vstack(target), rcond=None)[0].T.reshape(P, M, -1)
    np.testing.assert_allclose(res.coef, want, rtol=0, atol=1e-9)
    assert res.n_records == 2 and res.n_samples == sum(t.shape[0] for t in target)


def test_score_on_held_out_records_per_output():
    res = fit_fir(U[:100], Y[:100], n_ac=W.n_ac, n_c=W.n_c, kernel=TC(), tune="ml")
    scores = res.score(U[100:], Y[100:])
    assert len(scores) == P
    pred = res.predict(U[100:])
    for i, sc in enumerate(scores):
        np.testing.assert_allclose(sc.fit_percent, ffid.signals.fit_percent(Y[100:, i], pred[:, i]), rtol=1e-12)
        assert sc.n_rows == 50 and sc.n_records == 1
    # one input and one output as columns: the SISO score
    siso = fit_fir(U[:100, 0], Y[:100, 0], n_ac=W.n_ac, n_c=W.n_c)
    one = fit_fir(U[:100, :1], Y[:100, :1], n_ac=W.n_ac, n_c=W.n_c)
    assert one.score(U[100:, :1], Y[100:, :1])[0] == siso.score(U[100:, 0], Y[100:, 0])
    with pytest.raises(ValidationError, match="u and y must have 2 and 3 columns"):
        res.score(U[100:, :1], Y[100:])
