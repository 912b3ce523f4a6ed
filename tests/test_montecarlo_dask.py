"""Monte Carlo on a Dask cluster: the same numbers as in this process and with joblib workers.

The cluster is a ``distributed.LocalCluster`` with two worker processes, started by this
module; the tests that need it skip when ``distributed`` is not installed (the ``dask``
extra, which ``make test`` installs).
"""

import json
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import ffid.montecarlo as mc
from ffid import ValidationError
from ffid.cases.case1 import default_case1_estimators, run_case1
from ffid.montecarlo import monte_carlo

from tests.test_cli import FFID, _numbers


def _task(i, rng):
    # BLAS work (a least-squares solve) whose last bits would depend on the thread count
    a = rng.standard_normal((80, 30))
    b = rng.standard_normal(80)
    return i, np.linalg.lstsq(a, b, rcond=None)[0], a.T @ a


def _failing(i, rng):
    if i == 2:
        raise ZeroDivisionError("run 2 fails")
    return i


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    # dashboard_address=":0": a free port. None still binds the default 8787 and warns
    # (an error here) when another cluster on the machine holds it.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as c:
        yield c


@pytest.fixture
def client(cluster):
    import distributed

    with distributed.Client(cluster, set_as_default=False) as c:
        yield c


def _assert_identical(a, b):
    assert len(a) == len(b)
    for (i, x, g), (j, y, h) in zip(a, b):
        assert i == j
        assert np.array_equal(x, y) and np.array_equal(g, h)


def test_cluster_gives_the_numbers_of_one_and_two_jobs(cluster, client):
    one = monte_carlo(_task, 6, seed=3, jobs=1)
    assert [i for i, _, _ in one] == list(range(6))
    _assert_identical(one, monte_carlo(_task, 6, seed=3, jobs=2))
    _assert_identical(one, monte_carlo(_task, 6, seed=3, scheduler=client))
    _assert_identical(one, monte_carlo(_task, 6, seed=3, scheduler=cluster.scheduler_address))


def test_case1_study_on_cluster_equals_one_and_two_jobs(client):
    est = default_case1_estimators(tuned=False)  # the --quick estimators, full-size Case I data
    a = run_case1(runs=4, seed=2, estimators=est, jobs=1)
    for b in (run_case1(runs=4, seed=2, estimators=est, jobs=2),
              run_case1(runs=4, seed=2, estimators=est, scheduler=client)):
        assert list(b.fit) == list(a.fit)
        for name in a.fit:
            assert np.array_equal(a.fit[name], b.fit[name])
            assert np.array_equal(a.sq_error[name], b.sq_error[name])
            for x, y in zip(a.examples[name], b.examples[name]):
                assert np.array_equal(x.coef, y.coef)


def test_users_client_is_left_open_and_own_client_closed(client, cluster, monkeypatch):
    monte_carlo(_task, 2, scheduler=client)
    assert client.status == "running"
    made = []
    connect = mc._connect
    monkeypatch.setattr(mc, "_connect", lambda address: made.append(connect(address)) or made[-1])
    monte_carlo(_task, 2, scheduler=cluster.scheduler_address)
    assert len(made) == 1 and made[0].status == "closed"


def test_progress_in_run_order_on_cluster(client):
    seen = []
    monte_carlo(_task, 4, scheduler=client, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_failing_run_raises_and_leaves_client_usable(client):
    with pytest.raises(ZeroDivisionError, match="run 2 fails"):
        monte_carlo(_failing, 5, scheduler=client)
    assert monte_carlo(_failing, 2, scheduler=client) == [0, 1]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_names_the_address(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(mc, "_CONNECT_TIMEOUT", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.perf_counter()
    with pytest.raises(ConnectionError, match=f"cannot connect to the Dask scheduler at '{address}' within 1 s"):
        monte_carlo(_task, 2, scheduler=address)
    assert time.perf_counter() - start < 10


@pytest.mark.parametrize(
    "scheduler, match",
    [
        ("", "scheduler must be a Dask scheduler address like 'tcp://127.0.0.1:8786'; got ''"),
        ("http://127.0.0.1:8786", r"got 'http://127.0.0.1:8786' \(unknown address scheme 'http'"),
        ("tcp://127.0.0.1", r"got 'tcp://127.0.0.1' \(missing port number"),
    ],
)
def test_bad_scheduler_address(scheduler, match):
    pytest.importorskip("distributed")
    with pytest.raises(ValidationError, match=match):
        monte_carlo(_task, 2, scheduler=scheduler)


@pytest.mark.parametrize("scheduler", [8786, b"tcp://127.0.0.1:8786", object()])
def test_scheduler_of_wrong_type(scheduler):
    with pytest.raises(TypeError, match="scheduler must be a Dask scheduler address .str. or a distributed.Client; got"):
        monte_carlo(_task, 2, scheduler=scheduler)


def test_scheduler_excludes_jobs():
    with pytest.raises(ValidationError, match="jobs must be 1 when a scheduler is given .* got 2"):
        monte_carlo(_task, 2, jobs=2, scheduler="tcp://127.0.0.1:8786")


def test_missing_distributed_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    with pytest.raises(ImportError, match=r'pip install "ffid\[dask\]"'):
        monte_carlo(_task, 2, scheduler="tcp://127.0.0.1:8786")


def test_runs_sharing_a_process_take_turns_with_one_blas_thread():
    # Two runs offered at once by two threads of one process (a Dask worker with two
    # threads): they must not overlap, each computes with one BLAS thread, and the
    # process's own setting is back afterwards.
    from threadpoolctl import threadpool_info

    def blas_threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    before = blas_threads()

    def task(i, rng):
        start, first = time.perf_counter(), blas_threads()
        time.sleep(0.2)
        return start, time.perf_counter(), first + blas_threads()

    with ThreadPoolExecutor(2) as pool:
        (s0, e0, n0), (s1, e1, n1) = pool.map(lambda i: mc._run_one(task, 0, i), [0, 1])
    assert e0 <= s1 or e1 <= s0
    assert n0 == n1 == [1] * (2 * len(before))
    assert blas_threads() == before


def test_cli_reproduce_on_cluster_equals_one_job(cluster, tmp_path):
    assert FFID is not None
    proc = subprocess.run([FFID, "reproduce", "case1", "--runs", "3", "--seed", "2", "--quiet", "--quick",
                           "--out", str(tmp_path), "--scheduler", cluster.scheduler_address],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    local = run_case1(runs=3, seed=2, estimators=default_case1_estimators(tuned=False))
    assert _numbers(json.loads(proc.stdout)["summary"]) == _numbers(local.summary())


@pytest.mark.parametrize(
    "extra, hide_distributed, pattern",
    [
        (["--jobs", "2"], False,
         "--jobs applies to local worker processes; with --scheduler the cluster's workers run the runs"),
        ([], True, '--scheduler: running on a Dask cluster needs dask[distributed], which is not installed'),
    ],
)
def test_cli_scheduler_errors(extra, hide_distributed, pattern, tmp_path, monkeypatch, capsys):
    from ffid.cli import main

    if hide_distributed:
        monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    status = main(["reproduce", "case1", "--runs", "2", "--quick", "--out", str(tmp_path),
                   "--scheduler", "tcp://127.0.0.1:8786", *extra])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("ffid: error: ") and pattern in err, err
    if hide_distributed:
        assert 'pip install "ffid[dask]"' in err
