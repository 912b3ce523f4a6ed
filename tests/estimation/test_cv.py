"""Tuning by cross-validation (tune="cv"): the criterion against a direct computation on the
formed regressor, the tuned optimum against a grid search, invariance to units, bad input."""

import warnings

import numpy as np
import pytest

import ffid
from ffid import TC, LagWindow, Ridge, regressor
from ffid.estimation.evidence import cross_validation
from ffid.estimation.tuning import BoundaryWarning, tune_kernel
from ffid.regression import Folds
from ffid.util.validation import ValidationError
from tests.estimation.common import fir_signals


def _direct_cv(u, y, window, kernel, s, cuts, edges="zero"):
    """Blocked K-fold CV by hand: ReLS ``(Phi^T Phi + s D^-1)^-1 Phi^T y`` written as
    ``D Phi^T (Phi D Phi^T + s I)^-1 y`` on the training rows (numpy), scored on the fold."""
    phi = regressor(u, window, edges=edges)
    rows = y if edges == "zero" else y[window.n_c: y.size - window.n_ac]
    d = kernel.matrix(window)
    total = 0.0
    for k in range(len(cuts) - 1):
        held = np.arange(cuts[k], cuts[k + 1])
        keep = np.setdiff1d(np.arange(phi.shape[0]), held)
        p, t = phi[keep], rows[keep]
        theta = d @ p.T @ np.linalg.solve(p @ d @ p.T + s * np.eye(keep.size), t)
        e = rows[held] - phi[held] @ theta
        total += float(e @ e)
    return total / phi.shape[0]


@pytest.mark.parametrize("edges", ["zero", "valid"])
@pytest.mark.parametrize("kernel", [TC(scale=0.7, decay=0.6), Ridge(scale=0.2)], ids=["tc", "ridge"])
def test_cv_value_equals_the_direct_computation_on_the_formed_regressor(edges, kernel):
    u, y, w, _ = fir_signals(3, n=130, n_ac=3, n_c=5, noise=0.2)
    folds = Folds.from_signals(u, y, w, edges=edges, n_folds=4)
    n_rows = folds.n_samples
    cuts = np.linspace(0, n_rows, 5).round().astype(int)
    for s in (0.01, 0.3):
        assert cross_validation(folds, kernel, s) == pytest.approx(_direct_cv(u, y, w, kernel, s, cuts, edges),
                                                                   rel=1e-9)


def test_leave_one_record_out_equals_the_direct_computation():
    rec = [fir_signals(seed, n=90, n_ac=2, n_c=4, noise=0.2) for seed in (1, 2, 3)]
    w = rec[0][2]
    us, ys = [r[0] for r in rec], [r[1] for r in rec]
    folds = Folds.from_signals(us, ys, w)
    assert folds.split == "records"
    kernel, s = TC(scale=0.5, decay=0.7), 0.05
    d = kernel.matrix(w)
    total = 0.0
    for k in range(3):
        p = np.vstack([regressor(us[j], w) for j in range(3) if j != k])
        t = np.concatenate([ys[j] for j in range(3) if j != k])
        theta = d @ p.T @ np.linalg.solve(p @ d @ p.T + s * np.eye(t.size), t)
        e = ys[k] - regressor(us[k], w) @ theta
        total += float(e @ e)
    assert cross_validation(folds, kernel, s) == pytest.approx(total / 270, rel=1e-9)


def test_tuned_ridge_scale_is_the_minimum_of_a_grid_search():
    """1-D problem: Ridge's scale; CV at the tuned scale within a hair of a fine grid's minimum,
    and the tuned scale next to the grid's minimiser."""
    u, y, w, _ = fir_signals(11, n=160, n_ac=4, n_c=6, noise=0.4)
    folds = Folds.from_signals(u, y, w, n_folds=5)
    s = 0.16
    res = tune_kernel(folds.data, Ridge(), criterion="cv", noise_variance=s, folds=folds)
    grid = np.logspace(-4, 2, 601)
    values = np.array([cross_validation(folds, Ridge(scale=g), s) for g in grid])
    i = int(np.argmin(values))
    assert 0 < i < grid.size - 1, "the grid must bracket the minimum"
    assert res.value == pytest.approx(cross_validation(folds, res.kernel, s), rel=1e-12)
    # CV is flat at its minimum: L-BFGS-B (differences of log CV) stops within 1e-8 of it
    # (measured 6.7e-9 above the grid's best point, at a scale 0.2 % from the grid's minimiser)
    assert res.value <= values[i] * (1 + 1e-7)
    assert grid[i - 3] <= res.kernel.scale <= grid[i + 3]
    assert res.criterion == "cv" and res.converged and res.starts[0].converged


def test_fit_fir_tune_cv_gives_the_estimate_at_the_cv_optimum():
    u, y, w, theta0 = fir_signals(5, n=200, n_ac=3, n_c=6, noise=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = ffid.fit_fir(u, y, n_ac=3, n_c=6, kernel=TC(), tune="cv", cv_folds=4)
    folds = Folds.from_signals(u, y, w, n_folds=4)
    assert res.tuning.criterion == "cv"
    assert res.tuning.value == pytest.approx(cross_validation(folds, res.kernel, res.noise_variance), rel=1e-9)
    ref = ffid.fit_fir(u, y, n_ac=3, n_c=6, kernel=res.kernel, noise_variance=res.noise_variance)
    np.testing.assert_allclose(res.coef, ref.coef, rtol=1e-9, atol=1e-12)
    # a reasonable estimate of the true response
    assert np.linalg.norm(res.coef - theta0) < 0.5 * np.linalg.norm(theta0)
    est = ffid.KernelFIR(n_ac=3, n_c=6, kernel=TC(), tune="cv", cv_folds=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        est.fit(u, y)
    np.testing.assert_allclose(est.coef_, res.coef, rtol=1e-12, atol=0)


@pytest.mark.parametrize("a, b", [(1e-6, 1.0), (1.0, 1e5), (1e40, 1e-40), (3.0, 7.0)])
def test_cv_tuning_is_equivariant_under_the_units_of_u_and_y(a, b):
    """u -> a u, y -> b y: CV moves by b^2, the scale by (b / a)^2, the decay stays (the tuning
    runs in normalised units). The normalised data differ by rounding, which L-BFGS-B on
    differences of log CV amplifies in the flat directions of the optimum: measured, CV equal
    to 2e-8 relative and the hyperparameters to 7e-4 (against 1e-11 for the marginal
    likelihood with its analytic gradient)."""
    u, y, w, _ = fir_signals(8, n=180, n_ac=3, n_c=7, noise=0.2)
    s = 0.04
    base_folds = Folds.from_signals(u, y, w)
    base = tune_kernel(base_folds.data, TC(), criterion="cv", noise_variance=s, folds=base_folds)
    folds = Folds.from_signals(a * u, b * y, w)
    res = tune_kernel(folds.data, TC(scale=(b / a) ** 2), criterion="cv", noise_variance=s * b * b, folds=folds)
    assert res.value == pytest.approx(base.value * b * b, rel=1e-7)
    assert res.kernel.decay == pytest.approx(base.kernel.decay, rel=1e-2)
    assert res.kernel.scale == pytest.approx(base.kernel.scale * (b / a) ** 2, rel=1e-2)
    assert res.start_value == pytest.approx(base.start_value * b * b, rel=1e-9)


def test_cv_refuses_a_tuned_noise_variance_and_missing_folds():
    u, y, w, _ = fir_signals(2, n=100, n_ac=2, n_c=3)
    folds = Folds.from_signals(u, y, w)
    with pytest.raises(ValidationError, match=r"noise_variance='tune' is for tune='ml'; got tune='cv'"):
        tune_kernel(folds.data, TC(), criterion="cv", noise_variance="tune", folds=folds)
    with pytest.raises(ValidationError, match=r"noise_variance='tune' is for tune='ml'; got tune='cv'"):
        ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=TC(), tune="cv", noise_variance="tune")
    with pytest.raises(ValidationError, match=r"^criterion='cv' needs folds"):
        tune_kernel(folds.data, TC(), criterion="cv")
    with pytest.raises(ValidationError, match=r"^folds applies to criterion='cv'; got folds with criterion='ml'"):
        tune_kernel(folds.data, TC(), folds=folds)
    other = Folds.from_signals(u, y, LagWindow(1, 1))
    with pytest.raises(ValidationError, match=r"^folds must split the rows of data"):
        tune_kernel(folds.data, TC(), criterion="cv", folds=other)
    with pytest.raises(ValidationError, match=r"^cv_folds and cv_split apply to tune='cv' or kernel='auto'; got tune='ml'"):
        ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=TC(), tune="ml", cv_folds=3)
    with pytest.raises(ValidationError, match=r"^cv_folds must be an integer >= 2; got 1"):
        ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=TC(), tune="cv", cv_folds=1)
    with pytest.raises(TypeError, match=r"^folds must be a ffid.regression.Folds; got RegressionData"):
        cross_validation(folds.data, TC(), 0.1)
