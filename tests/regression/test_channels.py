"""Records and regression data of several inputs and outputs (ChannelRecords, ChannelData,
channel_statistics, channel_block)."""

import numpy as np
import pytest

from ffid import LagWindow, ValidationError
from ffid.regression import RegressionData, regressor
from ffid.regression.compression import ChannelData
from ffid.regression.gram import channel_statistics
from ffid.regression.records import ChannelRecords
from ffid.regression.regressor import channel_block

RNG = np.random.default_rng(11)
U2 = [RNG.standard_normal((60, 3)), RNG.standard_normal((45, 3))]
Y2 = [RNG.standard_normal((60, 2)), RNG.standard_normal((45, 2))]


def _stacked(records, window, edges):
    rows = []
    for u, y in records:
        phi = np.hstack([regressor(u[:, j], window, edges=edges) for j in range(u.shape[1])])
        keep = np.arange(u.shape[0]) if edges != "valid" else np.arange(window.n_c, u.shape[0] - window.n_ac)
        rows.append(np.hstack([phi, y[keep]]))
    return np.vstack(rows)


@pytest.mark.parametrize("edges", ["zero", "valid", "periodic"])
@pytest.mark.parametrize("window", [LagWindow(2, 3), LagWindow(0, 4), LagWindow(3, 0), LagWindow(0, 0)], ids=str)
def test_channel_statistics_equal_the_dense_products(edges, window):
    recs = ChannelRecords.from_signals(U2, Y2)
    g, c, yty, n = channel_statistics(recs, window, edges)
    b = _stacked(recs, window, edges)
    m = b.T @ b
    k = 3 * window.n_theta
    scale = np.abs(m).max()
    np.testing.assert_allclose(g, m[:k, :k], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(c, m[:k, k:], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(yty, m[k:, k:], rtol=0, atol=1e-13 * scale)
    assert n == b.shape[0] and np.array_equal(g, g.T)
    np.testing.assert_array_equal(np.vstack([channel_block(u, y, window, edges) for u, y in recs]), b)


@pytest.mark.parametrize("edges", ["zero", "valid", "periodic"])
def test_qr_and_gram_compressions_give_the_same_products(edges):
    w = LagWindow(2, 4)
    recs = ChannelRecords.from_signals(U2, Y2)
    qr = ChannelData.from_records(recs, w, edges=edges, compression="qr")
    gram = ChannelData.from_records(recs, w, edges=edges, compression="gram")
    b = _stacked(recs, w, edges)
    for d in (qr, gram):
        assert d.n_inputs == 3 and d.n_outputs == 2 and d.n_params == 3 * w.n_theta
        np.testing.assert_allclose(d.R.T @ d.R, b.T @ b, rtol=0, atol=1e-12 * np.abs(b.T @ b).max())
        assert np.array_equal(d.R, np.triu(d.R))


def test_output_and_combination_are_the_single_output_regressions():
    w = LagWindow(2, 3)
    recs = ChannelRecords.from_signals(U2, Y2)
    data = ChannelData.from_records(recs, w)
    v = np.array([0.6, -0.8])
    for d, target in ((data.output(1), [y[:, 1] for y in Y2]), (data.combination(v), [y @ v for y in Y2])):
        assert isinstance(d, RegressionData) and d.n_inputs == 3 and d.n_params == 3 * w.n_theta
        b = np.vstack([np.hstack([np.hstack([regressor(u[:, j], w) for j in range(3)]), t[:, None]])
                       for u, t in zip(U2, target)])
        np.testing.assert_allclose(d.R.T @ d.R, b.T @ b, rtol=0, atol=1e-12 * np.abs(b.T @ b).max())
    e = np.vstack(Y2) - _stacked(recs, w, "zero")[:, :-2] @ np.linalg.lstsq(
        _stacked(recs, w, "zero")[:, :-2], np.vstack(Y2), rcond=None)[0]
    np.testing.assert_allclose(data.residual_cross_products, e.T @ e, rtol=1e-10)
    with pytest.raises(IndexError, match="output index must be in 0..1; got 2"):
        data.output(2)


def test_one_dimensional_signals_are_one_channel():
    recs = ChannelRecords.from_signals(RNG.standard_normal(30), RNG.standard_normal((30, 2)))
    assert recs.n_inputs == 1 and recs.n_outputs == 2 and recs.u[0].shape == (30, 1)


@pytest.mark.parametrize("u, y, match", [
    (np.zeros((10, 2)), np.zeros((9, 2)), r"u and y must have equal lengths \(rows\); got 10 and 9"),
    ([np.zeros((10, 2)), np.zeros((10, 3))], [np.zeros((10, 1))] * 2,
     r"every record of u must have the same number of columns \(channels\); got 2, 3"),
    (np.zeros((10, 0)), np.zeros((10, 1)), r"u must have at least one column"),
    (np.zeros((10, 2, 2)), np.zeros((10, 1)), r"u must be 1-D \(N,\) or 2-D \(N, channels\); got an array of shape"),
    (np.array([[0.0, np.nan]] * 5), np.zeros((5, 1)), r"u\[:, 1\] must be finite; got nan at index 0"),
    ([np.zeros((10, 1))], [np.zeros((10, 1))] * 2, "u and y must hold the same number of records; got 1 and 2"),
])
def test_bad_channel_records_are_refused(u, y, match):
    with pytest.raises(ValidationError, match=match):
        ChannelRecords.from_signals(u, y)
