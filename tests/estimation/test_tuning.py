"""Empirical Bayes and GCV tuning: optimiser properties and recovery of known hyperparameters
(ffid.estimation.tuning)."""

import warnings

import numpy as np
import scipy.optimize
import pytest

import ffid
from ffid import OBF, TC, LagWindow, RegressionData, TwoSided, fit_fir, regressor
from ffid.estimation.polesearch import select_obf_structure
from ffid.estimation.tuning import BoundaryWarning, tune_kernel
from tests.estimation.common import SCALES, prior_data, rational_data, scaled_signals
from tests.kernels.cases import KERNELS, kernel_params

#: The registered kernels tuned from their values as start (by both criteria).


TUNED = ("tc", "dc-negative-corr", "ss", "two-sided-tc", "obf-real", "obf-near-rational")


@pytest.fixture(scope="module")
def rational():
    # causal pair, anti-causal real pole, direct term
    num = np.poly([0.3, -0.5]) * 0.5
    den = np.poly([0.75 + 0.3j, 0.75 - 0.3j, 1.5]).real
    return rational_data(1, num, den)


@pytest.mark.parametrize("name", TUNED)
@pytest.mark.parametrize("method", ["ml", "gcv"])
def test_tuned_value_never_worse_than_start(rational, name, method):
    data, _ = rational
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, KERNELS[name], criterion=method)
    if method == "ml":
        assert res.value >= res.start_value
        assert res.value == pytest.approx(
            ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance), rel=1e-10
        )
    else:
        assert res.value <= res.start_value
        assert res.value == pytest.approx(ffid.gcv(data, res.kernel, res.noise_variance), rel=1e-10)
    assert len(res.starts) == 1
    assert res.starts[0].value == res.value


def test_more_restarts_never_lower_and_seed_reproducible(rational):
    data, _ = rational
    kernel = KERNELS["obf-near-rational"]
    values = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        for k in (0, 1, 3):
            values.append(tune_kernel(data, kernel, n_restarts=k, rng=7).value)
        again = tune_kernel(data, kernel, n_restarts=3, rng=7)
    assert values[0] <= values[1] <= values[2]
    assert again.value == values[2]
    assert len(again.starts) == 4
    assert all(set(r.start) == {"scale", "poles"} for r in again.starts)


def test_ml_recovers_prior_hyperparameters():
    true = TC(scale=0.5, decay=0.8)
    values = []
    for seed in range(6):
        data, _ = prior_data(seed, true)
        res = tune_kernel(data, TC(1.0, 0.5), noise_variance="tune")
        values.append((res.kernel.decay, res.kernel.scale, res.noise_variance))
    decay, scale, noise = np.median(np.array(values), axis=0)
    assert decay == pytest.approx(0.8, abs=0.05)
    assert noise == pytest.approx(0.05, rel=0.25)
    assert 0.1 < scale < 2.5


def test_gradient_vanishes_at_interior_optimum(rational):
    data, _ = rational
    res = tune_kernel(data, TC(1.0, 0.5), noise_variance="tune")
    assert not res.at_bounds
    _, grad = ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance, gradient=True)
    # gradient in the optimiser's coordinates (log scale, logit decay, log noise)
    k = res.kernel
    g = [grad["scale"] * k.scale, grad["decay"] * k.decay * (1 - k.decay), grad["noise_variance"] * res.noise_variance]
    assert np.max(np.abs(g)) < 1e-3


def test_fixed_hyperparameters_stay_fixed(rational):
    data, _ = rational
    res = tune_kernel(data, TC(1.0, 0.6, decay_bounds="fixed"))
    assert res.kernel.decay == 0.6
    assert res.kernel.scale != 1.0
    obf = OBF([0.5, 1.6], scale=0.3, scale_bounds="fixed", poles_bounds="fixed")
    res = tune_kernel(data, obf)
    assert res.kernel == obf and res.starts == ()


def test_poles_stay_on_their_side_and_approach_truth(rational):
    data, _ = rational
    res = tune_kernel(data, KERNELS["obf-near-rational"], n_restarts=2, rng=0)
    poles = np.asarray(res.kernel.poles)
    assert np.sum(np.abs(poles) < 1) == 2 and np.sum(np.abs(poles) > 1) == 1
    assert np.min(np.abs(poles - (0.75 + 0.3j))) < 0.05
    assert np.min(np.abs(poles - 1.5)) < 0.1
    assert res.value > res.start_value


def test_boundary_warning_names_the_coordinate(rational):
    data, _ = rational
    with pytest.warns(BoundaryWarning, match="decay"):
        res = tune_kernel(data, TC(1.0, 0.15, decay_bounds=(0.1, 0.2)))
    assert "decay" in res.at_bounds


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda d: ffid.estimate(d, tune="ml"), ffid.ValidationError, "tune='ml' needs a kernel"),
        (lambda d: ffid.estimate(d, kernel=TC(), tune="bayes"), ffid.ValidationError, "tune must be one of 'ml', 'gcv'"),
        (lambda d: ffid.estimate(d, kernel=TC(), noise_variance="tune"), ffid.ValidationError, "needs tune='ml'"),
        (lambda d: tune_kernel(d, TC(), criterion="gcv", noise_variance="tune"), ffid.ValidationError, "noise_variance='tune' is for tune='ml'"),
        (lambda d: tune_kernel(d, TC(), n_restarts=-1), ffid.ValidationError, "n_restarts must be a non-negative integer"),
        (lambda d: tune_kernel(d, TC(), rng="seed"), TypeError, "rng must be a numpy.random.Generator"),
        (lambda d: tune_kernel(d, None), TypeError, "kernel must be a ffid.kernels.Kernel to tune"),
        (lambda d: select_obf_structure(d, [[0.5 + 0.1j]]), ffid.ValidationError, "complex-conjugate pairs"),
        (lambda d: select_obf_structure(d, [[0.5, 0.6]]), ffid.ValidationError, "one conjugate pair or one real pole"),
        (lambda d: select_obf_structure(d, [[0.5]], multiplicities=(0,)), ffid.ValidationError, "multiplicities must be integers >= 1"),
    ],
)
def test_bad_tuning_arguments(rational, call, exc, match):
    data, _ = rational
    with pytest.raises(exc, match=match):
        call(data)


@pytest.mark.parametrize("name", ["obf-near-rational", "two-sided-tc", "dc-negative-corr"])
def test_objective_gradient_in_optimiser_coordinates(rational, name):
    """The optimiser's gradient (analytic, with pole coordinates by differences of the factor)
    agrees with central differences of the objective itself."""
    from ffid.estimation.tuning import _objective, _Parametrisation

    data, _ = rational
    par = _Parametrisation(KERNELS[name], 0.02, True)
    fun = _objective(par, data, "ml")
    x = par.x0 + 0.01  # off the start, inside the box
    _, grad = fun(x)
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = 1e-5
        fd = (fun(x + step)[0] - fun(x - step)[0]) / 2e-5
        assert grad[i] == pytest.approx(fd, rel=1e-5, abs=1e-5), par.coords[i].label


@kernel_params("tc", "two-sided-tc")
@pytest.mark.parametrize("tune_noise", [False, True])
def test_structured_tc_objective_equals_general_one(rational, kernel, tune_noise):
    """The precomputed F diag(w) F^T path for TC kernels gives the same value and gradient."""
    from ffid.estimation.solvers import factored_solve
    from ffid.estimation.tuning import _objective, _Parametrisation

    data, _ = rational
    par = _Parametrisation(kernel, 0.02, tune_noise)
    fast = _objective(par, data, "ml")
    x = par.x0 + 0.05
    value, grad = fast(x)
    k, s = par.kernel_at(x)
    ref = factored_solve(data, k.factor(data.window), s).log_ml
    assert -value == pytest.approx(ref, rel=1e-10)
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = 1e-5
        up = par.kernel_at(x + step)
        dn = par.kernel_at(x - step)
        fd = (factored_solve(data, up[0].factor(data.window), up[1]).log_ml
              - factored_solve(data, dn[0].factor(data.window), dn[1]).log_ml) / 2e-5
        assert -grad[i] == pytest.approx(fd, rel=1e-5, abs=1e-6), par.coords[i].label


def test_tc_tuning_on_badly_conditioned_smooth_input():
    """A smooth input (cond(Phi) >> 1e6) must not break the TC path (it stays exact: a QR)."""
    from ffid.estimation.tuning import _general_objective, _objective, _Parametrisation

    rng = np.random.default_rng(8)
    t = np.arange(600)
    # a smooth rest-to-rest motion (raised-cosine up, hold, down): cond(Phi) ~ 5e7
    u = np.where(t < 100, 0.0, np.where(t < 400, 0.5 * (1 - np.cos(np.pi * (t - 100) / 300)), 1.0))
    u = np.where(t > 500, 1 - 0.5 * (1 - np.cos(np.pi * np.clip(t - 500, 0, 100) / 100)), u)
    w = LagWindow(20, 30)
    theta0 = 0.5 * 0.8 ** np.abs(w.lags)
    y = regressor(u, w) @ theta0 + 0.01 * rng.standard_normal(600)
    data = RegressionData.from_signals(u, y, w)
    assert np.linalg.cond(data.R_phi) > 1e6
    start = TwoSided(causal=TC(1.0, 0.9), anticausal=TC(1.0, 0.9))
    for tune_noise in (False, True):
        par = _Parametrisation(start, 1e-4, tune_noise)
        fast, general = _objective(par, data, "ml"), _general_objective(par, data, "ml")
        for shift in (0.0, 0.3, -2.0):
            (v1, g1), (v2, g2) = fast(par.x0 + shift), general(par.x0 + shift)
            assert v1 == pytest.approx(v2, rel=1e-10)
            np.testing.assert_allclose(g1, g2, rtol=1e-6, atol=1e-6 * abs(v2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, start)
    assert res.value > res.start_value + 1.0
    assert res.kernel != start
    assert res.value == pytest.approx(ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance), rel=1e-9)


@pytest.mark.parametrize("n_ac, n_c", [(12, 0), (0, 12)])
def test_two_sided_tc_tunes_on_a_one_sided_window(n_ac, n_c):
    # an empty side has no weights (regression: block_weights of an empty index set)
    rng = np.random.default_rng(7)
    u = rng.standard_normal(200)
    y = u + 0.1 * rng.standard_normal(200)
    data = RegressionData.from_signals(u, y, LagWindow(n_ac, n_c))
    with warnings.catch_warnings():  # y = u: the decays run to their bounds
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, TwoSided(causal=TC(), anticausal=TC()))
    assert np.isfinite(res.value) and res.value >= res.start_value


@pytest.mark.parametrize("tune_noise", [False, True])
def test_obf_scale_objective_equals_general_one(rational, tune_noise):
    """OBF with fixed poles: the O(r) SVD objective gives the general QR path's value and gradient."""
    from ffid.estimation.tuning import _general_objective, _objective, _Parametrisation, _scale_objective

    data, _ = rational
    par = _Parametrisation(KERNELS["obf-real"], 0.02, tune_noise)
    fast = _objective(par, data, "ml")
    assert fast.__qualname__.startswith(_scale_objective.__name__)
    general = _general_objective(par, data, "ml")
    for shift in (-3.0, 0.0, 0.5, 4.0):
        x = par.x0 + shift
        value, grad = fast(x)
        ref_value, ref_grad = general(x)
        assert value == pytest.approx(ref_value, rel=1e-10)
        np.testing.assert_allclose(grad, ref_grad, rtol=1e-8, atol=1e-8 * max(1.0, abs(ref_value)))


def test_obf_scale_objective_equals_direct_gaussian_density():
    """... and the N x N Gaussian log-density (scipy.stats.multivariate_normal), with its gradient."""
    import scipy.stats

    from ffid.estimation.tuning import _objective, _Parametrisation

    rng = np.random.default_rng(11)
    w = LagWindow(6, 9)
    u = rng.standard_normal(90)
    kernel = OBF([0.6 + 0.3j, 0.6 - 0.3j, 1.6], n_inf=2, scale=0.4)
    y = regressor(u, w) @ (0.8 ** np.abs(w.lags)) + 0.3 * rng.standard_normal(90)
    data = RegressionData.from_signals(u, y, w)
    phi = regressor(u, w)
    par = _Parametrisation(kernel, 0.05, True)
    fun = _objective(par, data, "ml")

    def direct(x):
        k, s = par.kernel_at(x)
        sigma = phi @ k.matrix(w) @ phi.T + s * np.eye(len(y))
        return scipy.stats.multivariate_normal(np.zeros(len(y)), sigma).logpdf(y)

    x = par.x0 + np.array([0.7, -0.4])
    value, grad = fun(x)
    assert -value == pytest.approx(direct(x), rel=1e-10)
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = 1e-5
        fd = (direct(x + step) - direct(x - step)) / 2e-5
        assert -grad[i] == pytest.approx(fd, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("which", ["rational", "smooth"])
def test_structured_hessian_matches_differences_of_the_gradient(rational, which):
    """The exact Hessian of the TC path (for Newton) against central differences of its gradient."""
    from ffid.estimation.tuning import _objective, _Parametrisation

    if which == "rational":
        data, _ = rational
    else:
        t = np.arange(500)
        rng = np.random.default_rng(4)
        u = np.cumsum(np.cumsum(rng.standard_normal(500))) / 500
        w = LagWindow(15, 20)
        y = regressor(u, w) @ (0.5 * 0.8 ** np.abs(w.lags)) + 0.01 * rng.standard_normal(t.size)
        data = RegressionData.from_signals(u, y, w)
    par = _Parametrisation(TwoSided(causal=TC(1.0, 0.7), anticausal=TC(0.2, 0.4)), 0.02, False)
    fun = _objective(par, data, "ml")
    x = par.x0 + np.array([0.3, -0.2, 0.1, 0.4])
    value, derivatives = fun.newton(x)
    grad, hess = derivatives()
    v2, g2 = fun(x)
    assert value == v2
    np.testing.assert_allclose(grad, g2, rtol=1e-10, atol=1e-10 * np.abs(g2).max())
    fd = np.empty_like(hess)
    for j in range(x.size):
        step = np.zeros(x.size)
        step[j] = 1e-5
        fd[:, j] = (fun(x + step)[1] - fun(x - step)[1]) / 2e-5
    np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_derivatives_share_one_triangular_inverse(rational, monkeypatch):
    """Gradient then Hessian from one ``trtri`` (the Hessian by ``lauum``) equal the Hessian
    alone (``potri``); the stationarity check reuses the gradient Newton formed."""
    import ffid.estimation.solvers as solvers
    from ffid.estimation.tuning import _objective, _Parametrisation

    data, _ = rational
    par = _Parametrisation(TwoSided(causal=TC(1.0, 0.7), anticausal=TC(0.2, 0.4)), 0.02, False)
    x = par.x0 + np.array([0.3, -0.2, 0.1, 0.4])
    h_alone = _objective(par, data, "ml").newton(x)[1].hessian()
    fun = _objective(par, data, "ml")
    calls = {"inverse": 0, "gradient": 0}
    inverse, gradient = solvers.TriangularSolve.inverse_factor, solvers.TriangularSolve.weight_gradient

    def counted(name, f):
        def wrapped(*a, **k):
            calls[name] += 1
            return f(*a, **k)
        return wrapped

    monkeypatch.setattr(solvers.TriangularSolve, "inverse_factor", counted("inverse", inverse))
    monkeypatch.setattr(solvers.TriangularSolve, "weight_gradient", counted("gradient", gradient))
    value, derivs = fun.newton(x)
    g = derivs.gradient()
    h = derivs.hessian()
    assert calls == {"inverse": 1, "gradient": 1}
    np.testing.assert_allclose(h, h_alone, rtol=1e-10, atol=1e-10 * np.abs(h).max())
    np.testing.assert_array_equal(derivs()[0], g)
    v2, g2 = fun(x)  # the stationarity check at the same point: nothing formed again
    assert calls == {"inverse": 1, "gradient": 1}
    assert v2 == value
    np.testing.assert_array_equal(g2, g)


def test_newton_chord_steps_near_the_optimum():
    """Near the optimum Newton keeps the previous Hessian (a chord step) and still stops at the
    minimiser."""
    from ffid.estimation.tuning import _Derivatives, _newton

    def problem(curvature):
        hessians = []

        def fun(x):
            f = float(np.sum(np.log(np.cosh(x - 1.0))) + 0.05 * float(x @ x))
            g = np.tanh(x - 1.0) + 0.1 * x

            def hess(_):
                hessians.append(x.copy())
                return curvature(x)

            return f, _Derivatives(lambda _: g, hess, lambda: None)

        return fun, hessians

    exact = lambda x: np.diag(1.0 / np.cosh(x - 1.0) ** 2 + 0.1)  # noqa: E731
    fun, hessians = problem(exact)
    lo, hi = np.full(2, -10.0), np.full(2, 10.0)
    res = _newton(fun, np.array([2.5, -1.0]), lo, hi, 50)
    ref = scipy.optimize.minimize(lambda x: fun(x)[0], np.zeros(2), jac=lambda x: fun(x)[1].gradient(),
                                  method="BFGS", options={"gtol": 1e-10})
    assert res.success and res.fun <= ref.fun + 1e-8  # its stopping rule: f to 1e7 eps
    np.testing.assert_allclose(res.x, ref.x, atol=1e-3)
    assert len(hessians) < res.nfev - 1  # some steps reused the previous Hessian


def test_newton_reaches_the_lbfgsb_optimum(rational):
    """Newton on the TC path ends where L-BFGS-B on the general QR objective ends."""
    import scipy.optimize

    from ffid.estimation.tuning import _general_objective, _Parametrisation

    data, _ = rational
    start = TwoSided(causal=TC(1.0, 0.5), anticausal=TC(0.1, 0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, start, noise_variance=0.01)
    assert res.starts[0].message.startswith("Newton") and res.starts[0].converged
    par = _Parametrisation(start, 0.01, False)
    ref = scipy.optimize.minimize(_general_objective(par, data, "ml"), par.x0, jac=True, method="L-BFGS-B",
                                  bounds=list(zip(par.lower, par.upper)))
    assert res.value >= -ref.fun - 1e-7 * abs(ref.fun)
    assert res.value == pytest.approx(-ref.fun, rel=1e-7)


@kernel_params("two-sided-tc", "obf-real")
def test_tuning_restores_the_blas_thread_setting(kernel):
    # the triangular and low-rank routes run on one BLAS thread and give the process's setting back
    from threadpoolctl import threadpool_info

    def blas_threads():
        return [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]

    rng = np.random.default_rng(3)
    u = rng.standard_normal(300)
    data = RegressionData.from_signals(u, np.convolve(u, [1.0, 0.5])[:300] + 0.1 * rng.standard_normal(300),
                                       LagWindow(5, 5))
    before = blas_threads()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, kernel)
    assert blas_threads() == before
    ffid.estimate(data, kernel=res.kernel, noise_variance=res.noise_variance)
    assert blas_threads() == before


@pytest.mark.parametrize("a", SCALES)
@kernel_params("tc", "dc-negative-corr", "ss", "obf-real")
def test_tuned_rels_scales_with_the_signals(kernel, a):
    """y -> a y scales the tuned ReLS estimate by a; u -> b u by 1/b.

    Fixed in tuning.py/kernels.py: the default start scale=1 was 18 decades
    from the data, the marginal likelihood flat there, and the tuned estimate zero.
    """
    u, y = scaled_signals()
    base = fit_fir(u, y, n_ac=2, n_c=6, kernel=kernel, tune="ml")
    tol = 1e-5 * np.abs(base.coef).max()
    up = fit_fir(u, a * y, n_ac=2, n_c=6, kernel=kernel, tune="ml")
    np.testing.assert_allclose(up.coef / a, base.coef, rtol=0, atol=tol)
    down = fit_fir(a * u, y, n_ac=2, n_c=6, kernel=kernel, tune="ml")
    np.testing.assert_allclose(down.coef * a, base.coef, rtol=0, atol=tol)


def test_a_scale_tuned_to_its_given_upper_bound_stays_inside_it():
    """The tuner maps a coordinate on its bound back with rounding (exp(log(100)) =
    100.00000000000004); the value is clipped into the given bounds, which the kernel then accepts."""
    rng = np.random.default_rng(0)
    u = rng.standard_normal(300)
    w = LagWindow(2, 6)
    y = 1e3 * (regressor(u, w) @ (0.8 ** np.abs(w.lags))) + rng.standard_normal(300)  # wants scale >> 100
    data = RegressionData.from_signals(u, y, w)
    kernel = KERNELS["ss-bounded"]
    assert kernel.hyperparameters[0].bounds == (0.01, 100.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BoundaryWarning)
        res = tune_kernel(data, kernel)
    assert any(issubclass(w.category, BoundaryWarning) and "scale" in str(w.message) for w in caught)
    assert res.kernel.scale <= 100.0 and res.kernel.scale == pytest.approx(100.0)
    assert "scale" in res.at_bounds


def test_the_noise_estimate_is_resolved_once_per_tuning():
    """noise_variance="estimate": one least-squares estimate, so one rank-deficiency warning
    (it was computed on the data and again on the normalised data)."""
    u = np.full(50, 2.0)
    y = 3.0 + 0.1 * np.random.default_rng(4).standard_normal(50)
    data = RegressionData.from_signals(u, y, LagWindow(1, 1), edges="valid")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tune_kernel(data, TC())
    assert sum("rank deficient" in str(w.message) for w in caught) == 1


def test_tuning_reports_its_starts_on_the_progress_logger(monkeypatch, caplog):
    import logging

    import ffid.estimation.tuning as tuning_module
    from ffid.estimation.tuning import tune_kernel as tune
    from ffid.kernels import TC as TCKernel
    from tests.estimation.common import fir_data

    monkeypatch.setattr(tuning_module, "_PROGRESS_DELAY", 0.0)
    data = fir_data(3)[0]
    with caplog.at_level(logging.INFO, logger="ffid.progress"):
        tune(data, TCKernel(), n_restarts=2, rng=0)
    lines = [r.getMessage() for r in caplog.records if r.name == "ffid.progress"]
    assert lines[0].startswith("tuning (ml): 0/3 starts") and lines[-1].startswith("tuning (ml): 3/3 starts")


def test_normalisation_kept_for_a_block_gives_the_same_tunings(rational, monkeypatch):
    """Within ``normalisation_kept`` the data are checked and normalised once for every tuning
    (the pole searches tune dozens of candidates), with the same results; nothing is kept after."""
    import ffid.estimation.tuning as tuning
    from ffid.kernels import OBF

    data, _ = rational
    kernels = [OBF((0.7,), scale=1.0, poles_bounds="fixed"), TC(), TwoSided(causal=TC(), anticausal=TC())]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        alone = [tune_kernel(data, k) for k in kernels]
        calls = {"n": 0}
        of = tuning._Units.of.__func__

        def counted(cls, d):
            calls["n"] += 1
            return of(cls, d)

        monkeypatch.setattr(tuning._Units, "of", classmethod(counted))
        with tuning.normalisation_kept(data):
            with tuning.normalisation_kept(data):  # nested: the outer block keeps it
                kept = [tune_kernel(data, k) for k in kernels]
            assert id(data) in tuning._KEPT_NORMALISATION
    assert calls["n"] == 1
    assert id(data) not in tuning._KEPT_NORMALISATION
    for a, b in zip(alone, kept):
        assert a.value == b.value and a.kernel == b.kernel


def test_ray_check_of_the_scale_route_reads_the_objectives_spectrum(rational):
    """The ray check on the low-rank scale route uses the objective's SVD of ``R_phi Psi``
    (scaled by the scale at the point) and finds what it finds from its own SVD."""
    from ffid.estimation.tuning import _objective, _Parametrisation, _ray_start, _StartEvaluations
    from ffid.kernels import OBF

    data, _ = rational
    par = _Parametrisation(OBF((0.7, 0.5 + 0.3j, 0.5 - 0.3j), scale=1e-6, poles_bounds="fixed"), 0.01, True)
    fun = _objective(par, data, "ml")
    assert hasattr(fun, "spectrum")

    def plain(x):  # the same objective without the attribute: the ray check forms its own SVD
        return fun(x)

    x = par.x0
    with_spectrum = _StartEvaluations(fun)
    without = _StartEvaluations(plain)
    a = _ray_start(par, data, x, "ml", with_spectrum, with_spectrum.value(x))
    b = _ray_start(par, data, x, "ml", without, without.value(x))
    assert a is not None and b is not None  # the start is decades off: the ray finds better
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
