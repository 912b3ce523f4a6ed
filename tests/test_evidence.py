"""Marginal likelihood gradient, GCV and the factored solves (ffid.solvers) against independent computations."""

import numpy as np
import pytest

from ffid.kernels.factors import Diagonalised, UpperTriangular
import scipy.stats

import ffid
from ffid import DC, OBF, SS, TC, LagWindow, RegressionData, Ridge, TwoSided, regressor
from ffid.estimation.solvers import factored_solve

KERNELS = {
    "tc": TC(scale=2.0, decay=0.7),
    "dc": DC(scale=1.5, decay=0.8, corr=0.3),
    "dc-neg": DC(scale=1.5, decay=0.8, corr=-0.4),
    "ss": SS(scale=3.0, decay=0.75),
    "two-sided": TwoSided(causal=TC(1.0, 0.6), anticausal=DC(0.5, 0.7, -0.2)),
    "obf": OBF([0.6 + 0.3j, 0.6 - 0.3j, 1.5, 0.4], n_inf=2, scale=0.8),
    "sum": OBF([0.5], n_inf=1, scale=1.0) + TC(0.3, 0.5),
    "ridge": Ridge(0.4),
}


def _data(seed, n=120, n_ac=5, n_c=7):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    theta0 = rng.standard_normal(w.n_theta) * 0.7 ** np.abs(w.lags)
    y = regressor(u, w) @ theta0 + 0.3 * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w), u, y, w


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_gradient_matches_central_differences(name):
    data, *_ = _data(1)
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


@pytest.mark.parametrize("name", ["tc", "obf", "two-sided"])
def test_gradient_against_direct_gaussian(name):
    """d/dh log N(y; 0, Sigma) = 1/2 tr((a a^T - Sigma^-1) dSigma) computed with N x N matrices."""
    data, u, y, w = _data(2, n=80)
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


@pytest.mark.parametrize("name", ["tc", "obf", "ss", "sum"])
def test_gcv_matches_explicit_hat_matrix(name):
    data, u, y, w = _data(3, n=70)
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


def test_gradient_terms_against_dense_forms():
    data, u, y, w = _data(4, n=60)
    kernel = KERNELS["two-sided"]
    s = 0.3
    phi = regressor(u, w)
    inv = np.linalg.inv(phi @ kernel.matrix(w) @ phi.T + s * np.eye(len(y)))
    m, big = factored_solve(data, kernel.factor(w), s).gradient_terms()
    np.testing.assert_allclose(m, phi.T @ inv @ y, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(big, phi.T @ inv @ phi, rtol=1e-9, atol=1e-10)


def test_bad_arguments():
    data, *_ = _data(5)
    with pytest.raises(TypeError, match="kernel must be a ffid.kernels.Kernel; got NoneType"):
        ffid.log_marginal_likelihood(data, None, 0.1)
    with pytest.raises(ffid.ValidationError, match="noise_variance must be a positive finite number; got 0"):
        ffid.log_marginal_likelihood(data, TC(), 0.0)
    with pytest.raises(ffid.ValidationError, match="noise_variance must be a positive finite number"):
        ffid.gcv(data, TC(), -1.0)


# ------------------------------------------------ triangular route for D = F diag(w) F^T


def _smooth_data(seed=7, n=400, n_ac=12, n_c=15):
    """A cumulative sum of low-passed noise: cond(Phi) far beyond 1e6."""
    import scipy.signal

    rng = np.random.default_rng(seed)
    b, a = scipy.signal.butter(4, 0.03)
    u = np.cumsum(scipy.signal.lfilter(b, a, rng.standard_normal(n)))
    w = LagWindow(n_ac, n_c)
    y = regressor(u, w) @ (0.1 * np.exp(-np.abs(w.lags) / 4.0)) + 0.01 * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w), u, y, w


@pytest.mark.parametrize("which", ["white", "smooth"])
@pytest.mark.parametrize("kernel", [TwoSided(causal=TC(2.0, 0.8), anticausal=TC(0.3, 0.6)), TC(1.0, 0.9)],
                         ids=["two-sided", "tc"])
def test_triangular_solve_equals_factored_qr(which, kernel):
    """Same QR as factored_solve with the full factor F diag(sqrt w): coef, cov, log ML."""
    from ffid.estimation.solvers import TriangularData

    data, u, y, w = _data(6) if which == "white" else _smooth_data()
    form = kernel.factor_form(w)
    assert isinstance(form, Diagonalised)
    f, wts = form.f, form.weights
    tri = TriangularData(data, f)
    for s in (0.09, 1e-5):
        ref = factored_solve(data, f * np.sqrt(wts), s)
        sol = tri.solve(wts, s)
        assert sol.log_ml == pytest.approx(ref.log_ml, rel=1e-11)
        np.testing.assert_allclose(sol.coef, ref.coef, rtol=1e-9, atol=1e-10 * np.abs(ref.coef).max())
        np.testing.assert_allclose(sol.covariance(), ref.covariance(), rtol=1e-8,
                                   atol=1e-10 * np.abs(ref.covariance()).max())


def test_triangular_solve_against_direct_gaussian_with_zero_weights_and_general_f():
    """log N(y; 0, Phi F W F^T Phi^T + s I) and its gradient by w and s, with N x N matrices,
    for an F that is upper triangular only after a row permutation (not all ones), and some w = 0."""
    from ffid.estimation.solvers import TriangularData

    data, u, y, w = _data(7, n=70)
    rng = np.random.default_rng(3)
    n = w.n_theta
    perm = rng.permutation(n)
    f = np.empty((n, n))
    f[perm] = np.triu(rng.uniform(0.5, 1.5, (n, n)))
    wts = rng.uniform(0.0, 0.5, n)
    wts[[2, 5]] = 0.0
    s = 0.2
    tri = TriangularData(data, f)
    sol = tri.solve(wts, s)
    phi = regressor(u, w)
    sigma = phi @ f @ np.diag(wts) @ f.T @ phi.T + s * np.eye(len(y))
    ref = scipy.stats.multivariate_normal(np.zeros(len(y)), sigma).logpdf(y)
    assert sol.log_ml == pytest.approx(ref, rel=1e-10)
    inv = np.linalg.inv(sigma)
    a = inv @ y
    dw = {"a": rng.standard_normal(n) * wts, "b": wts.copy()}  # zero where w = 0, as kernels' dw
    grads, g_s = sol.weight_gradient(dw, wts, noise=True)
    pf = phi @ f
    for name, d in dw.items():
        ds = pf @ np.diag(d) @ pf.T
        assert grads[name] == pytest.approx(0.5 * (a @ ds @ a - np.trace(inv @ ds)), rel=1e-8, abs=1e-10)
    assert g_s == pytest.approx(0.5 * (a @ a - np.trace(inv)), rel=1e-8)


def test_triangular_data_rejects_a_non_triangular_f():
    from ffid.estimation.solvers import TriangularData

    data, *_ = _data(8, n=50)
    n = data.window.n_theta
    with pytest.raises(ValueError, match="F must be 13 x 13 for this window; got"):
        TriangularData(data, np.eye(n + 1))
    with pytest.raises(ValueError, match="F has no row order in which it is upper triangular"):
        TriangularData(data, np.ones((n, n)))


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (0, 4), (3, 0)])
def test_kernel_solve_on_windows_with_an_empty_side(n_ac, n_c):
    """TC on a window with no causal (or no anti-causal) lag: the triangular route still agrees."""
    from ffid.estimation.solvers import kernel_solve

    data, u, y, w = _data(9, n=60, n_ac=n_ac, n_c=n_c)
    kernel = TC(0.8, 0.6)
    sol = kernel_solve(data, kernel, 0.1)
    ref = factored_solve(data, kernel.factor(w), 0.1)
    assert sol.log_ml == pytest.approx(ref.log_ml, rel=1e-12)
    np.testing.assert_allclose(sol.coef, ref.coef, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sol.covariance(), ref.covariance(), rtol=1e-10, atol=1e-12)


UPPER_KERNELS = {
    "two-sided": TwoSided(causal=TC(2.0, 0.8), anticausal=TC(0.3, 0.6)),
    "tc-both-sides": TC(1.0, 0.9),
    # weights that underflow to zero far from lag 0 (decay**m < 1e-308 for m > ~150)
    "underflow": TwoSided(causal=TC(1.0, 0.01), anticausal=TC(0.5, 0.005)),
    "dc": TwoSided(causal=DC(1.5, 0.8, 0.6), anticausal=DC(0.5, 0.7, -0.4)),
    "dc-tc": TwoSided(causal=TC(1.0, 0.9), anticausal=DC(0.5, 0.9, 0.95)),
    "dc-underflow": DC(1.0, 0.01, 0.3),
}


@pytest.mark.parametrize("which", ["white", "smooth"])
@pytest.mark.parametrize("name", sorted(UPPER_KERNELS))
def test_upper_solve_equals_factored_qr_and_the_triangular_route(which, name):
    """The lag-order upper-triangular route (fixed fits, DC tuning) against the QR with the
    kernel's own factor and, for TC, the permuted route: log ML, estimate, covariance."""
    from ffid.estimation.solvers import TriangularData, UpperSolve, kernel_solve

    kernel = UPPER_KERNELS[name]
    data, u, y, w = _data(6, n=400, n_ac=150, n_c=160) if which == "white" else _smooth_data()
    form = kernel.factor_form(w)
    structured = (form.f, form.weights) if isinstance(form, Diagonalised) else None
    # an exact factor of D, formed densely, for the reference QR
    ref_factor = structured[0] * np.sqrt(structured[1]) if structured is not None else kernel.factor(w)
    for s in (0.09, 1e-5):
        sol = kernel_solve(data, kernel, s)
        assert isinstance(sol, UpperSolve)
        others = [factored_solve(data, ref_factor, s)]
        if structured is not None:
            others.append(TriangularData(data, structured[0]).solve(structured[1], s))
        for other in others:
            assert sol.log_ml == pytest.approx(other.log_ml, rel=1e-11)
            np.testing.assert_allclose(sol.coef, other.coef, rtol=1e-9, atol=1e-10 * np.abs(other.coef).max())
            np.testing.assert_allclose(sol.covariance(), other.covariance(), rtol=1e-8,
                                       atol=1e-10 * np.abs(other.covariance()).max())
        np.testing.assert_allclose(sol.r_factor(), data.R_phi @ sol.factor, rtol=1e-12,
                                   atol=1e-13 * np.abs(sol.r_factor()).max())


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (0, 4), (3, 0), (5, 7), (40, 30)])
@pytest.mark.parametrize("name", sorted(UPPER_KERNELS))
def test_upper_factor_reproduces_the_kernel_matrix(n_ac, n_c, name):
    """The UpperTriangular factor form: upper triangular, L L^T = D (closed forms against kernel.matrix)."""
    kernel = UPPER_KERNELS[name]
    w = LagWindow(n_ac, n_c)
    upper = _upper_form(kernel, w)
    factor = upper.matrix()
    d = kernel.matrix(w)
    assert np.array_equal(np.tril(factor, -1), np.zeros_like(d))
    np.testing.assert_allclose(factor @ factor.T, d, rtol=1e-12, atol=1e-15 * np.abs(d).max())
    x = np.random.default_rng(4).standard_normal((w.n_theta, 3))
    np.testing.assert_allclose(upper.left_multiply(x), factor @ x, rtol=1e-12,
                               atol=1e-14 * np.abs(factor @ x).max())
    a = np.asfortranarray(x.T @ np.eye(w.n_theta))
    upper.right_multiply(a)
    np.testing.assert_allclose(a, x.T @ factor, rtol=1e-12, atol=1e-14 * np.abs(x.T @ factor).max())


def _upper_form(kernel, w):
    """The kernel's upper-triangular factor form (itself, or the one a Diagonalised form carries), or None."""
    form = kernel.factor_form(w)
    if isinstance(form, Diagonalised):
        return form.upper
    return form if isinstance(form, UpperTriangular) else None


def test_kernels_without_a_closed_form_factor_have_none():
    w = LagWindow(4, 5)
    for kernel in (SS(1.0, 0.8), OBF([0.5], scale=1.0), Ridge(1.0), TwoSided(causal=TC(), anticausal=SS()),
                   TC(1.0, 0.5) + TC(0.5, 0.3)):
        assert _upper_form(kernel, w) is None


def test_factor_gradient_equals_the_matrix_gradient_of_l_lh():
    """d log p / dh for D_h = L_h L^T + L L_h^T: the product route (one pass over R_phi)
    against m^T D_h m - tr(M D_h) with dense n x n matrices."""
    from ffid.estimation.evidence import factor_gradient, kernel_gradient

    data, *_ = _data(11)
    rng = np.random.default_rng(12)
    n = data.window.n_theta
    factor = rng.standard_normal((n, 4)) * 0.5
    sol = factored_solve(data, factor, 0.15)
    d_factors = {"a": rng.standard_normal((n, 4)), "b": factor / 3.0}
    got = factor_gradient(sol, d_factors)
    ref = kernel_gradient(sol, {k: v @ factor.T + factor @ v.T for k, v in d_factors.items()})
    for k in d_factors:
        assert got[k] == pytest.approx(ref[k], rel=1e-10)
