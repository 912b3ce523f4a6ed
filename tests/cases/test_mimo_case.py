"""The MIMO case study (ffid.cases.mimo, ffid reproduce mimo) and the issue's targets on the
two-axis stand-in: N = 1000, 201 taps per pair, a non-minimum-phase transmission zero."""

import json
import warnings

import numpy as np
import pytest

import ffid
from ffid.cases.twoaxis import twoaxis_experiment


@pytest.fixture(scope="module")
def experiment():
    return twoaxis_experiment(0)


def _fit(ex, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ffid.estimation.BoundaryWarning)
        return ffid.fit_fir(ex.y, ex.r_measured, n_ac=ex.n_ac, n_c=ex.n_c, **kw)


def test_least_squares_and_tc_by_marginal_likelihood_reach_their_targets(experiment):
    ls = _fit(experiment)
    assert 60 < experiment.coefficient_fit(ls) < 72  # the reference: LS 66 %
    # the independent reference computation of tests/cases/test_twoaxis.py reaches 92.7 % (seed 0)
    for kw in (dict(kernel=ffid.TC(), tune="ml"),
               dict(kernel=ffid.TwoSided(causal=ffid.TC(), anticausal=ffid.TC()), tune="ml", per_pair=True)):
        res = _fit(experiment, **kw)
        assert experiment.coefficient_fit(res) >= 89
        assert all(t.converged for t in res.tuning)


@pytest.mark.slow
def test_obf_with_poles_shared_from_data_reaches_its_target(experiment):
    res = _fit(experiment, kernel="obf-auto")
    assert experiment.coefficient_fit(res) >= 89
    poles = res.pole_search.poles
    assert any(abs(z) > 1 for z in poles) and all(k.kernel.poles == res.kernels[0].kernel.poles for k in res.kernels)


@pytest.mark.slow
def test_reproduce_mimo_writes_its_files(tmp_path):
    from ffid.cli import main

    out = tmp_path / "mimo"
    assert main(["reproduce", "mimo", "--out", str(out)]) == 0
    from ffid.cases.mimo import MIMO_FILES, RELS_TC
    assert sorted(p.name for p in out.iterdir()) == sorted(MIMO_FILES)
    results = json.loads((out / "results.json").read_text())
    assert results["summary"]["coefficient_fit"][RELS_TC] >= 89
    norms = results["summary"]["tracking_norm2"]["second task"]
    # feedforward from the task experiment reduces the error of both axes against none
    assert np.all(np.array(norms[RELS_TC]) < 0.1 * np.array(norms["no feedforward"]))
