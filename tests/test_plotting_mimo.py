"""The grids of a MIMO model (ffid.plotting.plot_impulse_grid, plot_bode_grid): what is drawn is the data."""

from __future__ import annotations

import numpy as np
import pytest

import ffid
from ffid.plotting import plot_bode_grid, plot_impulse_grid
from ffid.util.validation import ValidationError


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(18)
    u = rng.standard_normal((200, 2))
    y = np.stack([u[:, 0] + 0.5 * np.roll(u[:, 1], 1), np.roll(u[:, 0], -1), u[:, 1]], axis=1)
    y = y + 0.05 * rng.standard_normal(y.shape)
    return ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=ffid.TC(scale=1.0, decay=0.5), noise_variance=0.0025)


def _band_limits(collection):
    y = np.concatenate([p.vertices[:, 1] for p in collection.get_paths()])
    return y.min(), y.max()


@pytest.mark.parametrize("dt", [None, 0.01])
def test_impulse_grid_draws_every_entry_with_its_band(model, dt):
    fig = plot_impulse_grid(model, dt=dt, band=3.0, inputs=["a", "b"], outputs=["c", "d", "e"])
    axes = np.array(fig.axes).reshape(3, 2)
    x = model.lags * (1.0 if dt is None else dt)
    for i in range(3):
        for j in range(2):
            ax = axes[i, j]
            line = ax.get_lines()[0]
            np.testing.assert_array_equal(line.get_xdata(), x)
            np.testing.assert_array_equal(line.get_ydata(), model.coef[i, j])
            low, high = _band_limits(ax.collections[0])
            assert low == pytest.approx(np.min(model.coef[i, j] - 3.0 * model.std[i, j]))
            assert high == pytest.approx(np.max(model.coef[i, j] + 3.0 * model.std[i, j]))
            assert ax.get_title() == f"{'ab'[j]} -> {'cde'[i]}"
    assert axes[2, 0].get_xlabel() == ("lag k" if dt is None else "time [s]")


def test_impulse_grid_without_std_has_no_band(model):
    class Saved:  # a model read from a file without its covariance
        lags, coef, std = model.lags, model.coef, None

    fig = plot_impulse_grid(Saved())
    assert all(not ax.collections for ax in fig.axes)


def test_bode_grid_is_the_magnitude_of_each_entry(model):
    w = np.linspace(0.01, np.pi, 50)
    fig = plot_bode_grid(model, w, dt=0.001)
    h = model.frequency_response(w)
    axes = np.array(fig.axes).reshape(3, 2)
    for i in range(3):
        for j in range(2):
            line = axes[i, j].get_lines()[0]
            np.testing.assert_allclose(line.get_xdata(), w / (2 * np.pi * 0.001))
            np.testing.assert_allclose(line.get_ydata(), 20 * np.log10(np.abs(h[:, i, j])), rtol=1e-10)
            assert axes[i, j].collections  # the band: the covariance is known


@pytest.mark.parametrize("call, message", [
    (lambda m: plot_impulse_grid(m, std=np.ones(3)), r"std must have the shape of result.coef"),
    (lambda m: plot_impulse_grid(m, truth=np.ones((1, 1, 6))), r"truth must have the shape of result.coef"),
    (lambda m: plot_impulse_grid(m, inputs=["a"]), r"inputs and outputs must name the 2 inputs and 3 outputs"),
    (lambda m: plot_bode_grid(ffid.fit_fir(np.arange(40.0), np.arange(40.0), n_ac=0, n_c=1), np.ones(3)),
     r"result.coef must have shape \(p, m, n_theta\)"),
])
def test_bad_arguments_are_refused(model, call, message):
    with pytest.raises(ValidationError, match=message):
        call(model)
