"""The report's feedforward panel with its band, and plot_feedforward's band."""

import html

import numpy as np

import ffid
from ffid import TC
from ffid.plotting import plot_feedforward
from ffid.report import fit_report
from tests.common import U, Y


def _band_edges(ax):
    """The y-range of the shaded band at each x (its polygon's vertices)."""
    (poly,) = [c for c in ax.collections if c.get_label().endswith("-sigma band")]
    v = poly.get_paths()[0].vertices
    return v[:, 0], v[:, 1]


def test_plot_feedforward_draws_the_band_of_its_std():
    t = np.arange(-3, 10)
    ff = np.cos(t / 4.0)
    std = np.linspace(0.0, 0.2, t.size)
    ax = plot_feedforward(t, ff, std=std, band=1.5).axes[0]
    x, y = _band_edges(ax)
    for xi, f, s in zip(t, ff, std):
        at = np.isclose(x, xi)
        np.testing.assert_allclose([y[at].min(), y[at].max()], [f - 1.5 * s, f + 1.5 * s], atol=1e-12)
    assert "1.5-sigma band" in [t.get_text() for t in ax.get_legend().get_texts()]
    assert not plot_feedforward(t, ff).axes[0].collections[1:]  # no std: only the pre-actuation span


def test_report_draws_and_describes_the_feedforward_band():
    r = np.sin(np.linspace(0, np.pi, 50)) ** 2
    res = ffid.fit_fir(U, Y, n_ac=2, n_c=3, kernel=TC(), noise_variance=0.0025)
    page = html.unescape(fit_report(res, u=[U], y=[Y], reference=r, band=2.0))
    std = ffid.apply_fir(res, r).std
    assert "The band is -/+2 standard deviations of F(q) r at each sample" in page
    assert f"(posterior; largest std {float(std.max()):.3g})" in page
    ls = html.unescape(fit_report(ffid.fit_fir(U, Y, n_ac=2, n_c=3), u=[U], y=[Y], reference=r))
    assert "(least-squares; largest std" in ls
