"""The regressor Phi of paper eq. (2) and the stacked block [Phi y] (ffid.regression.regressor)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid import LagWindow, ValidationError, regressor
from tests.regression.common import phi_by_definition

#: Records and windows for the property tests of the regressor.


RECORDS = dict(
    n=st.integers(1, 40),
    n_ac=st.integers(0, 6),
    n_c=st.integers(0, 6),
    edges=st.sampled_from(["zero", "valid", "periodic"]),
    seed=st.integers(0, 2**32 - 1),
)


@settings(max_examples=60, deadline=None)
@given(**RECORDS)
def test_regressor_matches_definition(n, n_ac, n_c, edges, seed):
    u = np.random.default_rng(seed).standard_normal(n)
    if edges in ("valid", "periodic") and n < n_ac + n_c + 1:
        with pytest.raises(ValidationError, match="at least"):
            regressor(u, LagWindow(n_ac, n_c), edges=edges)
        return
    phi = regressor(u, LagWindow(n_ac, n_c), edges=edges)
    np.testing.assert_array_equal(phi, phi_by_definition(u, n_ac, n_c, edges))


@settings(max_examples=40, deadline=None)
@given(**RECORDS)
def test_qr_block_is_the_regressor_with_y(n, n_ac, n_c, edges, seed):
    """The Fortran-ordered [Phi y] that the QR path factors equals the regressor and the output."""
    from ffid.regression import row_times
    from ffid.regression.regressor import regression_block

    if edges in ("valid", "periodic") and n < n_ac + n_c + 1:
        return
    rng = np.random.default_rng(seed)
    u, y = rng.standard_normal(n), rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    block = regression_block(u, y, w, edges)
    assert block.flags.f_contiguous
    np.testing.assert_array_equal(block[:, :-1], phi_by_definition(u, n_ac, n_c, edges))
    np.testing.assert_array_equal(block[:, -1], y[row_times(n, w, edges)])


def test_valid_rows_count():
    phi = regressor(np.arange(20.0), LagWindow(3, 4), edges="valid")
    assert phi.shape == (20 - 3 - 4, 8)


def test_unknown_edges_named():
    with pytest.raises(ValidationError, match="edges must be one of 'zero', 'valid', 'periodic'; got 'same'"):
        regressor(np.ones(5), LagWindow(1, 1), edges="same")
