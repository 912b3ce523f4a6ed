"""Every field of a model file is checked against docs/model-file.md (issue 18, item 7)."""

import json

import numpy as np
import pytest

import ffid
from ffid.kernels import TC
from ffid.io.modelfile import ModelFileError, load_model, model_to_dict, save_model

RNG = np.random.default_rng(71)
U = RNG.standard_normal(200)
Y = np.convolve(U, [0.3, 1.0, 0.5])[1:201] + 0.05 * RNG.standard_normal(200)


@pytest.fixture(scope="module")
def docs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fields")
    save_model(ffid.fit_fir(U, Y, n_ac=1, n_c=2), d / "ls.json")
    save_model(ffid.fit_fir(U, Y, n_ac=1, n_c=2, kernel=TC()), d / "rels.json", include_cov=True)
    return {"ls": json.loads((d / "ls.json").read_text()), "rels": json.loads((d / "rels.json").read_text())}


def _write(tmp_path, doc):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    return path


def _cov_with(cov, i, j, value):
    c = [list(row) for row in cov]
    c[i][j] = value
    return c


CHANGES = [
    ("ls", "version", True, r"field 'version' must be an integer; got true"),
    ("ls", "version", 1.0, r"field 'version' must be an integer; got 1.0"),
    ("ls", "format", ["ffid-model"], r"is not an ffid model file"),
    ("ls", "noise_variance_method", "guessed", r"field 'noise_variance_method' must be one of 'given', 'ls-residuals', "
                                               r"'tuned', 'periods'; got 'guessed'"),
    ("ls", "noise_variance_method", "tuned", r"field 'noise_variance_method' cannot be 'tuned' for a least-squares model"),
    ("ls", "log_marginal_likelihood", 3.5, r"field 'log_marginal_likelihood' must be null for a least-squares model"),
    ("ls", "lags", [-1, 0, True, 2], r"field 'lags' must be the integers -1..2"),
    ("ls", "lags", [-1, 0.0, 1, 2], r"field 'lags' must be the integers -1..2"),
    ("ls", "n_samples", 0, r"field 'n_samples' must be an integer >= 1"),
    ("ls", "n_records", True, r"field 'n_records' must be an integer >= 1; got true"),
    ("ls", "edges", ["zero"], r"field 'edges' must be one of 'zero', 'valid'"),
    ("ls", "dt", -1.0, r"field 'dt' must be null or a positive number"),
    ("ls", "tuning", [1], r"field 'tuning' must be null or an object"),
    ("ls", "selection", "tc-ml", r"field 'selection' must be null or an object"),
]


@pytest.mark.parametrize("which, key, value, pattern", CHANGES, ids=[f"{k}={v!r}" for _, k, v, _ in CHANGES])
def test_a_malformed_field_is_refused_naming_the_file_and_field(tmp_path, docs, which, key, value, pattern):
    path = _write(tmp_path, {**docs[which], key: value})
    with pytest.raises(ModelFileError, match=r"^model file '.*m.json': " + pattern):
        load_model(path)


def test_more_records_than_rows_is_refused(tmp_path, docs):
    path = _write(tmp_path, {**docs["ls"], "n_records": 3, "n_samples": 2})
    with pytest.raises(ModelFileError, match=r"field 'n_samples' must be an integer >= 3; got 2"):
        load_model(path)


def test_negative_std_is_refused(tmp_path, docs):
    doc = {**docs["rels"], "cov": None}
    doc["std"] = [-s if i == 2 else s for i, s in enumerate(doc["std"])]
    with pytest.raises(ModelFileError, match=r"field 'std' must hold non-negative numbers; got -[0-9.e-]+ at lag 1$"):
        load_model(_write(tmp_path, doc))


def test_asymmetric_cov_is_refused(tmp_path, docs):
    cov = docs["rels"]["cov"]
    doc = {**docs["rels"], "cov": _cov_with(cov, 0, 1, cov[0][1] * (1 + 1e-6))}
    with pytest.raises(ModelFileError, match=r"field 'cov' must be symmetric \(to a relative 1e-12\); got cov\[0\]\[1\]"):
        load_model(_write(tmp_path, doc))


def test_cov_symmetric_to_round_off_is_accepted(tmp_path, docs):
    cov = docs["rels"]["cov"]
    doc = {**docs["rels"], "cov": _cov_with(cov, 0, 1, float(np.nextafter(cov[0][1], np.inf)))}
    assert load_model(_write(tmp_path, doc)).has_cov


def test_a_cov_that_is_not_psd_is_refused(tmp_path, docs):
    n = len(docs["rels"]["coef"])
    cov = np.eye(n) * 1e-4
    cov[0, 1] = cov[1, 0] = 2e-4  # eigenvalues -1e-4 and 3e-4 in the first block
    std = np.sqrt(np.diag(cov)).tolist()
    doc = {**docs["rels"], "cov": cov.tolist(), "std": std}
    with pytest.raises(ModelFileError, match=r"field 'cov' must be positive semi-definite \(smallest eigenvalue "
                                             r">= -1e-10 times the largest\); got eigenvalues from -0.0001 to 0.0003"):
        load_model(_write(tmp_path, doc))
    cov[0, 0] = -1e-4
    with pytest.raises(ModelFileError, match=r"field 'cov' must be positive semi-definite; got a negative variance"):
        load_model(_write(tmp_path, {**doc, "cov": cov.tolist()}))


def test_std_must_match_the_cov(tmp_path, docs):
    doc = dict(docs["rels"])
    doc["std"] = [s * (1.001 if i == 0 else 1.0) for i, s in enumerate(doc["std"])]
    with pytest.raises(ModelFileError, match=r"field 'std' must equal the square roots of the diagonal of 'cov' "
                                             r"\(to a relative 1e-08\); got std .* at lag -1$"):
        load_model(_write(tmp_path, doc))


def test_duplicate_keys_are_refused(tmp_path, docs):
    text = json.dumps(docs["ls"])
    path = tmp_path / "dup.json"
    path.write_text(text[:-1] + ', "noise_variance": 99.0}')
    with pytest.raises(ModelFileError, match=r"^model file '.*dup.json': field 'noise_variance' must appear once "
                                             r"in its object; got it twice$"):
        load_model(path)
    doc = {**docs["rels"], "kernel": None}
    text = json.dumps({**docs["rels"]})
    path.write_text(text.replace('"name": "TC"', '"name": "TC", "name": "SS"'))
    with pytest.raises(ModelFileError, match=r"field 'name' must appear once"):
        load_model(path)
    assert doc  # the document itself is unchanged


def test_deep_nesting_is_refused_without_recursion_error(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ModelFileError, match=r"must not be nested this deeply"):
        load_model(path)
    path.write_text('{"a": ' * 100_000 + "1" + "}" * 100_000)
    with pytest.raises(ModelFileError, match=r"must not be nested this deeply"):
        load_model(path)


def test_files_written_by_ffid_load_for_every_kernel_and_cov(tmp_path):
    from tests.kernels.cases import kernels

    for kernel in kernels():
        res = ffid.fit_fir(U, Y, n_ac=3, n_c=4, kernel=kernel)
        m = load_model(save_model(res, tmp_path / "k.json", include_cov=True))
        assert np.array_equal(m.result.cov, res.cov)


def test_non_finite_results_are_refused_by_the_writer_naming_the_field():
    res = ffid.fit_fir(U, Y, n_ac=1, n_c=2)
    bad = type(res)(**{**{f: getattr(res, f) for f in res.__dataclass_fields__}, "noise_variance": float("inf")})
    with pytest.raises(ffid.ValidationError, match=r"^result.noise_variance must be finite to be saved .*; got inf$"):
        model_to_dict(bad)


def test_a_round_off_negative_variance_written_by_ffid_loads(tmp_path, docs):
    # a singular posterior can give a variance of -1e-30: FIRResult.std clips it to 0, and the file loads
    doc = dict(docs["rels"])
    cov = [list(row) for row in doc["cov"]]
    big = max(max(abs(x) for x in row) for row in cov)
    for j in range(len(cov)):
        cov[0][j] = cov[j][0] = 0.0
    cov[0][0] = -1e-14 * big
    std = [0.0, *doc["std"][1:]]
    m = load_model(_write(tmp_path, {**doc, "cov": cov, "std": std}))
    assert m.std[0] == 0.0 and m.result.cov[0, 0] < 0
    cov[0][0] = -1e-8 * big
    with pytest.raises(ModelFileError, match=r"field 'cov' must be positive semi-definite; got a negative variance"):
        load_model(_write(tmp_path, {**doc, "cov": cov, "std": std}))
