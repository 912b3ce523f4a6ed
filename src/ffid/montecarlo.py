"""Monte Carlo studies: independent seeded runs, sequential, in parallel processes, or on Dask.

Run ``i`` of a study with seed ``s`` draws from ``numpy.random.default_rng([s, i])``,
and each run uses one BLAS thread, so its numbers do not depend on the number
of runs, their order, the number of worker processes, or the machine of a Dask
cluster that runs it (given the same versions of numpy, scipy and their BLAS).
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Callable, TypeVar

import numpy as np

from ffid.util.progress import Progress
from ffid.util.validation import ValidationError, as_nonneg_int

if TYPE_CHECKING:  # pragma: no cover
    from distributed import Client

__all__ = ["monte_carlo"]

T = TypeVar("T")

#: Seconds to wait for a Dask scheduler given by address before giving up.
_CONNECT_TIMEOUT = 10.0

# The BLAS thread limit belongs to the process, not to a thread: a run that restored it
# while another run in the same process still computes would give that one more threads
# (and threadpoolctl 3.8 ignores an OpenBLAS limit set by a second thread while the first
# holds one). Runs that share a process (the threads of a Dask worker) therefore take
# turns, each setting and restoring the limit in its own thread. Re-entrant, so that a
# run may itself run a study in its thread.
_one_run_at_a_time = threading.RLock()


def _run_one(task: Callable[[int, np.random.Generator], T], seed: int, i: int) -> T:
    # One BLAS thread in every run, in this process or a worker: a BLAS routine's
    # summation order depends on its thread count, and the numbers of a study must
    # not depend on how many workers run it (parallelism is across runs instead).
    from threadpoolctl import threadpool_limits

    with _one_run_at_a_time, threadpool_limits(limits=1, user_api="blas"):
        return task(i, np.random.default_rng([seed, i]))


def import_distributed() -> Any:
    """The ``distributed`` module, or an ImportError that says which extra to install."""
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(
            f"running on a Dask cluster needs dask[distributed], which is not installed ({exc}); "
            'install the optional extra with: pip install "ffid[dask]"'
        ) from exc
    return distributed


def _connect(address: str) -> Client:
    """A new client of the Dask scheduler at `address`; clear errors if it cannot be reached."""
    distributed = import_distributed()
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    if not address.strip():
        raise ValidationError("scheduler must be a Dask scheduler address like 'tcp://127.0.0.1:8786'; got ''")
    try:
        get_backend(parse_address(address)[0])
        return distributed.Client(address, timeout=_CONNECT_TIMEOUT, set_as_default=False)
    except ValueError as exc:  # unknown scheme, missing port
        raise ValidationError(
            f"scheduler must be a Dask scheduler address like 'tcp://127.0.0.1:8786'; got {address!r} ({exc})"
        ) from None
    except OSError as exc:  # refused, unknown host, timed out
        raise ConnectionError(
            f"cannot connect to the Dask scheduler at {address!r} within {_CONNECT_TIMEOUT:g} s "
            "(is a scheduler running there?)"
        ) from exc


def _on_cluster(
    client: Client,
    task: Callable[[int, np.random.Generator], T],
    runs: int,
    seed: int,
    progress: Callable[[int, int], None],
) -> list[T]:
    futures = client.map(_run_one, [task] * runs, [seed] * runs, range(runs), pure=False)
    results: list[T] = []
    try:
        for i, future in enumerate(futures):
            results.append(future.result())
            progress(i + 1, runs)
    finally:
        if len(results) < runs:  # a run failed or we were interrupted: drop the rest
            client.cancel(futures)
    return results


def monte_carlo(
    task: Callable[[int, np.random.Generator], T],
    runs: int,
    *,
    seed: int = 0,
    jobs: int = 1,
    scheduler: str | Client | None = None,
    progress: Callable[[int, int], None] | None = None,
    label: str = "Monte Carlo",
) -> list[T]:
    """Run ``task(i, rng)`` for ``i = 0 .. runs-1``; results in run order.

    Parameters
    ----------
    task : callable(i, rng) -> result
        One run. With ``jobs > 1`` or a `scheduler` it is pickled (cloudpickle,
        so closures work) and sent to worker processes, so it must not rely on
        global state changed after the call, and its result must be picklable.
    runs : int
        Number of runs, >= 1.
    seed : int
        Run ``i`` gets ``numpy.random.default_rng([seed, i])``.
    jobs : int
        Worker processes on this machine (joblib, loky backend); 1 runs in this
        process. Must be 1 when a `scheduler` is given: the cluster's workers
        then run the runs.
    scheduler : str or distributed.Client, optional
        Run the runs on a Dask cluster: the address of its scheduler (such as
        ``"tcp://127.0.0.1:8786"``), to which a client is connected for this
        call and closed afterwards, or a ``distributed.Client`` of yours, which
        is used and left open. Needs the ``dask`` extra
        (``pip install "ffid[dask]"``). An address that does not answer within
        10 s raises :class:`ConnectionError`.
    progress : callable(done, total), optional
        Called as runs complete, in order.
    label : str
        Starts the progress lines of the study (``"case1"``): counts, elapsed
        time and the time left go to the ``ffid.progress`` logger
        (:class:`ffid.util.progress.Progress`; silent unless logging is
        configured, as the ``ffid`` command does).

    Returns
    -------
    list
        ``[task(0, rng_0), task(1, rng_1), ...]``.

    Notes
    -----
    Every run uses one BLAS thread (threadpoolctl), in this process, in joblib
    workers and on Dask workers, so that the results are bit-for-bit the same
    for any `jobs` and with or without a `scheduler`; parallelism is across
    runs instead. The thread limit belongs to a process, so a Dask worker with
    several threads runs one run at a time: start workers with one thread each
    (``dask worker ADDRESS --nthreads 1 --nworkers N``).
    """
    runs = as_nonneg_int(runs, "runs")
    if runs == 0:
        raise ValidationError("runs must be a positive integer; got 0")
    seed = as_nonneg_int(seed, "seed")
    jobs = as_nonneg_int(jobs, "jobs")
    if jobs == 0:
        raise ValidationError("jobs must be a positive integer; got 0")
    if scheduler is not None:
        if jobs != 1:
            raise ValidationError(
                f"jobs must be 1 when a scheduler is given (the cluster's workers run the runs); got {jobs}"
            )
        if not isinstance(scheduler, str):
            try:
                from distributed import Client as client_type
            except ImportError:  # then `scheduler` cannot be a Client either
                client_type = None
            if client_type is None or not isinstance(scheduler, client_type):
                raise TypeError(
                    "scheduler must be a Dask scheduler address (str) or a distributed.Client; "
                    f"got {type(scheduler).__name__}"
                )
    with Progress(label, total=runs, unit="runs") as tracker:
        def step(done: int, total: int) -> None:
            tracker.update(done)
            if progress is not None:
                progress(done, total)

        return _dispatch(task, runs, seed, jobs, scheduler, step)


def _dispatch(task: Callable[[int, np.random.Generator], T], runs: int, seed: int, jobs: int,
              scheduler: str | Client | None, progress: Callable[[int, int], None]) -> list[T]:
    """The runs of :func:`monte_carlo` (arguments checked), here, in joblib workers or on Dask."""
    if isinstance(scheduler, str):
        client = _connect(scheduler)
        try:
            return _on_cluster(client, task, runs, seed, progress)
        finally:
            client.close()
    if scheduler is not None:
        return _on_cluster(scheduler, task, runs, seed, progress)
    if jobs == 1:
        results: list[Any] = []
        for i in range(runs):
            results.append(_run_one(task, seed, i))
            progress(i + 1, runs)
        return results
    import joblib

    gen = joblib.Parallel(n_jobs=jobs, return_as="generator")(
        joblib.delayed(_run_one)(task, seed, i) for i in range(runs)
    )
    results = []
    for i, res in enumerate(gen):
        results.append(res)
        progress(i + 1, runs)
    return results
