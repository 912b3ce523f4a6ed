"""Tuning that does not stop early: converged means stationary, data-driven restarts, and the
noise-variance default that survives few spare rows (issue 14, part B)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import ffid
from ffid import TC, LagWindow, RegressionData, Ridge
from ffid.cases.case1 import Case1Setup
from ffid.cases.case2 import Case2Setup
from ffid.estimation.noise import SpareRowsWarning, enough_spare_rows, resolve_noise_variance
from ffid.estimation.tuning import BoundaryWarning, ConvergenceWarning, tune_kernel
from tests.estimation.common import fir_signals

CD_ARM = Path(__file__).parents[1] / "data" / "cd_player_arm.dat"


@pytest.fixture(scope="module")
def cd_arm():
    """262 regression rows, 251 coefficients: the issue's few-spare-rows setting."""
    d = np.loadtxt(CD_ARM)[:512, [0, 2]]  # columns 1 (an input) and 3 (an output), the first 512 samples
    data = RegressionData.from_signals(d[:, 0], d[:, 1], LagWindow(125, 125), edges="valid")
    assert (data.n_samples, data.window.n_theta) == (262, 251)
    return d[:, 0], d[:, 1], data


def test_ridge_with_tuned_noise_reaches_the_optimum_that_restarts_find(cd_arm):
    """Before the fix (commit 5ecf277) the start as given stopped at the local optimum
    log ML = 306.77 (scale 0.36, noise variance 4.98e-4) with converged=True, while restarts
    found 312.21 (a grid of the closed form along scale and noise variance: 312.0); and the
    third start of n_restarts=5, rng=0 stopped at log ML = -0.73 after 20 evaluations with
    converged=True on L-BFGS-B's relative-reduction rule, its projected gradient 60.8."""
    u, y, data = cd_arm
    kw = dict(n_ac=125, n_c=125, kernel=Ridge(), tune="ml", noise_variance="tune", edges="valid")
    with pytest.warns(ConvergenceWarning, match=r"the start from the kernel as given stopped at a local optimum"):
        res = ffid.fit_fir(u, y, **kw)
    with pytest.warns(ConvergenceWarning):
        more = ffid.fit_fir(u, y, n_restarts=5, rng=0, **kw)
    assert more.tuning.value == pytest.approx(312.2073, abs=1e-3)
    assert res.tuning.value == pytest.approx(more.tuning.value, abs=1e-6)
    assert res.tuning.converged
    given, ray = res.tuning.starts
    assert given.origin == "given" and given.value == pytest.approx(306.7676, abs=1e-3)
    assert ray.origin == "ray" and ray.converged and res.tuning.best_start == 1
    # the start that stopped early is now continued to the optimum, and says so
    early = more.tuning.starts[2]
    assert early.origin == "random" and "not stationary" in early.message
    assert early.value == pytest.approx(312.2073, abs=1e-3)
    # the optimum is stationary: the gradient of the log ML (its own code path) in log coordinates
    _, grad = ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance, gradient=True)
    assert abs(grad["scale"] * res.kernel.scale) < 1e-2
    assert abs(grad["noise_variance"] * res.noise_variance) < 1e-2


def test_auto_noise_variance_is_tuned_with_few_spare_rows(cd_arm):
    """noise_variance="auto" (the default): 11 spare rows, so tuned by ML; "estimate" warns with
    both spellings. Held-out fit on samples 512..1023 of the same record is in docs/tuning.md."""
    u, y, data = cd_arm
    assert not enough_spare_rows(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        auto = ffid.fit_fir(u, y, n_ac=125, n_c=125, kernel=TC(), tune="ml", edges="valid")
        tuned = ffid.fit_fir(u, y, n_ac=125, n_c=125, kernel=TC(), tune="ml", edges="valid", noise_variance="tune")
    assert auto.noise_variance_method == "tuned"
    assert auto.noise_variance == tuned.noise_variance
    with pytest.warns(SpareRowsWarning, match=r"only 11 spare regression rows.*noise_variance=\"tune\".*"
                                              r"--noise-variance tune"):
        est = ffid.fit_fir(u, y, n_ac=125, n_c=125, kernel=TC(), tune="ml", edges="valid",
                           noise_variance="estimate")
    assert est.noise_variance_method == "ls-residuals"


def test_auto_is_the_estimate_with_enough_spare_rows():
    u, y, w, _ = fir_signals(1, n=200, n_ac=3, n_c=4)
    data = RegressionData.from_signals(u, y, w)
    assert enough_spare_rows(data)
    for criterion in (None, "ml", "gcv", "cv"):
        auto = resolve_noise_variance(data, "auto", criterion=criterion)
        est = resolve_noise_variance(data, "estimate", criterion=criterion)
        assert auto == est and auto.method == "ls-residuals"


@pytest.mark.parametrize("n, enough", [(27, True), (26, False), (20, False)])
def test_the_spare_row_threshold(n, enough):
    """N - n_theta >= max(20, n_theta / 2): n_theta = 7 needs 20 spare rows."""
    u, y, w, _ = fir_signals(2, n=n, n_ac=3, n_c=3)
    data = RegressionData.from_signals(u, y, w)
    assert enough_spare_rows(data) is enough
    if enough:
        resolve_noise_variance(data, "auto")  # no warning (filterwarnings=error)
    else:
        with pytest.warns(SpareRowsWarning):
            resolve_noise_variance(data, "auto")  # a fit at fixed hyperparameters warns as "estimate" does
        assert resolve_noise_variance(data, "auto", criterion="gcv").method == "ls-residuals"  # no warning
        assert resolve_noise_variance(data, "auto", criterion="ml").method == "tuned"
    # the relative part: n_theta = 201 needs 101 spare rows
    wide = [RegressionData.from_signals(*fir_signals(2, n=n, n_ac=100, n_c=100)[:2], LagWindow(100, 100))
            for n in (302, 301)]
    assert [enough_spare_rows(d) for d in wide] == [True, False]


def test_the_case_studies_have_enough_spare_rows_so_auto_is_the_estimate():
    """The paper's case studies keep their numbers: "auto" is "estimate" on their regressions."""
    s1 = Case1Setup()
    assert s1.n_samples - s1.window.n_theta >= max(20, s1.window.n_theta / 2)  # 1000 - 401
    s2 = Case2Setup()
    n2 = s2.estimation_task.n_samples
    assert n2 - s2.window.n_theta >= max(20, s2.window.n_theta / 2)  # edges="zero": all N rows


def test_converged_means_stationary_and_no_stationary_start_warns():
    u, y, w, _ = fir_signals(4, n=150, n_ac=4, n_c=6)
    data = RegressionData.from_signals(u, y, w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = tune_kernel(data, TC(), noise_variance="tune", n_restarts=2, rng=1)
    for r in res.starts:
        assert r.converged == (r.projected_gradient <= 1e-2 or "precision" in r.message)
    _, grad = ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance, gradient=True)
    assert abs(grad["scale"] * res.kernel.scale) < 1e-2
    assert abs(grad["decay"] * res.kernel.decay * (1 - res.kernel.decay)) < 1e-2  # logit coordinate
    assert res.to_dict()["converged"] is True
    with pytest.warns(ConvergenceWarning, match=r"ended on no stationary point"):
        stopped = tune_kernel(data, TC(), noise_variance="tune", maxiter=0)
    assert not stopped.converged and not stopped.starts[0].converged
