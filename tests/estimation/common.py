"""Data of the estimation tests: seeded records of known FIR and rational systems."""

import dataclasses

import numpy as np

from ffid import LagWindow, RegressionData, regressor
from ffid.kernels import Kernel
from ffid.systems import two_sided_impulse_response


def fir_signals(seed, n=150, n_ac=6, n_c=8, noise=0.1):
    """White input, a random FIR on the window (decaying away from lag 0), white noise:
    ``(u, y, window, theta0)``."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    w = LagWindow(n_ac, n_c)
    theta0 = rng.standard_normal(w.n_theta) * 0.7 ** np.abs(w.lags)
    y = regressor(u, w) @ theta0 + noise * rng.standard_normal(n)
    return u, y, w, theta0


def fir_data(seed, n=120, n_ac=5, n_c=7):
    """:func:`fir_signals` with noise 0.3, as regression data: ``(data, u, y, window)``."""
    u, y, w, _ = fir_signals(seed, n, n_ac, n_c, noise=0.3)
    return RegressionData.from_signals(u, y, w), u, y, w


def prior_data(seed, kernel, n=400, n_ac=10, n_c=25, noise=0.05):
    """Data whose true response is drawn from the kernel's prior."""
    rng = np.random.default_rng(seed)
    w = LagWindow(n_ac, n_c)
    d = kernel.matrix(w)
    theta0 = np.linalg.cholesky(d + 1e-12 * np.trace(d) * np.eye(w.n_theta)) @ rng.standard_normal(w.n_theta)
    u = rng.standard_normal(n)
    y = regressor(u, w) @ theta0 + np.sqrt(noise) * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w), theta0


def rational_data(seed, num, den, n=600, n_ac=30, n_c=40, noise=0.01):
    """White input through the two-sided impulse response of ``num/den`` on the window, white noise."""
    rng = np.random.default_rng(seed)
    w = LagWindow(n_ac, n_c)
    theta0 = two_sided_impulse_response(num, den, n_ac=n_ac, n_c=n_c)
    u = rng.standard_normal(n)
    y = regressor(u, w) @ theta0 + np.sqrt(noise) * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, w), theta0


#: Factors by which the signals are scaled in the scaling tests.
SCALES = (1e-9, 1e9)


def scaled_signals():
    """A record of a FIR with one preview tap, for the scaling tests."""
    rng = np.random.default_rng(11)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.3, 1.0, 0.5, 0.25, 0.12, 0.06])[1:301] + 0.05 * rng.standard_normal(300)
    return u, y


#: A rational two-sided system: causal pair and real pole, anti-causal pair (by location) and real pole.
CAUSAL = np.array([0.8 + 0.3j, 0.8 - 0.3j, 0.5])
ANTICAUSAL = np.array([1.25 + 0.4j, 1.25 - 0.4j, -1.6])
TRUE_POLES = np.concatenate([CAUSAL, ANTICAUSAL])


def two_sided_system(numerator_degree: int = 4):
    """``(num, den)`` with the poles :data:`TRUE_POLES` (improper for a numerator degree above 6)."""
    den = np.real(np.poly(TRUE_POLES))
    num = np.array([1.0, -0.4, 0.3, 0.2, -0.1, 0.05, 0.3, 0.2])[: numerator_degree + 1]
    return num, den


def _sorted(p):
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag, p.real))]


def xi(p):
    """Basis parameters: ``p`` inside the unit circle, ``1/p`` outside."""
    p = np.asarray(p, dtype=complex)
    return np.where(np.abs(p) < 1, p, 1 / p)


def assert_same_poles(found, truth, tol):
    found, truth = _sorted(found), _sorted(truth)
    assert found.shape == truth.shape
    np.testing.assert_allclose(found, truth, rtol=0, atol=tol)


def noisy_data(seed: int, n: int = 600, window: LagWindow = LagWindow(40, 40), sigma: float = 0.1):
    """A record of the fast-decaying system of this module, white input, noise of std `sigma`."""
    num, den = two_sided_system()
    h = two_sided_impulse_response(num, den, n_ac=200, n_c=200)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = np.convolve(u, h)[200 : 200 + n] + sigma * rng.standard_normal(n)
    truth = h[200 - window.n_ac : 201 + window.n_c]
    return u, y, RegressionData.from_signals(u, y, window), truth


def scaled_start(kernel, factor):
    """`kernel` with every prior-variance scale multiplied by `factor` (the start in other units)."""
    changes = {}
    for f in dataclasses.fields(kernel):
        part = getattr(kernel, f.name)
        if isinstance(part, Kernel):
            changes[f.name] = scaled_start(part, factor)
    for h in kernel.hyperparameters:
        if h.kind == "positive" and "__" not in h.name:
            changes[h.name] = h.value * factor
    return dataclasses.replace(kernel, **changes)
