"""The factored ReLS solve and its routes against the dense QR (ffid.estimation.solvers)."""

import numpy as np
import pytest
import scipy.stats

import ffid
from ffid import TC, LagWindow, RegressionData, fit_fir, regressor
from ffid.estimation.solvers import (
    FactoredSolve,
    TriangularSolve,
    UpperSolve,
    choose_route,
    factored_solve,
    kernel_solve,
    solve,
)
from ffid.kernels.factors import Diagonalised
from tests.common import U, Y
from tests.estimation.common import fir_data
from tests.kernels.cases import KERNELS, ExplicitKernel, kernel_params, kernels


def test_gradient_terms_against_dense_forms():
    data, u, y, w = fir_data(4, n=60)
    kernel = KERNELS["two-sided-tc-dc"]
    s = 0.3
    phi = regressor(u, w)
    inv = np.linalg.inv(phi @ kernel.matrix(w) @ phi.T + s * np.eye(len(y)))
    m, big = factored_solve(data, kernel.factor(w), s).gradient_terms()
    np.testing.assert_allclose(m, phi.T @ inv @ y, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(big, phi.T @ inv @ phi, rtol=1e-9, atol=1e-10)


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
@kernel_params(where=lambda c: c.form is Diagonalised)
def test_triangular_solve_equals_factored_qr(which, kernel):
    """Same QR as factored_solve with the full factor F diag(sqrt w): coef, cov, log ML."""
    from ffid.estimation.solvers import TriangularData

    data, u, y, w = fir_data(6) if which == "white" else _smooth_data()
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

    data, u, y, w = fir_data(7, n=70)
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

    data, *_ = fir_data(8, n=50)
    n = data.window.n_theta
    with pytest.raises(ValueError, match="F must be 13 x 13 for this window; got"):
        TriangularData(data, np.eye(n + 1))
    with pytest.raises(ValueError, match="F has no row order in which it is upper triangular"):
        TriangularData(data, np.ones((n, n)))


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (0, 4), (3, 0)])
def test_kernel_solve_on_windows_with_an_empty_side(n_ac, n_c):
    """TC on a window with no causal (or no anti-causal) lag: the triangular route still agrees."""
    from ffid.estimation.solvers import kernel_solve

    data, u, y, w = fir_data(9, n=60, n_ac=n_ac, n_c=n_c)
    kernel = TC(0.8, 0.6)
    sol = kernel_solve(data, kernel, 0.1)
    ref = factored_solve(data, kernel.factor(w), 0.1)
    assert sol.log_ml == pytest.approx(ref.log_ml, rel=1e-12)
    np.testing.assert_allclose(sol.coef, ref.coef, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sol.covariance(), ref.covariance(), rtol=1e-10, atol=1e-12)


# ------------------------------------------------ upper-triangular route for TC and DC kernels


@pytest.mark.parametrize("which", ["white", "smooth"])
@pytest.mark.parametrize("name", ["two-sided-tc", "tc", "two-sided-tc-underflow", "two-sided-dc",
                                  "two-sided-tc-dc-high-corr", "dc-underflow"])
def test_upper_solve_equals_factored_qr_and_the_triangular_route(which, name):
    """The lag-order upper-triangular route (fixed fits, DC tuning) against the QR with the
    kernel's own factor and, for TC, the permuted route: log ML, estimate, covariance."""
    from ffid.estimation.solvers import TriangularData, UpperSolve, kernel_solve

    kernel = KERNELS[name]
    data, u, y, w = fir_data(6, n=400, n_ac=150, n_c=160) if which == "white" else _smooth_data()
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


# ------------------------------------------------ singular kernels


def _primal(phi, y, d, s):
    return d @ phi.T @ np.linalg.solve(phi @ d @ phi.T + s * np.eye(phi.shape[0]), y)


@kernel_params("dc-near-singular", "tc-tiny-decay", "sum-rank-one-twice", "sum-ridge-tiny-obf")
def test_numerically_singular_kernels_are_safe(kernel):
    """The factored form D = L L^T drops directions without prior variance: exact, no crash, no warning."""
    w = LagWindow(5, 25)
    phi = ffid.regressor(U, w)
    res = fit_fir(U, Y, n_ac=5, n_c=25, kernel=kernel, noise_variance=0.01)
    assert np.all(np.isfinite(res.coef)) and np.all(np.isfinite(res.cov))
    assert np.isfinite(res.log_marginal_likelihood)
    d = kernel.matrix(w)
    np.testing.assert_allclose(res.coef, _primal(phi, Y, d, 0.01), atol=1e-7 * max(1.0, np.abs(res.coef).max()))


# ------------------------------------------------ choose_route: the one place where a route is chosen


def _diagonalised_without_upper(kernel, window):
    """The kernel's Diagonalised form without its upper-triangular factor (a kernel with F fixed only)."""
    form = kernel.factor_form(window)
    return Diagonalised(form.weights, form.gradients, lambda: form.f, None)


W = LagWindow(4, 5)
ROUTES = [
    # (form, criterion, free hyperparameters, route)
    ("obf-mixed", None, (), "low-rank"),
    ("obf-mixed", "ml", ("scale",), "low-rank-scale"),
    ("obf-mixed", "ml", ("scale", "noise_variance"), "low-rank-scale"),
    ("obf-mixed", "ml", ("noise_variance",), "low-rank-scale"),
    ("obf-mixed", "ml", (), "low-rank-scale"),
    ("obf-mixed", "gcv", ("scale",), "low-rank"),
    ("obf-free-poles", "ml", ("scale", "poles"), "low-rank"),
    ("obf-free-poles", "ml", ("scale",), "low-rank-scale"),
    ("ridge", "ml", ("scale", "noise_variance"), "low-rank-scale"),
    ("ridge", None, ("scale",), "low-rank"),
    ("sum-obf-tc", "ml", ("k1__scale",), "low-rank"),
    ("ss", "ml", ("scale", "decay"), "low-rank"),
    ("ss", None, (), "low-rank"),
    ("tc", None, (), "upper"),
    ("tc", "ml", ("scale", "decay"), "triangular"),
    ("tc", "ml", ("noise_variance",), "triangular"),
    ("tc", "gcv", ("scale", "decay"), "upper"),
    ("two-sided-tc", "ml", ("causal__decay",), "triangular"),
    ("dc-negative-corr", None, (), "upper"),
    ("dc-negative-corr", "ml", ("scale", "decay", "corr", "noise_variance"), "upper"),
    ("dc-negative-corr", "gcv", ("corr",), "upper"),
    ("two-sided-tc-dc", "ml", ("causal__scale",), "upper"),
    ("tc without upper", None, (), "triangular"),
    ("tc without upper", "ml", ("scale",), "triangular"),
    ("tc without upper", "gcv", ("scale",), "triangular"),
    ("explicit", None, (), "dense"),
    ("explicit", "ml", (), "dense"),
    ("explicit", "gcv", ("noise_variance",), "dense"),
]


def _form(name, window=W):
    if name == "tc without upper":
        return _diagonalised_without_upper(KERNELS["tc"], window)
    if name == "explicit":
        return ExplicitKernel(KERNELS["dc-negative-corr"].matrix(window)).factor_form(window)
    return KERNELS[name].factor_form(window)


@pytest.mark.parametrize("name, criterion, free, route", ROUTES,
                         ids=[f"{n}-{c}-{'+'.join(f) or 'none'}" for n, c, f, _ in ROUTES])
def test_choose_route(name, criterion, free, route):
    assert choose_route(_form(name), criterion=criterion, free=free) == route
    assert choose_route(_form(name), criterion=criterion, free=list(free)) == route  # any iterable


# ------------------------------------------------ solve: every route is the same QR


SOLVED = [
    # (form, route, type of the solve)
    ("obf-mixed", "low-rank", FactoredSolve),
    ("ridge", "low-rank", FactoredSolve),
    ("sum-obf-tc", "low-rank", FactoredSolve),
    ("ss", "low-rank", FactoredSolve),
    ("tc", "upper", UpperSolve),
    ("two-sided-tc-underflow", "upper", UpperSolve),
    ("dc-negative-corr", "upper", UpperSolve),
    ("two-sided-tc-dc", "upper", UpperSolve),
    ("tc without upper", "triangular", TriangularSolve),
    ("explicit", "dense", FactoredSolve),
]


@pytest.mark.parametrize("window", [LagWindow(6, 8), LagWindow(0, 5), LagWindow(4, 0)], ids=str)
@pytest.mark.parametrize("name, route, kind", SOLVED, ids=[n for n, _, _ in SOLVED])
def test_solve_on_every_route_equals_the_qr_with_the_formed_factor(name, route, kind, window):
    data, *_ = fir_data(14, n=150, n_ac=window.n_ac, n_c=window.n_c)
    form = _form(name, window)
    assert choose_route(form) == route
    for s in (0.1, 1e-4):
        sol = solve(data, form, s)
        assert type(sol) is kind
        ref = factored_solve(data, form.matrix(), s)
        assert sol.log_ml == pytest.approx(ref.log_ml, rel=1e-12)
        np.testing.assert_allclose(sol.coef, ref.coef, rtol=1e-10, atol=1e-12 * np.abs(ref.coef).max())
        cov, ref_cov = sol.covariance(), ref.covariance()
        np.testing.assert_allclose(cov, ref_cov, rtol=1e-9, atol=1e-12 * np.abs(ref_cov).max())
        assert sol.rss == pytest.approx(ref.rss, rel=1e-10)
        assert sol.dof() == pytest.approx(ref.dof(), rel=1e-10)


def test_kernel_solve_is_solve_on_the_kernels_form():
    data, *_ = fir_data(15)
    for kernel in kernels("tc", "dc-negative-corr", "obf-mixed"):
        a = kernel_solve(data, kernel, 0.1)
        b = solve(data, kernel.factor_form(data.window), 0.1)
        assert type(a) is type(b) and a.log_ml == b.log_ml
        np.testing.assert_array_equal(a.coef, b.coef)
