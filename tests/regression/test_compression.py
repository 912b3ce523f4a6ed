"""The compressed regression data: the triangular factor of [Phi y] by QR or from the Gram
statistics (ffid.regression.compression)."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest
import scipy.signal

import ffid.regression
from ffid.cases.case1 import Case1Setup, _true_response, case1_kernel, simulate_case1
from ffid.estimation import NumericalWarning, estimate
from ffid.regression import LagWindow, RegressionData, regressor
from ffid.regression.gram import regression_statistics
from ffid.util.validation import ValidationError
from tests.kernels.cases import KERNELS
from tests.regression.common import phi_by_definition


@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_regression_data_factor_equals_gram_of_stacked_records(edges):
    rng = np.random.default_rng(1)
    w = LagWindow(3, 5)
    us = [rng.standard_normal(n) for n in (40, 25, 60)]
    ys = [rng.standard_normal(n) for n in (40, 25, 60)]
    data = RegressionData.from_signals(us, ys, w, edges=edges)
    blocks = []
    for u, y in zip(us, ys):
        phi = phi_by_definition(u, 3, 5, edges)
        times = range(len(u)) if edges == "zero" else range(5, len(u) - 3)
        blocks.append(np.column_stack([phi, y[list(times)]]))
    full = np.vstack(blocks)
    assert data.n_samples == full.shape[0]
    assert data.n_records == 3
    np.testing.assert_allclose(data.R.T @ data.R, full.T @ full, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(data.gram, full[:, :-1].T @ full[:, :-1], atol=1e-10)
    np.testing.assert_allclose(data.cross, full[:, :-1].T @ full[:, -1], atol=1e-10)
    assert np.isclose(data.yty, full[:, -1] @ full[:, -1], rtol=1e-12)
    lstsq = np.linalg.lstsq(full[:, :-1], full[:, -1], rcond=None)
    assert np.isclose(data.rss_ls, lstsq[1][0], rtol=1e-9)


def test_regression_data_short_record_padded_square():
    w = LagWindow(2, 2)
    data = RegressionData.from_signals(np.ones(3) * [1, 2, 3], np.array([1.0, 0.0, 2.0]), w)
    assert data.R.shape == (6, 6)
    assert data.n_samples == 3


def test_from_signals_bad_method():
    with pytest.raises(ValidationError, match="compression"):
        RegressionData.from_signals(np.ones(5), np.ones(5), LagWindow(1, 1), compression="svd")


# ------------------------------------------------------------ the Gram path


@pytest.fixture(scope="module")
def case1_data():
    setup = Case1Setup()
    h_long = _true_response(setup)
    rng = np.random.default_rng(12)
    y, r = simulate_case1(rng, setup, h_long)
    qr = RegressionData.from_signals(y, r, setup.window, compression="qr")
    gram = RegressionData.from_signals(y, r, setup.window, compression="gram")
    return setup, qr, gram


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_case1_gram_factor(case1_data):
    _, qr, gram = case1_data
    assert (qr.compression, gram.compression, gram.jitter) == ("qr", "gram", 0.0)
    assert gram.n_samples == qr.n_samples and gram.n_records == qr.n_records == 1
    np.testing.assert_array_equal(gram.R, np.triu(gram.R))
    assert _rel(gram.R.T @ gram.R, qr.R.T @ qr.R) < 1e-12
    assert gram.yty == pytest.approx(qr.yty, rel=1e-12)
    assert gram.rss_ls == pytest.approx(qr.rss_ls, rel=1e-8)
    assert _rel(gram.gram, qr.gram) < 1e-12 and _rel(gram.cross, qr.cross) < 1e-12


@pytest.mark.parametrize("kernel", [case1_kernel(scale=1.0), KERNELS["two-sided-tc"]], ids=["obf", "tc"])
def test_case1_rels_gram_equals_qr(case1_data, kernel):
    setup, qr, gram = case1_data
    a = estimate(qr, kernel=kernel, noise_variance=setup.noise_variance)
    b = estimate(gram, kernel=kernel, noise_variance=setup.noise_variance)
    assert _rel(b.coef, a.coef) < 1e-8
    assert b.log_marginal_likelihood == pytest.approx(a.log_marginal_likelihood, rel=1e-8)
    assert _rel(b.cov, a.cov) < 1e-8


def test_case1_ls_gram_equals_qr(case1_data):
    # White-noise input: cond(Phi) is small, so the normal equations lose nothing that matters.
    _, qr, gram = case1_data
    a, b = estimate(qr), estimate(gram)
    assert _rel(b.coef, a.coef) < 1e-8
    assert b.noise_variance == pytest.approx(a.noise_variance, rel=1e-8)


def test_auto_picks_by_memory(case1_data, monkeypatch):
    setup, qr, _ = case1_data
    rng = np.random.default_rng(0)
    u, y = rng.standard_normal(300), rng.standard_normal(300)
    w = LagWindow(5, 5)
    assert RegressionData.from_signals(u, y, w).compression == "qr"
    monkeypatch.setattr(ffid.regression.compression, "QR_MEMORY_BUDGET", 300 * 12 * 8 - 1)
    auto = RegressionData.from_signals(u, y, w)
    assert auto.compression == "gram"
    ref = RegressionData.from_signals(u, y, w, compression="qr")
    assert _rel(auto.R.T @ auto.R, ref.R.T @ ref.R) < 1e-12


def test_several_records_gram_equals_qr():
    rng = np.random.default_rng(5)
    us = [rng.standard_normal(n) for n in (120, 90, 200)]
    ys = [rng.standard_normal(n) for n in (120, 90, 200)]
    w = LagWindow(7, 11)
    for edges in ("zero", "valid"):
        a = RegressionData.from_signals(us, ys, w, edges=edges, compression="qr")
        b = RegressionData.from_signals(us, ys, w, edges=edges, compression="gram")
        assert (b.n_samples, b.n_records) == (a.n_samples, 3)
        assert _rel(b.R.T @ b.R, a.R.T @ a.R) < 1e-12
        assert _rel(estimate(b).coef, estimate(a).coef) < 1e-8


# ------------------------------------------------------------ badly conditioned inputs


def _case2_signals():
    from ffid.cases.case2 import Case2Setup
    from ffid.cases.printer import printer_loop
    from ffid.feedforward.loop import closed_loop_experiment

    setup = Case2Setup()
    loop = printer_loop(setup.printer)
    r1 = setup.estimation_task.reference(setup.dt)
    exp = closed_loop_experiment(loop, r1, noise="reference", noise_variance=setup.noise_variance,
                                 rng=np.random.default_rng([0, 0]))
    return exp.y, exp.r_measured, setup.window


def _smooth_signals(n=1500, seed=7):
    """Cumulative sum of low-pass-filtered noise (cond(Phi) far beyond 1e6) and a noisy FIR output."""
    rng = np.random.default_rng(seed)
    b, a = scipy.signal.butter(4, 0.02)
    u = np.cumsum(scipy.signal.lfilter(b, a, rng.standard_normal(n)))
    w = LagWindow(30, 30)
    theta = 0.1 * np.exp(-np.abs(w.lags) / 5.0)
    y = regressor(u, w) @ theta + 0.01 * rng.standard_normal(n)
    return u, y, w


@pytest.mark.parametrize("signals", [_case2_signals, _smooth_signals], ids=["case2", "cumsum"])
def test_ill_conditioned_falls_back_to_qr(signals):
    u, y, w = signals()
    ref = RegressionData.from_signals(u, y, w, compression="qr")
    with pytest.warns(NumericalWarning, match="QR of the formed regressor"):
        data = RegressionData.from_signals(u, y, w, compression="gram")
    assert data.compression == "qr" and data.jitter == 0.0
    assert data.rss_ls == pytest.approx(ref.rss_ls, rel=1e-2)
    np.testing.assert_array_equal(data.R, ref.R)


def test_ill_conditioned_too_large_adds_jitter(monkeypatch):
    u, y, w = _smooth_signals()
    ref = RegressionData.from_signals(u, y, w, compression="qr")
    monkeypatch.setattr(ffid.regression.compression, "QR_MEMORY_BUDGET", 0)
    with pytest.warns(NumericalWarning, match=r"jitter=\S+ to its diagonal"):
        data = RegressionData.from_signals(u, y, w, compression="gram")
    assert data.compression == "gram" and data.jitter > 0
    g, c, yty, _ = regression_statistics(u, y, w)
    # R^T R is the Gram matrix with the recorded jitter on the Phi^T Phi block, and the
    # factor meets the documented condition bound.
    bordered = np.block([[g + data.jitter * np.eye(w.n_theta), c[:, None]], [c[None, :], np.array([[yty]])]])
    assert _rel(data.R.T @ data.R, bordered) < 1e-12
    assert np.linalg.cond(data.R_phi, 1) ** 2 < 1e13
    # The jitter is the smallest of its decade sequence: a tenth of it is rejected.
    assert ffid.regression.compression._gram_factor(g, c, yty, data.jitter / 10)[1] is not None
    # Ridge by the jitter: its residual is no smaller than the least-squares one.
    theta = estimate(data).coef
    rss = float(np.sum((y - regressor(u, w) @ theta) ** 2))
    assert rss >= ref.rss_ls * (1 - 1e-6)


def test_large_record_without_forming_phi():
    n, w = 200_000, LagWindow(400, 400)
    rng = np.random.default_rng(11)
    u = rng.standard_normal(n)
    y = np.convolve(u, [0.5, 1.0, -0.3])[1 : n + 1] + 0.1 * rng.standard_normal(n)
    tracemalloc.start()
    try:
        data = RegressionData.from_signals(u, y, w)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert data.compression == "gram" and data.jitter == 0.0 and data.n_samples == n
    phi_bytes = n * w.n_theta * 8  # 1.28 GB
    assert peak < phi_bytes / 20, f"peak {peak / 2**20:.1f} MiB"
    # Spot checks of Phi^T Phi and Phi^T y against sums over the padded signal.
    g, c = data.gram, data.cross
    pad = np.concatenate([np.zeros(w.n_c), u, np.zeros(w.n_ac)])
    for i, j in [(0, 0), (0, 800), (400, 401), (123, 700), (800, 800)]:
        ki, kj = w.lags[i], w.lags[j]
        col_i = pad[w.n_c - ki : w.n_c - ki + n]
        col_j = pad[w.n_c - kj : w.n_c - kj + n]
        assert g[i, j] == pytest.approx(col_i @ col_j, rel=1e-9, abs=1e-9 * g[0, 0])
        if i == j:
            assert c[i] == pytest.approx(col_i @ y, rel=1e-8, abs=1e-9 * np.sqrt(g[0, 0] * (y @ y)))
    coef = estimate(data).coef
    # y(t) = 0.5 u(t + 1) + u(t) - 0.3 u(t - 1) + noise: lags -1, 0, 1.
    np.testing.assert_allclose(coef[w.n_ac - 1 : w.n_ac + 2], [0.5, 1.0, -0.3], atol=0.01)


@pytest.mark.parametrize("order", ["C", "F"])
def test_gram_factor_works_in_place_and_restores_g_where_it_fails(order):
    from ffid.regression.compression import GRAM_MAX_CONDITION, _gram_factor

    rng = np.random.default_rng(7)
    phi = rng.standard_normal((60, 8))
    y = rng.standard_normal(60)
    g0, c, yty = phi.T @ phi, phi.T @ y, float(y @ y)
    g0 = 0.5 * (g0 + g0.T)
    g = np.array(g0, order=order)
    r, problem = _gram_factor(g, c, yty, 0.0)
    assert problem is None
    np.testing.assert_allclose(r.T @ r, np.block([[g0, c[:, None]], [c[None, :], yty]]), rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(r, np.triu(r))
    # not positive definite, and positive definite but too badly conditioned: g comes back as it was
    bad = g0.copy()
    bad[3, 3] = -1.0
    w, v = np.linalg.eigh(g0)
    tiny = np.full(w.size - 1, w[-1] / GRAM_MAX_CONDITION / 1e3)  # cond 1e15
    ill = (v * np.r_[tiny, w[-1]]) @ v.T
    ill = 0.5 * (ill + ill.T)
    for m, why in [(bad, "Cholesky failed"), (ill, "badly conditioned")]:
        work = np.array(m, order=order)
        r, problem = _gram_factor(work, c, yty, 1e-300)
        assert r.size == 0 and why in problem
        np.testing.assert_array_equal(work, m)


@pytest.mark.parametrize("compression", ["qr", "gram"])
def test_r_phi_product_equals_the_general_product(compression):
    rng = np.random.default_rng(11)
    u = rng.standard_normal(800)
    y = np.convolve(u, [0.5, 1.0, -0.3])[:800] + 0.1 * rng.standard_normal(800)
    data = RegressionData.from_signals(u, y, LagWindow(12, 30), compression=compression)
    b = rng.standard_normal((data.n_params, 5))
    for transpose in (False, True):
        ref = (data.R_phi.T if transpose else data.R_phi) @ b
        np.testing.assert_allclose(data.r_phi_product(b, transpose=transpose), ref, rtol=1e-12, atol=1e-12)
    # a vector, or an R that is not a C-ordered triangle: the general product
    np.testing.assert_array_equal(data.r_phi_product(b[:, 0]), data.R_phi @ b[:, 0])
    full = dataclasses.replace(data, R=np.asfortranarray(data.R))
    np.testing.assert_array_equal(full.r_phi_product(b), full.R_phi @ b)
