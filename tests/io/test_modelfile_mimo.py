"""Model files of version 2 (several inputs and outputs): exact round trips and clear refusals."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import ffid
from ffid.estimation.tuning import BoundaryWarning
from ffid.io.modelfile import (MIMO_MODEL_FILE_VERSION, ModelFileError, SavedMIMOModel, SavedModel, load_model,
                               mimo_model_to_dict, model_from_dict, model_to_dict, save_model)
from ffid.kernels import TC

N_AC, N_C = 3, 5


@pytest.fixture(scope="module")
def data():
    """Two inputs, two outputs, coupled, with a little noise correlated across the outputs."""
    rng = np.random.default_rng(16)
    n = 300
    u = rng.standard_normal((n, 2))
    e = rng.standard_normal((n, 2)) @ np.array([[0.05, 0.0], [0.02, 0.04]])
    y = np.stack([np.convolve(u[:, 0], [0.3, 1.0, 0.5])[1:n + 1] + 0.3 * u[:, 1],
                  u[:, 1] - 0.2 * np.roll(u[:, 0], 1)], axis=1) + e
    return u, y


FITS = {
    "ls": dict(kernel=None),
    "tc": dict(kernel=TC(scale=1.0, decay=0.5), noise_variance=0.003),
    "tc-full": dict(kernel=TC(scale=1.0, decay=0.5), noise_covariance="full"),
    "tc-ml-per-pair": dict(kernel=TC(), tune="ml", per_pair=True),
    "obf-auto": dict(kernel="obf-auto"),
}


@pytest.fixture(scope="module")
def fits(data):
    u, y = data
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)  # tuned scales may end on a bound at this size
        for name, kwargs in FITS.items():
            out[name] = ffid.fit_fir(u, y, n_ac=N_AC, n_c=N_C, **kwargs)
    return out


@pytest.mark.parametrize("name", list(FITS))
@pytest.mark.parametrize("include_cov", [False, True])
def test_a_mimo_model_round_trips(tmp_path, data, fits, name, include_cov):
    u, _ = data
    res = fits[name]
    path = save_model(res, tmp_path / "m.json", dt=0.001, command="ffid fit d.csv", include_cov=include_cov)
    doc = json.loads(path.read_text())
    assert doc["version"] == MIMO_MODEL_FILE_VERSION == 2
    m = load_model(path)
    assert isinstance(m, SavedMIMOModel) and m.version == 2
    assert (m.dt, m.command, m.ffid_version) == (0.001, "ffid fit d.csv", ffid.__version__)
    r = m.result
    assert r.coef.shape == (2, 2, N_AC + N_C + 1)
    assert np.array_equal(r.coef, res.coef)
    assert np.array_equal(r.lags, res.lags)
    assert np.array_equal(m.std, res.std)
    assert np.array_equal(r.noise_covariance, res.noise_covariance)
    assert np.array_equal(r.rotation, res.rotation)
    assert r.noise_covariance_method == res.noise_covariance_method
    assert r.kernels == res.kernels
    assert [x.noise_variance for x in r.rows] == [x.noise_variance for x in res.rows]
    assert r.log_marginal_likelihood == res.log_marginal_likelihood
    assert (r.n_samples, r.n_records, r.edges) == (res.n_samples, res.n_records, res.edges)
    assert np.array_equal(r.predict(u), res.predict(u))
    w = np.linspace(0.01, np.pi, 7)
    assert np.array_equal(r.frequency_response(w), res.frequency_response(w))
    assert m.has_cov is include_cov
    if include_cov:  # the rows' covariances, rotated back: the same covariance and standard deviations
        np.testing.assert_allclose(r.cov, res.cov, rtol=0, atol=1e-15 * np.max(np.abs(res.cov)))
        np.testing.assert_allclose(r.std, res.std, rtol=1e-12)
    else:
        assert r.cov is None and r.std is None
    # the rows' coefficients are V^T coef again
    for k, row in enumerate(r.rows):
        np.testing.assert_allclose(row.coef, res.rows[k].coef, rtol=0, atol=1e-12 * np.max(np.abs(res.coef)))
    # written again: the same bytes
    again = m.save(tmp_path / "again.json")
    assert again.read_text() == path.read_text()


def test_the_shared_poles_and_each_rows_tuning_are_kept(tmp_path, fits):
    res = fits["obf-auto"]
    m = load_model(save_model(res, tmp_path / "m.json"))
    assert m.pole_search["poles"] == [[z.real, z.imag] for z in res.pole_search.poles]
    assert m.pole_search["n_inf"] == res.pole_search.n_inf
    assert [t["value"] for t in m.tuning] == [row.tuning.value for row in res.rows]
    assert m.result.pole_search is None  # informational: not rebuilt into a SharedPoleSearch


def test_model_to_dict_gives_version_2_for_mimo_and_version_1_for_siso(data, fits):
    u, y = data
    assert model_to_dict(fits["tc"]) == mimo_model_to_dict(fits["tc"])
    siso = ffid.fit_fir(u[:, 0], y[:, 0], n_ac=N_AC, n_c=N_C)
    doc = model_to_dict(siso)
    assert doc["version"] == 1 and "n_outputs" not in doc
    assert isinstance(model_from_dict(json.loads(json.dumps(doc))), SavedModel)


def test_the_file_has_one_filter_per_line(tmp_path, fits):
    path = save_model(fits["tc"], tmp_path / "m.json")
    lines = path.read_text().splitlines()
    first = fits["tc"].coef[0, 0]
    assert any(line.strip().rstrip(",") == json.dumps([float(c) for c in first]) for line in lines)


def _doc(fits, **changes):
    doc = json.loads(json.dumps(mimo_model_to_dict(fits["tc"], include_cov=True)))
    doc.update(changes)
    return doc


def _bad_rotation(fits):
    return _doc(fits, rotation=[[1.0, 0.1], [0.0, 1.0]])


def _row_without(fits, key):
    doc = _doc(fits)
    del doc["rows"][1][key]
    return doc


def _bad_std(fits):
    doc = _doc(fits)
    doc["std"][0][1][2] *= 1.01
    return doc


BAD = [
    ("version 2 without n_outputs", lambda f: {k: v for k, v in _doc(f).items() if k != "n_outputs"},
     r"has model-file version 2; this ffid .* reads version 1 .* and version 2 .* no field 'n_outputs'"),
    ("version 3", lambda f: _doc(f, version=3), r"has model-file version 3; this ffid .* reads version 1"),
    ("missing rows", lambda f: {k: v for k, v in _doc(f).items() if k != "rows"}, r"field 'rows' is missing"),
    ("coef of another shape", lambda f: _doc(f, coef=[[[0.0] * 9] * 2]),
     r"field 'coef' must be a 2 x 2 x 9 nested list of finite numbers"),
    ("a string in coef", lambda f: _doc(f, coef=[[["x"] * 9] * 2] * 2), r"field 'coef' must be a 2 x 2 x 9"),
    ("rotation not orthogonal", _bad_rotation, r"field 'rotation' must be an orthogonal matrix"),
    ("one row only", lambda f: _doc(f, rows=_doc(f)["rows"][:1]), r"field 'rows' must be a list of 2 objects"),
    ("a row without its kernel", lambda f: _row_without(f, "kernel"), r"rows\[1\]: field 'kernel' is missing"),
    ("a row without its noise variance", lambda f: _row_without(f, "noise_variance"),
     r"rows\[1\]: field 'noise_variance' is missing"),
    ("std off the covariances", _bad_std, r"field 'std' must equal the standard deviations of the rows' covariances"),
    ("unknown noise covariance method", lambda f: _doc(f, noise_covariance_method="tuned"),
     r"field 'noise_covariance_method' must be one of 'diagonal', 'full-ls-residuals', 'full-given'"),
    ("lags off the window", lambda f: _doc(f, lags=list(range(9))),
     r"field 'lags' must be the integers -3..5 in increasing order"),
]


@pytest.mark.parametrize("make, message", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_a_malformed_version_2_file_is_refused_naming_the_field(tmp_path, fits, make, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(make(fits)))
    with pytest.raises(ModelFileError, match=message):
        load_model(path)


def test_save_model_never_overwrites_an_input(tmp_path, fits):
    data = tmp_path / "d.csv"
    data.write_text("a,b\n1,2\n")
    with pytest.raises(Exception, match="input"):
        save_model(fits["ls"], data, inputs=[data])
    assert data.read_text() == "a,b\n1,2\n"


def test_a_nan_is_refused_before_writing(tmp_path, fits):
    res = fits["ls"]
    bad = type(res)(**{**{f: getattr(res, f) for f in ("lags", "noise_covariance", "noise_covariance_method",
                                                        "rows", "rotation", "n_samples", "n_records", "edges")},
                       "coef": np.full(res.coef.shape, np.nan)})
    with pytest.raises(ffid.util.validation.ValidationError, match=r"result.coef must be finite"):
        save_model(bad, tmp_path / "m.json")
    assert not (tmp_path / "m.json").exists()
