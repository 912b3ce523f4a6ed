"""`ffid report`: one self-contained HTML page, checked as text and in headless Chromium."""

import base64
import html
import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from ffid.report import Section, anticausal_share, frequency_response_band, html_page

_BESIDE = Path(sys.executable).with_name("ffid")
FFID = str(_BESIDE) if _BESIDE.exists() else shutil.which("ffid")
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
PNG = b"\x89PNG\r\n\x1a\n"
IMG = re.compile(r'<img\b[^>]*\bsrc="data:image/png;base64,([A-Za-z0-9+/=]+)"')


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG and data[12:16] == b"IHDR", "not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    rng = np.random.default_rng(5)
    taps = np.array([0.3, 0.8, 1.0, 0.4, -0.1])  # lags -2..2
    for name in ("a", "b"):
        u = rng.standard_normal(250)
        y = np.convolve(u, taps)[2:252] + 0.05 * rng.standard_normal(250)
        lines = ["u,y,r"] + [f"{float(a)!r},{float(b)!r},{float(np.sin(i / 20.0))!r}"
                             for i, (a, b) in enumerate(zip(u, y))]
        (d / f"{name}.csv").write_text("\n".join(lines) + "\n")
    assert FFID is not None, "the ffid console script is not installed: run `make test`"
    proc = subprocess.run(
        [FFID, "report", "a.csv", "b.csv", "--u", "u", "--y", "y", "--n-ac", "10", "--n-c", "10",
         "--kernel", "obf", "--poles", "0.5, 2.0", "--n-inf", "3", "--dt", "0.002", "--feedforward-from", "r",
         "--out", "report.html"],
        capture_output=True, text=True, cwd=d, timeout=600,
    )
    return d, proc


def test_report_is_one_self_contained_page(report):
    d, proc = report
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["out"] == "report.html" and out["figures"] == 7
    page = (d / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    for external in ("<script", "<link", 'src="http', "url(", "<iframe"):
        assert external not in page
    images = IMG.findall(page)
    assert len(images) == 7 == page.count("<img ")
    for b64 in images:
        w, h = _png_size(base64.b64decode(b64))
        assert w >= 400 and h >= 200
    for heading in ("Data", "Fitted model", "Uncertainty", "Residual analysis", "Frequency response",
                    "Feedforward on the reference"):
        assert f"<h2>{heading}</h2>" in page
    assert "<h2>Validation</h2>" not in page and "window check" in page
    assert out["validation"] is None and out["window_check"]["ok"] in (True, False)
    assert "a.csv" in page and "b.csv" in page and "anti-causal share" in page
    assert "ellipse of the posterior of F(e^(iw))" in html.unescape(page)  # the frequency-response band
    assert "column 'r' of a.csv (chosen with --feedforward-from)" in html.unescape(page)
    assert not list(d.glob(".*.tmp"))


def test_report_says_which_column_the_feedforward_panel_uses_by_default(report):
    d, _ = report
    proc = subprocess.run([FFID, "report", "a.csv", "--u", "u", "--y", "y", "--n-ac", "3", "--n-c", "3",
                           "--out", "default.html"], capture_output=True, text=True, cwd=d, timeout=600)
    assert proc.returncode == 0, proc.stderr
    page = html.unescape((d / "default.html").read_text())
    assert "column 'y' of a.csv (the --reference (--y) column: for an inverse model the reference r" in page
    assert "choose another column with --feedforward-from" in page


def _chromium(args, tmp):
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
         f"--user-data-dir={tmp}", *args],
        capture_output=True, text=True, timeout=120,
    )


def test_report_renders_in_headless_chromium_with_its_figures(report, tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); the browser check is skipped")
    d, proc = report
    assert proc.returncode == 0, proc.stderr
    url = (d / "report.html").resolve().as_uri()
    shot = tmp_path / "shot.png"
    with ThreadPoolExecutor(2) as pool:
        shoot = pool.submit(_chromium, [f"--screenshot={shot}", "--window-size=1200,2000", url], tmp_path / "p1")
        dump = pool.submit(_chromium, ["--dump-dom", url], tmp_path / "p2")
        shoot, dump = shoot.result(), dump.result()
    assert shoot.returncode == 0 and shot.exists(), shoot.stderr[-2000:]
    assert dump.returncode == 0, dump.stderr[-2000:]
    # the DOM the browser built holds the seven figures, each a valid PNG
    images = IMG.findall(dump.stdout)
    assert len(images) == 7
    assert all(_png_size(base64.b64decode(b)) for b in images)
    # the screenshot is not blank and shows the figures' blue curves and bands
    from matplotlib.image import imread

    pixels = imread(shot)[..., :3]
    assert pixels.shape[:2] == (2000, 1200)
    not_white = np.any(pixels < 0.95, axis=-1).mean()
    blue = np.all(np.abs(pixels - np.array([31, 119, 180]) / 255) < 0.08, axis=-1).sum()
    assert not_white > 0.05, f"screenshot looks blank ({not_white:.1%} non-white pixels)"
    assert blue > 500, f"no figure curves in the screenshot ({blue} blue pixels)"


def test_report_with_validation_data_scores_the_model_and_analyses_its_residuals_there():
    import html as html_mod

    from ffid import fit_fir
    from ffid.report import fit_report

    rng = np.random.default_rng(6)
    taps = np.array([0.3, 0.8, 1.0, 0.4, -0.1])  # lags -2..2
    u, uv = rng.standard_normal(300), rng.standard_normal(200)
    y = np.convolve(u, taps)[2:302] + 0.05 * rng.standard_normal(300)
    yv = np.convolve(uv, taps)[2:202] + 0.05 * rng.standard_normal(200)
    res = fit_fir(u, y, n_ac=4, n_c=4)
    page = fit_report(res, u=[u], y=[y], reference=y, validation=([uv], [yv], ["val.csv"]), max_lag=10)
    assert len(IMG.findall(page)) == 8  # least squares has its covariance: a standard-deviation figure too
    headings = re.findall(r"<h2>(.*?)</h2>", page)
    assert headings.index("Validation") + 1 == headings.index("Residual analysis")
    rows = dict(re.findall(r"<tr><td>(.*?)</td><td>(.*?)</td></tr>", page))
    score = res.score(uv, yv)
    assert rows["fit"].startswith(f"{score.fit_percent:.2f} %") and rows["R^2"] == f"{score.r2:.4f}"
    ra = res.residual_analysis(uv, yv, max_lag=10)  # on the validation data
    assert f"p = {ra.ljung_box_p:.3g}" in rows["whiteness (Ljung-Box)"]
    assert html_mod.unescape(rows["window check"]) == str(res.window_check())
    assert "the validation data (val.csv)" in page


def test_html_page_escapes_text_and_embeds_figures():
    page = html_page("a <b> & c", [Section("<script>x</script>", paragraphs=["1 < 2"], table=[("k", "<v>")],
                                           figures=[("cap", PNG + b"rest")])])
    assert "<script>" not in page and "&lt;script&gt;" in page and "1 &lt; 2" in page
    assert IMG.findall(page) == [base64.b64encode(PNG + b"rest").decode()]


def test_band_and_share_helpers():
    lags = np.arange(-2, 3)
    coef = np.array([0.0, 1.0, 2.0, 0.0, 0.0])
    assert anticausal_share(lags, coef) == pytest.approx(0.2)
    assert anticausal_share(lags, np.zeros(5)) is None
    # delta-method band against a direct finite-difference propagation
    rng = np.random.default_rng(3)
    a = rng.standard_normal((5, 5))
    cov = a @ a.T * 1e-4
    w = np.array([0.3, 1.1])
    h, mag_std, phase_std = frequency_response_band(lags, coef, cov, w)
    eps = 1e-7
    jac_mag = np.empty((2, 5))
    for j in range(5):
        step = np.zeros(5)
        step[j] = eps
        hp, _, _ = frequency_response_band(lags, coef + step, None, w)
        hm, _, _ = frequency_response_band(lags, coef - step, None, w)
        jac_mag[:, j] = (np.abs(hp) - np.abs(hm)) / (2 * eps)
    assert mag_std == pytest.approx(np.sqrt(np.einsum("ij,jk,ik->i", jac_mag, cov, jac_mag)), rel=1e-6)
    assert frequency_response_band(lags, coef, None, w)[1] is None


def test_reproduce_case1_report_embeds_the_written_figures(tmp_path):
    from ffid.cases.case1 import Case1Setup, Case1Study
    from ffid.cli import _case1_report

    study = Case1Study(setup=Case1Setup(), seed=3, theta0=np.zeros(401),
                       sq_error={"LS": np.array([2.0]), "ReLS, paper OBF kernel": np.array([0.5])},
                       fit={"LS": np.array([40.0]), "ReLS, paper OBF kernel": np.array([80.0])},
                       examples={"LS": [], "ReLS, paper OBF kernel": []})
    written = []
    for name in ("fig4_impulse.png", "fig5_bode.png", "results.md"):
        (tmp_path / name).write_bytes(PNG + name.encode())
        written.append(tmp_path / name)
    page = _case1_report(study, tmp_path, written).read_text()
    assert [base64.b64decode(b) for b in IMG.findall(page)] == [PNG + b"fig4_impulse.png", PNG + b"fig5_bode.png"]
    assert "Case I" in page and "ReLS, paper OBF kernel" in page
