"""Tuning does not depend on the units of the data, nor on the machine's BLAS threads
(ffid.estimation.tuning; issue 18, items 2, 3 and 9).

Under ``u -> a u``, ``y -> b y`` the marginal likelihood of the kernel ``D a^-2 b^2`` and
noise variance ``s b^2`` is that of ``(D, s)`` minus ``N log b`` (``Sigma -> b^2 Sigma``), so
the tuned decays, correlations and poles must not move, the scales and the noise variance
must scale so, the log ML must shift by ``-N log b`` and the estimate scale by ``b / a``.
"""

import warnings

import numpy as np
import pytest

import ffid
from ffid import OBF, SS, TC, LagWindow, RegressionData, Ridge, TwoSided, regressor
from ffid.estimation.tuning import BoundaryWarning, tune_kernel
from ffid.kernels import DC
from tests.estimation.common import scaled_start
from tests.kernels.cases import pair

#: The kernels of the sweeps: every kind, scale-only and free-pole OBF.
SWEPT = {
    "tc": TC(scale=1.0, decay=0.9),
    "two-sided-tc": TwoSided(causal=TC(2.0, 0.8), anticausal=TC(0.3, 0.6)),
    "dc": DC(scale=0.5, decay=0.7, corr=-0.6),
    "ss": SS(scale=3.0, decay=0.9),
    "ridge": Ridge(scale=0.3),
    "obf-fixed-poles": OBF(poles=[0.6, -0.3, 2.5], scale=0.4),
    "obf-free-poles": OBF(poles=pair(0.7, 1.0) + [1.25], n_inf=1, poles_bounds=(0.1, 0.95)),
}

#: (a, b): u -> a u, y -> b y; D then scales by b^2 / a^2, which must stay representable.
UNITS = [(1e-150, 1.0), (1e150, 1.0), (1.0, 1e-150), (1.0, 1e150), (1e-80, 1e-80), (1e80, 1e80),
         (1e-100, 1e-50), (1e60, 1e120), (1.0, 1e-15), (1e3, 1e4), (1e-7, 1e5)]


def signals(seed=5, n=300):
    """A two-sided FIR (one preview tap, decaying causal part) in white noise."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = LagWindow(3, 9)
    theta = np.where(w.lags < 0, 0.4 * 0.5 ** np.abs(w.lags), 0.8 ** np.abs(w.lags) * np.cos(0.7 * w.lags))
    y = regressor(u, w) @ theta + 0.1 * rng.standard_normal(n)
    return u, y, w


def positive_names(kernel):
    return [h.name for h in kernel.hyperparameters if h.kind == "positive"]


def tuned(data, kernel, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        return tune_kernel(data, kernel, **kw)


def assert_same_shape(res, base, d_factor, s_factor, rtol):
    """Non-scale hyperparameters equal; scales by `d_factor`; noise variance by `s_factor`."""
    got, ref = res.kernel.get_params(), base.kernel.get_params()
    positive = positive_names(base.kernel)
    for name, value in ref.items():
        if name in positive:
            assert got[name] == pytest.approx(value * d_factor, rel=rtol), name
        else:
            np.testing.assert_allclose(np.asarray(got[name]), np.asarray(value), rtol=rtol, atol=rtol, err_msg=name)
    assert res.noise_variance == pytest.approx(base.noise_variance * s_factor, rel=rtol)


@pytest.fixture(scope="module")
def base_signals():
    return signals()


@pytest.fixture(scope="module")
def base_results(base_signals):
    u, y, w = base_signals
    data = RegressionData.from_signals(u, y, w)
    out = {}
    for name, kernel in SWEPT.items():
        for noise in ("estimate", "tune"):
            out[name, noise] = tuned(data, kernel, noise_variance=noise)
    return data, out


@pytest.mark.parametrize("noise", ["estimate", "tune"])
@pytest.mark.parametrize("name", list(SWEPT))
def test_tuning_is_equivariant_under_the_units_of_u_and_y(base_signals, base_results, name, noise):
    u, y, w = base_signals
    data0, results = base_results
    base = results[name, noise]
    n = data0.n_samples
    # The normalised data of every unit are the same up to rounding, and so is the tuning
    # (measured: 1e-11 relative in the hyperparameters), except where the optimum is flat
    # in some direction: free poles with the noise variance tuned move by 2e-6 (log ML
    # within 3e-7 nats), where L-BFGS-B's relative-reduction rule stops.
    rtol = 1e-4 if (name, noise) == ("obf-free-poles", "tune") else 1e-9
    for a, b in UNITS:
        data = RegressionData.from_signals(a * u, b * y, w)
        d_factor = (b / a) ** 2
        res = tuned(data, scaled_start(SWEPT[name], d_factor), noise_variance=noise)
        assert_same_shape(res, base, d_factor, b * b, rtol=rtol)
        shift = -n * np.log(b)
        assert res.value == pytest.approx(base.value + shift, rel=1e-9, abs=1e-9 * abs(shift))
        assert res.start_value == pytest.approx(base.start_value + shift, rel=1e-9, abs=1e-9 * abs(shift))
        # the reported value is the log ML of the original data
        direct = ffid.log_marginal_likelihood(data, res.kernel, res.noise_variance)
        assert res.value == pytest.approx(direct, rel=1e-9)
        est = ffid.estimate(data, kernel=res.kernel, noise_variance=res.noise_variance)
        ref = ffid.estimate(data0, kernel=base.kernel, noise_variance=base.noise_variance)
        np.testing.assert_allclose(est.coef * (a / b), ref.coef, rtol=0, atol=1e-6 * np.abs(ref.coef).max())


@pytest.mark.parametrize("name", list(SWEPT))
def test_the_default_start_in_other_units_reaches_the_same_optimum(base_signals, base_results, name):
    """The start as given (scale 1 and all): y * 1e-15 used to leave SS at its start decay."""
    u, y, w = base_signals
    _, results = base_results
    base = results[name, "estimate"]
    for a, b in [(1.0, 1e-15), (1e-10, 1.0), (1.0, 1e4), (1e80, 1e80), (1e-80, 1e-80)]:
        data = RegressionData.from_signals(a * u, b * y, w)
        res = tuned(data, SWEPT[name])
        assert_same_shape(res, base, (b / a) ** 2, b * b, rtol=1e-4)
        assert all(r.converged for r in res.starts), [r.message for r in res.starts]


def test_ss_decay_leaves_its_start_with_y_scaled_by_1e_minus_15(base_signals):
    """Issue 18.2: SS stayed at decay 0.9 with converged=True (the relative stopping rule of
    L-BFGS-B against |log ML| ~ 1e4)."""
    u, y, w = base_signals
    ref = tuned(RegressionData.from_signals(u, y, w), SS(decay=0.9))
    res = tuned(RegressionData.from_signals(u, 1e-15 * y, w), SS(decay=0.9))
    assert abs(ref.kernel.decay - 0.9) > 1e-2
    assert res.kernel.decay == pytest.approx(ref.kernel.decay, rel=1e-4)
    assert res.starts[0].converged


@pytest.mark.parametrize("magnitude", [1e80, 1e-80, 1e100])
@pytest.mark.parametrize("name", ["tc", "obf-fixed-poles", "obf-free-poles", "two-sided-tc"])
def test_tc_and_obf_tune_on_data_of_extreme_magnitude(base_signals, base_results, name, magnitude):
    """Issue 18.3: 'scale must be a real number in (0, inf); got nan' at 1e80."""
    u, y, w = base_signals
    _, results = base_results
    base = results[name, "estimate"]
    for a, b in [(magnitude, magnitude), (magnitude, 1.0), (1.0, magnitude)]:
        data = RegressionData.from_signals(a * u, b * y, w)
        res = tuned(data, scaled_start(SWEPT[name], (b / a) ** 2))
        assert_same_shape(res, base, (b / a) ** 2, b * b, rtol=1e-6)


def test_given_bounds_follow_the_units(base_signals):
    """A given scale interval is in the user's units: an optimum outside it stays clipped to it."""
    u, y, w = base_signals
    data = RegressionData.from_signals(u, 1e-6 * y, w)
    free = tuned(data, SS(scale=1e-12, decay=0.85))
    assert free.kernel.scale > 1e-11
    bounded = tuned(data, SS(scale=1e-12, decay=0.85, scale_bounds=(1e-13, 1e-11)))
    assert bounded.kernel.scale == pytest.approx(1e-11) and bounded.kernel.scale <= 1e-11
    assert bounded.kernel.scale_bounds == (1e-13, 1e-11)
    assert "scale" in bounded.at_bounds


@pytest.mark.parametrize("name", ["obf-free-poles", "ss"])
def test_tuning_does_not_depend_on_the_blas_threads(base_signals, name):
    """Issue 18.9: free-pole OBF and SS optima differed with 1 and 2 BLAS threads."""
    from threadpoolctl import threadpool_limits

    u, y, w = base_signals
    rng = np.random.default_rng(17)
    big_u = rng.standard_normal(2000)
    big_w = LagWindow(20, 60)
    big_y = regressor(big_u, big_w) @ (0.9 ** np.abs(big_w.lags)) + 0.3 * rng.standard_normal(2000)
    out = []
    for threads in (1, 2):
        with threadpool_limits(threads):
            data = RegressionData.from_signals(big_u, big_y, big_w)
            out.append((data.R.copy(), tuned(data, SWEPT[name] if name != "ss" else SS(decay=0.8),
                                             noise_variance="tune")))
    (r1, res1), (r2, res2) = out
    np.testing.assert_array_equal(r1, r2)
    for key, value in res1.kernel.get_params().items():
        np.testing.assert_allclose(np.asarray(res2.kernel.get_params()[key]), np.asarray(value), rtol=1e-10,
                                   atol=0, err_msg=key)
    assert res2.noise_variance == pytest.approx(res1.noise_variance, rel=1e-10)
    assert res2.value == pytest.approx(res1.value, rel=1e-12)
