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
