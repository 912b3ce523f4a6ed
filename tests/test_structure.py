"""Lag window, regressor (paper eq. 2) and the compressed regression data."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid import LagWindow, RegressionData, ValidationError, regressor


def _phi_by_definition(u, n_ac, n_c, edges):
    """Phi[t, j] = u(t - k_j), zero outside the record; independent of the library."""
    n = len(u)
    lags = range(-n_ac, n_c + 1)
    times = range(n) if edges == "zero" else range(n_c, n - n_ac)
    rows = []
    for t in times:
        rows.append([u[t - k] if 0 <= t - k < n else 0.0 for k in lags])
    return np.array(rows, dtype=float).reshape(len(times), n_ac + n_c + 1)


def test_window_lags_and_masks():
    w = LagWindow(2, 3)
    assert w.n_theta == 6
    assert w.lags.tolist() == [-2, -1, 0, 1, 2, 3]
    assert w.causal.tolist() == [False, False, False, True, True, True]
    assert w.anticausal.tolist() == [True, True, True, False, False, False]


@pytest.mark.parametrize("bad", [-1, 1.5, "3", None, True])
def test_window_rejects_bad_sizes(bad):
    with pytest.raises(ValidationError, match="n_c must be a non-negative integer"):
        LagWindow(1, bad)


#: Records and windows for the property tests of the regressor.
RECORDS = dict(
    n=st.integers(1, 40),
    n_ac=st.integers(0, 6),
    n_c=st.integers(0, 6),
    edges=st.sampled_from(["zero", "valid"]),
    seed=st.integers(0, 2**32 - 1),
)


@settings(max_examples=60, deadline=None)
@given(**RECORDS)
def test_regressor_matches_definition(n, n_ac, n_c, edges, seed):
    u = np.random.default_rng(seed).standard_normal(n)
    if edges == "valid" and n < n_ac + n_c + 1:
        with pytest.raises(ValidationError, match="at least"):
            regressor(u, LagWindow(n_ac, n_c), edges=edges)
        return
    phi = regressor(u, LagWindow(n_ac, n_c), edges=edges)
    np.testing.assert_array_equal(phi, _phi_by_definition(u, n_ac, n_c, edges))


@settings(max_examples=40, deadline=None)
@given(**RECORDS)
def test_qr_block_is_the_regressor_with_y(n, n_ac, n_c, edges, seed):
    """The Fortran-ordered [Phi y] that the QR path factors equals the regressor and the output."""
    from ffid.regression import row_times
    from ffid.regression.regressor import regression_block

    if edges == "valid" and n < n_ac + n_c + 1:
        return
    rng = np.random.default_rng(seed)
    u, y = rng.standard_normal(n), rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    block = regression_block(u, y, w, edges)
    assert block.flags.f_contiguous
    np.testing.assert_array_equal(block[:, :-1], _phi_by_definition(u, n_ac, n_c, edges))
    np.testing.assert_array_equal(block[:, -1], y[row_times(n, w, edges)])


def test_valid_rows_count():
    phi = regressor(np.arange(20.0), LagWindow(3, 4), edges="valid")
    assert phi.shape == (20 - 3 - 4, 8)


@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_regression_data_factor_equals_gram_of_stacked_records(edges):
    rng = np.random.default_rng(1)
    w = LagWindow(3, 5)
    us = [rng.standard_normal(n) for n in (40, 25, 60)]
    ys = [rng.standard_normal(n) for n in (40, 25, 60)]
    data = RegressionData.from_signals(us, ys, w, edges=edges)
    blocks = []
    for u, y in zip(us, ys):
        phi = _phi_by_definition(u, 3, 5, edges)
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


@pytest.mark.parametrize(
    "u, y, match",
    [
        (np.ones(10), np.ones(9), "equal lengths"),
        ([np.ones(10), np.ones(8)], [np.ones(10)], "same number of records"),
        (np.ones((10, 2)), np.ones(10), "u must be 1-D"),
        (np.r_[np.ones(9), np.nan], np.ones(10), "u must be finite"),
        (np.ones(10), np.r_[np.ones(9), np.inf], "y must be finite"),
        (np.ones(10) + 1j, np.ones(10), "u must be real-valued"),
    ],
)
def test_regression_data_bad_input(u, y, match):
    with pytest.raises(ValidationError, match=match):
        RegressionData.from_signals(u, y, LagWindow(1, 1))


def test_valid_edges_need_long_enough_record():
    with pytest.raises(ValidationError, match="at least 8 samples for edges='valid'"):
        RegressionData.from_signals(np.ones(7), np.ones(7), LagWindow(3, 4), edges="valid")


def test_unknown_edges_named():
    with pytest.raises(ValidationError, match="edges must be one of 'zero', 'valid'; got 'same'"):
        regressor(np.ones(5), LagWindow(1, 1), edges="same")
