"""The lag window -n_ac..n_c and the rows of the regression (ffid.regression.window)."""

import dataclasses

import numpy as np
import pytest

from ffid import LagWindow, ValidationError, regressor
from ffid.regression.window import n_rows, row_times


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


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (3, 0), (0, 4), (2, 5)])
def test_window_sizes_and_lags(n_ac, n_c):
    w = LagWindow(n_ac, n_c)
    assert w.n_theta == n_ac + n_c + 1 == w.lags.size
    assert w.lags.dtype == np.int64 and w.lags[0] == -n_ac and w.lags[-1] == n_c
    assert np.all(np.diff(w.lags) == 1)
    assert w.causal.sum() == n_c and w.anticausal.sum() == n_ac + 1  # the direct term is in the anti-causal block
    assert not np.any(w.causal & w.anticausal)


def test_window_is_an_immutable_value():
    w = LagWindow(2.0, 3)  # integral floats are integers
    assert (w.n_ac, w.n_c) == (2, 3) and type(w.n_ac) is int
    assert w == LagWindow(2, 3) and hash(w) == hash(LagWindow(2, 3)) and w != LagWindow(3, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.n_ac = 4  # type: ignore[misc]
    with pytest.raises(ValidationError, match="n_ac must be a non-negative integer; got True"):
        LagWindow(True, 1)


@pytest.mark.parametrize("edges", ["zero", "valid"])
@pytest.mark.parametrize("n", [9, 10, 25])
def test_rows_of_the_edge_conventions(n, edges):
    w = LagWindow(3, 5)  # valid rows need n >= 9
    t = row_times(n, w, edges)
    want = np.arange(n) if edges == "zero" else np.arange(5, n - 3)  # t = n_c, ..., N - 1 - n_ac
    np.testing.assert_array_equal(t, want)
    assert n_rows(n, w, edges) == t.size == regressor(np.ones(n), w, edges=edges).shape[0]
    assert w.min_length(edges) == (1 if edges == "zero" else 9)
