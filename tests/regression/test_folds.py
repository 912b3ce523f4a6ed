"""Cross-validation folds: the compressed folds against the formed regressor."""

import numpy as np
import pytest

from ffid.regression import Folds, LagWindow, RegressionData, Records, regressor
from ffid.util.validation import ValidationError


def _record(seed, n=240):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = np.convolve(u, [0.5, 1.0, -0.3], mode="same") + 0.1 * rng.standard_normal(n)
    return u, y


@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_blocked_folds_are_contiguous_row_blocks(edges):
    u, y = _record(0)
    window = LagWindow(3, 4)
    folds = Folds.from_signals(u, y, window, edges=edges, n_folds=4)
    phi = regressor(u, window, edges=edges)
    rows = y if edges == "zero" else y[window.n_c: y.size - window.n_ac]
    cuts = np.linspace(0, phi.shape[0], 5).round().astype(int)
    theta = np.random.default_rng(1).standard_normal(window.n_theta)
    assert folds.split == "blocked" and folds.n_folds == 4
    assert folds.n_rows == tuple(np.diff(cuts))
    for k in range(4):
        e = rows[cuts[k]:cuts[k + 1]] - phi[cuts[k]:cuts[k + 1]] @ theta
        assert folds.validation_error(k, theta) == pytest.approx(float(e @ e), rel=1e-12)
        keep = np.r_[0:cuts[k], cuts[k + 1]:phi.shape[0]]
        g = phi[keep].T @ phi[keep]
        train = folds.training(k)
        assert train.n_samples == keep.size
        np.testing.assert_allclose(train.gram, g, rtol=1e-10, atol=1e-10 * np.abs(g).max())
        np.testing.assert_allclose(train.cross, phi[keep].T @ rows[keep], rtol=1e-10, atol=1e-9)
        assert folds.training(k) is train  # formed once


def test_all_folds_together_are_the_regression_data():
    u, y = _record(2)
    window = LagWindow(2, 5)
    folds = Folds.from_signals(u, y, window)
    full = RegressionData.from_signals(u, y, window, compression="qr")
    assert folds.n_folds == 5 and folds.n_samples == full.n_samples
    np.testing.assert_allclose(folds.data.gram, full.gram, rtol=1e-10, atol=1e-10)
    assert folds.data.yty == pytest.approx(full.yty, rel=1e-12)


def test_several_records_leave_one_out_by_default():
    recs = [_record(s, n) for s, n in [(3, 200), (4, 150), (5, 180)]]
    u, y = [r[0] for r in recs], [r[1] for r in recs]
    window = LagWindow(2, 2)
    folds = Folds.from_signals(u, y, window)
    assert folds.split == "records" and folds.n_rows == (200, 150, 180)
    one = RegressionData.from_signals(u[1], y[1], window, compression="qr")
    np.testing.assert_allclose(folds.validation(1).gram, one.gram, rtol=1e-10, atol=1e-10)
    rest = RegressionData.from_signals([u[0], u[2]], [y[0], y[2]], window, compression="qr")
    np.testing.assert_allclose(folds.training(1).gram, rest.gram, rtol=1e-10, atol=1e-10)
    assert folds.training(1).n_records == 2
    blocked = Folds.from_signals(u, y, window, n_folds=3)
    assert blocked.split == "blocked" and blocked.n_samples == 530


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_folds=1), "n_folds must be an integer >= 2"),
    (dict(n_folds=True), "n_folds must be an integer >= 2"),
    (dict(n_folds=500), "needs at least 500 regression rows"),
    (dict(split="records"), "needs at least 2 records"),
    (dict(split="shuffle"), "split"),
])
def test_bad_folds_are_refused(kwargs, match):
    u, y = _record(6, 100)
    with pytest.raises(ValidationError, match=match):
        Folds.from_signals(u, y, LagWindow(1, 1), **kwargs)


def test_bad_fold_index_and_theta():
    u, y = _record(7, 100)
    folds = Folds.from_records(Records.from_signals(u, y), LagWindow(1, 1), n_folds=2)
    with pytest.raises(ValidationError, match="k must be a fold index 0..1"):
        folds.training(2)
    with pytest.raises(ValidationError, match=r"theta must have shape \(3,\)"):
        folds.validation_error(0, np.zeros(4))
