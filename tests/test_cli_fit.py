"""`ffid fit`, `ffid apply` and `ffid show`, run through the installed console script.

Each subprocess costs about as much as importing ffid (numpy, scipy), so the
runs of a test are started together (`_run_many`) and checked afterwards.
"""

import ast
import json
import shutil
import subprocess
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import scipy.io

import ffid
from ffid.feedforward import apply_fir
from ffid.kernels import DC, OBF, TC
from ffid.io.modelfile import load_model
from ffid.estimation.tuning import BoundaryWarning

_BESIDE = Path(sys.executable).with_name("ffid")
FFID = str(_BESIDE) if _BESIDE.exists() else shutil.which("ffid")

POLES_TEXT = "0.6+0.3j, 0.6-0.3j,1.5"
POLES = (0.6 + 0.3j, 0.6 - 0.3j, 1.5)
N_AC, N_C = 12, 15
PNG = b"\x89PNG\r\n\x1a\n"


def _run_many(commands, cwd):
    """Run several ffid command lines at once; returns their CompletedProcess in order."""
    assert FFID is not None, "the ffid console script is not installed: run `make test` (pip install -e '.[test]')"

    def one(args):
        return subprocess.run([FFID, *args], capture_output=True, text=True, cwd=cwd, timeout=600)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return list(pool.map(one, commands))


def _record(rng, n):
    """A non-causal system on lags -3..4 driven by white noise, with a little output noise."""
    taps = np.array([0.15, -0.4, 0.9, 1.0, 0.5, -0.2, 0.1, 0.05])  # lags -3..4
    u = rng.standard_normal(n)
    y = np.convolve(u, taps)[3 : 3 + n] + 0.05 * rng.standard_normal(n)
    return u, y


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_fit")
    rng = np.random.default_rng(2024)
    rec = {name: _record(rng, n) for name, n in (("csv", 300), ("npz", 260), ("mat", 280))}
    u, y = rec["csv"]
    lines = ["time,u,y"] + [f"{0.01 * i!r},{float(a)!r},{float(b)!r}" for i, (a, b) in enumerate(zip(u, y))]
    (d / "d.csv").write_text("\n".join(lines) + "\n")
    np.savez(d / "d.npz", u=rec["npz"][0], y=rec["npz"][1])
    scipy.io.savemat(d / "d.mat", {"u": rec["mat"][0][:, None], "y": rec["mat"][1][None, :]})
    ref = np.sin(np.linspace(0, np.pi, 120)) ** 2
    (d / "ref.csv").write_text("r\n" + "\n".join(repr(float(v)) for v in ref) + "\n")
    (d / "poles.txt").write_text("# kernel poles\n0.6+0.3j, 0.6-0.3j   # a causal pair\n1.5\n")
    common = ["--u", "u", "--y", "y", "--n-ac", str(N_AC), "--n-c", str(N_C)]
    commands = {
        "csv": ["fit", "d.csv", *common, "--kernel", "obf", "--poles", POLES_TEXT, "--n-inf", "4",
                "--dt", "0.01", "--save-cov", "--out", "a.json", "--plot", "a.png"],
        "npz": ["fit", "d.npz", *common, "--kernel", "tc", "--scale", "0.5", "--decay", "0.8",
                "--noise-variance", "0.01", "--edges", "valid", "--out", "b.json"],
        "multi": ["fit", "d.mat", "d.csv", *common, "--kernel", "dc", "--corr", "0.3"],
        "mat": ["fit", "d.mat", *common, "--out", "c.json"],
        "tuned": ["fit", "d.npz", *common, "--kernel", "obf", "--poles", "@poles.txt", "--tune", "ml",
                  "--out", "e.json", "-q"],
        "auto": ["fit", "d.npz", *common, "--kernel", "obf", "--poles", "auto", "--pole-route", "frf",
                 "--out", "f.json"],
    }
    procs = dict(zip(commands, _run_many(list(commands.values()), d)))
    return d, rec, ref, procs


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_fit_on_csv_npz_mat_and_several_files_equals_fit_fir(work):
    d, rec, _, procs = work
    for name, proc in procs.items():
        assert proc.returncode == 0, (name, proc.stderr)
    expected = {
        "a.json": ffid.fit_fir(*rec["csv"], n_ac=N_AC, n_c=N_C, kernel=OBF(POLES, n_inf=4)),
        "b.json": ffid.fit_fir(*rec["npz"], n_ac=N_AC, n_c=N_C, kernel=TC(scale=0.5, decay=0.8),
                               noise_variance=0.01, edges="valid"),
        "c.json": ffid.fit_fir(*rec["mat"], n_ac=N_AC, n_c=N_C),
        "e.json": ffid.fit_fir(*rec["npz"], n_ac=N_AC, n_c=N_C, kernel=OBF(POLES), tune="ml", rng=0),
    }
    with warnings.catch_warnings():  # the CLI prints it to stderr; here only the numbers matter
        warnings.simplefilter("ignore", BoundaryWarning)
        expected["f.json"] = ffid.fit_fir(*rec["npz"], n_ac=N_AC, n_c=N_C, kernel="obf-auto", pole_route="frf", rng=0)
    for fname, res in expected.items():
        doc = json.loads((d / fname).read_text())
        _close(doc["coef"], res.coef)
        assert doc["lags"] == res.lags.tolist()
        assert doc["n_samples"] == res.n_samples and doc["edges"] == res.edges
        if res.kernel is None:
            assert doc["kernel"] is None and doc["band_method"] == "least-squares"
            _close(doc["std"], res.std)
        else:
            _close(doc["std"], res.std)
            _close(doc["log_marginal_likelihood"], res.log_marginal_likelihood)
    # model file fields
    a = json.loads((d / "a.json").read_text())
    assert a["format"] == "ffid-model" and a["version"] == 1 and a["ffid_version"] == ffid.__version__
    assert a["dt"] == 0.01 and a["command"].startswith("ffid fit d.csv --u u --y y")
    assert a["kernel"]["name"] == "OBF" and a["kernel"]["n_inf"] == 4
    assert a["kernel"]["poles"] == [[0.6, 0.3], [0.6, -0.3], [1.5, 0.0]]
    _close(a["cov"], expected["a.json"].cov)
    assert json.loads((d / "b.json").read_text())["cov"] is None  # covariance only on request
    assert json.loads((d / "e.json").read_text())["tuning"]["method"] == "ml"
    found = json.loads((d / "f.json").read_text())["tuning"]["pole_search"]
    search = expected["f.json"].pole_search
    assert found["route"] == "frf" and found["order"] == list(search.best.order)
    assert len(found["candidates"]) == len(search.candidates)
    assert "found OBF poles from the data: frf route" in procs["auto"].stderr
    assert (d / "a.png").read_bytes()[:8] == PNG
    # stdout: a summary with --out; the model document itself without
    summary = json.loads(procs["csv"].stdout)
    assert summary["model"] == "a.json" and summary["summary"]["n_theta"] == N_AC + N_C + 1
    assert "ffid: wrote a.json" in procs["csv"].stderr
    multi = json.loads(procs["multi"].stdout)
    res = ffid.fit_fir([rec["mat"][0], rec["csv"][0]], [rec["mat"][1], rec["csv"][1]],
                       n_ac=N_AC, n_c=N_C, kernel=DC(corr=0.3))
    _close(multi["coef"], res.coef)
    assert multi["n_records"] == 2 and multi["n_samples"] == 580
    assert procs["tuned"].stderr == ""  # -q: no log lines
    assert not list(d.glob(".*.tmp"))


def test_model_file_round_trips_exactly(work):
    d = work[0]
    for fname in ("a.json", "b.json", "c.json", "e.json", "f.json"):
        text = (d / fname).read_text()
        doc = json.loads(text)
        m = load_model(d / fname)
        assert m.result.coef.tolist() == doc["coef"]  # bit for bit
        assert m.save(d / f"again-{fname}").read_text() == text


def test_apply_and_show_match_the_python_functions(work):
    d, rec, ref, _ = work
    apply_csv, apply_stdout, show = _run_many([
        ["apply", "a.json", "ref.csv", "--out", "ff.csv"],
        ["apply", "c.json", "d.npz", "--column", "u"],
        ["show", "a.json", "--plot", "show.png"],
    ], d)
    for proc in (apply_csv, apply_stdout, show):
        assert proc.returncode == 0, proc.stderr
    model = load_model(d / "a.json")
    expected = apply_fir(model.result, ref)
    rows = np.loadtxt(d / "ff.csv", delimiter=",", skiprows=1)
    assert (d / "ff.csv").read_text().splitlines()[0] == "t,time,ff"
    assert rows[:, 0].tolist() == expected.t.tolist()  # t = -n_ac .. N-1+n_c
    assert rows[0, 0] == -N_AC and rows[-1, 0] == ref.size - 1 + N_C
    assert np.array_equal(rows[:, 2], expected.values)  # written with repr: exact
    info = json.loads(apply_csv.stdout)
    assert info["preactuation_samples"] == N_AC and info["n"] == ref.size + N_AC + N_C
    out = json.loads(apply_stdout.stdout)
    expected_c = apply_fir(load_model(d / "c.json").result, rec["npz"][0])
    assert out["t"] == expected_c.t.tolist() and out["ff"] == expected_c.values.tolist()
    summary = json.loads(show.stdout)
    assert summary["has_cov"] is True and summary["version"] == 1
    coef, lags = model.result.coef, model.result.lags
    share = float(np.sum(coef[lags <= -1] ** 2) / np.sum(coef**2))
    assert summary["summary"]["anticausal_share"] == pytest.approx(share, rel=1e-12)
    assert 0.3 < share < 0.6  # the test system has preview taps (0.43 of its energy)
    assert (d / "show.png").read_bytes()[:8] == PNG


def _bad_files(d):
    (d / "bad_cell.csv").write_text("u,y\n1,2\n3,4\n5,abc\n")
    (d / "header_only.csv").write_text("u,y\n")
    np.savez(d / "unequal.npz", u=np.ones(100), y=np.ones(99))
    (d / "binary.csv").write_bytes(b"u,y\n\x89\xff\x00\x01\n")
    (d / "data.xlsx").write_text("u,y\n1,2\n")
    scipy.io.savemat(d / "noy.mat", {"u": np.ones((50, 1))})
    good = json.loads((d / "a.json").read_text())
    (d / "v2.json").write_text(json.dumps({**good, "version": 2}))
    (d / "nocoef.json").write_text(json.dumps({k: v for k, v in good.items() if k != "coef"}))


FIT = ["--u", "u", "--y", "y", "--n-ac", "3", "--n-c", "3"]

#: (command line, text the one-line message must contain)
BAD_INPUTS = [
    (["fit", "d.csv", "--u", "nope", "--y", "y", "--n-ac", "3", "--n-c", "3"], "'d.csv': no column 'nope'; columns are 'time', 'u', 'y'"),
    (["fit", "bad_cell.csv", *FIT], "'bad_cell.csv': line 4, column 'y': 'abc', which is not a number"),
    (["fit", "header_only.csv", *FIT], "'header_only.csv': has a header but no data rows"),
    (["fit", "unequal.npz", *FIT], "'unequal.npz': --u 'u' has 100 samples but --y 'y' has 99"),
    (["fit", "d.csv", *FIT, "--kernel", "gauss"], "argument --kernel: invalid choice: 'gauss'"),
    (["fit", "missing.csv", *FIT], "'missing.csv': no such file"),
    (["fit", "binary.csv", *FIT], "'binary.csv': is not a UTF-8 text file"),
    (["fit", "data.xlsx", *FIT], "'data.xlsx': unknown file extension '.xlsx'; expected one of .csv, .tsv, .dat, .txt, .npz, .mat"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "0.6+0.3j,1.5"],
     "--poles must come in complex-conjugate pairs; (0.6+0.3j) has no conjugate partner"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "0.6,1.0"], "--poles must lie off the unit circle"),
    (["fit", "noy.mat", *FIT], "'noy.mat': no variable 'y'; variables are 'u'"),
    (["show", "v2.json"], "model file 'v2.json': has model-file version 2; this ffid"),
    (["apply", "nocoef.json", "ref.csv"], "model file 'nocoef.json': field 'coef' is missing"),
    (["fit", "d.csv", *FIT, "--out", "d.csv"], "--out: output 'd.csv' is also an input file; refusing to overwrite it"),
]


#: Bad inputs run through the installed script in the default run (one of each kind:
#: data file, argument, model file, output); the whole table runs there with -m slow,
#: and in-process (same code, no interpreter start-up) by default.
SCRIPT_SAMPLE = (1, 4, 11, 13)


def _bad_runs(work, cases):
    d = work[0]
    _bad_files(d)
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    procs = _run_many([BAD_INPUTS[i][0] for i in cases], d)
    after = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    return dict(zip(cases, procs)), before, after


def _check_one_line(proc, pattern):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ffid: error: ")
    assert pattern in lines[0]
    assert proc.stdout == ""


def test_bad_input_through_the_script_exits_2_with_one_line(work):
    procs, before, after = _bad_runs(work, SCRIPT_SAMPLE)
    for i, proc in procs.items():
        _check_one_line(proc, BAD_INPUTS[i][1])
    assert before == after  # no input overwritten, no partial output left


@pytest.mark.slow
def test_every_bad_input_through_the_script(work):
    procs, before, after = _bad_runs(work, tuple(range(len(BAD_INPUTS))))
    for i, proc in procs.items():
        _check_one_line(proc, BAD_INPUTS[i][1])
    assert before == after


# More bad inputs (with BAD_INPUTS they run in-process through ffid.cli.main: the same code path, fast).
MORE_BAD = [
    (["fit", "d.csv", *FIT, "--noise-variance", "-1"], "--noise-variance: must be 'auto', 'estimate', 'tune', 'periods' or a positive number; got '-1'"),
    (["apply", "a.json", "ref.csv", "--out", "ref.csv"], "--out: output 'ref.csv' is also an input file"),
    (["fit", "d.csv", *FIT, "--plot", "d.csv"], "--plot: unsupported file type '.csv'"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "@poles.txt", "--out", "poles.txt"],
     "--out: output 'poles.txt' is also an input file"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "0.6+x"], "--poles: item 1 '0.6+x' is not a complex number in Python notation"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "@nofile.txt"], "--poles: pole file 'nofile.txt' does not exist"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "@ref.csv"], "--poles: pole file 'ref.csv' item 1 'r' is not a complex number"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "0.5,,0.4"], "--poles: item 2 is empty"),
    (["fit", "d.csv", *FIT, "--kernel", "obf"], "--kernel obf needs --poles and/or --n-inf >= 1"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "nan"], "--poles must be finite"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--poles", "0.5"], "--poles applies to --kernel obf; got --kernel tc"),
    (["fit", "d.csv", *FIT, "--corr", "0.5"], "--corr applies to --kernel dc; got --kernel none"),
    (["fit", "d.csv", *FIT, "--tune", "ml"], "--tune ml needs a kernel"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--noise-variance", "tune"], "--noise-variance tune needs --tune ml"),
    (["fit", "d.csv", *FIT, "--restarts", "3"], "--restarts applies to --tune ml/gcv"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--cv-folds", "3"], "--cv-folds applies to --tune cv or --kernel auto; got --tune none"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--tune", "cv", "--cv-folds", "1"],
     "--cv-folds: must be an integer >= 2; got '1'"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--tune", "cv", "--noise-variance", "tune"],
     "--noise-variance tune needs --tune ml; got --tune cv"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "auto", "--tune", "cv"], "--poles auto tunes by marginal likelihood"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "auto", "--n-inf", "1"], "--n-inf does not apply to --poles auto"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "auto", "--tune", "gcv"], "--poles auto tunes by marginal likelihood"),
    (["fit", "d.csv", *FIT, "--kernel", "obf", "--poles", "0.5", "--pole-route", "frf"], "--pole-route applies to --kernel obf --poles auto"),
    (["fit", "d.csv", *FIT, "--kernel", "tc", "--poles", "auto"], "--poles applies to --kernel obf; got --kernel tc"),
    (["fit", "d.csv", *FIT, "--decay", "1.5", "--kernel", "tc"], "--decay: must be a number in (0, 1); got '1.5'"),
    (["fit", "d.csv", *FIT, "--dt", "0"], "--dt: must be a positive finite number; got '0'"),
    (["fit", "d.csv", "--u", "u", "--y", "y", "--n-ac", "-1", "--n-c", "3"], "--n-ac: must be a non-negative integer; got '-1'"),
    (["fit", "d.csv", "--u", "u", "--n-ac", "1", "--n-c", "3"], "the following arguments are required: --reference/--y"),
    (["fit", "d.csv", *FIT, "--edges", "wrap"], "argument --edges: invalid choice: 'wrap'"),
    (["fit", "d.csv", "--u", "u", "--y", "y", "--n-ac", "200", "--n-c", "200"],
     "cannot fit d.csv: --noise-variance estimate needs more regression rows than coefficients"),
    (["fit", "d.csv", "--u", "u", "--y", "y", "--n-ac", "200", "--n-c", "200", "--edges", "valid"],
     "'d.csv': has 300 samples; --edges valid with --n-ac 200 --n-c 200 needs at least 401"),
    (["fit", "d.csv", *FIT, "--plot", "fig.bmp"], "--plot: unsupported file type '.bmp'"),
    (["fit", "d.csv", *FIT, "--out", "x.json", "--plot", "x.json"], "--plot: unsupported file type '.json'"),
    (["fit", "d.csv", *FIT, "--out", "x.png", "--plot", "x.png"], "--plot: output 'x.png' is the same file as --out"),
    (["fit", "d.csv", *FIT, "--out", "."], "--out: output '.' is a directory"),
    (["apply", "a.json", "d.csv"], "'d.csv' has 3 columns ('time', 'u', 'y'); choose the reference with --column"),
    (["apply", "a.json", "ref.csv", "--column", "s"], "'ref.csv': no column 's'; columns are 'r'"),
    (["apply", "a.json", "ref.csv", "--out", "ff.txt"], "--out: unsupported file type '.txt'"),
    (["apply", "missing.json", "ref.csv"], "model file 'missing.json': no such file"),
    (["show", "a.json", "--plot", "a.json"], "--plot: unsupported file type '.json'"),
    (["show", "d.csv"], "model file 'd.csv': is not valid JSON"),
    (["report", "d.csv", *FIT, "--out", "r.txt"], "--out: unsupported file type '.txt'"),
    (["report", "d.csv", *FIT], "the following arguments are required: --out"),
]


ALL_BAD = BAD_INPUTS + MORE_BAD


@pytest.mark.parametrize("args, pattern", ALL_BAD, ids=[m[:50] for _, m in ALL_BAD])
def test_bad_input_exits_2_with_one_line_naming_it(work, monkeypatch, capsys, args, pattern):
    from ffid.cli import main

    _bad_files(work[0])
    monkeypatch.chdir(work[0])
    try:
        status = main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        status = exc.code
    captured = capsys.readouterr()
    assert status == 2, captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffid: error: "), captured.err
    assert pattern in lines[0]
    assert captured.out == ""


def test_internal_failure_exits_1_and_traceback_only_with_v(work, monkeypatch, capsys):
    import ffid.cli as cli

    def broken(args):
        raise RuntimeError("boom")

    monkeypatch.chdir(work[0])
    monkeypatch.setattr(cli, "_cmd_show", broken)
    assert cli.main(["show", "a.json"]) == 1
    err = capsys.readouterr().err
    assert err == "ffid: internal error: RuntimeError: boom (run with -v for a traceback)\n"
    with pytest.raises(RuntimeError, match="boom"):
        cli.main(["-v", "show", "a.json"])


def test_cli_module_imports_nothing_heavy_at_top_level():
    tree = ast.parse(Path(ffid.cli.__file__).read_text() if hasattr(ffid, "cli") else
                     Path(ffid.__file__).with_name("cli.py").read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            top.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            top.add(node.module)
    assert not top & {"numpy", "scipy", "matplotlib"}
    assert not any(m.startswith(("ffid.", "ffid")) and m not in ("ffid._version",) for m in top if m.startswith("ffid"))


def test_fit_tuned_by_cross_validation_equals_fit_fir(work, monkeypatch, capsys):
    """--tune cv --cv-folds K is fit_fir(tune="cv", cv_folds=K); the model file says "cv"."""
    from ffid.cli import main

    d, rec, _, _ = work
    monkeypatch.chdir(d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        status = main(["fit", "d.npz", "--u", "u", "--y", "y", "--n-ac", str(N_AC), "--n-c", str(N_C),
                       "--kernel", "tc", "--tune", "cv", "--cv-folds", "4", "--noise-variance", "auto",
                       "--out", "cv.json", "-q"])
        res = ffid.fit_fir(*rec["npz"], n_ac=N_AC, n_c=N_C, kernel=TC(), tune="cv", cv_folds=4)
    capsys.readouterr()
    assert status == 0
    doc = json.loads((d / "cv.json").read_text())
    _close(doc["coef"], res.coef)
    assert doc["tuning"]["method"] == "cv" and doc["noise_variance_method"] == "ls-residuals"
    _close(load_model(d / "cv.json").result.coef, res.coef)
