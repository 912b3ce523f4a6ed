"""`ffid fit --kernel auto` and `ffid report --kernel auto`: the prior chosen by cross-validation."""

import json

import numpy as np
import pytest

from ffid.cli import main
from ffid.io.modelfile import load_model

pytestmark = pytest.mark.filterwarnings("ignore::ffid.estimation.tuning.BoundaryWarning")

CANDIDATES = "ls,ridge-ml,tc-gcv"


@pytest.fixture()
def work(tmp_path, monkeypatch):
    rng = np.random.default_rng(41)
    u = rng.standard_normal(400)
    y = np.convolve(u, [0.3, 1.0, 0.5, 0.2])[1:401] + 0.1 * rng.standard_normal(400)
    np.savetxt(tmp_path / "d.csv", np.column_stack([u, y]), delimiter=",", header="u,y", comments="")
    monkeypatch.chdir(tmp_path)
    return tmp_path


FIT = ["fit", "d.csv", "--u", "u", "--y", "y", "--n-ac", "3", "--n-c", "5", "--kernel", "auto"]


def test_fit_auto_logs_the_table_and_saves_it(work, capsys):
    assert main([*FIT, "--candidates", CANDIDATES, "--cv-folds", "4", "--out", "m.json"]) == 0
    captured = capsys.readouterr()
    assert "kernel chosen by 4-fold cross-validation" in captured.err
    for name in CANDIDATES.split(","):
        assert name in captured.err
    summary = json.loads(captured.out)["summary"]["selection"]
    assert [c["name"] for c in summary["candidates"]] == CANDIDATES.split(",")
    m = load_model("m.json")
    assert m.selection["chosen"] == summary["chosen"] and m.selection["n_folds"] == 4


def test_fit_auto_to_stdout_holds_the_selection(work, capsys):
    assert main(["-q", *FIT, "--candidates", "ls,ridge-ml"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["selection"]["chosen"] in ("ls", "ridge-ml")


def test_report_auto_has_the_selection_table(work, capsys):
    assert main(["-q", "report", *FIT[1:], "--candidates", "ls,ridge-ml", "--out", "r.html"]) == 0
    page = (work / "r.html").read_text()
    assert "Kernel selection (cross-validation)" in page and "<th>CV MSE</th>" in page
    assert "<td>ridge-ml</td>" in page


@pytest.mark.parametrize("extra, pattern", [
    (["--tune", "ml"], "--kernel auto tunes each candidate by its own criterion"),
    (["--candidates", "ls,tc"], "candidates must be names from"),
    (["--scale", "2"], "--scale applies to --kernel obf/tc/dc/ss; got --kernel auto"),
    (["--pole-route", "frf"], "--pole-route applies to --kernel obf --poles auto"),
])
def test_bad_auto_options_exit_2_naming_them(work, capsys, extra, pattern):
    assert main([*FIT, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and pattern in err[0], err


def test_candidates_and_folds_need_kernel_auto(work, capsys):
    args = [a for a in FIT if a not in ("--kernel", "auto")]
    assert main([*args, "--cv-folds", "3"]) == 2
    assert "--cv-folds applies to --tune cv or --kernel auto" in capsys.readouterr().err
    assert main([*args, "--kernel", "tc", "--candidates", "ls"]) == 2
    assert "--candidates applies to --kernel auto" in capsys.readouterr().err
