"""`ffid apply MODEL REFERENCE --band [K]`: lower and upper columns beside the feedforward."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ffid
from ffid import TC
from ffid.io.modelfile import load_model

TAPS = np.array([0.3, 1.0, 0.5, -0.2, 0.1])  # lags -1..3


def _main(args):
    from ffid.cli import main

    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        return exc.code


@pytest.fixture
def work(tmp_path, monkeypatch):
    rng = np.random.default_rng(15)
    u = rng.standard_normal(300)
    y = np.convolve(u, TAPS)[1:301] + 0.05 * rng.standard_normal(300)
    res = ffid.fit_fir(u, y, n_ac=1, n_c=3, kernel=TC(), noise_variance=0.0025)
    ffid.save_model(res, tmp_path / "m.json", dt=0.01, include_cov=True)
    ffid.save_model(res, tmp_path / "nocov.json")
    ffid.save_model(ffid.fit_fir(u, y, n_ac=1, n_c=3), tmp_path / "ls.json", include_cov=True)
    ref = np.sin(np.linspace(0, np.pi, 40)) ** 2
    (tmp_path / "ref.csv").write_text("r\n" + "".join(f"{v!r}\n" for v in ref.tolist()))
    monkeypatch.chdir(tmp_path)
    return tmp_path, ref


def test_band_columns_are_the_signal_band_of_the_saved_covariance(work, capsys):
    d, ref = work
    signal = ffid.apply_fir(load_model(d / "m.json").result, ref)
    assert signal.std is not None and signal.std.max() > 0
    assert _main(["apply", "m.json", "ref.csv", "--out", "ff.csv", "--band"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["band"] == 1.96 and info["max_std"] == pytest.approx(signal.std.max(), rel=1e-12)
    lines = (d / "ff.csv").read_text().splitlines()
    assert lines[0] == "t,time,ff,lower,upper"
    rows = np.loadtxt(d / "ff.csv", delimiter=",", skiprows=1)
    assert rows[:, 0].tolist() == signal.t.tolist()
    np.testing.assert_array_equal(rows[:, 2], signal.values)
    np.testing.assert_array_equal(rows[:, 3], signal.lower(1.96))  # written with repr: exact
    np.testing.assert_array_equal(rows[:, 4], signal.upper(1.96))
    assert _main(["apply", "m.json", "ref.csv", "--band", "3", "--out", "ff.npz"]) == 0
    with np.load(d / "ff.npz") as z:
        np.testing.assert_allclose(z["upper"] - z["lower"], 6.0 * signal.std, rtol=1e-12)
    capsys.readouterr()
    assert _main(["apply", "m.json", "ref.csv", "--band", "2"]) == 0  # JSON on stdout
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_array_equal(out["lower"], signal.lower(2.0))
    np.testing.assert_array_equal(out["upper"], signal.upper(2.0))


def test_without_band_no_columns_are_added(work, capsys):
    assert _main(["apply", "m.json", "ref.csv"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "lower" not in out and "band" not in out


def test_a_least_squares_model_has_its_band(work, capsys):
    assert _main(["apply", "ls.json", "ref.csv", "--band", "2", "--out", "ls_ff.csv"]) == 0
    model = ffid.load_model(work[0] / "ls.json")
    ff = ffid.apply_fir(model.result, work[1])
    rows = np.loadtxt(work[0] / "ls_ff.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, -1], ff.upper(2.0), rtol=1e-12)


@pytest.mark.parametrize(
    "args, message",
    [
        (["apply", "nocov.json", "ref.csv", "--band"],
         "--band needs the model's covariance, and 'nocov.json' has none: it was saved without it; "
         "fit again with --save-cov"),
        (["apply", "m.json", "ref.csv", "--band", "0"], "argument --band: must be a positive finite number; got '0'"),
        (["apply", "m.json", "ref.csv", "--band", "inf"], "argument --band: must be a positive finite number; got 'inf'"),
    ],
)
def test_bad_band_is_one_line_naming_the_option(work, capsys, args, message):
    assert _main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (work[0] / "ff.csv").exists()
