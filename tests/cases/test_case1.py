"""Case I of the paper (section VI-A, paper note 1)."""

import numpy as np
import pytest

from ffid.cases.case1 import (
    CASE1_ESTIMATORS,
    CASE1_KERNEL_POLES,
    Case1Setup,
    default_case1_estimators,
    case1_inverse_system,
    case1_true_frequency_response,
    run_case1,
)
from ffid.systems import impulse_response_dtft, two_sided_impulse_response


def _pairs(poles):
    return sorted({(round(p.real, 3), round(abs(p.imag), 3)) for p in poles})


def test_case1_discrete_poles_match_paper_to_3_decimals():
    _, den = case1_inverse_system()
    assert _pairs(np.roots(den)) == [(0.922, 0.298), (1.02, 0.158)]


def test_case1_kernel_poles_are_doubled_damping():
    _, den = case1_inverse_system(damping_factor=2.0)
    assert _pairs(np.roots(den)) == _pairs(CASE1_KERNEL_POLES) == [(0.895, 0.285), (1.054, 0.153)]


def test_case1_dtft_of_two_sided_response_matches_inverse_system():
    num, den = case1_inverse_system()
    n = 2000
    h = two_sided_impulse_response(num, den, n_ac=n, n_c=n)
    w = np.linspace(0.01, np.pi - 0.01, 256)
    ref = case1_true_frequency_response(w)
    got = impulse_response_dtft(h, np.arange(-n, n + 1), w)
    assert np.max(np.abs(got - ref)) / np.max(np.abs(ref)) < 1e-9


@pytest.mark.slow
def test_runs_are_independent_of_run_count():
    """Slow: 12.9 s on the 2-core machine (15.2 s with another test run beside it), measured."""
    small = Case1Setup(n_samples=300, n_ac=30, n_c=30)
    a = run_case1(runs=3, seed=5, setup=small)
    b = run_case1(runs=2, seed=5, setup=small)
    assert list(a.fit) == list(CASE1_ESTIMATORS)
    for name in a.fit:
        np.testing.assert_array_equal(a.fit[name][:2], b.fit[name])


def test_case1_few_runs_regularisation_helps():
    study = run_case1(runs=5, seed=1, estimators=default_case1_estimators(tuned=False))
    s = study.summary()
    assert s["ReLS, paper OBF kernel"]["median_fit_percent"] > s["LS"]["median_fit_percent"] + 40
    # the study's squared errors agree with a fit done by hand on the first run's data
    first = study.examples["LS"][0]
    assert study.sq_error["LS"][0] == pytest.approx(np.sum((first.coef - study.theta0) ** 2))
    assert study.theta0.shape == (401,)


@pytest.mark.slow
def test_case1_200_runs_reproduce_the_paper():
    """Paper section VI-A and the tuning targets, over 200 seeded runs (all slow tests: 741 s, idle 2 cores)."""
    study = run_case1(runs=200, seed=0, jobs=2)
    med = {name: row["median_fit_percent"] for name, row in study.summary().items()}
    assert 22.0 <= med["LS"] <= 33.0, med
    assert 83.0 <= med["ReLS, paper OBF kernel"] <= 89.0, med
    assert med["ReLS, two-sided TC (ML)"] >= 77.0, med
    # Poles tuned by marginal likelihood from the paper's pole locations, each pair once.
    assert med["ReLS, OBF paper poles x1 tuned (ML)"] >= 88.0, med
    # From the paper's doubled set the tuned double pairs gain little over the fixed kernel:
    # the likelihood's optimum for a double-pole prior is not at the true (single) poles
    # (measured: median 87.3 in a 20-run probe, 88.0 over these 200 runs with 92 of them ending
    # on the pole-radius bound; restarts did not raise it).
    assert med["ReLS, OBF paper poles x2 tuned (ML)"] >= 85.0, med
    assert med["ReLS, OBF multiplicity+poles (ML)"] >= 91.0, med
    # No pole knowledge: poles and order from the data (issue #8 target: >= 90).
    assert med["ReLS, OBF poles from data (ML)"] >= 90.0, med
