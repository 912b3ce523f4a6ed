"""Input/output records, validated once at the public entry point (ffid.regression.records)."""

import numpy as np
import pytest

from ffid import LagWindow, RegressionData, ValidationError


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
