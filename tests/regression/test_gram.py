"""Regression statistics without forming Phi (ffid.regression.gram)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid.regression import LagWindow, regressor, row_times
from ffid.regression.gram import regression_statistics
from ffid.util.validation import ValidationError


def _dense(us, ys, window, edges):
    """Phi^T Phi, Phi^T y, y^T y and rows from the formed regressor (the reference)."""
    g = np.zeros((window.n_theta, window.n_theta))
    c = np.zeros(window.n_theta)
    yty, rows = 0.0, 0
    for u, y in zip(us, ys):
        phi = regressor(u, window, edges=edges)
        t = y[row_times(u.size, window, edges)]
        g += phi.T @ phi
        c += phi.T @ t
        yty += float(t @ t)
        rows += phi.shape[0]
    return g, c, yty, rows


@st.composite
def _problem(draw):
    n_ac = draw(st.integers(0, 15))
    n_c = draw(st.integers(0, 15))
    edges = draw(st.sampled_from(["zero", "valid", "periodic"]))
    window = LagWindow(n_ac, n_c)
    # edges="zero" includes records shorter than the window.
    low = 1 if edges == "zero" else window.n_theta
    lengths = draw(st.lists(st.integers(low, low + 80), min_size=1, max_size=3))
    seed = draw(st.integers(0, 2**32 - 1))
    return window, edges, lengths, seed


@settings(deadline=None, max_examples=150)
@given(_problem())
def test_statistics_equal_dense(problem):
    window, edges, lengths, seed = problem
    rng = np.random.default_rng(seed)
    # Offsets and scales so that the relative comparison is not flattered by zero means.
    us = [rng.standard_normal(n) * rng.uniform(0.1, 10) + rng.uniform(-3, 3) for n in lengths]
    ys = [rng.standard_normal(n) * rng.uniform(0.1, 10) for n in lengths]
    arg_u, arg_y = (us[0], ys[0]) if len(us) == 1 and seed % 2 else (us, ys)
    g, c, yty, rows = regression_statistics(arg_u, arg_y, window, edges=edges)
    g0, c0, yty0, rows0 = _dense(us, ys, window, edges)
    assert rows == rows0
    assert g.shape == (window.n_theta,) * 2 and c.shape == (window.n_theta,)
    np.testing.assert_array_equal(g, g.T)
    # Relative to the scales the FFT error is proportional to: max |G| (the largest
    # energy of a column) and ||u|| ||y|| (the Cauchy-Schwarz bound of c).
    g_scale = max(np.abs(g0).max(), 1e-300)
    assert np.abs(g - g0).max() <= 1e-10 * g_scale
    c_scale = max(np.sqrt(sum(u @ u for u in us) * sum(y @ y for y in ys)), 1e-300)
    assert np.abs(c - c0).max() <= 1e-10 * c_scale
    assert yty == pytest.approx(yty0, rel=1e-12)


def test_statistics_docstring_sizes():
    rng = np.random.default_rng(3)
    window = LagWindow(40, 60)
    u, y = rng.standard_normal(3000), rng.standard_normal(3000)
    for edges in ("zero", "valid"):
        g, c, yty, rows = regression_statistics(u, y, window, edges=edges)
        g0, c0, yty0, rows0 = _dense([u], [y], window, edges)
        assert rows == rows0
        assert np.abs(g - g0).max() <= 1e-12 * np.abs(g0).max()
        assert np.abs(c - c0).max() <= 1e-12 * np.sqrt((u @ u) * (y @ y))


@pytest.mark.parametrize(
    ("u", "y", "window", "kwargs", "exc", "pattern"),
    [
        (np.ones(5), np.ones(4), LagWindow(1, 1), {}, ValidationError, "equal lengths; got 5 and 4"),
        ([np.ones(5)], [np.ones(5), np.ones(5)], LagWindow(1, 1), {}, ValidationError,
         "same number of records; got 1 and 2"),
        (np.ones(2), np.ones(2), LagWindow(1, 1), {"edges": "valid"}, ValidationError,
         "at least 3 samples"),
        (np.ones(5), np.ones(5), LagWindow(1, 1), {"edges": "circular"}, ValidationError, "edges"),
        (np.ones(5), np.ones(5), (1, 1), {}, TypeError, "window must be a ffid.regression.LagWindow"),
        (np.array([1.0, np.nan]), np.ones(2), LagWindow(0, 0), {}, ValidationError, "u"),
    ],
)
def test_statistics_bad_input(u, y, window, kwargs, exc, pattern):
    with pytest.raises(exc, match=re.escape(pattern) if " " in pattern else pattern):
        regression_statistics(u, y, window, **kwargs)
