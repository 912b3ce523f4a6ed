"""`ffid fit/report --validate FILE`: the model scored on another data file, and the window check."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import ffid
from ffid import TC

TAPS = np.array([0.3, 1.0, 0.5, -0.2, 0.1])  # lags -1..3
FIT = ["--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "3"]
PNG = b"\x89PNG\r\n\x1a\n"


def _main(args):
    from ffid.cli import main

    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        return exc.code


def _record(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    return u, np.convolve(u, TAPS)[1: n + 1] + 0.05 * rng.standard_normal(n)


def _csv(path, u, y):
    path.write_text("u,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(u.tolist(), y.tolist())))


@pytest.fixture
def work(tmp_path, monkeypatch):
    recs = {"est": _record(1, 300), "val": _record(2, 200), "val2": _record(3, 150)}
    for name, (u, y) in recs.items():
        _csv(tmp_path / f"{name}.csv", u, y)
    monkeypatch.chdir(tmp_path)
    return tmp_path, recs


def test_fit_validate_prints_the_scores_of_the_model_on_the_other_files(work, capsys):
    d, recs = work
    args = ["fit", "est.csv", *FIT, "--kernel", "tc", "--noise-variance", "0.0025", "--validate", "val.csv",
            "--validate", "val2.csv", "--out", "m.json", "--validate-plot", "v.png"]
    assert _main(args) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    res = ffid.fit_fir(*recs["est"], n_ac=1, n_c=3, kernel=TC(), noise_variance=0.0025)
    score = res.score([recs["val"][0], recs["val2"][0]], [recs["val"][1], recs["val2"][1]])
    v = out["validation"]
    assert v["files"] == ["val.csv", "val2.csv"] and v["n_rows"] == 350 and v["n_records"] == 2
    assert v["fit_percent"] == pytest.approx(score.fit_percent, rel=1e-9)
    assert v["r2"] == pytest.approx(score.r2, rel=1e-9) and v["rmse"] == pytest.approx(score.rmse, rel=1e-9)
    assert out["window_check"] == res.window_check().to_dict()
    ra = res.residual_analysis([recs["val"][0], recs["val2"][0]], [recs["val"][1], recs["val2"][1]])
    assert out["residuals"]["data"] == "validation data"
    assert out["residuals"]["ljung_box_p"] == pytest.approx(ra.ljung_box_p, rel=1e-9, abs=1e-300)
    assert out["residuals"]["white"] == ra.white and out["residuals"]["independent"] == ra.independent
    assert "autocorrelation" not in out["residuals"]
    assert "ffid: residuals (validation data): whiteness: Ljung-Box Q = " in captured.err
    assert f"ffid: validation on val.csv, val2.csv: fit {score.fit_percent:.2f} %" in captured.err
    assert "ffid: window " in captured.err
    assert (d / "v.png").read_bytes()[:8] == PNG
    # without --validate: no validation, the window check still there
    assert _main(["fit", "est.csv", *FIT, "--out", "n.json", "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["validation"] is None and set(out["window_check"]) >= {"ok", "suggested_n_ac", "suggested_n_c"}
    alone = ffid.fit_fir(*recs["est"], n_ac=1, n_c=3).residual_analysis(*recs["est"])
    assert out["residuals"]["data"] == "estimation data"
    assert out["residuals"]["ljung_box"] == pytest.approx(alone.ljung_box, rel=1e-9)


@pytest.mark.parametrize("extra, message", [
    (["--validate", "missing.csv"], "missing.csv"),
    (["--validate-plot", "v.png"], "--validate-plot needs --validate FILE"),
    (["--validate", "val.csv", "--validate-plot", "v.txt"], "--validate-plot: unsupported file type"),
    (["--validate", "val.csv", "--out", "val.csv"], "--out: output 'val.csv' is also an input file"),
    (["--validate", "short.csv", "--edges", "valid"], "short.csv"),
])
def test_fit_validate_bad_input_is_one_line(work, capsys, extra, message):
    d, _ = work
    _csv(d / "short.csv", np.ones(3), np.ones(3))
    assert _main(["fit", "est.csv", *FIT, *extra]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert lines[-1].startswith("ffid: error: ") and message in lines[-1], captured.err
    assert (d / "val.csv").read_text().startswith("u,y\n")  # never overwritten


def test_report_validate_adds_the_validation_section(work, capsys):
    d, _ = work
    assert _main(["report", "est.csv", *FIT, "--validate", "val.csv", "--out", "r.html", "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    page = (d / "r.html").read_text()
    assert "<h2>Validation</h2>" in page and "<h2>Residual analysis</h2>" in page
    assert "the validation data (val.csv)" in page
    assert out["validation"]["files"] == ["val.csv"] and out["figures"] == page.count("<img ")


def test_residual_analysis_that_cannot_be_done_is_reported_not_fatal(tmp_path, monkeypatch, capsys):
    """A constant u has no correlations: the fit and the report stand, the summary says why."""
    n = 60
    _csv(tmp_path / "c.csv", np.full(n, 2.0), 3.0 + 0.01 * np.sin(np.arange(n)))
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # as for the console script (the CLI logs the rank warning)
        assert _main(["fit", "c.csv", *FIT, "--edges", "valid", "--noise-variance", "0.01", "--out", "m.json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["residuals"] == {"data": "estimation data",
                                "skipped": "u must not be constant on these records: its correlations are undefined"}
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert _main(["report", "c.csv", *FIT, "--edges", "valid", "--noise-variance", "0.01", "--out", "r.html"]) == 0
    assert "no analysis (u must not be constant" in (tmp_path / "r.html").read_text()
