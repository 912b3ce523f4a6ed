"""`ffid fit` on periodic records (--edges periodic, --period, --noise-variance periods) and on
DaISy-style .dat and .tsv files, through the installed console script."""

import json

import numpy as np
import pytest

import ffid
from tests.test_cli_fit import _run_many

P, M, N_AC, N_C = 40, 4, 2, 3


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_periodic")
    rng = np.random.default_rng(31)
    u = np.tile(rng.standard_normal(P), M)
    taps = [0.3, -0.5, 1.0, 0.4, -0.2, 0.1]  # lags -2..3
    y = sum(c * np.roll(u, k) for c, k in zip(taps, range(-N_AC, N_C + 1))) + 0.05 * rng.standard_normal(u.size)
    other = rng.standard_normal(u.size)
    # DaISy layout: '%15.7e' fields each followed by a tab, no header; y in col1, u in col3
    rows = np.column_stack([y, other, u])
    (d / "p.dat").write_text("".join("".join(f"{v:15.7e}\t" for v in row) + "\n" for row in rows))
    (d / "p.tsv").write_text("y\tu\n" + "".join(f"{float(a)!r}\t{float(b)!r}\n" for a, b in zip(y, u)))
    common = ["--n-ac", str(N_AC), "--n-c", str(N_C), "--edges", "periodic"]
    commands = {
        "dat": ["fit", "p.dat", "--u", "col3", "--y", "col1", *common, "--period", "auto",
                "--noise-variance", "periods", "--kernel", "tc", "--out", "m.json"],
        "tsv": ["fit", "p.tsv", "--u", "u", "--y", "y", *common, "--period", str(P), "--out", "t.json"],
        "bare index": ["fit", "p.dat", "--u", "3", "--y", "col1", *common],
        "period without periodic": ["fit", "p.tsv", "--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "1",
                                    "--period", "40"],
        "periods without period": ["fit", "p.tsv", "--u", "u", "--y", "y", *common, "--noise-variance", "periods"],
        "bad period": ["fit", "p.tsv", "--u", "u", "--y", "y", *common, "--period", "0"],
        "not whole periods": ["fit", "p.tsv", "--u", "u", "--y", "y", *common, "--period", "30"],
    }
    procs = dict(zip(commands, _run_many(list(commands.values()), d)))
    read = np.array([[float(f"{v:15.7e}") for v in row] for row in rows])
    return d, (read[:, 2], read[:, 0]), (u, y), procs


def test_periodic_fit_from_a_daisy_file(work):
    d, (u_dat, y_dat), (u, y), procs = work
    proc = procs["dat"]
    assert proc.returncode == 0, proc.stderr
    expected = ffid.fit_fir(u_dat, y_dat, n_ac=N_AC, n_c=N_C, edges="periodic", period="auto",
                            noise_variance="periods", kernel=ffid.TC())
    doc = json.loads((d / "m.json").read_text())
    np.testing.assert_allclose(doc["coef"], expected.coef, rtol=0, atol=1e-12)
    assert doc["edges"] == "periodic" and doc["noise_variance_method"] == "periods"
    assert doc["n_samples"] == P
    summary = json.loads(proc.stdout)["summary"]
    assert summary["period"] == P and summary["n_periods"] == M
    assert f"averaged over {M} periods of {P} samples (period found in --u)" in proc.stderr
    proc = procs["tsv"]
    assert proc.returncode == 0, proc.stderr
    expected = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, edges="periodic", period=P)
    np.testing.assert_allclose(json.loads((d / "t.json").read_text())["coef"], expected.coef, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name, message", [
    ("bare index", "'p.dat': columns of a .dat/.txt file (no header) are named col1..col3 (1-based); got '3' "
                   "(write col3 for column 3)"),
    ("period without periodic", "--period applies to --edges periodic; got --edges zero"),
    ("periods without period", "--noise-variance periods needs --period"),
    ("bad period", "argument --period: must be a positive integer (samples) or 'auto'; got '0'"),
    ("not whole periods", "u must hold whole periods: its length 160 is not a multiple of --period 30"),
])
def test_bad_periodic_and_daisy_options_are_one_line(work, name, message):
    proc = work[3][name]
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
