"""Model files of format 1 written before the package restructuring still read, and round-trip.

The files in ``tests/data`` were written by ffid at commit 32f62f3 with
``tests/data/make_format1_models.py`` (see ``tests/data/README.md``).
"""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

from ffid import load_model

DATA = Path(__file__).parent.parent / "data"
FILES = sorted(DATA.glob("format1_*.json"))


def test_the_files_are_there():
    assert [p.name for p in FILES] == ["format1_ls.json", "format1_obf_auto.json", "format1_twosided_tuned.json"]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_a_format1_file_reads_and_is_written_again_unchanged(path, tmp_path):
    model = load_model(path)
    assert model.version == 1
    again = model.save(tmp_path / path.name)
    assert again.read_text() == path.read_text()


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_the_current_ffid_fits_the_same_models(path, tmp_path):
    """The script that wrote the files, run with the current ffid: the same fields and kernels,
    the same numbers to rounding (BLAS may differ in the last bits between machines)."""
    argv = sys.argv
    sys.argv = ["make_format1_models.py", str(tmp_path)]
    try:
        runpy.run_path(str(DATA / "make_format1_models.py"), run_name="__main__")
    finally:
        sys.argv = argv
    old, new = json.loads(path.read_text()), json.loads((tmp_path / path.name).read_text())
    # ffid now records what the band holds (band_method), and gives least squares its covariance
    assert [k for k in new if k != "band_method"] == list(old)
    for key in ("format", "version", "command", "dt", "n_ac", "n_c", "lags", "noise_variance_method", "edges",
                "n_samples", "n_records"):
        assert new[key] == old[key], key
    # A tuned model's optimum moves with the tuner's stopping rules where the log ML is flat
    # (obf-auto: 4e-8 nats higher since the tuner stops on f - f(start), coefficients 4.5e-7
    # off); its log ML is compared to 1e-10 below, or to 1e-5 nats for obf-auto, whose
    # pole gradient is analytic now (issue 17) where it was central differences of the basis:
    # the optimiser stops 2e-6 nats away on the flat optimum.
    tuned = old["tuning"] is not None
    rtol = 1e-5 if tuned else 1e-8
    np.testing.assert_allclose(new["coef"], old["coef"], rtol=0 if tuned else rtol,
                               atol=rtol * np.max(np.abs(old["coef"])) if tuned else 1e-12)
    if old["std"] is not None and not tuned:
        np.testing.assert_allclose(new["std"], old["std"], rtol=rtol, atol=0)
    if old["std"] is not None and tuned:
        # the band now adds the tuned hyperparameters' uncertainty (docs/uncertainty.md): wider overall
        # (a tap may narrow: the posterior variance averaged over the hyperparameters' spread)
        assert new["band_method"] == "posterior+hyperparameters"
        assert np.sum(np.square(new["std"])) > np.sum(np.square(old["std"]))
    if old["kernel"] is not None:
        assert new["kernel"].keys() == old["kernel"].keys()
        assert new["kernel"]["name"] == old["kernel"]["name"]
        assert new["log_marginal_likelihood"] == pytest.approx(old["log_marginal_likelihood"], rel=1e-10,
                                                               abs=1e-5 if "obf_auto" in path.name else 0)
    if old["tuning"] is not None:
        assert new["tuning"].keys() == old["tuning"].keys()
        assert new["tuning"]["method"] == old["tuning"]["method"]
        assert new["tuning"]["value"] == pytest.approx(old["tuning"]["value"], rel=1e-10,
                                                       abs=1e-5 if "obf_auto" in path.name else 0)
