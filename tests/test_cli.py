"""The installed ``ffid`` console script, run end to end."""

import json
import shutil
import subprocess
import sys

import pytest

from pathlib import Path

# The console script installed beside the running interpreter (the venv's), else on PATH.
_BESIDE = Path(sys.executable).with_name("ffid")
FFID = str(_BESIDE) if _BESIDE.exists() else shutil.which("ffid")


def _run(*args, cwd=None):
    assert FFID is not None, "the ffid console script is not installed: run `make test` (pip install -e '.[test]')"
    return subprocess.run([FFID, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def test_version_is_fast_and_plain():
    import ffid

    proc = _run("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"ffid {ffid.__version__}"


def _numbers(summary):
    """The reproducible part of a study summary (timings excluded)."""
    return {name: {k: v for k, v in row.items() if k != "seconds_per_run"} for name, row in summary.items()}


def test_reproduce_case1_writes_figures_and_tables(tmp_path):
    out = tmp_path / "c1"
    proc = _run("reproduce", "case1", "--runs", "3", "--seed", "2", "--out", str(out), "--quiet", "--quick")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert set(summary["summary"]) == {"LS", "ReLS, paper OBF kernel"}
    for name in ("fig4_impulse.png", "fig5_bode.png", "fit_boxplot.png", "results.md", "results.json", "report.html"):
        assert (out / name).stat().st_size > 0
    assert (out / "fig4_impulse.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    results = json.loads((out / "results.json").read_text())
    assert results["runs"] == 3 and results["seed"] == 2
    assert results["summary"] == summary["summary"]
    assert not list(out.glob(".*.tmp"))
    # the same seed gives the same numbers, with 1 or 2 worker processes
    proc2 = _run("reproduce", "case1", "--runs", "3", "--seed", "2", "--out", str(tmp_path / "again"),
                 "--quiet", "--quick", "--jobs", "2")
    assert _numbers(json.loads(proc2.stdout)["summary"]) == _numbers(summary["summary"])


@pytest.mark.slow
def test_reproduce_case1_with_tuned_kernels(tmp_path):
    from ffid.cases.case1 import CASE1_ESTIMATORS

    proc = _run("reproduce", "case1", "--runs", "2", "--out", str(tmp_path), "--quiet", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert list(json.loads(proc.stdout)["summary"]) == list(CASE1_ESTIMATORS)


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["reproduce", "case9"], "invalid choice: 'case9'"),
        (["reproduce", "case1", "--runs", "0"], "--runs: must be a positive integer; got '0'"),
        (["reproduce", "case1", "--runs", "x"], "--runs: must be a positive integer; got 'x'"),
        (["reproduce", "case1", "--seed", "-1"], "--seed: must be a non-negative integer"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, pattern):
    proc = _run(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert pattern in lines[0]


def test_module_entry_point():
    proc = subprocess.run([sys.executable, "-m", "ffid", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("ffid ")
