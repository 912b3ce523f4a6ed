"""Coverage of the 95 % bands as a tested property (issue 15): Case I, seeded Monte Carlo.

The benchmark (``benchmarks/coverage.py``) measures it over more runs and both case studies;
this slow test keeps a looser bound on fewer runs, with seeds of its own.
"""

import warnings

import numpy as np
import pytest

from ffid import RegressionData
from ffid.cases.case1 import Case1Setup, case1_inverse_system, case1_kernel, simulate_case1
from ffid.estimation import estimate, fit_fir
from ffid.kernels import TC, TwoSided
from ffid.signals import apply_fir
from ffid.systems import two_sided_impulse_response

Z95 = 1.959963984540054
RUNS = 8


@pytest.fixture(scope="module")
def case1_fits():
    setup = Case1Setup()
    half = setup.sim_half_length
    h = two_sided_impulse_response(*case1_inverse_system(dt=setup.dt), n_ac=half, n_c=half)
    theta0 = h[half - setup.n_ac: half + setup.n_c + 1]
    estimators = {
        "obf-auto": lambda d: estimate(d, kernel="obf-auto"),
        "tc-ml": lambda d: estimate(d, kernel=TwoSided(causal=TC(), anticausal=TC()), tune="ml"),
        "auto": "auto",   # through fit_fir on the signals, which builds the cross-validation folds
        "obf-paper": lambda d: estimate(d, kernel=case1_kernel()),
    }
    fits = {name: [] for name in estimators}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # boundary and convergence notes of individual runs
        for i in range(RUNS):
            y, r = simulate_case1(np.random.default_rng([31337, i]), setup, h)
            data = RegressionData.from_signals(y, r, setup.window)
            for name, fn in estimators.items():
                fits[name].append(fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel="auto") if fn == "auto"
                                  else fn(data))
    return fits, theta0


def _reference():
    rng = np.random.default_rng(99)
    return np.convolve(rng.standard_normal(300), np.ones(8) / 8, mode="same")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["obf-auto", "tc-ml", "auto"])
def test_bands_of_tuned_and_chosen_kernels_cover_the_true_taps(case1_fits, name):
    fits, theta0 = case1_fits
    inside = np.concatenate([np.abs(f.coef - theta0) <= Z95 * f.std for f in fits[name]])
    assert 0.80 <= inside.mean() <= 0.995, f"{name}: {100 * inside.mean():.1f} % of the taps inside"
    assert all(f.band_method == "posterior+hyperparameters" for f in fits[name] if f.kernel is not None)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["obf-auto", "tc-ml", "auto"])
def test_bands_of_the_feedforward_signal_cover_the_true_one(case1_fits, name):
    fits, theta0 = case1_fits
    r = _reference()
    truth = np.convolve(r, theta0)
    inside = np.concatenate([np.abs(apply_fir(f, r).values - truth) <= Z95 * apply_fir(f, r).std
                             for f in fits[name]])
    assert 0.80 <= inside.mean() <= 0.995, f"{name}: {100 * inside.mean():.1f} % of the samples inside"


@pytest.mark.slow
def test_the_papers_fixed_kernel_keeps_its_posterior_which_does_not_cover(case1_fits):
    """The documented limit: a fixed low-rank prior's band is its posterior (docs/uncertainty.md)."""
    fits, theta0 = case1_fits
    inside = np.concatenate([np.abs(f.coef - theta0) <= Z95 * f.std for f in fits["obf-paper"]])
    assert inside.mean() < 0.5
    assert all(f.band_method == "posterior" for f in fits["obf-paper"])
