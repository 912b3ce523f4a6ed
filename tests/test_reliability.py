"""Reliability (issue 7): bad input through the API and the command line, atomic output.

The bad-input table ``BAD`` holds one row per kind of bad input. Each row has
the call through the Python API (exception type and message pattern) and the
equivalent ``ffid`` command line (exit status 2, exactly one line on stderr,
message pattern). Both are run for every row: the command line in-process
through :func:`ffid.cli.main` (the same code as the console script, without
the interpreter start-up), and a sample through the installed script.
Rows for issue 18 (internal errors and silent wrong answers on bad input) follow the marker
"issue 18". Bad inputs already covered by estimation/test_fit.py, test_cli_fit.py,
io/test_datafiles.py and io/test_modelfile.py are not repeated with the same values.
The numerical edge cases of issue 7 are tested with their subjects: the basis
(kernels/test_basis.py), the factor forms (kernels/test_factors.py), least
squares, fits, tuning and solvers (estimation/), atomic writes (io/test_atomic.py).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import scipy.io
import scipy.sparse

import ffid
from ffid import LagWindow, RegressionData, ValidationError, estimate, fit_fir
from ffid.kernels.basis import orthonormal_basis
from ffid.io.datafiles import DataFileError, read_columns
from ffid.feedforward import apply_fir
from ffid.kernels import DC, OBF, SS, TC
from ffid.io.modelfile import ModelFileError, kernel_from_dict, load_model, save_model
from tests.common import N, U, Y

_BESIDE = Path(sys.executable).with_name("ffid")
FFID = str(_BESIDE) if _BESIDE.exists() else shutil.which("ffid")

CIRCLE = (complex(np.exp(0.5j)), complex(np.exp(-0.5j)))  # a conjugate pair on the unit circle


def _with(x, i, value):
    x = np.array(x, dtype=complex if isinstance(value, complex) else float)
    x[i] = value
    return x


def _csv(path: Path, header: str, rows) -> None:
    path.write_text(header + "\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Data and model files for the table (written once)."""
    d = tmp_path_factory.mktemp("reliability")
    _csv(d / "good.csv", "u,y", zip(U.tolist(), Y.tolist()))
    np.savez(d / "nan_u.npz", u=_with(U, 7, np.nan), y=Y)
    np.savez(d / "inf_y.npz", u=U, y=_with(Y, 11, np.inf))
    np.savez(d / "unequal.npz", u=U, y=Y[:-1])
    np.savez(d / "empty.npz", u=np.zeros(0), y=np.zeros(0))
    np.savez(d / "two_d.npz", u=np.column_stack([U, U]), y=Y)
    np.savez(d / "complex.npz", u=U + 0.5j, y=Y)
    np.savez(d / "short.npz", u=U[:6], y=Y[:6])
    np.savez(d / "zero_u.npz", u=np.zeros(N), y=Y)
    np.savez(d / "zero_y.npz", u=U, y=np.zeros(N))
    rows = list(zip(U.tolist(), Y.tolist()))
    _csv(d / "nan.csv", "u,y", rows[:2] + [(float("nan"), 1.0)] + rows[3:])
    _csv(d / "no_y.csv", "time,u", zip(range(N), U.tolist()))
    _csv(d / "cell.csv", "u,y", rows[:5] + [(1.0, "n/a")] + rows[6:])
    (d / "header_only.csv").write_text("# exported by the logger\nu,y\n# no samples\n")
    scipy.io.savemat(d / "ref_only.mat", {"u": U[:, None], "ref": Y[None, :]})
    model = fit_fir(U, Y, n_ac=1, n_c=3)
    save_model(model, d / "good.json")
    doc = json.loads((d / "good.json").read_text())
    (d / "v3.json").write_text(json.dumps({**doc, "version": 3}))
    (d / "no_nv.json").write_text(json.dumps({k: v for k, v in doc.items() if k != "noise_variance"}))
    tc = {"name": "TC", "scale": 1.0, "decay": 0.9, "scale_bounds": [2.0, 3.0], "decay_bounds": None}
    rels = fit_fir(U, Y, n_ac=1, n_c=3, kernel=TC())
    save_model(rels, d / "rels.json")
    rdoc = json.loads((d / "rels.json").read_text())
    (d / "bounds.json").write_text(json.dumps({**rdoc, "kernel": tc}))
    (d / "hp.json").write_text(json.dumps({**rdoc, "kernel": {**tc, "scale_bounds": None, "rate": 0.5}}))
    _csv(d / "nan_ref.csv", "r", [(0.0,), (1.0,), ("nan",), (0.5,)])
    # issue 18
    np.save(d / "one.npy", U)
    (d / "one.npy").rename(d / "npy_named.npz")
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    np.savez(d / "huge.npz", u=U * 1e200, y=Y)
    _csv(d / "underscore.csv", "u,y", rows[:3] + [("1_000", 1.0)] + rows[4:])
    np.savez(d / "bool_u.npz", u=U > 0, y=Y)
    np.savez(d / "timedelta_u.npz", u=np.arange(N).astype("timedelta64[s]"), y=Y)
    scipy.io.savemat(d / "full.mat", {"u": U[:, None], "y": Y[:, None]})
    data = (d / "full.mat").read_bytes()
    (d / "truncated.mat").write_bytes(data[: len(data) // 2])
    scipy.io.savemat(d / "sparse.mat", {"u": scipy.sparse.csc_matrix(U[:, None]), "y": Y[:, None]})
    (d / "v_true.json").write_text(json.dumps({**doc, "version": True}))
    (d / "method.json").write_text(json.dumps({**doc, "noise_variance_method": "guessed"}))
    (d / "neg_std.json").write_text(json.dumps({**rdoc, "std": [-s for s in rdoc["std"]]}))
    save_model(rels, d / "rels_cov.json", include_cov=True)
    cdoc = json.loads((d / "rels_cov.json").read_text())
    cov = np.asarray(cdoc["cov"])
    cov[0, 1] = cov[1, 0] = 10 * np.sqrt(cov[0, 0] * cov[1, 1])  # |correlation| 10: not PSD
    (d / "not_psd.json").write_text(json.dumps({**cdoc, "cov": cov.tolist()}))
    (d / "dup.json").write_text(json.dumps(doc)[:-1] + ', "coef": [0, 0, 0, 0, 0]}')
    return d


@dataclass(frozen=True)
class Bad:
    """One bad input: the API call and its error, the command line and its message."""

    id: str
    api: Callable[[Path], Any]
    exc: type[BaseException]
    api_match: str
    cli: list[str]
    cli_match: str


FIT = ["--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "3"]


def _fit(**kw):
    opts = dict(n_ac=1, n_c=3)
    opts.update(kw)
    u = opts.pop("u", U)
    y = opts.pop("y", Y)
    return lambda d: fit_fir(u, y, **opts)


BAD = [
    # --- signals
    Bad("nan in u", _fit(u=_with(U, 7, np.nan)), ValidationError, r"u must be finite; got nan at index 7",
        ["fit", "nan_u.npz", *FIT], r"'nan_u.npz': array 'u' must be finite; got nan at sample 7"),
    Bad("inf in y", _fit(y=_with(Y, 11, np.inf)), ValidationError, r"y must be finite; got inf at index 11",
        ["fit", "inf_y.npz", *FIT], r"array 'y' must be finite; got inf at sample 11"),
    Bad("nan cell in a csv", lambda d: read_columns(d / "nan.csv", ["u", "y"]), DataFileError,
        r"line 4, column 'u': must be finite; got 'nan'",
        ["fit", "nan.csv", *FIT], r"'nan.csv': line 4, column 'u': must be finite; got 'nan'"),
    Bad("unequal lengths", _fit(y=Y[:-1]), ValidationError, r"u and y must have equal lengths; got 120 and 119",
        ["fit", "unequal.npz", *FIT], r"--u 'u' has 120 samples but --y 'y' has 119; they must have equal lengths"),
    Bad("empty signals", _fit(u=np.zeros(0), y=np.zeros(0)), ValidationError, r"u must have at least 1 samples; got 0",
        ["fit", "empty.npz", *FIT], r"'empty.npz': array 'u' is empty"),
    Bad("2-D u", _fit(u=np.column_stack([U, U])[:, :, None]), ValidationError,
        r"u must be 1-D \(N,\) or 2-D \(N, channels\); got an array of shape \(120, 2, 1\)",
        ["fit", "two_d.npz", *FIT], r"array 'u' must be 1-D; got shape 120x2"),
    Bad("complex u", _fit(u=U + 0.5j), ValidationError, r"u must be real-valued; got complex dtype complex128",
        ["fit", "complex.npz", *FIT], r"array 'u' must be real-valued; got complex numbers"),
    Bad("record shorter than the window", _fit(u=U[:6], y=Y[:6], n_ac=4, n_c=4, edges="valid"), ValidationError,
        r"u must have at least 9 samples for edges='valid' with n_ac=4, n_c=4; got 6",
        ["fit", "short.npz", "--u", "u", "--y", "y", "--n-ac", "4", "--n-c", "4", "--edges", "valid"],
        r"has 6 samples; --edges valid with --n-ac 4 --n-c 4 needs at least 9"),
    Bad("too few rows for least squares", _fit(u=U[:6], y=Y[:6], n_ac=4, n_c=4, noise_variance=1.0), ValidationError,
        r"least squares needs at least n_theta=9 regression rows; got 6",
        ["fit", "short.npz", "--u", "u", "--y", "y", "--n-ac", "4", "--n-c", "4", "--noise-variance", "1"],
        r"cannot fit short.npz: least squares needs at least n_theta=9 regression rows; got 6"),
    # --- an all-zero input is an error (Phi = 0: no information; see _validation.require_excitation)
    Bad("all-zero u, least squares", _fit(u=np.zeros(N)), ValidationError,
        r"u must not be identically zero on the regression rows: Phi = 0 carries no information",
        ["fit", "zero_u.npz", *FIT], r"cannot fit zero_u.npz: u must not be identically zero"),
    Bad("all-zero u, ReLS", _fit(u=np.zeros(N), kernel=TC(), noise_variance=0.1), ValidationError,
        r"got an all-zero u",
        ["fit", "zero_u.npz", *FIT, "--kernel", "tc", "--noise-variance", "0.1"], r"u must not be identically zero"),
    Bad("all-zero u, tuned", _fit(u=np.zeros(N), kernel=SS(), noise_variance=0.1, tune="ml"), ValidationError,
        r"u must not be identically zero",
        ["fit", "zero_u.npz", *FIT, "--kernel", "ss", "--noise-variance", "0.1", "--tune", "ml"],
        r"u must not be identically zero"),
    Bad("all-zero y, noise estimated", _fit(y=np.zeros(N)), ValidationError,
        r"found zero least-squares residual", ["fit", "zero_y.npz", *FIT], r"found zero least-squares residual"),
    Bad("all-zero y, noise tuned", _fit(y=np.zeros(N), kernel=TC(), noise_variance="tune", tune="ml"),
        ValidationError, r"noise_variance='tune' needs a y that is not identically zero",
        ["fit", "zero_y.npz", *FIT, "--kernel", "tc", "--noise-variance", "tune", "--tune", "ml"],
        r"got an all-zero y"),
    # --- lag window
    Bad("negative n_c", lambda d: ffid.KernelFIR(n_ac=1, n_c=-3).fit(U, Y), ValidationError,
        r"n_c must be a non-negative integer; got -3",
        ["fit", "good.csv", "--u", "u", "--y", "y", "--n-ac", "1", "--n-c=-3"],
        r"argument --n-c: must be a non-negative integer; got '-3'"),
    Bad("non-integer n_c", lambda d: LagWindow(1, 1.5), ValidationError, r"n_c must be a non-negative integer; got 1.5",
        ["fit", "good.csv", "--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "1.5"],
        r"argument --n-c: must be a non-negative integer; got '1.5'"),
    Bad("n_ac as text", _fit(n_ac="three"), ValidationError, r"n_ac must be a non-negative integer; got 'three'",
        ["fit", "good.csv", "--u", "u", "--y", "y", "--n-ac", "three", "--n-c", "1"],
        r"argument --n-ac: must be a non-negative integer; got 'three'"),
    # --- poles
    Bad("complex poles on the unit circle", lambda d: OBF(CIRCLE), ValidationError,
        r"poles must lie off the unit circle \(\|p\| != 1 within 1e-08\)",
        ["fit", "good.csv", *FIT, "--kernel", "obf", "--poles", ",".join(repr(p) for p in CIRCLE)],
        r"--poles must lie off the unit circle"),
    Bad("a complex pole without its conjugate", lambda d: OBF([1.5 + 0.5j, 0.4]), ValidationError,
        r"poles must come in complex-conjugate pairs; \(1.5\+0.5j\) has no conjugate partner",
        ["fit", "good.csv", *FIT, "--kernel", "obf", "--poles", "1.5+0.5j,0.4"],
        r"\(1.5\+0.5j\) has no conjugate partner"),
    Bad("an infinite pole", lambda d: orthonormal_basis([0.5, np.inf], n_ac=2, n_c=2), ValidationError,
        r"poles must be finite", ["fit", "good.csv", *FIT, "--kernel", "obf", "--poles", "0.5,inf"],
        r"--poles must be finite"),
    # --- noise variance
    Bad("zero noise variance", _fit(noise_variance=0.0), ValidationError,
        r"noise_variance must be a positive finite number; got 0.0",
        ["fit", "good.csv", *FIT, "--noise-variance", "0"], r"--noise-variance: must be 'auto', 'estimate', 'tune', 'periods' or a positive number; got '0'"),
    Bad("infinite noise variance",
        lambda d: estimate(RegressionData.from_signals(U, Y, LagWindow(1, 3)), kernel=TC(), noise_variance=np.inf),
        ValidationError, r"noise_variance must be a positive finite number; got inf",
        ["fit", "good.csv", *FIT, "--kernel", "tc", "--noise-variance", "inf"], r"got 'inf'"),
    Bad("nan noise variance",
        lambda d: ffid.log_marginal_likelihood(RegressionData.from_signals(U, Y, LagWindow(1, 3)), TC(), float("nan")),
        ValidationError, r"noise_variance must be a positive finite number; got nan",
        ["fit", "good.csv", *FIT, "--kernel", "tc", "--noise-variance", "nan"], r"got 'nan'"),
    # --- hyperparameters and their bounds
    Bad("scale bounds that exclude the start", lambda d: TC(scale=1.0, scale_bounds=(2.0, 3.0)), ValidationError,
        r"scale_bounds \(2, 3\) must contain scale=1",
        ["show", "bounds.json"], r"field 'kernel': scale_bounds \(2, 3\) must contain scale=1"),
    Bad("decay bounds that exclude the start", lambda d: DC(decay=0.9, decay_bounds=(0.1, 0.5)), ValidationError,
        r"decay_bounds \(0.1, 0.5\) must contain decay=0.9",
        ["apply", "bounds.json", "nan_ref.csv"], r"must contain scale=1"),
    Bad("unknown hyperparameter", lambda d: TC().with_params(rate=0.5), ValidationError,
        r"unknown hyperparameter 'rate' for TC; expected one of \['scale', 'decay'\]",
        ["show", "hp.json"], r"kernel TC has no parameter 'rate'"),
    # --- names of kernels and options
    Bad("unknown kernel name", lambda d: kernel_from_dict({"name": "RBF"}), ModelFileError,
        r"unknown kernel name 'RBF'; expected one of BlockDiagonal, DC, OBF",
        ["fit", "good.csv", *FIT, "--kernel", "rbf"], r"argument --kernel: invalid choice: 'rbf'"),
    Bad("misspelt option", _fit(kernal=TC()), TypeError, r"unexpected keyword argument 'kernal'",
        ["fit", "good.csv", *FIT, "--kernal", "tc"], r"unrecognized arguments: --kernal"),
    Bad("unknown edges", _fit(edges="circular"), ValidationError, r"edges must be one of 'zero', 'valid', 'periodic'; got 'circular'",
        ["fit", "good.csv", *FIT, "--edges", "circular"], r"argument --edges: invalid choice: 'circular'"),
    Bad("unknown tuning method", _fit(kernel=TC(), tune="mle"), ValidationError,
        r"tune must be one of 'ml', 'gcv', 'cv'; got 'mle'",
        ["fit", "good.csv", *FIT, "--kernel", "tc", "--tune", "mle"], r"argument --tune: invalid choice: 'mle'"),
    Bad("negative restarts", _fit(kernel=TC(), tune="ml", n_restarts=-2), ValidationError,
        r"n_restarts must be a non-negative integer; got -2",
        ["fit", "good.csv", *FIT, "--kernel", "tc", "--tune", "ml", "--restarts=-2"],
        r"argument --restarts: must be a non-negative integer; got '-2'"),
    # --- model files
    Bad("model file of another version", lambda d: load_model(d / "v3.json"), ModelFileError,
        r"has model-file version 3; this ffid .* reads version 1",
        ["apply", "v3.json", "nan_ref.csv"], r"model file 'v3.json': has model-file version 3"),
    Bad("model file without a field", lambda d: load_model(d / "no_nv.json"), ModelFileError,
        r"field 'noise_variance' is missing", ["show", "no_nv.json"], r"model file 'no_nv.json': field 'noise_variance' is missing"),
    # --- data files
    Bad("csv without the named column", lambda d: read_columns(d / "no_y.csv", ["u", "y"]), DataFileError,
        r"no column 'y'; columns are 'time', 'u'",
        ["fit", "no_y.csv", *FIT], r"'no_y.csv': no column 'y'; columns are 'time', 'u'"),
    Bad("csv with a non-numeric cell", lambda d: read_columns(d / "cell.csv", ["u", "y"]), DataFileError,
        r"line 7, column 'y': 'n/a', which is not a number",
        ["fit", "cell.csv", *FIT], r"'cell.csv': line 7, column 'y': 'n/a', which is not a number"),
    Bad("csv with a header only", lambda d: read_columns(d / "header_only.csv", ["u"]), DataFileError,
        r"has a header but no data rows", ["fit", "header_only.csv", *FIT], r"'header_only.csv': has a header but no data rows"),
    Bad(".mat file without the named variable", lambda d: read_columns(d / "ref_only.mat", ["u", "y"]), DataFileError,
        r"no variable 'y'; variables are 'u', 'ref'",
        ["fit", "ref_only.mat", *FIT], r"'ref_only.mat': no variable 'y'; variables are 'u', 'ref'"),
    # --- issue 18: internal errors and silent wrong answers on bad input
    Bad(".npy file named .npz", lambda d: read_columns(d / "npy_named.npz", ["u", "y"]), DataFileError,
        r"is not an .npz archive \(it holds a single .npy array\)",
        ["fit", "npy_named.npz", *FIT], r"'npy_named.npz': is not an .npz archive"),
    Bad("model file nested 100000 deep", lambda d: load_model(d / "deep.json"), ModelFileError,
        r"must not be nested this deeply", ["show", "deep.json"],
        r"model file 'deep.json': JSON arrays and objects must not be nested this deeply"),
    Bad("window too large for memory", _fit(n_ac=10_000_000), ValidationError,
        r"the lag window \(n_ac=10000000, n_c=3\) must be small enough for the factor R of \[Phi y\] "
        r"\(10000005 x 10000005 numbers\) to fit in memory; it needs 728 TiB",
        ["fit", "good.csv", "--u", "u", "--y", "y", "--n-ac", "10000000", "--n-c", "3"],
        r"cannot fit good.csv: the lag window \(--n-ac 10000000, --n-c 3\) must be small enough .* it needs 728 TiB"),
    Bad("data of magnitude 1e200", _fit(u=U * 1e200), ValidationError,
        r"u must have a sum of squares below 1.8e\+305 .*; rescale the data",
        ["fit", "huge.npz", *FIT], r"cannot fit huge.npz: u must have a sum of squares below"),
    Bad("csv cell with an underscore", lambda d: read_columns(d / "underscore.csv", ["u", "y"]), DataFileError,
        r"line 5, column 'u': '1_000', which is not a number",
        ["fit", "underscore.csv", *FIT], r"'underscore.csv': line 5, column 'u': '1_000', which is not a number"),
    Bad("boolean u", _fit(u=U > 0), TypeError, r"u must contain real numbers; got booleans \(dtype bool\)",
        ["fit", "bool_u.npz", *FIT], r"'bool_u.npz': array 'u' must hold real numbers; got booleans"),
    Bad("timedelta u", _fit(u=np.arange(N).astype("timedelta64[s]")), TypeError,
        r"u must contain real numbers; got durations \(dtype timedelta64\[s\]\)",
        ["fit", "timedelta_u.npz", *FIT], r"array 'u' must hold real numbers; got dtype timedelta64\[s\]"),
    Bad("OBF prior zero on the window", _fit(n_c=0, kernel=OBF([0.5]), noise_variance=0.1), ValidationError,
        r"kernel must not be zero on the lag window: an OBF kernel with only causal poles and n_inf=0",
        ["fit", "good.csv", "--u", "u", "--y", "y", "--n-ac", "1", "--n-c", "0", "--kernel", "obf", "--poles", "0.5"],
        r"cannot fit good.csv: --kernel must not be zero on the lag window"),
    Bad("restarts without tuning", _fit(kernel=TC(), n_restarts=2), ValidationError,
        r"n_restarts applies to tune='ml' or 'gcv' \(or kernel='obf-auto' or 'auto'\); got n_restarts=2 with tune=None",
        ["fit", "good.csv", *FIT, "--kernel", "tc", "--restarts", "2"], r"--restarts applies to --tune ml/gcv"),
    Bad("model file version true", lambda d: load_model(d / "v_true.json"), ModelFileError,
        r"field 'version' must be an integer; got true", ["show", "v_true.json"], r"field 'version' must be an integer"),
    Bad("model file with an unknown noise variance method", lambda d: load_model(d / "method.json"), ModelFileError,
        r"field 'noise_variance_method' must be one of 'given', 'ls-residuals', 'tuned', 'periods'; got 'guessed'",
        ["show", "method.json"], r"model file 'method.json': field 'noise_variance_method' must be one of"),
    Bad("model file with a negative std", lambda d: load_model(d / "neg_std.json"), ModelFileError,
        r"field 'std' must hold non-negative numbers; got -", ["show", "neg_std.json"], r"field 'std' must hold non-negative"),
    Bad("model file with a covariance that is not PSD", lambda d: load_model(d / "not_psd.json"), ModelFileError,
        r"field 'cov' must be positive semi-definite", ["show", "not_psd.json"], r"field 'cov' must be positive semi-definite"),
    Bad("model file with a duplicate key", lambda d: load_model(d / "dup.json"), ModelFileError,
        r"field 'coef' must appear once in its object; got it twice", ["show", "dup.json"],
        r"model file 'dup.json': field 'coef' must appear once"),
    Bad("truncated .mat file", lambda d: read_columns(d / "truncated.mat", ["u", "y"]), DataFileError,
        r"is not a valid MAT file \(truncated or corrupt\)", ["fit", "truncated.mat", *FIT],
        r"'truncated.mat': is not a valid MAT file \(truncated or corrupt\)$"),
    Bad("sparse .mat variable", lambda d: read_columns(d / "sparse.mat", ["u", "y"]), DataFileError,
        r"variable 'u' is a sparse matrix; save it full", ["fit", "sparse.mat", *FIT],
        r"'sparse.mat': variable 'u' is a sparse matrix; save it full$"),
    Bad("reference with a nan", lambda d: apply_fir(load_model(d / "good.json").result, [0.0, 1.0, np.nan]),
        ValidationError, r"r must be finite; got nan at index 2",
        ["apply", "good.json", "nan_ref.csv"], r"'nan_ref.csv': line 4, column 'r': must be finite; got 'nan'"),
]


def test_table_is_large_and_unique():
    assert len(BAD) >= 30
    assert len({b.id for b in BAD}) == len(BAD)


@pytest.mark.parametrize("bad", BAD, ids=[b.id for b in BAD])
def test_bad_input_through_the_api(files, bad):
    with pytest.raises(bad.exc, match=bad.api_match) as info:
        bad.api(files)
    assert isinstance(info.value, (ValueError, TypeError))
    assert "\n" not in str(info.value)


def _main(args):
    from ffid.cli import main

    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from parse_args
        return exc.code


@pytest.mark.parametrize("bad", BAD, ids=[b.id for b in BAD])
def test_bad_input_through_the_cli(files, monkeypatch, capsys, bad):
    monkeypatch.chdir(files)
    before = sorted(p.name for p in files.iterdir())
    status = _main(bad.cli)
    captured = capsys.readouterr()
    assert status == 2, captured.err
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffid: error: "), captured.err
    assert re.search(bad.cli_match, lines[0]), lines[0]
    assert captured.out == ""
    assert sorted(p.name for p in files.iterdir()) == before  # nothing written


#: One row of each kind (signal, window, poles, hyperparameters, names, model file, data file),
#: through the installed console script.
SCRIPT_SAMPLE = ("nan in u", "all-zero u, ReLS", "non-integer n_c", "an infinite pole",
                 "scale bounds that exclude the start", "misspelt option", "model file of another version",
                 ".mat file without the named variable", "model file nested 100000 deep", "window too large for memory")


def test_bad_input_through_the_console_script(files):
    from concurrent.futures import ThreadPoolExecutor

    assert FFID is not None, "the ffid console script is not installed (pip install -e '.[test]')"
    rows = [b for b in BAD if b.id in SCRIPT_SAMPLE]
    assert len(rows) == len(SCRIPT_SAMPLE)

    def run(b):
        return subprocess.run([FFID, *b.cli], capture_output=True, text=True, cwd=files, timeout=600)

    with ThreadPoolExecutor(max_workers=4) as pool:
        procs = list(pool.map(run, rows))
    for b, proc in zip(rows, procs):
        assert proc.returncode == 2, (b.id, proc.stderr)
        lines = proc.stderr.splitlines()
        assert len(lines) == 1, (b.id, proc.stderr)
        assert re.search(b.cli_match, lines[0]), (b.id, lines[0])
        assert proc.stdout == ""


# ------------------------------------------------------ constant input: a warning


def test_constant_input_warning_through_the_cli_is_one_line(tmp_path, monkeypatch, capsys):
    _csv(tmp_path / "c.csv", "u,y", [(2.0, 3.0 + 0.01 * np.sin(i)) for i in range(60)])
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # as for the console script (pytest turns warnings into errors)
        status = _main(["fit", "c.csv", *FIT, "--edges", "valid", "--noise-variance", "0.01", "-q"])
    captured = capsys.readouterr()
    assert status == 0
    assert captured.err.splitlines() == [
        "ffid: warning: the regressor Phi is rank deficient to working precision; least squares returns "
        "the minimum-norm solution (SVD) instead of the unique one"
    ]


# ------------------------------------------------------------------ files


def _listing(d):
    return sorted(p.name for p in Path(d).iterdir())


def test_fit_output_is_written_atomically_and_a_failed_write_leaves_nothing(tmp_path, monkeypatch, capsys):
    _csv(tmp_path / "d.csv", "u,y", zip(U.tolist(), Y.tolist()))
    monkeypatch.chdir(tmp_path)

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    assert _main(["fit", "d.csv", *FIT, "--out", "m.json", "-q"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "No space left on device" in err[0]
    assert _listing(tmp_path) == ["d.csv"]  # no model, no temporary
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    assert _main(["fit", "d.csv", *FIT, "--out", "m.json", "-q"]) == 0
    assert _listing(tmp_path) == ["d.csv", "m.json"]
    assert load_model(tmp_path / "m.json").result.coef.shape == (5,)


def test_a_failed_figure_leaves_no_file_and_keeps_an_older_one(tmp_path, monkeypatch, capsys):
    import matplotlib.figure

    _csv(tmp_path / "d.csv", "u,y", zip(U.tolist(), Y.tolist()))
    (tmp_path / "fig.png").write_bytes(b"old figure")
    monkeypatch.chdir(tmp_path)

    def broken_savefig(self, *args, **kwargs):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken_savefig)
    assert _main(["fit", "d.csv", *FIT, "--plot", "fig.png", "--out", "m.json", "-q"]) == 2
    capsys.readouterr()
    assert _listing(tmp_path) == ["d.csv", "fig.png"]  # no model file either: the figure comes first
    assert (tmp_path / "fig.png").read_bytes() == b"old figure"


@pytest.mark.parametrize("command", [
    ["apply", "m.json", "m.json", "--column", "coef", "--out", "m.json"],
    ["fit", "d.csv", *FIT, "--out", "./d.csv"],
    ["report", "d.csv", *FIT, "--out", "d.csv"],
])
def test_outputs_never_overwrite_an_input(tmp_path, monkeypatch, capsys, command):
    _csv(tmp_path / "d.csv", "u,y", zip(U.tolist(), Y.tolist()))
    save_model(fit_fir(U, Y, n_ac=1, n_c=3), tmp_path / "m.json")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.chdir(tmp_path)
    assert _main(command) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
