"""The paper's case studies.

Case I (paper section VI-A, with NOTES item 1): a fourth-order non-causal
inverse system

.. math:: T^{-1}(s) = \\prod_{i=1}^{2} \\frac{\\omega_i^2}{s^2 + 2\\zeta_i\\omega_i s + \\omega_i^2},

``omega_1 = 2 pi * 1 rad/s``, ``omega_2 = -2 pi * 0.5 rad/s`` (the negative
natural frequency puts that pair in the right half plane), ``zeta = (0.1,
0.2)``, zero-order hold at ``Ts = 0.05 s``. Data ``r = T^{-1}(q) y - v`` with
white ``y`` (variance 1) and white ``v`` (variance 0.3), ``N = 1000``; models on
``n_ac = n_c = 200``.

The simulation treats ``y`` as a finite record (zero outside ``t = 0..N-1``)
and applies the full bounded two-sided response of ``T^{-1}`` to it, tails
beyond the model window included; so the zero-edge regression of
:mod:`ffid.structure` is exact up to the truncation of ``theta0`` to the
window, which is the bias the paper's comparison contains as well.

Each Monte Carlo run ``i`` draws from ``numpy.random.default_rng([seed, i])``,
so a run's data do not depend on how many runs are made or in which order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np
from numpy.typing import NDArray

from ffid._validation import ValidationError, as_nonneg_int
from ffid.estimation import FIRResult, estimate
from ffid.kernels import OBF, Kernel
from ffid.structure import LagWindow, RegressionData
from ffid.systems import c2d_zoh, frequency_response, two_sided_impulse_response

__all__ = [
    "CASE1_KERNEL_POLES",
    "Case1Setup",
    "Case1Study",
    "case1_inverse_system",
    "case1_kernel",
    "fit_percent",
    "run_case1",
]

#: The paper's Case I kernel poles, by location: {0.895 +- 0.285i} x 2 causal and
#: {1.054 +- 0.153i} x 2 anti-causal (NOTES items 1-2).
CASE1_KERNEL_POLES: tuple[complex, ...] = (
    0.895 + 0.285j, 0.895 - 0.285j, 0.895 + 0.285j, 0.895 - 0.285j,
    1.054 + 0.153j, 1.054 - 0.153j, 1.054 + 0.153j, 1.054 - 0.153j,
)


def case1_inverse_system(
    *, dt: float = 0.05, damping_factor: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discrete ``T^{-1}(z)`` of Case I, as (num, den) in descending powers of z.

    Parameters
    ----------
    dt : float
        Sampling time in s (0.05 s: NOTES item 1).
    damping_factor : float
        Multiplies both damping ratios; 2 gives the poles the paper's kernel
        uses (0.895 +- 0.285i, 1.054 +- 0.153i).
    """
    num = np.array([1.0])
    den = np.array([1.0])
    for omega, zeta in ((2 * np.pi * 1.0, 0.1), (-2 * np.pi * 0.5, 0.2)):
        z = zeta * damping_factor
        num = np.polymul(num, [omega**2])
        den = np.polymul(den, [1.0, 2 * z * omega, omega**2])
    return c2d_zoh(num, den, dt)


def case1_kernel(*, scale: float = 1.0) -> OBF:
    """The paper's Case I kernel: eq. (7) on :data:`CASE1_KERNEL_POLES`."""
    return OBF(CASE1_KERNEL_POLES, scale=scale)


@dataclass(frozen=True)
class Case1Setup:
    """Settings of Case I (paper VI-A with NOTES items 1 and 8)."""

    n_samples: int = 1000
    n_ac: int = 200
    n_c: int = 200
    noise_variance: float = 0.3
    input_variance: float = 1.0
    dt: float = 0.05
    #: Half-length of the two-sided response used to simulate (tails beyond it are < 1e-25).
    sim_half_length: int = 2000

    @property
    def window(self) -> LagWindow:
        return LagWindow(self.n_ac, self.n_c)


def _true_response(setup: Case1Setup) -> NDArray[np.float64]:
    num, den = case1_inverse_system(dt=setup.dt)
    h = setup.sim_half_length
    return two_sided_impulse_response(num, den, n_ac=h, n_c=h)


def simulate_case1(rng: np.random.Generator, setup: Case1Setup, h_long: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One data set ``(y, r)`` of Case I: ``r = T^{-1}(q) y - v``."""
    n = setup.n_samples
    y = np.sqrt(setup.input_variance) * rng.standard_normal(n)
    v = np.sqrt(setup.noise_variance) * rng.standard_normal(n)
    half = setup.sim_half_length
    r = np.convolve(y, h_long)[half : half + n] - v
    return y, r


def fit_percent(estimate_: NDArray[np.float64], truth: NDArray[np.float64]) -> float:
    """``100 (1 - ||theta_hat - theta0|| / ||theta0||)``."""
    return float(100.0 * (1.0 - np.linalg.norm(estimate_ - truth) / np.linalg.norm(truth)))


#: An estimator of a Monte Carlo study: regression data -> FIRResult.
Estimator = Callable[[RegressionData], FIRResult]


def default_case1_estimators() -> dict[str, Estimator]:
    """LS (eq. 3) and ReLS with the paper's kernel (eq. 5, 7), noise variance from LS residuals."""
    kernel = case1_kernel()
    return {
        "LS": lambda data: estimate(data),
        "ReLS, paper OBF kernel": lambda data: estimate(data, kernel=kernel),
    }


@dataclass(frozen=True)
class Case1Study:
    """Results of a Case I Monte Carlo study.

    Attributes
    ----------
    setup : Case1Setup
    seed : int
    theta0 : ndarray
        True two-sided impulse response of ``T^{-1}`` on the window.
    sq_error : dict of str to ndarray
        ``||theta_hat - theta0||^2`` per run, by estimator.
    fit : dict of str to ndarray
        fit% per run, by estimator.
    examples : dict of str to list of FIRResult
        Estimates of the first few runs (for figures).
    kernels : dict of str to dict
        ``Kernel.to_dict()`` of each estimator's first-run kernel (None for LS).
    """

    setup: Case1Setup
    seed: int
    theta0: NDArray[np.float64]
    sq_error: Mapping[str, NDArray[np.float64]]
    fit: Mapping[str, NDArray[np.float64]]
    examples: Mapping[str, list[FIRResult]] = field(repr=False)

    @property
    def runs(self) -> int:
        return len(next(iter(self.fit.values())))

    def summary(self) -> dict[str, dict[str, float]]:
        """Mean and median of the squared error and of fit% per estimator."""
        out = {}
        for name in self.fit:
            out[name] = {
                "mean_sq_error": float(np.mean(self.sq_error[name])),
                "median_sq_error": float(np.median(self.sq_error[name])),
                "mean_fit_percent": float(np.mean(self.fit[name])),
                "median_fit_percent": float(np.median(self.fit[name])),
            }
        return out

    def to_dict(self) -> dict:
        """JSON-ready results: setup, seed, summary and per-run figures."""
        return {
            "study": "case1",
            "seed": self.seed,
            "runs": self.runs,
            "setup": {k: getattr(self.setup, k) for k in self.setup.__dataclass_fields__},
            "summary": self.summary(),
            "per_run": {
                name: {"sq_error": self.sq_error[name].tolist(), "fit_percent": self.fit[name].tolist()}
                for name in self.fit
            },
            "kernels": {
                name: (None if not res or res[0].kernel is None else res[0].kernel.to_dict())
                for name, res in self.examples.items()
            },
        }


def run_case1(
    *,
    runs: int = 200,
    seed: int = 0,
    setup: Case1Setup | None = None,
    estimators: Mapping[str, Estimator] | None = None,
    n_examples: int = 10,
    progress: Callable[[int, int], None] | None = None,
) -> Case1Study:
    """Monte Carlo study of Case I.

    Parameters
    ----------
    runs : int
        Number of Monte Carlo runs (the paper's figures show one data set;
        the issue's regression tests use 200).
    seed : int
        Run ``i`` uses ``numpy.random.default_rng([seed, i])``.
    setup : Case1Setup, optional
    estimators : mapping of name to callable, optional
        Each maps :class:`~ffid.structure.RegressionData` to a
        :class:`~ffid.estimation.FIRResult`. Default: LS and ReLS with the
        paper's kernel (:func:`default_case1_estimators`).
    n_examples : int
        How many runs' estimates to keep for figures.
    progress : callable(done, total), optional
        Called after each run.
    """
    runs = as_nonneg_int(runs, "runs")
    if runs == 0:
        raise ValidationError("runs must be a positive integer; got 0")
    seed = as_nonneg_int(seed, "seed")
    setup = Case1Setup() if setup is None else setup
    estimators = default_case1_estimators() if estimators is None else dict(estimators)
    h_long = _true_response(setup)
    half = setup.sim_half_length
    theta0 = h_long[half - setup.n_ac : half + setup.n_c + 1]
    sq = {name: np.empty(runs) for name in estimators}
    fit = {name: np.empty(runs) for name in estimators}
    examples: dict[str, list[FIRResult]] = {name: [] for name in estimators}
    window = setup.window
    for i in range(runs):
        rng = np.random.default_rng([seed, i])
        y, r = simulate_case1(rng, setup, h_long)
        data = RegressionData.from_signals(y, r, window)
        for name, fn in estimators.items():
            res = fn(data)
            sq[name][i] = float(np.sum((res.coef - theta0) ** 2))
            fit[name][i] = fit_percent(res.coef, theta0)
            if i < n_examples:
                examples[name].append(res)
        if progress is not None:
            progress(i + 1, runs)
    return Case1Study(setup=setup, seed=seed, theta0=theta0, sq_error=sq, fit=fit, examples=examples)


def case1_true_frequency_response(w: NDArray[np.float64], setup: Case1Setup | None = None) -> NDArray[np.complex128]:
    """``T^{-1}(e^{i w})`` of Case I at `w` rad/sample."""
    setup = Case1Setup() if setup is None else setup
    num, den = case1_inverse_system(dt=setup.dt)
    return frequency_response(num, den, w)
