"""Long records (issue 17): the pilot start of TC/DC/SS tuning and the Cholesky route of the
triangular solves give the same optimum as the given start and the exact QR route."""

import numpy as np
import pytest

import ffid
import scipy.linalg
import scipy.signal

import ffid.estimation.pilot as pilot_mod
import ffid.estimation.solvers as solvers
from ffid import DC, SS, TC, LagWindow, RegressionData, Ridge, TwoSided, ValidationError
from ffid.estimation.pilot import pilot_estimate, pilot_kernel
from ffid.estimation.solvers import TriangularData
from ffid.estimation.tuning import tune_kernel


def _two_sided(n=2000, side=60, seed=0, noise=0.3):
    """A response with a different decay on each side (the issue's case, small)."""
    rng = np.random.default_rng(seed)
    w = LagWindow(side, side)
    k = w.lags
    theta = np.where(k > 0, 0.2 * np.exp(-k / 15.0) * np.cos(0.2 * k), 0.1 * np.exp(-np.abs(k) / 4.0))
    u = rng.standard_normal(n)
    y = scipy.signal.fftconvolve(u, theta)[side: side + n] + np.sqrt(noise) * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w), theta


def _from_prior(decay_c, decay_ac, side=80, n=2500, seed=1):
    """Coefficients drawn from a two-sided TC prior with the given decays (variance decay^m)."""
    rng = np.random.default_rng(seed)
    w = LagWindow(side, side)
    k = w.lags
    m = np.where(k > 0, k, 1 - k).astype(float)
    var = np.where(k > 0, 0.04 * decay_c**m, 0.04 * decay_ac**m)
    theta = rng.standard_normal(k.size) * np.sqrt(var)
    u = rng.standard_normal(n)
    y = scipy.signal.fftconvolve(u, theta)[side: side + n] + 0.05 * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w)


def test_pilot_reads_each_sides_decay():
    data = _from_prior(0.95, 0.8)
    k = pilot_kernel(data, TwoSided(TC(), TC()))
    assert k.causal.decay == pytest.approx(0.95, abs=0.02)
    assert k.anticausal.decay == pytest.approx(0.8, abs=0.05)
    # one shared envelope for TC() on both sides: between the two
    shared = pilot_kernel(data, TC())
    assert 0.8 - 0.05 < shared.decay < 0.95 + 0.02


def test_pilot_maps_ss_and_keeps_fixed_and_unsupported():
    data = _from_prior(0.9, 0.9)
    tc, ss = pilot_kernel(data, TC()), pilot_kernel(data, SS())
    assert ss.decay == pytest.approx(tc.decay ** (1 / 3))
    assert ss.scale == pytest.approx(3 * tc.scale, rel=1e-4)
    fixed = pilot_kernel(data, TC(decay=0.5, decay_bounds="fixed"))
    assert fixed.decay == 0.5 and fixed.scale != 1.0
    assert pilot_kernel(data, Ridge()) is None
    assert pilot_kernel(data, TC(scale_bounds="fixed", decay_bounds="fixed")) is None
    assert pilot_kernel(data, DC()).corr == DC().corr


def test_ridge_pilot_is_the_ridge_estimate(monkeypatch):
    data, _ = _two_sided(n=600, side=20)
    ls = pilot_estimate(data)
    np.testing.assert_allclose(ls, np.linalg.solve(data.R_phi, data.r_proj), rtol=1e-8, atol=1e-10)
    monkeypatch.setattr(pilot_mod, "PILOT_MAX_CONDITION", 1.0)  # always the ridge pilot
    n_rows, n = data.n_samples, data.window.n_theta
    s = data.rss_ls / (n_rows - n)
    p = max(data.yty - n_rows * s, 1e-3 * data.yty) / np.sum(data.R_phi**2)
    expected = np.linalg.solve(data.gram + (s / p) * np.eye(n), data.cross)
    np.testing.assert_allclose(pilot_estimate(data), expected, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("kernel", [TC(), TwoSided(TC(), TC()), DC()], ids=lambda k: k.name)
def test_pilot_start_reaches_the_same_optimum(kernel, monkeypatch):
    data, _ = _two_sided()
    given = tune_kernel(data, kernel, start="given")
    assert tune_kernel(data, kernel).starts[0].origin == "given"  # "auto" below CHOLESKY_MIN_N
    monkeypatch.setattr(ffid.estimation.tuning, "CHOLESKY_MIN_N", data.n_params)  # a long window
    auto = tune_kernel(data, kernel)
    assert auto.starts[0].origin == "pilot" and given.starts[0].origin == "given"
    assert auto.converged and given.converged
    assert auto.value == pytest.approx(given.value, abs=1e-4)
    for name, v in given.kernel.get_params().items():
        if isinstance(v, float):
            assert auto.kernel.get_params()[name] == pytest.approx(v, rel=2e-3), name
    assert auto.starts[0].n_evaluations <= given.starts[0].n_evaluations


def test_start_pilot_and_validation():
    data, _ = _two_sided(n=800, side=20)
    forced = tune_kernel(data, TC(), start="pilot")
    assert forced.starts[0].origin == "pilot"
    ridge = tune_kernel(data, Ridge(), start="pilot")  # no pilot for Ridge: the given start
    assert tune_kernel(data, SS()).starts[0].origin == "given"  # "auto": a pilot for TC, DC only
    assert tune_kernel(data, SS(), start="pilot").starts[0].origin == "pilot"
    assert ridge.starts[0].origin == "given"
    with pytest.raises(ValidationError, match="start"):
        tune_kernel(data, TC(), start="pilots")


def _routes(data, kernel, s):
    form = kernel.factor_form(data.window)
    return form, TriangularData(data, form.f, route="qr"), TriangularData(data, form.f, route="cholesky")


def test_cholesky_route_equals_the_qr_route():
    data, _ = _two_sided(n=1500, side=40)
    kernel = TwoSided(TC(0.03, 0.9), TC(0.02, 0.7))
    form, tq, tc = _routes(data, kernel, 0.3)
    a, b = tq.solve(form.weights, 0.3), tc.solve(form.weights, 0.3)
    assert tc.counts == {"cholesky": 1, "qr": 0} and tq.counts == {"cholesky": 0, "qr": 1}
    assert b.log_ml == pytest.approx(a.log_ml, rel=1e-12)
    assert b.rho2 == pytest.approx(a.rho2, rel=1e-9)
    np.testing.assert_allclose(b.coef, a.coef, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b.covariance(), a.covariance(), rtol=1e-8, atol=1e-14)
    ga, sa = a.weight_gradient(form.gradients, form.weights, noise=True)
    gb, sb = b.weight_gradient(form.gradients, form.weights, noise=True)
    assert sb == pytest.approx(sa, rel=1e-9)
    for name in ga:
        assert gb[name] == pytest.approx(ga[name], rel=1e-8, abs=1e-8)
    jac = np.array(list(form.gradients.values()))
    jac2 = np.zeros((jac.shape[0], jac.shape[0], jac.shape[1]))
    for x, y in zip(a.weight_hessian(jac, jac2, form.weights), b.weight_hessian(jac, jac2, form.weights)):
        np.testing.assert_allclose(y, x, rtol=1e-8, atol=1e-8)


def test_cholesky_route_falls_back_when_badly_conditioned(monkeypatch):
    data, _ = _two_sided(n=500, side=20)
    kernel = TC(0.03, 0.9)
    form, tq, tc = _routes(data, kernel, 0.3)
    monkeypatch.setattr(solvers, "CHOLESKY_MAX_CONDITION", 1.0)  # no P is that well conditioned
    b = tc.solve(form.weights, 0.3)
    assert tc.counts == {"cholesky": 0, "qr": 1}
    assert b.log_ml == pytest.approx(tq.solve(form.weights, 0.3).log_ml, rel=1e-12)


def test_tuning_by_the_cholesky_route_reaches_the_qr_optimum(monkeypatch):
    data, _ = _two_sided()
    qr = tune_kernel(data, TwoSided(TC(), TC()))
    monkeypatch.setattr(solvers, "CHOLESKY_MIN_N", 1)  # route "auto" takes the Cholesky here
    made = []
    init = TriangularData.__init__

    def kept(self, *a, **k):
        init(self, *a, **k)
        made.append(self)

    monkeypatch.setattr(TriangularData, "__init__", kept)
    chol = tune_kernel(data, TwoSided(TC(), TC()))
    assert made and made[-1].counts["cholesky"] > 0 and made[-1].counts["qr"] == 0
    assert chol.converged
    assert chol.value == pytest.approx(qr.value, abs=1e-6)
    for name, v in qr.kernel.get_params().items():
        if isinstance(v, float):
            assert chol.kernel.get_params()[name] == pytest.approx(v, rel=1e-5), name


def test_triangular_route_is_checked():
    data, _ = _two_sided(n=300, side=10)
    form = TC().factor_form(data.window)
    with pytest.raises(ValueError, match="route"):
        TriangularData(data, form.f, route="lu")


@pytest.mark.parametrize("route", ["qr", "cholesky"])
def test_solves_of_one_arrangement_share_memory_without_overwriting_a_kept_one(route):
    # the n x n work arrays come from the arrangement's workspace; a solve that is kept
    # keeps its factor intact while other evaluations, gradients and Hessians run
    data, _ = _two_sided(n=800, side=30)
    kernel = TwoSided(TC(0.03, 0.9), TC(0.02, 0.7))
    form = kernel.factor_form(data.window)
    tri = TriangularData(data, form.f, route=route)
    kept = tri.solve(form.weights, 0.3)
    rb, value, coef = kept.rb.copy(), kept.log_ml, kept.coef.copy()
    jac = np.array(list(form.gradients.values()))
    jac2 = np.zeros((jac.shape[0], jac.shape[0], jac.shape[1]))
    for scale in (0.5, 2.0, 4.0):
        other = tri.solve(form.weights * scale, 0.3)
        other.weight_gradient(form.gradients, form.weights * scale)
        other.weight_hessian(jac, jac2, form.weights * scale)
        del other
    np.testing.assert_array_equal(kept.rb, rb)
    np.testing.assert_array_equal(kept.coef, coef)
    fresh = TriangularData(data, form.f, route=route).solve(form.weights, 0.3)
    assert fresh.log_ml == value
    assert 0 < len(tri.workspace) <= tri.workspace.keep


@pytest.mark.parametrize("kernel", [TC(0.03, 0.9), TwoSided(TC(0.03, 0.9), TC(0.02, 0.7))], ids=["TC", "two-sided TC"])
@pytest.mark.parametrize("route", ["qr", "cholesky"])
def test_arrangement_from_the_forms_block_structure_equals_the_one_from_f(kernel, route):
    # TC forms give F's row order and all-ones blocks: the data are arranged without forming F,
    # with the same permutation, the same triangle and the same solves
    data, _ = _two_sided(n=600, side=25)
    form = kernel.factor_form(data.window)
    assert form.ones is not None
    rows, spans = form.ones
    np.testing.assert_array_equal(form.f[rows], scipy.linalg.block_diag(*[np.triu(np.ones((b - a, b - a)))
                                                                          for a, b in spans]))
    by_form = TriangularData(data, kernel.factor_form(data.window), route=route)
    assert by_form._f is None  # F not formed
    by_f = TriangularData(data, form.f, route=route)
    np.testing.assert_array_equal(by_form.perm, by_f.perm)
    np.testing.assert_array_equal(by_form.b, by_f.b)
    a, b = by_form.solve(form.weights, 0.3), by_f.solve(form.weights, 0.3)
    assert a.log_ml == b.log_ml
    np.testing.assert_array_equal(a.coef, b.coef)
    np.testing.assert_array_equal(by_form.f, form.f)  # formed on request


def test_block_kernels_combine_the_block_structure():
    from ffid.kernels.blocks import BlockDiagonal, Repeated

    w = LagWindow(4, 6)
    for kernel in (Repeated(TC(), 2), BlockDiagonal((TC(0.5, 0.8), TwoSided(TC(), TC(0.1, 0.5))))):
        form = kernel.factor_form(w)
        rows, spans = form.ones
        np.testing.assert_array_equal(form.f[rows], scipy.linalg.block_diag(*[np.triu(np.ones((b - a, b - a)))
                                                                              for a, b in spans]))
