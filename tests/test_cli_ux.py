"""CLI usability (issue 19): progress lines in a log, column spellings, hints, CLI spellings in
errors, exact CSV times, no silent replacement of earlier results, a guide that writes elsewhere."""

import json
import re
import shutil
import subprocess
import sys
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

import ffid
import ffid.util.progress as progress_module
from ffid.cli import _cli_message, build_parser, main
from ffid.signals import sample_times

_BESIDE = Path(sys.executable).with_name("ffid")
FFID = str(_BESIDE) if _BESIDE.exists() else shutil.which("ffid")
ROOT = Path(__file__).resolve().parents[1]
FIT = ["--n-ac", "3", "--n-c", "4"]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """d.csv: columns time, y_meas (the measured output) and r (the reference), 300 samples."""
    d = tmp_path_factory.mktemp("cli_ux")
    rng = np.random.default_rng(19)
    u = rng.standard_normal(300)
    taps = np.array([0.2, -0.5, 1.0, 0.4, -0.1, 0.05, 0.0, 0.02])  # lags -3..4
    y = np.convolve(u, taps)[3:303] + 0.05 * rng.standard_normal(300)
    rows = ["time,y_meas,r"] + [f"{0.05 * i!r},{float(a)!r},{float(b)!r}" for i, (a, b) in enumerate(zip(u, y))]
    (d / "d.csv").write_text("\n".join(rows) + "\n")
    (d / "move.csv").write_text("r\n" + "\n".join(repr(float(v)) for v in np.sin(np.linspace(0, 3, 40)) ** 2) + "\n")
    return d


def _main(args, capsys):
    """Run the CLI in this process: (status, stdout, stderr)."""
    try:
        status = main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        status = exc.code
    out = capsys.readouterr()
    return status, out.out, out.err


# ------------------------------------------------------------------ progress


def _reproduce_with_stderr_to_file(tmp_path, monkeypatch, args):
    log = tmp_path / "stderr.log"
    with open(log, "w") as err:
        monkeypatch.setattr(sys, "stderr", err)
        status = main(args)
    monkeypatch.undo()
    _detach_cli_handlers()
    return status, log.read_text()


def _detach_cli_handlers():
    """The CLI's log handler on the file just closed would fail in later tests: take it off."""
    import logging

    logger = logging.getLogger("ffid")
    for handler in list(logger.handlers):
        if getattr(handler, "_ffid_cli", False):
            logger.removeHandler(handler)


def test_reproduce_writes_progress_lines_to_a_log(tmp_path, monkeypatch, capsys):
    """stderr to a file: lines with counts, the elapsed time and the time left, no carriage returns."""
    monkeypatch.setattr(progress_module, "INTERVAL", 0.0)  # a line at every quarter of the 4 runs
    status, text = _reproduce_with_stderr_to_file(
        tmp_path, monkeypatch, ["reproduce", "case1", "--runs", "4", "--quick", "--out", str(tmp_path / "c1")])
    capsys.readouterr()
    assert status == 0, text
    assert "\r" not in text
    lines = [line for line in text.splitlines() if re.match(r"ffid: case1: \d/4 runs", line)]
    assert [line.split()[2] for line in lines] == ["0/4", "1/4", "2/4", "3/4", "4/4"]
    assert lines[0] == "ffid: case1: 0/4 runs (0 %), 0.0 s elapsed"
    for line in lines[1:4]:
        assert re.search(r"\(\d+ %\), [\d.]+ s elapsed, about [\d.]+ s left$", line), line
    assert re.search(r"4/4 runs \(100 %\), done in [\d.]+ s$", lines[4])


def test_quiet_has_no_progress(tmp_path, monkeypatch, capsys):
    status, text = _reproduce_with_stderr_to_file(
        tmp_path, monkeypatch, ["reproduce", "case1", "--runs", "2", "--quick", "-q", "--out", str(tmp_path / "c")])
    capsys.readouterr()
    assert status == 0 and text == ""


@pytest.mark.slow
def test_reproduce_case1_runs_4_progress_in_a_log_file(tmp_path):
    """The installed command, all estimators, stderr redirected to a file (as in `make demo > log 2>&1`)."""
    log = tmp_path / "log.txt"
    with open(log, "w") as err:
        proc = subprocess.run([FFID, "reproduce", "case1", "--runs", "4", "--out", str(tmp_path / "c1")],
                              stdout=subprocess.DEVNULL, stderr=err, timeout=1800)
    text = log.read_text()
    assert proc.returncode == 0, text
    assert "ffid: case1: 0/4 runs (0 %), 0.0 s elapsed" in text
    assert re.search(r"ffid: case1: 4/4 runs \(100 %\), done in \d", text)
    # the runs' own loops (pole search, structure selection) stay silent inside the study
    assert "pole search:" not in text and "structure selection:" not in text


# ------------------------------------------------------------- column names


def test_measured_output_and_reference_spell_u_and_y(data, monkeypatch, capsys):
    monkeypatch.chdir(data)
    new = _main(["fit", "d.csv", "--measured-output", "y_meas", "--reference", "r", *FIT, "--out", "new.json", "-q"],
                capsys)
    old = _main(["fit", "d.csv", "--u", "y_meas", "--y", "r", *FIT, "--out", "old.json", "-q"], capsys)
    assert new[0] == old[0] == 0
    a, b = ffid.load_model(data / "new.json"), ffid.load_model(data / "old.json")
    np.testing.assert_array_equal(a.result.coef, b.result.coef)
    u, y = ffid.io.read_columns(data / "d.csv", ["y_meas", "r"])
    np.testing.assert_array_equal(a.result.coef, ffid.fit_fir(u, y, n_ac=3, n_c=4).coef)


def test_help_shows_the_descriptive_spellings_first():
    text = build_parser()._subparsers._group_actions[0].choices["fit"].format_help()
    assert "--measured-output COLUMN, --u COLUMN" in text
    assert "--reference COLUMN, --y COLUMN" in text
    assert text.index("--measured-output") < text.index("--u COLUMN")


@pytest.mark.parametrize("columns, message", [
    (["--u", "r", "--y", "r"], "--u 'r' and --y 'r' are the same column of 'd.csv': the model would be the identity"),
    (["--measured-output", "2", "--reference", "r"], "--measured-output '2' and --reference 'r' are the same column"),
    (["--u", "y_meas", "--u", "r", "--y", "r"], None),  # argparse: the last --u wins; then r, r
])
def test_the_same_column_as_input_and_output_is_refused(data, monkeypatch, capsys, columns, message):
    monkeypatch.chdir(data)
    status, _, err = _main(["fit", "d.csv", *columns, *FIT], capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert message is None or message in err
    assert "the model would be the identity" in err


def test_two_spellings_of_one_column_are_refused(data, monkeypatch, capsys):
    monkeypatch.chdir(data)
    status, _, err = _main(["fit", "d.csv", "--u", "y_meas", "--measured-output", "y_meas", "--y", "r", *FIT], capsys)
    assert status == 2
    assert "--u and --measured-output are two spellings of one option; give one" in err
    # the report's old --reference (the feedforward column) meets the new one with a pointer
    status, _, err = _main(["report", "d.csv", "--u", "y_meas", "--y", "r", "--reference", "r", *FIT,
                            "--out", "x.html"], capsys)
    assert status == 2 and "--feedforward-from" in err


# ------------------------------------------------------------------- hints


@pytest.mark.parametrize("argv, hint", [
    (["--poles", "-0.5,0.3"], "a value that starts with '-' must be attached with '=', like --poles=-0.5,0.3"),
    (["--candidates", "-x"], "if the value starts with '-', attach it with '=': --candidates=VALUE"),
])
def test_a_value_starting_with_a_dash_gets_a_hint(data, monkeypatch, capsys, argv, hint):
    monkeypatch.chdir(data)
    status, _, err = _main(["fit", "d.csv", "--u", "y_meas", "--y", "r", *FIT, "--kernel", "obf", *argv], capsys)
    assert status == 2 and "expected one argument" in err and hint in err
    assert len(err.strip().splitlines()) == 1


def test_poles_attached_with_equals_work(data, monkeypatch, capsys):
    monkeypatch.chdir(data)
    status, out, err = _main(["fit", "d.csv", "--u", "y_meas", "--y", "r", *FIT, "--kernel", "obf",
                              "--poles=-0.5,0.3", "--out", "neg.json", "-q"], capsys)
    assert status == 0, err


# ------------------------------------------------------- CLI spellings in errors


@pytest.mark.parametrize("library, cli", [
    ("noise_variance='estimate' needs more regression rows than coefficients (N > n_theta=9); got N=5. Give "
     "noise_variance as a number, or tune it (Python: noise_variance=\"tune\" with tune=\"ml\"; CLI: "
     "--noise-variance tune --tune ml)",
     "--noise-variance estimate needs more regression rows than coefficients (N > n_theta=9); got N=5. Give "
     "--noise-variance as a number, or tune it (--noise-variance tune --tune ml)"),
    ("leave the default noise_variance=\"auto\" (CLI: --noise-variance auto)",
     "leave the default --noise-variance auto"),
    ("noise_variance='periods' needs period= (records of several whole periods); got period=None",
     "--noise-variance periods needs --period (records of several whole periods); got no --period"),
    ("tune='gcv' needs a kernel; got kernel=None", "--tune gcv needs a kernel; got --kernel none"),
    ("kernel='obf-auto' is tuned by marginal likelihood; got tune='cv'",
     "--kernel obf --poles auto is tuned by marginal likelihood; got --tune cv"),
    ("cv_folds must be an integer >= 2; got 1", "--cv-folds must be an integer >= 2; got 1"),
    ("cannot fit d.csv: n_ac must be a non-negative integer", "cannot fit d.csv: --n-ac must be a non-negative integer"),
    ("--kernel obf: scale must be positive", "--kernel obf: --scale must be positive"),
    ("'d.csv': no column 'y'; columns are 'time', 'u'", "'d.csv': no column 'y'; columns are 'time', 'u'"),
])
def test_library_messages_in_cli_spelling(library, cli):
    assert _cli_message(library) == cli


def test_a_library_error_reaches_the_cli_in_its_spelling(data, monkeypatch, capsys):
    """Fewer rows than coefficients: the library's noise_variance='estimate' message, as options."""
    monkeypatch.chdir(data)
    (data / "short.csv").write_text("y_meas,r\n" + "\n".join(f"{i % 3}.0,{i % 5}.0" for i in range(20)) + "\n")
    status, _, err = _main(["fit", "short.csv", "--u", "y_meas", "--y", "r", "--n-ac", "15", "--n-c", "15",
                            "--noise-variance", "estimate"], capsys)
    assert status == 2
    assert "--noise-variance estimate needs more regression rows" in err
    assert "noise_variance" not in err and "Python:" not in err


# ------------------------------------------------------------------ CSV


def test_sample_times_are_the_nearest_doubles_of_the_decimal_products():
    t = np.arange(-400, 400)
    for dt in (0.05, 0.001, 2.5e-4, 0.1, 0.002, 3.0):
        times = sample_times(t, dt)
        exact = np.array([float(Decimal(repr(dt)) * int(k)) for k in t])
        np.testing.assert_array_equal(times, exact)
        np.testing.assert_allclose(times, t * dt, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(sample_times(t, 1 / 3), t * (1 / 3))  # no finite decimal form: as computed
    assert repr(float(sample_times([-199], 0.05)[0])) == "-9.95"
    assert not np.signbit(sample_times([0], 0.05)).any()


def test_apply_writes_times_as_written(data, monkeypatch, capsys):
    monkeypatch.chdir(data)
    assert _main(["fit", "d.csv", "--u", "y_meas", "--y", "r", "--n-ac", "200", "--n-c", "4", "--dt", "0.05",
                  "--kernel", "tc", "--noise-variance", "0.01", "--out", "m.json", "-q"], capsys)[0] == 0
    assert _main(["apply", "m.json", "move.csv", "--out", "ff.csv", "-q"], capsys)[0] == 0
    rows = (data / "ff.csv").read_text().splitlines()
    assert rows[0] == "t,time,ff"
    times = [row.split(",")[1] for row in rows[1:]]
    assert times[:3] == ["-10.0", "-9.95", "-9.9"]
    assert all(len(x.split(".")[-1]) <= 2 for x in times)  # no -9.950000000000001
    ff = np.array([float(row.split(",")[2]) for row in rows[1:]])
    model = ffid.load_model(data / "m.json")
    np.testing.assert_array_equal(ff, ffid.apply_fir(model.result, ffid.io.read_column(data / "move.csv")).values)


# --------------------------------------------------------------- reproduce


def test_reproduce_refuses_earlier_results_unless_forced(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = ["reproduce", "case1", "--runs", "1", "--quick", "--out", "res", "-q"]
    assert _main(args, capsys)[0] == 0
    before = (tmp_path / "res" / "results.json").read_text()
    (tmp_path / "res" / "notes.txt").write_text("mine")
    status, _, err = _main([*args[:-3], "--seed", "5", "--out", "res", "-q"], capsys)
    assert status == 2
    assert err.strip() == ("ffid: error: --out: 'res' holds the results of an earlier run (fig4_impulse.png, "
                           "fig5_bode.png, fit_boxplot.png, ...); give --force to replace them, or another --out "
                           "folder")
    assert (tmp_path / "res" / "results.json").read_text() == before
    status, _, err = _main([*args[:-3], "--seed", "5", "--out", "res", "--force", "-q"], capsys)
    assert status == 0, err
    assert json.loads((tmp_path / "res" / "results.json").read_text())["seed"] == 5
    assert (tmp_path / "res" / "notes.txt").read_text() == "mine"  # other files are left alone


def test_reproduce_into_a_folder_of_other_files(tmp_path, monkeypatch, capsys):
    """A non-empty folder without earlier results is fine (nothing in it is replaced)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "readme.txt").write_text("x")
    assert _main(["reproduce", "case1", "--runs", "1", "--quick", "--out", "out", "-q"], capsys)[0] == 0
    assert (tmp_path / "out" / "results.md").exists()


# ------------------------------------------------------------------- docs


def test_getting_started_works_in_a_fresh_folder():
    """Every command block after the install writes below a folder made for the guide, not the repository."""
    text = (ROOT / "docs" / "getting-started.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    install, first, *rest = blocks
    assert "make venv" in install
    assert first.splitlines()[0] == "mkdir -p ~/ffid-work && cd ~/ffid-work"  # outside the repository
    assert all("cd " not in b for b in rest)  # and stays there
    assert text.index("--measured-output") < text.index("`--u`")  # the descriptive spelling first


# --------------------------------------------------------- results.md text


def test_kernel_text_reads_as_a_reader_writes_it():
    from ffid.cases import CASE1_KERNEL_POLES
    from ffid.kernels import DC, OBF, TC, Ridge, TwoSided, kernel_text

    assert kernel_text(None) == "none (least squares)"
    assert kernel_text(OBF(CASE1_KERNEL_POLES)) == (
        "OBF(causal poles 0.895 ± 0.285j (x2); anti-causal poles 1.054 ± 0.153j (x2); scale 1; poles fixed)")
    assert kernel_text(OBF([0.5, 2.0], n_inf=3, scale=0.25, poles_bounds=None)) == (
        "OBF(causal poles 0.5; anti-causal poles 2; n_inf 3; scale 0.25)")
    assert kernel_text(TwoSided(causal=TC(scale=4.853746e-05, decay=0.9657), anticausal=TC(scale=0.79, decay=0.76))) == (
        "TwoSided(causal: TC(scale 4.854e-05; decay 0.9657); anti-causal: TC(scale 0.79; decay 0.76))")
    assert kernel_text(TC(scale=2.0, decay=0.5, scale_bounds=(0.1, 10))) == "TC(scale 2; decay 0.5; scale in [0.1, 10])"
    assert kernel_text(DC(scale=1.0, decay=0.9, corr=-0.5) + Ridge(scale=0.1)) == (
        "DC(scale 1; decay 0.9; corr -0.5) + Ridge(scale 0.1)")
    for text in (kernel_text(OBF(CASE1_KERNEL_POLES)), kernel_text(TC())):
        assert "{" not in text and "'fixed'" not in text and "[[" not in text


def test_case_markdown_names_the_bound_and_the_kernel():
    """The Case I text says which hyperparameter sat on which bound; Case II prints kernels as text."""
    import dataclasses

    from ffid.cases.case1 import Case1Setup, Case1Study, bound_descriptions, case1_markdown
    from ffid.estimation import estimate
    from ffid.kernels import OBF, TC
    from ffid.regression import RegressionData

    rng = np.random.default_rng(3)
    u = rng.standard_normal(200)
    data = RegressionData.from_signals(u, np.convolve(u, [1.0, 0.5, 0.25])[:200], ffid.regression.LagWindow(2, 6))
    tuned = estimate(data, kernel=TC(), tune="ml", noise_variance=0.01)
    fake = dataclasses.replace(tuned, tuning=dataclasses.replace(tuned.tuning, at_bounds=("decay",)))
    lo, hi = {h.name: h for h in tuned.kernel.hyperparameters}["decay"].bounds
    closer = "upper" if abs(tuned.kernel.decay - hi) <= abs(tuned.kernel.decay - lo) else "lower"
    assert bound_descriptions(fake) == (f"decay at its {closer} bound {hi if closer == 'upper' else lo:g}",)
    obf = dataclasses.replace(fake, kernel=OBF([0.999, 0.3, 1 / 0.5], poles_bounds=None),
                              tuning=dataclasses.replace(tuned.tuning, at_bounds=("poles[0].radius (causal)",
                                                                                  "poles[2].radius (anticausal)")))
    assert bound_descriptions(obf) == (
        "causal pole radius |xi| at its upper bound 0.999, next to the unit circle",
        "anti-causal pole radius |xi| at its lower bound 0")
    assert bound_descriptions(tuned if not tuned.tuning.at_bounds else dataclasses.replace(
        tuned, tuning=dataclasses.replace(tuned.tuning, at_bounds=()))) == ()

    hits = bound_descriptions(obf)
    study = Case1Study(setup=Case1Setup(), seed=0, theta0=np.zeros(3),
                       sq_error={"on a bound": np.ones(2), "LS": np.ones(2)},
                       fit={"on a bound": np.ones(2), "LS": np.ones(2)}, examples={"on a bound": [], "LS": []},
                       at_bounds={"on a bound": 2, "LS": 0},
                       bounds_hit={"on a bound": {hits[0]: 2, hits[1]: 2}, "LS": {}})
    text = case1_markdown(study)
    assert ("- on a bound: 2 of 2 runs: causal pole radius |xi| at its upper bound 0.999, next to the unit circle "
            "(2 runs); anti-causal pole radius |xi| at its lower bound 0 (2 runs).") in text
    assert "BoundaryWarning" in text and "LS: " not in text
