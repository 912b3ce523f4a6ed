"""Monte Carlo studies: independent seeded runs, sequential or in parallel processes.

Run ``i`` of a study with seed ``s`` draws from ``numpy.random.default_rng([s, i])``,
and each run uses one BLAS thread, so its numbers do not depend on the number
of runs, their order, or the number of worker processes.
"""

from __future__ import annotations

from typing import Any, Callable, TypeVar

import numpy as np

from ffid._validation import ValidationError, as_nonneg_int

__all__ = ["monte_carlo"]

T = TypeVar("T")


def _run_one(task: Callable[[int, np.random.Generator], T], seed: int, i: int) -> T:
    # One BLAS thread in every run, in this process or a worker: a BLAS routine's
    # summation order depends on its thread count, and the numbers of a study must
    # not depend on how many workers run it (parallelism is across runs instead).
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return task(i, np.random.default_rng([seed, i]))


def monte_carlo(
    task: Callable[[int, np.random.Generator], T],
    runs: int,
    *,
    seed: int = 0,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[T]:
    """Run ``task(i, rng)`` for ``i = 0 .. runs-1``; results in run order.

    Parameters
    ----------
    task : callable(i, rng) -> result
        One run. With ``jobs > 1`` it is sent to worker processes (joblib,
        loky backend, which pickles closures), so it must not rely on global
        state changed after the call.
    runs : int
        Number of runs, >= 1.
    seed : int
        Run ``i`` gets ``numpy.random.default_rng([seed, i])``.
    jobs : int
        Worker processes; 1 runs in this process. Every run uses one BLAS
        thread (threadpoolctl), in this process and in the workers, so that the
        results are bit-for-bit the same for any `jobs`.
    progress : callable(done, total), optional
        Called as runs complete, in order.
    """
    runs = as_nonneg_int(runs, "runs")
    if runs == 0:
        raise ValidationError("runs must be a positive integer; got 0")
    seed = as_nonneg_int(seed, "seed")
    jobs = as_nonneg_int(jobs, "jobs")
    if jobs == 0:
        raise ValidationError("jobs must be a positive integer; got 0")
    results: list[Any] = []
    if jobs == 1:
        for i in range(runs):
            results.append(_run_one(task, seed, i))
            if progress is not None:
                progress(i + 1, runs)
        return results
    import joblib

    gen = joblib.Parallel(n_jobs=jobs, return_as="generator")(
        joblib.delayed(_run_one)(task, seed, i) for i in range(runs)
    )
    for i, res in enumerate(gen):
        results.append(res)
        if progress is not None:
            progress(i + 1, runs)
    return results
