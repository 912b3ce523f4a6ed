"""Seeded Monte Carlo runs: independent of run count and of the number of worker processes."""

import numpy as np
import pytest

from ffid import ValidationError
from ffid.cases.case1 import Case1Setup, default_case1_estimators, run_case1
from ffid.montecarlo import monte_carlo


def _task(i, rng):
    return i, rng.standard_normal(3)


def test_runs_follow_seed_sequence_and_order():
    out = monte_carlo(_task, 4, seed=11)
    assert [i for i, _ in out] == [0, 1, 2, 3]
    for i, draw in out:
        np.testing.assert_array_equal(draw, np.random.default_rng([11, i]).standard_normal(3))


def test_two_jobs_give_identical_results():
    one = monte_carlo(_task, 5, seed=3, jobs=1)
    two = monte_carlo(_task, 5, seed=3, jobs=2)
    for (i, a), (j, b) in zip(one, two):
        assert i == j
        np.testing.assert_array_equal(a, b)


def test_progress_called_in_order():
    seen = []
    monte_carlo(_task, 3, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(runs=0), "runs must be a positive integer; got 0"),
        (dict(runs=2, jobs=0), "jobs must be a positive integer; got 0"),
        (dict(runs=2, seed=-1), "seed must be a non-negative integer; got -1"),
        (dict(runs=1.5), "runs must be a non-negative integer; got 1.5"),
    ],
)
def test_bad_arguments(kwargs, match):
    runs = kwargs.pop("runs")
    with pytest.raises(ValidationError, match=match):
        monte_carlo(_task, runs, **kwargs)


def test_case1_study_independent_of_jobs():
    small = Case1Setup(n_samples=200, n_ac=15, n_c=15)
    est = default_case1_estimators(tuned=False)
    a = run_case1(runs=3, seed=2, setup=small, estimators=est, jobs=1)
    b = run_case1(runs=3, seed=2, setup=small, estimators=est, jobs=2)
    for name in a.fit:
        np.testing.assert_array_equal(a.fit[name], b.fit[name])
        np.testing.assert_array_equal(a.sq_error[name], b.sq_error[name])
