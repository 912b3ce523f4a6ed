"""The lag window -n_ac..n_c and the rows of the regression (ffid.regression.window)."""

import pytest

from ffid import LagWindow, ValidationError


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
