"""`ffid fit/apply/show/report` with several columns (--u a,b --y c,d): models of several axes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ffid
from ffid import TC
from ffid.io.modelfile import SavedMIMOModel, load_model
from ffid.signals import apply_fir

N_AC, N_C = 2, 4
FIXED = ["--kernel", "tc", "--scale", "1", "--decay", "0.5", "--noise-variance", "0.003"]


def _main(args):
    from ffid.cli import main

    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        return exc.code


@pytest.fixture
def work(tmp_path, monkeypatch):
    rng = np.random.default_rng(17)
    n = 250
    u = rng.standard_normal((n, 2))
    y = np.stack([np.convolve(u[:, 0], [0.3, 1.0, 0.5])[1:n + 1] + 0.3 * u[:, 1],
                  u[:, 1] - 0.2 * np.roll(u[:, 0], 1)], axis=1) + 0.05 * rng.standard_normal((n, 2))
    rows = ["time,a,b,c,d"] + [f"{0.01 * t!r},{float(u[t, 0])!r},{float(u[t, 1])!r},{float(y[t, 0])!r},"
                               f"{float(y[t, 1])!r}" for t in range(n)]
    (tmp_path / "d.csv").write_text("\n".join(rows) + "\n")
    ref = np.stack([np.sin(np.linspace(0, np.pi, 30)) ** 2, np.linspace(0, 1, 30)], axis=1)
    (tmp_path / "ref.csv").write_text("r1,r2\n" + "".join(f"{a!r},{b!r}\n" for a, b in ref.tolist()))
    (tmp_path / "ref0.csv").write_text("r1,r2\n" + "".join(f"{a!r},0.0\n" for a in ref[:, 0].tolist()))
    monkeypatch.chdir(tmp_path)
    return tmp_path, u, y, ref


WINDOW = ["--n-ac", str(N_AC), "--n-c", str(N_C)]


@pytest.mark.parametrize("columns", [["--u", "a,b", "--y", "c,d"], ["--measured-output", "a,b", "--reference", "c,d"],
                                     ["--u", "1, 2", "--y", "3,4"]], ids=["names", "long-names", "indices"])
def test_fit_with_several_columns_is_fit_fir_on_them(work, capsys, columns):
    _, u, y, _ = work
    assert _main(["fit", "d.csv", *columns, *WINDOW, *FIXED, "--out", "m.json", "--dt", "0.01"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, kernel=TC(scale=1.0, decay=0.5), noise_variance=0.003)
    m = load_model("m.json")
    assert isinstance(m, SavedMIMOModel)
    assert np.array_equal(m.result.coef, res.coef)
    assert np.array_equal(m.std, res.std)
    s = out["summary"]
    assert (s["n_inputs"], s["n_outputs"], s["n_theta"], s["dt"]) == (2, 2, N_AC + N_C + 1, 0.01)
    assert [e["dc_gain"] for e in s["entries"]] == [float(np.sum(c)) for c in res.coef.reshape(4, -1)]
    assert [r["noise_variance"] for r in s["rows"]] == [0.003, 0.003]
    assert s["log_marginal_likelihood"] == res.log_marginal_likelihood


def test_per_pair_and_full_noise_covariance_reach_fit_fir(work, capsys):
    _, u, y, _ = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--kernel", "tc", "--tune", "gcv",
                  "--per-pair", "--noise-covariance", "full", "--out", "m.json", "-q"]) == 0
    res = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, kernel=TC(), tune="gcv", per_pair=True, noise_covariance="full")
    m = load_model("m.json")
    assert np.array_equal(m.result.coef, res.coef)
    assert m.result.noise_covariance_method == "full-ls-residuals"
    assert m.result.kernels == res.kernels
    assert all(type(k).__name__ == "BlockDiagonal" for k in m.result.kernels)  # hyperparameters per pair


def test_fit_without_out_prints_the_version_2_document(work, capsys):
    _, u, y, _ = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c", *WINDOW, "-q"]) == 0
    doc = json.loads(capsys.readouterr().out)
    res = ffid.fit_fir(u, y[:, :1], n_ac=N_AC, n_c=N_C)
    assert (doc["version"], doc["n_inputs"], doc["n_outputs"]) == (2, 2, 1)
    assert np.array_equal(np.array(doc["coef"]), res.coef)


def test_apply_writes_one_column_per_axis(work, capsys):
    _, u, y, ref = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, *FIXED, "--out", "m.json", "--save-cov",
                  "--dt", "0.01", "-q"]) == 0
    capsys.readouterr()
    assert _main(["apply", "m.json", "ref.csv", "--out", "ff.csv", "-q"]) == 0
    info = json.loads(capsys.readouterr().out)
    table = np.genfromtxt("ff.csv", delimiter=",", names=True)
    assert table.dtype.names == ("t", "time", "ff0", "ff1")
    coef = load_model("m.json").result.coef
    for i in range(2):  # each axis: the sum over the inputs of the single-filter feedforward
        expected = sum(apply_fir(coef[i, j], ref[:, j], n_ac=N_AC).values for j in range(2))
        np.testing.assert_allclose(table[f"ff{i}"], expected, rtol=0, atol=1e-14)
    assert table["t"][0] == -N_AC and table["t"][-1] == ref.shape[0] - 1 + N_C
    assert info["max_abs"] == [float(np.abs(table[f"ff{i}"]).max()) for i in range(2)]


def test_apply_band_is_the_signal_std_of_each_axis(work, capsys):
    """With the second reference zero, axis i's band is the single-input band of F_i0 with its covariance block."""
    _, u, y, ref = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, *FIXED, "--out", "m.json", "--save-cov",
                  "-q"]) == 0
    capsys.readouterr()
    assert _main(["apply", "m.json", "ref0.csv", "--out", "ff.csv", "--band", "2", "-q"]) == 0
    info = json.loads(capsys.readouterr().out)
    table = np.genfromtxt("ff.csv", delimiter=",", names=True)
    model = load_model("m.json").result
    n = N_AC + N_C + 1
    for i in range(2):
        sig = apply_fir(model.coef[i, 0], ref[:, 0], n_ac=N_AC, cov=model.cov[i][:n, :n])
        np.testing.assert_allclose(table[f"upper{i}"] - table[f"ff{i}"], 2 * sig.std, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(table[f"ff{i}"] - table[f"lower{i}"], 2 * sig.std, rtol=1e-10, atol=1e-15)
    assert info["band"] == 2.0


def test_apply_band_with_both_references_against_the_stacked_regressor(work, capsys):
    _, u, y, ref = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, *FIXED, "--out", "m.json", "--save-cov",
                  "-q"]) == 0
    assert _main(["apply", "m.json", "ref.csv", "--column", "r1,r2", "--band", "1", "--out", "ff.csv", "-q"]) == 0
    table = np.genfromtxt("ff.csv", delimiter=",", names=True)
    model = load_model("m.json").result
    lags = model.lags
    for row, t in enumerate(table["t"].astype(int)):
        # phi_t = [r_j(t - k)] for j = 0, 1 and k in lags (coef[i].ravel() order), by hand
        phi = np.array([ref[t - k, j] if 0 <= t - k < ref.shape[0] else 0.0 for j in range(2) for k in lags])
        for i in range(2):
            assert table[f"ff{i}"][row] == pytest.approx(phi @ model.coef[i].ravel(), abs=1e-14)
            assert table[f"upper{i}"][row] - table[f"ff{i}"][row] == pytest.approx(
                np.sqrt(max(phi @ model.cov[i] @ phi, 0.0)), rel=1e-9, abs=1e-15)


def test_show_and_report_with_a_mimo_model(work, capsys):
    _, u, y, _ = work
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, *FIXED, "--out", "m.json", "-q"]) == 0
    capsys.readouterr()
    assert _main(["show", "m.json", "--plot", "g.png", "-q"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["version"] == 2 and shown["has_cov"] is False
    assert shown["summary"]["entries"][3]["max_std"] == float(np.max(load_model("m.json").std[1, 1]))
    assert Path("g.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _main(["report", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, *FIXED, "--out", "r.html", "-q"]) == 0
    info = json.loads(capsys.readouterr().out)
    page = Path("r.html").read_text(encoding="utf-8")
    assert info["figures"] == page.count("<img ") == 2
    for text in ("Output rows", "Entries F_ij", "a -&gt; c", "b -&gt; d", "0.003 (given)"):
        assert text in page


BAD = [
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--kernel", "auto"], "--kernel auto applies to one"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--kernel", "tc", "--tune", "cv"], "--tune cv applies to one"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--edges", "periodic", "--period", "50"],
     "--period applies to one"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--validate", "d.csv"], "--validate applies to one"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--per-pair"], "--per-pair needs a kernel"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--kernel", "obf", "--poles", "auto", "--restarts", "2"],
     "--restarts applies to --tune ml/gcv; --poles auto with several columns starts once"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--restarts", "2"], "--restarts applies to --tune ml/gcv"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--noise-covariance", "full", "--noise-variance", "0.1"],
     "--noise-variance applies to --noise-covariance diagonal"),
    (["fit", "d.csv", "--u", "a", "--y", "c", *WINDOW, "--kernel", "tc", "--per-pair"],
     "--per-pair applies to several --measured-output (--u) or --reference (--y) columns"),
    (["fit", "d.csv", "--u", "a", "--y", "c", *WINDOW, "--noise-covariance", "full"], "--noise-covariance applies to"),
    (["fit", "d.csv", "--u", "a,b", "--y", "c,a", *WINDOW], "--u 'a' and --y 'a' are the same column of 'd.csv'"),
    (["fit", "d.csv", "--u", "a,1", "--y", "c", *WINDOW], "--u 'a' and --u '1' are the same column of 'd.csv'"),
    (["fit", "d.csv", "--u", "a,", "--y", "c", *WINDOW], "--u: 'a,' has an empty column name"),
    (["fit", "d.csv", "--u", "a,x", "--y", "c", *WINDOW], "'d.csv': no column 'x'"),
    (["report", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--feedforward-from", "a", "--out", "r.html"],
     "--feedforward-from applies to one"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a[5:]) for a, _ in BAD])
def test_bad_mimo_options_are_one_line_naming_the_option(work, capsys, args, message):
    assert _main([*args, "-q"]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, message", [
    (["--column", "r1"], "--column: the model 'm.json' has 2 inputs; got 1 column(s) 'r1'"),
    (["--band"], "--band needs the model's covariance, and 'm.json' has none"),
    ([], None),  # ref.csv has exactly the model's two columns: used in order
])
def test_apply_refusals(work, capsys, args, message):
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--out", "m.json", "-q"]) == 0
    capsys.readouterr()
    status = _main(["apply", "m.json", "ref.csv", *args, "-q"])
    err = capsys.readouterr().err
    if message is None:
        assert status == 0
    else:
        assert status == 2 and message in err, err


def test_apply_needs_columns_when_the_reference_has_others(work, capsys):
    assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--out", "m.json", "-q"]) == 0
    assert _main(["apply", "m.json", "d.csv", "--out", "ff.csv", "-q"]) == 2
    assert "has 5 columns" in capsys.readouterr().err
    assert _main(["apply", "m.json", "d.csv", "--column", "a,b", "--out", "d.csv", "-q"]) == 2
    assert "also an input file" in capsys.readouterr().err


def test_fit_with_poles_auto_shares_the_poles_of_fit_fir(work, capsys):
    import warnings

    from ffid.estimation.tuning import BoundaryWarning

    _, u, y, _ = work
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)  # a scale may end on a bound at this size
        assert _main(["fit", "d.csv", "--u", "a,b", "--y", "c,d", *WINDOW, "--kernel", "obf", "--poles", "auto",
                      "--out", "m.json", "-q"]) == 0
        res = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, kernel="obf-auto")
    summary = json.loads(capsys.readouterr().out)["summary"]
    m = load_model("m.json")
    assert np.array_equal(m.result.coef, res.coef)
    assert m.pole_search["poles"] == summary["pole_search"]["poles"] == [[z.real, z.imag] for z in res.pole_search.poles]
