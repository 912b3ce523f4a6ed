"""The immutable result of a fit: prediction, frequency response, covariance on request (ffid.estimation.results)."""

import numpy as np
import pytest

import ffid
from ffid import OBF, TC, RegressionData, ValidationError, fit_fir, regressor
from tests.common import U, Y
from tests.estimation.common import fir_signals
from tests.kernels.cases import kernel_params


def test_predict_and_frequency_response():
    u, y, w, _ = fir_signals(8)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=TC(1.0, 0.7), noise_variance=0.01)
    np.testing.assert_allclose(res.predict(u), regressor(u, w) @ res.coef)
    om = np.linspace(0, np.pi, 7)
    direct = np.array([np.sum(res.coef * np.exp(-1j * x * w.lags)) for x in om])
    np.testing.assert_allclose(res.frequency_response(om), direct, atol=1e-12)
    # in Hz with fs
    np.testing.assert_allclose(res.frequency_response(om / (2 * np.pi) * 50.0, fs=50.0), direct, atol=1e-12)
    assert res.std.shape == (w.n_theta,)
    assert np.all(res.std >= 0)


def test_result_is_immutable():
    u, y, w, _ = fir_signals(9)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=TC(), noise_variance=0.1)
    with pytest.raises(ValueError):
        res.coef[0] = 1.0
    with pytest.raises(AttributeError):
        res.noise_variance = 2.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        res.cov = None  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.cov[0, 0] = 1.0


@kernel_params("tc", "two-sided-tc-dc", "obf-mixed")
def test_covariance_is_formed_on_request_and_kept(kernel):
    """A fit does not form the covariance; the first access does, once; copies and pickles hold it."""
    import copy
    import pickle

    u, y, w, _ = fir_signals(10)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=kernel, noise_variance=0.1)
    assert "cov" not in res.__dict__ and callable(res.cov_source)
    data = RegressionData.from_signals(u, y, w)
    ref = ffid.estimation.solvers.kernel_solve(data, kernel, 0.1).covariance()
    back = pickle.loads(pickle.dumps(res))
    assert isinstance(back.__dict__["cov"], np.ndarray) and isinstance(back.cov_source, np.ndarray)
    cov = res.cov
    assert cov is res.cov  # kept
    np.testing.assert_array_equal(cov, ref)
    np.testing.assert_array_equal(back.cov, ref)
    np.testing.assert_array_equal(copy.deepcopy(res).cov, ref)
    assert "cov" in res.__dict__


def test_to_dict_is_json_ready():
    import json

    u, y, w, _ = fir_signals(10)
    res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=OBF([0.5, 2.0], n_inf=1), noise_variance=0.1)
    text = json.dumps(res.to_dict())
    back = json.loads(text)
    assert back["lags"] == w.lags.tolist()
    assert back["kernel"]["name"] == "OBF"


@pytest.mark.parametrize("w, exc, match", [
    ("fast", TypeError, "w must be an array of real numbers; got str"),
    ([0.1, np.nan], ValidationError, "w must be finite; got nan"),
    ([0.1 + 1j], ValidationError, "w must be real-valued"),
])
def test_frequency_response_validates_its_grid(w, exc, match):
    res = fit_fir(U, Y, n_ac=1, n_c=3)
    with pytest.raises(exc, match=match):
        res.frequency_response(w)
