"""Property tests (hypothesis, derandomised): invariants of the estimators and kernels.

* the estimate is linear in the output signal for a fixed kernel and noise variance;
* a time shift of the input equals a shift of the lags (edges="zero", zero-padded records);
* the same seed gives identical results (tuning with restarts, Monte Carlo);
* no public function returns NaN or inf for finite, valid input.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import ffid
from ffid import LagWindow, RegressionData, apply_fir, fit_fir
from ffid.kernels.basis import orthonormal_basis
from ffid.kernels import TC
from ffid.montecarlo import monte_carlo
from ffid.estimation.tuning import BoundaryWarning
from tests.kernels.cases import kernels as registered
from tests.kernels.cases import redrawn_kernels

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

seeds = st.integers(0, 2**32 - 1)
radii = st.floats(0.05, 0.95)


def kernels():
    """Any registered kernel (tests/kernels/cases.py) with its hyperparameters redrawn in their domains."""
    return redrawn_kernels(ranges={"unit": (0.05, 0.98)})


windows = st.builds(LagWindow, st.integers(0, 8), st.integers(0, 12))


def _signal(seed, n, scale=1.0):
    return scale * np.random.default_rng(seed).standard_normal(n)


@SETTINGS
@given(k=st.one_of(st.none(), kernels()), w=windows, seed=seeds,
       a=st.floats(-10, 10), b=st.floats(-10, 10), edges=st.sampled_from(["zero", "valid"]))
def test_estimate_is_linear_in_the_output(k, w, seed, a, b, edges):
    n = 80
    u, y1, y2 = _signal(seed, n), _signal(seed + 1, n), _signal(seed + 2, n)
    opts = dict(n_ac=w.n_ac, n_c=w.n_c, kernel=k, noise_variance=0.3, edges=edges)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ffid.NumericalWarning)
        # a drawn OBF kernel may have more poles at infinity than the drawn window holds
        warnings.filterwarnings("ignore", "the OBF kernel has n_inf=", UserWarning)
        r1, r2 = fit_fir(u, y1, **opts), fit_fir(u, y2, **opts)
        both = fit_fir(u, a * y1 + b * y2, **opts)
    ref = a * r1.coef + b * r2.coef
    scale = max(1.0, np.abs(r1.coef).max(), np.abs(r2.coef).max()) * (abs(a) + abs(b) + 1)
    np.testing.assert_allclose(both.coef, ref, rtol=0, atol=1e-9 * scale)
    if k is not None:  # the posterior covariance does not depend on y
        np.testing.assert_allclose(both.cov, r1.cov, rtol=0, atol=1e-10 * max(1.0, np.abs(r1.cov).max()))


@SETTINGS
@given(seed=seeds, n_ac=st.integers(0, 5), n_c=st.integers(0, 8), data=st.data(),
       kernel=st.sampled_from([None, *registered("ridge")]))
def test_time_shift_of_the_input_is_a_lag_shift(seed, n_ac, n_c, data, kernel):
    """u'(t) = u(t - d) turns the coefficient on lag k into the one on lag k - d.

    The records are zero-padded so that nothing is lost at the edges
    (edges="zero"); the kernel must be shift-invariant (none, or ridge).
    """
    d = data.draw(st.integers(0, n_c))
    pad = n_ac + n_c + 2
    core = _signal(seed, 60)
    u = np.concatenate([np.zeros(pad), core, np.zeros(pad)])
    y = _signal(seed + 1, u.size)
    shifted = np.roll(u, d)  # wraps zeros only
    opts = dict(kernel=kernel, noise_variance=0.2)
    base = fit_fir(u, y, n_ac=n_ac, n_c=n_c, **opts)
    moved = fit_fir(shifted, y, n_ac=n_ac + d, n_c=n_c - d, **opts)
    np.testing.assert_array_equal(moved.lags, base.lags - d)
    np.testing.assert_allclose(moved.coef, base.coef, rtol=0, atol=1e-10 * max(1.0, np.abs(base.coef).max()))


@settings(max_examples=5, deadline=None, derandomize=True)
@given(seed=st.integers(0, 1000), kernel=st.sampled_from(registered("tc", "dc-positive-corr", "obf-real")))
def test_tuning_with_restarts_is_reproducible(seed, kernel):
    u, y = _signal(seed, 150), _signal(seed + 7, 150)
    y = y + np.convolve(u, [1.0, 0.5, 0.2])[:150]
    opts = dict(n_ac=2, n_c=6, kernel=kernel, tune="ml", n_restarts=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        first = fit_fir(u, y, rng=seed, **opts)
        again = fit_fir(u, y, rng=np.random.default_rng(seed), **opts)
    np.testing.assert_array_equal(first.coef, again.coef)
    assert first.kernel == again.kernel
    assert first.tuning.to_dict() == again.tuning.to_dict()


def _mc_task(i, rng):
    u = rng.standard_normal(60)
    y = np.convolve(u, [0.5, 1.0, 0.3])[1:61] + 0.1 * rng.standard_normal(60)
    return fit_fir(u, y, n_ac=1, n_c=3, kernel=TC(), noise_variance=0.01).coef


@pytest.mark.parametrize("seed", [0, 5])
def test_monte_carlo_is_reproducible(seed):
    first = monte_carlo(_mc_task, runs=4, seed=seed)
    again = monte_carlo(_mc_task, runs=4, seed=seed)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], first[1])  # runs differ from each other


finite_signals = st.integers(20, 120).flatmap(
    lambda n: st.tuples(st.just(n), seeds, st.floats(1e-6, 1e6), st.floats(1e-6, 1e6)))


@SETTINGS
@given(sig=finite_signals, w=windows, k=st.one_of(st.none(), kernels()),
       edges=st.sampled_from(["zero", "valid"]), nv=st.floats(1e-8, 1e4))
def test_no_public_function_returns_nan_or_inf_for_finite_input(sig, w, k, edges, nv):
    n, seed, su, sy = sig
    rows = n if edges == "zero" else n - w.n_ac - w.n_c
    assume(rows >= (1 if k is not None else w.n_theta))
    u, y = _signal(seed, n, su), _signal(seed + 1, n, sy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ffid.NumericalWarning)
        warnings.filterwarnings("ignore", "the OBF kernel has n_inf=", UserWarning)  # as above
        res = fit_fir(u, y, n_ac=w.n_ac, n_c=w.n_c, kernel=k, noise_variance=nv, edges=edges)
        data = RegressionData.from_signals(u, y, w, edges=edges)
        outputs = [res.coef, res.predict(u), res.frequency_response(np.linspace(0, np.pi, 17)),
                   apply_fir(res, u).values, res.noise_variance]
        if k is not None:
            outputs += [res.cov, res.std, res.log_marginal_likelihood,
                        ffid.log_marginal_likelihood(data, k, nv), ffid.gcv(data, k, nv)]
            value, grad = ffid.log_marginal_likelihood(data, k, nv, gradient=True)
            outputs += [value, *grad.values()]
    for out in outputs:
        assert np.all(np.isfinite(out)), out


@SETTINGS
@given(r=radii, angle=st.floats(0.05, 3.1), mult=st.integers(1, 4), n_inf=st.integers(0, 3),
       w=windows, method=st.sampled_from(["statespace", "kautz"]))
def test_basis_is_finite_and_has_at_most_unit_energy(r, angle, mult, n_inf, w, method):
    pair = [r * np.exp(1j * angle), r * np.exp(-1j * angle)]
    psi = orthonormal_basis(pair * mult + [1 / r], n_ac=w.n_ac, n_c=w.n_c, n_inf=n_inf, construction=method)
    assert np.all(np.isfinite(psi))
    assert np.all(np.sum(psi**2, axis=0) <= 1 + 1e-10)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=seeds, k=st.sampled_from(registered("tc", "ss", "dc-negative-corr")), tune=st.sampled_from(["ml", "gcv"]))
def test_tuned_estimates_are_finite(seed, k, tune):
    u, y = _signal(seed, 100), _signal(seed + 3, 100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = fit_fir(u, y, n_ac=2, n_c=5, kernel=k, tune=tune)
    assert np.all(np.isfinite(res.coef)) and np.all(np.isfinite(res.cov))
    assert np.isfinite(res.tuning.value)


#: Kernels of every kind for the tuning properties (not the numerically singular cases).
_TUNED = registered("tc", "two-sided-tc", "dc-negative-corr", "ss", "ridge", "obf-real", "obf-free-poles")


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 1000), k=st.sampled_from(_TUNED), tune=st.sampled_from(["ml", "gcv"]),
       log_a=st.floats(-120, 120), log_b=st.floats(-120, 120))
def test_tuning_never_ends_below_its_start_and_does_not_move_with_the_units(seed, k, tune, log_a, log_b):
    """Issue 18: the tuned value is never worse than the start's, and under u -> a u, y -> b y
    (with the start moved alike) the ML optimum is the same: decays, correlations and
    poles equal, scales times b^2 / a^2, the log ML of the data as given minus N log b."""
    from ffid.estimation.tuning import tune_kernel
    from tests.estimation.common import scaled_start

    assume(abs(log_b - log_a) < 140)  # the scales, times (b/a)^2, stay representable
    a, b = 10.0**log_a, 10.0**log_b
    u = _signal(seed, 150)
    y = np.convolve(u, [0.4, 1.0, 0.6, 0.3, 0.1])[1:151] + 0.1 * _signal(seed + 1, 150)
    w = LagWindow(2, 6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        base = tune_kernel(RegressionData.from_signals(u, y, w), k, criterion=tune)
        moved = tune_kernel(RegressionData.from_signals(a * u, b * y, w), scaled_start(k, (b / a) ** 2),
                            criterion=tune)
    for res in (base, moved):
        assert res.value >= res.start_value if tune == "ml" else res.value <= res.start_value
    assert moved.noise_variance == pytest.approx(base.noise_variance * b * b, rel=1e-12)
    if tune == "gcv":
        # Not compared: GCV tuning (L-BFGS-B on difference gradients) is flat in directions
        # such as a two-sided TC's pair of scales, and rounding-level differences of the data
        # lead it to other points (measured: GCV 1.3% apart, scale 609 against 471).
        return
    positive = {h.name for h in k.hyperparameters if h.kind == "positive"}
    for name, value in base.kernel.get_params().items():
        got = np.asarray(moved.kernel.get_params()[name])
        want = np.asarray(value) * ((b / a) ** 2 if name in positive else 1.0)
        # 1e-11 where the optimum is well determined; free poles on a flat log ML 1e-6
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=0, err_msg=name)
    assert moved.value == pytest.approx(base.value - 150 * np.log(b), rel=1e-9, abs=1e-9 * 150 * abs(np.log(b)))
