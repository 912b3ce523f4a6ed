"""Property tests (hypothesis, derandomised): invariants of the estimators and kernels.

* the estimate is linear in the output signal for a fixed kernel and noise variance;
* a time shift of the input equals a shift of the lags (edges="zero", zero-padded records);
* every kernel matrix is symmetric positive semi-definite, and its factor reproduces it;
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
from ffid.kernels import DC, OBF, SS, TC, Ridge, Sum, TwoSided
from ffid.montecarlo import monte_carlo
from ffid.estimation.tuning import BoundaryWarning

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

seeds = st.integers(0, 2**32 - 1)
decays = st.floats(0.05, 0.98)
scales = st.floats(1e-3, 1e3)
radii = st.floats(0.05, 0.95)


@st.composite
def kernels(draw):
    """Any kernel of ffid with hyperparameters in their domain."""
    kind = draw(st.sampled_from(["tc", "dc", "ss", "ridge", "obf", "twosided", "sum"]))
    if kind == "tc":
        return TC(draw(scales), draw(decays))
    if kind == "dc":
        return DC(draw(scales), draw(decays), draw(st.floats(-0.95, 0.95)))
    if kind == "ss":
        return SS(draw(scales), draw(decays))
    if kind == "ridge":
        return Ridge(draw(scales))
    if kind == "obf":
        r, angle = draw(radii), draw(st.floats(0.1, 3.0))
        pair = [r * np.exp(1j * angle), r * np.exp(-1j * angle)]
        outside = 1.0 / draw(radii)
        return OBF(pair + [outside], n_inf=draw(st.integers(0, 3)), scale=draw(scales))
    if kind == "twosided":
        return TwoSided(causal=SS(draw(scales), draw(decays)), anticausal=TC(draw(scales), draw(decays)))
    return Sum(TC(draw(scales), draw(decays)), Ridge(draw(scales)))


windows = st.builds(LagWindow, st.integers(0, 8), st.integers(0, 12))


def _signal(seed, n, scale=1.0):
    return scale * np.random.default_rng(seed).standard_normal(n)


@SETTINGS
@given(k=kernels(), w=windows)
def test_every_kernel_matrix_is_symmetric_psd_and_factored(k, w):
    d = k.matrix(w)
    assert d.shape == (w.n_theta, w.n_theta)
    assert np.all(np.isfinite(d))
    np.testing.assert_allclose(d, d.T, rtol=0, atol=1e-14 * max(1.0, np.abs(d).max()))
    eig = np.linalg.eigvalsh((d + d.T) / 2)
    assert eig.min() >= -1e-10 * max(eig.max(), 1e-300)
    f = k.factor(w)
    np.testing.assert_allclose(f @ f.T, d, rtol=0, atol=1e-9 * max(np.abs(d).max(), 1e-300))


@SETTINGS
@given(k=st.one_of(st.none(), kernels()), w=windows, seed=seeds,
       a=st.floats(-10, 10), b=st.floats(-10, 10), edges=st.sampled_from(["zero", "valid"]))
def test_estimate_is_linear_in_the_output(k, w, seed, a, b, edges):
    n = 80
    u, y1, y2 = _signal(seed, n), _signal(seed + 1, n), _signal(seed + 2, n)
    opts = dict(n_ac=w.n_ac, n_c=w.n_c, kernel=k, noise_variance=0.3, edges=edges)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ffid.NumericalWarning)
        r1, r2 = fit_fir(u, y1, **opts), fit_fir(u, y2, **opts)
        both = fit_fir(u, a * y1 + b * y2, **opts)
    ref = a * r1.coef + b * r2.coef
    scale = max(1.0, np.abs(r1.coef).max(), np.abs(r2.coef).max()) * (abs(a) + abs(b) + 1)
    np.testing.assert_allclose(both.coef, ref, rtol=0, atol=1e-9 * scale)
    if k is not None:  # the posterior covariance does not depend on y
        np.testing.assert_allclose(both.cov, r1.cov, rtol=0, atol=1e-10 * max(1.0, np.abs(r1.cov).max()))


@SETTINGS
@given(seed=seeds, n_ac=st.integers(0, 5), n_c=st.integers(0, 8), data=st.data(),
       kernel=st.sampled_from([None, Ridge(0.5)]))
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
@given(seed=st.integers(0, 1000), kernel=st.sampled_from([TC(), DC(), OBF([0.6, 1.4], n_inf=1)]))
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
@given(seed=seeds, k=st.sampled_from([TC(), SS(), DC()]), tune=st.sampled_from(["ml", "gcv"]))
def test_tuned_estimates_are_finite(seed, k, tune):
    u, y = _signal(seed, 100), _signal(seed + 3, 100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        res = fit_fir(u, y, n_ac=2, n_c=5, kernel=k, tune=tune)
    assert np.all(np.isfinite(res.coef)) and np.all(np.isfinite(res.cov))
    assert np.isfinite(res.tuning.value)
