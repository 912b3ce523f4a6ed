"""The report's selection section (kernel="auto") and the grid table it uses."""

import numpy as np
import pytest

import ffid
from ffid.report import Section, fit_report, html_page

pytestmark = pytest.mark.filterwarnings("ignore::ffid.estimation.tuning.BoundaryWarning")


def test_grid_has_a_header_row_and_escapes_its_cells():
    page = html_page("t", [Section("s", grid=[["a", "<b>"], ["1", "x & y"]])])
    assert "<tr><th>a</th><th>&lt;b&gt;</th></tr>" in page
    assert "<tr><td>1</td><td>x &amp; y</td></tr>" in page


def test_fit_report_shows_every_candidate_and_a_failed_one_with_its_reason():
    rng = np.random.default_rng(5)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.5, 1.0, 0.3])[1:301] + 0.1 * rng.standard_normal(300)
    res = ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel="auto", candidates=("ls", "ridge-ml", "tc-gcv"),
                       noise_variance="tune")
    page = fit_report(res, u=[u], y=[y], reference=u[:50])
    assert "Kernel selection (cross-validation)" in page
    for name in ("ls", "ridge-ml", "tc-gcv"):
        assert f"<td>{name}</td>" in page
    assert "failed: ValidationError: noise_variance=&#x27;tune&#x27; is for tune=&#x27;ml&#x27;" in page
    plain = fit_report(ffid.fit_fir(u, y, n_ac=2, n_c=3), u=[u], y=[y], reference=u[:50])
    assert "Kernel selection" not in plain
