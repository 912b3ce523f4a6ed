"""Booleans, durations and dates are not signals (issue 18, item 6); memory is checked before allocating."""

import numpy as np
import pytest

import ffid
from ffid import LagWindow, RegressionData
from ffid.regression.regressor import regressor
from ffid.util.validation import ValidationError, as_real_array, as_signal, require_memory

U = np.random.default_rng(3).standard_normal(30)


@pytest.mark.parametrize("x, what", [
    (np.ones(5, dtype=bool), r"booleans \(dtype bool\)"),
    ([True, False, True], r"booleans \(dtype bool\)"),
    (np.arange(5).astype("timedelta64[s]"), r"durations \(dtype timedelta64\[s\]\)"),
    (np.arange(5).astype("datetime64[D]"), r"dates \(dtype datetime64\[D\]\)"),
])
@pytest.mark.parametrize("check", [as_signal, as_real_array])
def test_non_numbers_are_refused_with_the_argument_named(check, x, what):
    with pytest.raises(TypeError, match=rf"^u must contain real numbers; got {what}$"):
        check(x, "u")


def test_fit_fir_refuses_a_boolean_input():
    with pytest.raises(TypeError, match=r"^u must contain real numbers; got booleans"):
        ffid.fit_fir(U > 0, U, n_ac=1, n_c=1)
    with pytest.raises(TypeError, match=r"^y\[1\] must contain real numbers; got durations"):
        ffid.fit_fir([U, U], [U, np.arange(30).astype("timedelta64[s]")], n_ac=1, n_c=1)


def test_integers_are_still_signals():
    assert as_signal(np.arange(4, dtype=np.int16), "u").dtype == np.float64


def test_require_memory_names_the_argument_and_the_size():
    with pytest.raises(ValidationError, match=r"^n must be small enough for A \(1000000000 x 1000000000 numbers\) "
                                              r"to fit in memory; it needs 7.11e\+03 PiB, more than the"):
        require_memory((10**9, 10**9), "n", "A")
    require_memory((10, 10), "n", "A")  # small: no error


@pytest.mark.parametrize("call", [
    lambda: ffid.fit_fir(U, U, n_ac=10_000_000, n_c=1),
    lambda: RegressionData.from_signals(U, U, LagWindow(10_000_000, 1)),
    lambda: regressor(np.ones(10**7), LagWindow(10**6, 10**6)),
], ids=["fit_fir", "RegressionData", "regressor"])
def test_a_window_too_large_for_memory_is_refused_before_allocating(call):
    with pytest.raises(ValidationError, match=r"^the lag window \(n_ac=10+, n_c=\d+\).* must be small enough for "
                                              r".* to fit in memory; it needs .* TiB, more than the"):
        call()


def test_data_of_extreme_magnitude_are_refused_not_inf():
    with pytest.raises(ValidationError, match=r"^u must have a sum of squares below 1.8e\+305 .*; got 10\^401.6 "
                                              r"\(largest \|u\| = 3.32e\+200\); rescale the data$"):
        ffid.fit_fir(U * 1e200, U, n_ac=1, n_c=1)
    with pytest.raises(ValidationError, match=r"^y must have a sum of squares below"):
        ffid.fit_fir(U, U * 1e160, n_ac=1, n_c=1)
    # large but representable magnitudes are fitted, and scale exactly
    a = ffid.fit_fir(U, U + 0.1 * np.roll(U, 1), n_ac=1, n_c=1)
    b = ffid.fit_fir(U * 1e100, (U + 0.1 * np.roll(U, 1)) * 1e100, n_ac=1, n_c=1)
    assert np.allclose(a.coef, b.coef, rtol=1e-12) and np.isfinite(b.noise_variance)
    assert np.isclose(b.noise_variance, a.noise_variance * 1e200, rtol=1e-10)
