"""Options that were silently ignored or gave an all-zero estimate (issue 18, item 6)."""

import numpy as np
import pytest

import ffid
from ffid import LagWindow, RegressionData, ValidationError, estimate
from ffid.kernels import OBF, TC

RNG = np.random.default_rng(61)
U = RNG.standard_normal(150)
Y = U + 0.4 * np.roll(U, -1) + 0.05 * RNG.standard_normal(150)


def test_an_obf_prior_zero_on_the_window_is_an_error():
    with pytest.raises(ValidationError, match=r"^kernel must not be zero on the lag window: an OBF kernel with only "
                                              r"causal poles and n_inf=0 spans the lags k >= 1, and n_c=0 has none"):
        ffid.fit_fir(U, Y, n_ac=3, n_c=0, kernel=OBF([0.5, 0.3 + 0.2j, 0.3 - 0.2j]))
    with pytest.raises(ValidationError, match=r"must not be zero on the lag window"):
        ffid.KernelFIR(n_ac=3, n_c=0, kernel=OBF([0.5]), tune="ml").fit(U, Y)


@pytest.mark.parametrize("kernel, n_c", [(OBF([0.5]), 1), (OBF([2.0]), 0), (OBF([0.5], n_inf=1), 0)],
                         ids=["causal pole, n_c=1", "anti-causal pole", "pole at infinity"])
def test_an_obf_prior_with_support_on_the_window_is_fitted(kernel, n_c):
    res = ffid.fit_fir(U, Y, n_ac=3, n_c=n_c, kernel=kernel)
    assert np.any(res.coef != 0)


def test_more_poles_at_infinity_than_the_window_holds_warns():
    with pytest.warns(UserWarning, match=r"^the OBF kernel has n_inf=4 poles at infinity, more than n_ac \+ 1 = 3: "
                                         r"they span the lags -3..0 and the window ends at lag -2, so 1 of "
                                         r"them are zero on it \(give n_ac >= n_inf - 1 = 3"):
        wide = ffid.fit_fir(U, Y, n_ac=2, n_c=2, kernel=OBF([0.5], n_inf=4))
    exact = ffid.fit_fir(U, Y, n_ac=2, n_c=2, kernel=OBF([0.5], n_inf=3))  # no warning: lags 0, -1, -2
    assert np.allclose(wide.coef, exact.coef, rtol=1e-10, atol=1e-12)  # the extra function is zero on the window


@pytest.mark.parametrize("kernel", [None, TC()], ids=["LS", "TC"])
def test_restarts_without_tuning_is_an_error(kernel):
    with pytest.raises(ValidationError, match=r"^n_restarts applies to tune='ml' or 'gcv' \(or kernel='obf-auto' or 'auto'\); "
                                              r"got n_restarts=3 with tune=None$"):
        ffid.fit_fir(U, Y, n_ac=1, n_c=1, kernel=kernel, n_restarts=3)
    data = RegressionData.from_signals(U, Y, LagWindow(1, 1))
    with pytest.raises(ValidationError, match=r"n_restarts applies to tune="):
        estimate(data, kernel=kernel, n_restarts=1)


def test_restarts_with_tuning_still_work():
    res = ffid.fit_fir(U, Y, n_ac=1, n_c=1, kernel=TC(), tune="ml", n_restarts=1, rng=0)
    assert len(res.tuning.starts) == 2


def test_a_noise_estimate_that_overflows_is_refused(monkeypatch):
    import ffid.estimation.fit as fit

    real = fit.resolve_noise_variance
    monkeypatch.setattr(fit, "resolve_noise_variance", lambda data, option: type(real(data, option))(np.inf,
                                                                                                       "ls-residuals"))
    with pytest.raises(ValidationError, match=r"^the noise variance estimate \(least-squares residuals\) must be "
                                              r"finite; got inf \(the data's magnitude overflows double precision"):
        ffid.fit_fir(U, Y, n_ac=1, n_c=1)
