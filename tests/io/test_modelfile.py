"""The versioned model file (ffid.modelfile): exact round trips and clear refusals."""

import json

import numpy as np
import pytest

import ffid
from ffid.kernels import OBF, TC
from ffid.io.modelfile import MODEL_FILE_VERSION, ModelFileError, kernel_from_dict, kernel_to_dict, load_model, model_to_dict, save_model
from tests.kernels.cases import OBF_POLES_5 as POLES
from tests.kernels.cases import cases, kernels


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(11)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.2, -0.5, 1.0, 0.4, 0.1])[2:302] + 0.05 * rng.standard_normal(300)
    return u, y


@pytest.mark.parametrize("kernel", [None, *kernels()], ids=["LS", *(c.id for c in cases())])
@pytest.mark.parametrize("include_cov", [False, True])
def test_model_file_round_trips_exactly(tmp_path, data, kernel, include_cov):
    u, y = data
    res = ffid.fit_fir(u, y, n_ac=6, n_c=8, kernel=kernel)
    path = save_model(res, tmp_path / "m.json", dt=0.001, command="ffid fit x.csv", include_cov=include_cov)
    m = load_model(path)
    assert np.array_equal(m.result.coef, res.coef)
    assert np.array_equal(m.result.lags, res.lags)
    assert m.result.kernel == res.kernel
    assert m.result.noise_variance == res.noise_variance
    assert m.result.noise_variance_method == res.noise_variance_method
    assert m.result.log_marginal_likelihood == res.log_marginal_likelihood
    assert (m.result.n_samples, m.result.n_records, m.result.edges) == (res.n_samples, res.n_records, res.edges)
    assert (m.dt, m.command, m.ffid_version, m.version) == (0.001, "ffid fit x.csv", ffid.__version__, MODEL_FILE_VERSION)
    # least squares carries the covariance of its estimate like any other model
    assert np.array_equal(m.std, res.std)
    assert m.band_method == res.band_method == ("least-squares" if kernel is None else m.band_method)
    assert m.has_cov is include_cov
    if include_cov:
        assert np.array_equal(m.result.cov, res.cov) and np.array_equal(m.result.std, res.std)
        assert m.result.band_method == res.band_method
    # the loaded model computes what the fitted one does
    w = np.linspace(0.1, 3.0, 7)
    assert np.array_equal(m.result.frequency_response(w), res.frequency_response(w))
    assert not m.result.coef.flags.writeable
    # saving the loaded model again gives the same file
    assert m.save(tmp_path / "again.json").read_text() == path.read_text()


def test_tuned_model_records_its_tuning(tmp_path, data):
    u, y = data
    res = ffid.fit_fir(u, y, n_ac=6, n_c=8, kernel=TC(), tune="ml")
    m = load_model(save_model(res, tmp_path / "m.json"))
    assert m.result.kernel == res.kernel
    assert m.tuning["method"] == "ml" and m.tuning["n_starts"] == 1
    assert m.tuning["value"] == res.tuning.value


def test_auto_model_records_its_selection_and_others_have_no_key(tmp_path, data):
    u, y = data
    res = ffid.fit_fir(u, y, n_ac=6, n_c=8, kernel="auto", candidates=("ls", "ridge-ml"))
    path = save_model(res, tmp_path / "m.json")
    m = load_model(path)
    assert m.selection == json.loads(json.dumps(res.selection.to_dict()))
    assert m.selection["chosen"] == res.selection.chosen.name
    assert m.result.kernel == res.kernel and np.array_equal(m.result.coef, res.coef)
    assert m.save(tmp_path / "again.json").read_text() == path.read_text()
    plain = save_model(ffid.fit_fir(u, y, n_ac=6, n_c=8, kernel=TC()), tmp_path / "plain.json")
    assert "selection" not in json.loads(plain.read_text()) and load_model(plain).selection is None


def test_kernel_dict_is_plain_json_with_pole_pairs():
    k = OBF(POLES, n_inf=1)
    d = kernel_to_dict(k)
    assert d["name"] == "OBF" and d["n_inf"] == 1 and d["poles_bounds"] == "fixed"
    assert d["poles"][0] == [0.6, 0.3]
    assert kernel_from_dict(json.loads(json.dumps(d))) == k


def test_save_refuses_an_input_and_leaves_nothing(tmp_path, data):
    u, y = data
    res = ffid.fit_fir(u, y, n_ac=2, n_c=2)
    src = tmp_path / "data.csv"
    src.write_text("u,y\n")
    with pytest.raises(ffid.ValidationError, match="is also an input file"):
        save_model(res, src, inputs=[src])
    assert src.read_text() == "u,y\n"
    assert not list(tmp_path.glob(".*.tmp"))


def _doc(data):
    u, y = data
    res = ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=OBF(POLES))
    return model_to_dict(res, dt=0.01)


def _edit(**changes):
    def apply(doc):
        for key, value in changes.items():
            if value is _DROP:
                del doc[key]
            else:
                doc[key] = value
        return doc

    return apply


_DROP = object()

BAD = [
    ("version 2", _edit(version=2), r"has model-file version 2; this ffid .* reads version 1"),
    ("no version", _edit(version=_DROP), r"field 'version' is missing"),
    ("other format", _edit(format="something"), r"is not an ffid model file"),
    ("missing coef", _edit(coef=_DROP), r"field 'coef' is missing"),
    ("missing kernel", _edit(kernel=_DROP), r"field 'kernel' is missing"),
    ("short coef", lambda d: {**d, "coef": d["coef"][:-1]}, r"field 'coef' must be a list of 6 finite numbers"),
    ("text coef", lambda d: {**d, "coef": ["a"] * 6}, r"field 'coef' must be a list of 6 finite numbers"),
    ("bad lags", lambda d: {**d, "lags": d["lags"][::-1]}, r"field 'lags' must be the integers -2..3"),
    ("negative noise", _edit(noise_variance=-1.0), r"field 'noise_variance' must be a positive finite number"),
    ("unknown kernel", lambda d: {**d, "kernel": {"name": "Magic"}}, r"unknown kernel name 'Magic'"),
    ("kernel parameter", lambda d: {**d, "kernel": {**d["kernel"], "speed": 1}}, r"kernel OBF has no parameter 'speed'"),
    ("unpaired pole", lambda d: {**d, "kernel": {**d["kernel"], "poles": [[0.5, 0.2]]}},
     r"field 'kernel': poles must come in complex-conjugate pairs"),
    ("pole format", lambda d: {**d, "kernel": {**d["kernel"], "poles": ["0.5"]}}, r"poles must be a list of \[real, imag\] pairs"),
    ("bad edges", _edit(edges="wrap"), r"field 'edges' must be one of 'zero', 'valid'"),
    ("bad dt", _edit(dt=0), r"field 'dt' must be null or a positive number"),
    ("kernel without std", _edit(std=None), r"field 'std' must be a list of 6 numbers"),
    ("cov shape", _edit(cov=[[1.0]]), r"field 'cov' must be null or a 6x6"),
    ("not an object", lambda d: [1, 2], r"must be a JSON object"),
]


@pytest.mark.parametrize("what, edit, pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_model_files_are_refused_with_the_field_named(tmp_path, data, what, edit, pattern):
    path = tmp_path / "model.json"
    path.write_text(json.dumps(edit(_doc(data))))
    with pytest.raises(ModelFileError, match=pattern) as info:
        load_model(path)
    assert "model.json" in str(info.value)


@pytest.mark.parametrize("content, pattern", [
    (None, "no such file"),
    ("{not json", r"is not valid JSON \(.* at line 1, column 2\)"),
    (b"\xff\xfe", "is not a UTF-8 JSON file"),
    ('{"format": "ffid-model", "version": 1, "coef": NaN}', r"field 'ffid_version' is missing"),
])
def test_unreadable_model_files(tmp_path, content, pattern):
    path = tmp_path / "model.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(ModelFileError, match=pattern):
        load_model(path)
