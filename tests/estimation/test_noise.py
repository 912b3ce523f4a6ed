"""The noise-variance option, resolved in one place (ffid.estimation.noise)."""

import re

import numpy as np
import pytest

import ffid
from ffid import TC, LagWindow, RegressionData, ValidationError, fit_fir, regressor
from ffid.estimation.noise import NoiseVariance, estimated_noise_variance, resolve_noise_variance


def test_noise_estimate_needs_more_rows_than_coefficients():
    rng = np.random.default_rng(13)
    u, y = rng.standard_normal(20), rng.standard_normal(20)
    with pytest.raises(ValidationError, match="noise_variance='estimate' needs more regression rows"):
        fit_fir(u, y, n_ac=10, n_c=10, kernel=TC())
    # with a given noise variance ReLS works on short records
    res = fit_fir(u, y, n_ac=10, n_c=10, kernel=TC(), noise_variance=0.1)
    assert np.all(np.isfinite(res.coef))
    with pytest.raises(ValidationError, match="least squares needs at least n_theta=21"):
        fit_fir(u, y, n_ac=10, n_c=10, noise_variance=0.1)


# ------------------------------------------------------------------ resolve_noise_variance


def _regression(seed=3, n=80, n_ac=2, n_c=3, edges="zero", y=None):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    if y is None:
        y = regressor(u, w) @ (0.7 ** np.abs(w.lags)) + 0.2 * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w, edges=edges), regressor(u, w, edges=edges), \
        y if edges == "zero" else y[w.n_c: n - w.n_ac]


CRITERIA = pytest.mark.parametrize("criterion", [None, "ml", "gcv"], ids=["fit", "ml", "gcv"])


@CRITERIA
@pytest.mark.parametrize("given", [0.3, 2, np.float32(0.5)], ids=["float", "int", "float32"])
def test_a_given_noise_variance_is_used_as_is(criterion, given):
    data, *_ = _regression()
    nv = resolve_noise_variance(data, given, criterion=criterion)
    assert nv == NoiseVariance(float(given), "given") and type(nv.value) is float
    assert not nv.tuned


@CRITERIA
@pytest.mark.parametrize("edges", ["zero", "valid"])
def test_the_estimate_is_the_least_squares_residual_over_the_degrees_of_freedom(criterion, edges):
    data, phi, y = _regression(edges=edges)
    _, rss, rank, _ = np.linalg.lstsq(phi, y, rcond=None)
    assert rank == phi.shape[1]
    nv = resolve_noise_variance(data, "estimate", criterion=criterion)
    assert nv.method == "ls-residuals" and not nv.tuned
    assert nv.value == pytest.approx(rss[0] / (phi.shape[0] - phi.shape[1]), rel=1e-10)
    assert nv.value == estimated_noise_variance(data)


def test_tune_starts_from_the_least_squares_estimate():
    data, phi, y = _regression()
    _, rss, *_ = np.linalg.lstsq(phi, y, rcond=None)
    nv = resolve_noise_variance(data, "tune", criterion="ml")
    assert nv.method == "tuned" and nv.tuned
    assert nv.value == pytest.approx(rss[0] / (phi.shape[0] - phi.shape[1]), rel=1e-10)


def test_tune_starts_from_the_output_power_without_residual_degrees_of_freedom():
    data, phi, y = _regression(n=10, n_ac=5, n_c=5)  # 10 rows, 11 coefficients
    nv = resolve_noise_variance(data, "tune", criterion="ml")
    assert nv.tuned and nv.value == pytest.approx(float(y @ y) / 10, rel=1e-12)


@pytest.mark.parametrize("option, criterion, data_kw, exc, message", [
    (0.0, None, {}, ValidationError, "noise_variance must be a positive finite number; got 0.0"),
    (-1, "ml", {}, ValidationError, "noise_variance must be a positive finite number; got -1.0"),
    (np.inf, None, {}, ValidationError, "noise_variance must be a positive finite number; got inf"),
    (np.nan, "gcv", {}, ValidationError, "noise_variance must be a positive finite number; got nan"),
    (True, None, {}, ValidationError, "noise_variance must be a positive finite number; got True"),
    (None, None, {}, ValidationError, "noise_variance must be a positive finite number; got None"),
    ("mle", None, {}, ValidationError, "noise_variance must be one of 'estimate', 'tune', 'auto'; got 'mle'"),
    ("tune", None, {}, ValidationError,
     "noise_variance='tune' needs tune='ml' (CLI: --noise-variance tune --tune ml); got tune=None"),
    ("tune", "gcv", {}, ValidationError,
     "noise_variance='tune' is for tune='ml'; got tune='gcv': GCV and cross-validation depend only on the ratio "
     "of kernel scale and noise variance, so give noise_variance as a number, 'estimate' or 'auto' "
     "(CLI: --noise-variance VALUE|estimate|auto)"),
    ("tune", "cv", {}, ValidationError,
     "noise_variance='tune' is for tune='ml'; got tune='cv': GCV and cross-validation depend only on the ratio "
     "of kernel scale and noise variance, so give noise_variance as a number, 'estimate' or 'auto' "
     "(CLI: --noise-variance VALUE|estimate|auto)"),
    ("tune", "ml", {"y": np.zeros(80)}, ValidationError,
     "noise_variance='tune' needs a y that is not identically zero on the regression rows; got an all-zero y "
     "(give noise_variance as a number)"),
    ("estimate", None, {"n": 10, "n_ac": 5, "n_c": 5}, ValidationError,
     "noise_variance='estimate' needs more regression rows than coefficients (N > n_theta=11); got N=10. "
     "Give noise_variance as a number, or tune it (Python: noise_variance=\"tune\" with tune=\"ml\"; "
     "CLI: --noise-variance tune --tune ml)"),
    ("estimate", "ml", {"y": np.zeros(80)}, ValidationError,
     "noise_variance='estimate' found zero least-squares residual (noise-free data?); give noise_variance as a "
     "positive number"),
], ids=["zero", "negative", "inf", "nan", "bool", "None", "unknown word", "tune without tuning", "tune with gcv",
        "tune with cv", "tune zero y", "estimate too few rows", "estimate zero residual"])
def test_bad_options_are_refused_with_their_message(option, criterion, data_kw, exc, message):
    data, *_ = _regression(**data_kw)
    with pytest.raises(exc, match="^" + re.escape(message) + "$"):
        resolve_noise_variance(data, option, criterion=criterion)


def _constant_input_data():
    """A constant input on the valid rows: three equal columns, so Phi has rank one and the
    least-squares residual is the centred sum of squares of y (closed form)."""
    u = np.full(50, 2.0)
    y = 3.0 + 0.1 * np.random.default_rng(4).standard_normal(50)
    rows = y[1:49]
    return RegressionData.from_signals(u, y, LagWindow(1, 1), edges="valid"), float(np.sum((rows - rows.mean()) ** 2))


def test_the_estimate_from_a_rank_deficient_regressor_warns():
    data, _ = _constant_input_data()
    with pytest.warns(ffid.NumericalWarning, match="rank deficient.*minimum-norm one"):
        value = resolve_noise_variance(data, "estimate").value
    assert value > 0


def test_the_estimate_from_a_rank_deficient_regressor_is_the_least_squares_residual():
    """rss_ls = R[-1, -1]^2 of the unpivoted QR is below the least-squares minimum here (round-off
    directions of R_phi absorb part of y: 0.485 against 0.516); ls_residual and the estimate are
    the minimum (closed form: the centred sum of squares of y)."""
    from ffid.estimation.least_squares import ls_residual

    data, rss = _constant_input_data()
    phi = regressor(np.full(50, 2.0), LagWindow(1, 1), edges="valid")
    assert np.linalg.matrix_rank(phi) == 1
    with pytest.warns(ffid.NumericalWarning):
        value = resolve_noise_variance(data, "estimate").value
    assert data.rss_ls < 0.99 * rss
    assert ls_residual(data) == pytest.approx(rss, rel=1e-8)
    assert value == pytest.approx(rss / (48 - 3), rel=1e-8)
