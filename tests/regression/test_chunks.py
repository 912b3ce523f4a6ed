"""Gram statistics from chunks (ffid.regression.chunks): equal to the in-memory route."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid import ValidationError
from ffid.regression import LagWindow, RegressionData, regression_statistics
from ffid.regression.chunks import block_statistics, chunked_regression_data, chunked_statistics

WINDOWS = [LagWindow(3, 4), LagWindow(0, 5), LagWindow(6, 0), LagWindow(0, 0)]


def _signals(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n), rng.standard_normal(n)


def _close(got, ref):
    scale = max(float(np.max(np.abs(ref[0]))), 1.0)
    np.testing.assert_allclose(got[0], ref[0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(got[1], ref[1], rtol=0, atol=1e-12 * scale)
    assert got[2] == pytest.approx(ref[2], rel=1e-13)
    assert got[3] == ref[3]


@pytest.mark.parametrize("window", WINDOWS, ids=str)
@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_every_segment_boundary_offset(window, edges):
    # rows per segment 1 .. n_theta + 2 put the boundaries at every offset of the window
    u, y = _signals(97)
    ref = regression_statistics(u, y, window, edges=edges)
    for rows in range(1, window.n_theta + 3):
        _close(chunked_statistics(u, y, window, edges=edges, chunk_rows=rows), ref)


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(0, 120), max_size=15), rows=st.integers(1, 40),
       n_ac=st.integers(0, 6), n_c=st.integers(0, 6), edges=st.sampled_from(["zero", "valid"]))
def test_blocks_of_any_lengths(cuts, rows, n_ac, n_c, edges):
    u, y = _signals(120, seed=3)
    w = LagWindow(n_ac, n_c)
    edges_at = sorted(cuts)
    blocks = [(u[a:b], y[a:b]) for a, b in zip([0] + edges_at, edges_at + [120])]
    _close(block_statistics(blocks, w, edges=edges, chunk_rows=rows), regression_statistics(u, y, w, edges=edges))


def test_several_records_add():
    (u1, y1), (u2, y2) = _signals(80, 1), _signals(55, 2)
    w = LagWindow(2, 3)
    ref = regression_statistics([u1, u2], [y1, y2], w)
    _close(chunked_statistics([u1, u2], [y1, y2], w, chunk_rows=9), ref)
    data = chunked_regression_data([u1, u2], [y1, y2], w, chunk_rows=9)
    direct = RegressionData.from_signals([u1, u2], [y1, y2], w, compression="gram")
    assert data.n_records == 2 and data.n_samples == direct.n_samples
    np.testing.assert_allclose(data.R, direct.R, atol=1e-10)


def test_memory_mapped_npy(tmp_path):
    u, y = _signals(400, 4)
    np.save(tmp_path / "u.npy", u)
    np.save(tmp_path / "y.npy", y)
    mu = np.load(tmp_path / "u.npy", mmap_mode="r")
    my = np.load(tmp_path / "y.npy", mmap_mode="r")
    w = LagWindow(5, 7)
    for edges in ("zero", "valid"):
        _close(chunked_statistics(mu, my, w, edges=edges, chunk_rows=33), regression_statistics(u, y, w, edges=edges))
    # the mapping is still readable after its pages were released
    assert float(mu[-1]) == u[-1]


def test_float32_memmap_is_read_as_float64(tmp_path):
    u, y = _signals(200, 5)
    np.save(tmp_path / "u.npy", u.astype(np.float32))
    mu = np.load(tmp_path / "u.npy", mmap_mode="r")
    w = LagWindow(2, 2)
    _close(chunked_statistics(mu, y, w, chunk_rows=17), regression_statistics(u.astype(np.float32), y, w))


def test_dask_array_on_the_scheduler():
    da = pytest.importorskip("dask.array")
    u, y = _signals(300, 6)
    w = LagWindow(4, 6)
    for edges in ("zero", "valid"):
        got = chunked_statistics(da.from_array(u, chunks=41), da.from_array(y, chunks=41), w, edges=edges,
                                 chunk_rows=29)
        _close(got, regression_statistics(u, y, w, edges=edges))


def test_dask_values_are_validated():
    da = pytest.importorskip("dask.array")
    u, y = _signals(100, 7)
    u[50] = np.nan
    with pytest.raises(ValidationError, match="must be finite"):
        chunked_statistics(da.from_array(u, chunks=30), da.from_array(y, chunks=30), LagWindow(1, 1), chunk_rows=20)


@pytest.mark.parametrize("bad, match", [
    (lambda u, y: ([(u[:10], y[:9])], {}), "equal lengths"),
    (lambda u, y: ([u[:10]], {}), r"\(u_block, y_block\) pairs"),
    (lambda u, y: ([(u[:10].reshape(2, 5), y[:10])], {}), "must be 1-D"),
    (lambda u, y: ([(u[:4], y[:4])], {"edges": "valid"}), "at least 5 samples"),
    (lambda u, y: ([(u, y)], {"edges": "periodic"}), "periodic"),
    (lambda u, y: ([(u, y)], {"chunk_rows": 0}), "chunk_rows must be an integer >= 1"),
])
def test_blocks_that_do_not_fit(bad, match):
    u, y = _signals(30, 8)
    blocks, kw = bad(u, y)
    with pytest.raises(ValidationError, match=match):
        block_statistics(blocks, LagWindow(2, 2), **kw)


def test_arrays_that_do_not_fit():
    u, y = _signals(30, 9)
    w = LagWindow(2, 2)
    with pytest.raises(ValidationError, match="equal lengths"):
        chunked_statistics(u, y[:-1], w)
    with pytest.raises(ValidationError, match="must be 1-D"):
        chunked_statistics(u.reshape(5, 6), y.reshape(5, 6), w)
    with pytest.raises(ValidationError, match="same number of records"):
        chunked_statistics([u, u], [y], w)
    with pytest.raises(TypeError, match="block_statistics"):
        chunked_statistics(iter([u]), iter([y]), w)
    with pytest.raises(TypeError, match="LagWindow"):
        chunked_statistics(u, y, (2, 2))


def test_from_statistics_checks_its_input():
    u, y = _signals(60, 10)
    w = LagWindow(2, 2)
    g, c, yty, n = regression_statistics(u, y, w)
    with pytest.raises(ValidationError, match="shapes"):
        RegressionData.from_statistics(g[:-1, :-1], c, yty, n, w)
    with pytest.raises(ValidationError, match="finite"):
        RegressionData.from_statistics(g, c * np.nan, yty, n, w)
    with pytest.raises(ValidationError, match="n_rows"):
        RegressionData.from_statistics(g, c, yty, 0, w)
    data = RegressionData.from_statistics(g, c, yty, n, w)
    np.testing.assert_allclose(data.R, RegressionData.from_signals(u, y, w, compression="gram").R, atol=1e-12)


def test_from_statistics_adds_jitter_to_a_singular_gram():
    from ffid.util.validation import NumericalWarning

    u = np.zeros(50)
    u[10] = 1.0  # one impulse: Phi^T Phi is the identity, made singular below
    y = np.random.default_rng(11).standard_normal(50)
    w = LagWindow(2, 2)
    g, c, yty, n = regression_statistics(u, y, w)
    g[0, :] = g[:, 0] = 0.0
    with pytest.warns(NumericalWarning, match="jitter"):
        data = RegressionData.from_statistics(g, c, yty, n, w)
    assert data.jitter > 0 and data.compression == "gram"
