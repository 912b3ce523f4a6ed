"""BLAS threads per operation (ffid.util.blas): the policy's limits applied and restored, nested use."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from ffid.util.blas import (DEFAULT_POLICY, ENV_VAR, OPERATIONS, blas_policy, blas_threads, get_policy,
                            one_blas_thread, set_policy)
from ffid.util.validation import ValidationError


def _blas_threads():
    return [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def _counts():
    return [n for _, n in _blas_threads()]


@pytest.fixture
def two_threads():
    """The process on two BLAS threads for the test (restored after), so that a limit to one shows."""
    with threadpool_limits(limits=2, user_api="blas"):
        if min(_counts()) < 2:
            pytest.skip("this BLAS cannot run two threads")
        yield


@pytest.fixture(autouse=True)
def _policy_restored():
    before = get_policy()
    yield
    set_policy(before)


def test_one_blas_thread_inside_and_the_setting_restored_after():
    before = _blas_threads()
    assert before, "numpy's BLAS is loaded"
    with one_blas_thread():
        assert _counts() == [1] * len(before)
    assert _blas_threads() == before


def test_the_setting_is_restored_after_an_error():
    before = _blas_threads()
    with pytest.raises(RuntimeError, match="inside"):
        with blas_threads("qr"):
            raise RuntimeError("inside")
    assert _blas_threads() == before


def test_every_operation_has_a_default_and_the_policy_starts_from_it_without_the_variable():
    assert set(DEFAULT_POLICY) == set(OPERATIONS)
    if ENV_VAR not in os.environ:
        assert get_policy() == dict(DEFAULT_POLICY)


@pytest.mark.parametrize("op", OPERATIONS)
def test_each_operation_is_limited_to_its_count_and_restored(two_threads, op):
    before = _blas_threads()
    set_policy({o: 2 for o in OPERATIONS}, **{op: 1})
    with blas_threads(op):
        assert _counts() == [1] * len(before)
    assert _blas_threads() == before
    others = [o for o in OPERATIONS if o != op]
    with blas_threads(others[0]):
        assert _counts() == [2] * len(before)


def test_none_leaves_the_count_as_found(two_threads):
    set_policy(qr=None)
    with blas_threads("qr"):
        assert _counts() == [2] * len(_counts())
    with threadpool_limits(limits=1, user_api="blas"), blas_threads("qr"):
        assert set(_counts()) == {1}


def test_a_count_is_a_ceiling_inside_a_block_on_fewer_threads(two_threads):
    set_policy(covariance=2)
    with threadpool_limits(limits=1, user_api="blas"):
        with blas_threads("covariance"):
            assert set(_counts()) == {1}
        assert set(_counts()) == {1}
    assert set(_counts()) == {2}


def test_nested_operations_restore_in_order(two_threads):
    set_policy({o: 2 for o in OPERATIONS}, qr=1)
    before = _blas_threads()
    with blas_threads("frequency_response"):          # 2: as found
        assert set(_counts()) == {2}
        with blas_threads("qr"):                      # 1
            assert set(_counts()) == {1}
            with blas_threads("solve"):               # 2 inside 1: stays 1
                assert set(_counts()) == {1}
            assert set(_counts()) == {1}
        assert set(_counts()) == {2}
    assert _blas_threads() == before


def test_set_policy_returns_the_policy_before_and_restores_it():
    first = get_policy()
    before = set_policy(covariance=3, gram=None)
    assert before == first
    now = get_policy()
    assert now["covariance"] == 3 and now["gram"] is None
    assert {o: now[o] for o in OPERATIONS if o not in ("covariance", "gram")} == \
        {o: first[o] for o in OPERATIONS if o not in ("covariance", "gram")}
    set_policy(before)
    assert get_policy() == first


def test_get_policy_is_a_copy():
    p = get_policy()
    p["qr"] = 7
    assert get_policy()["qr"] != 7 or DEFAULT_POLICY["qr"] == 7


def test_blas_policy_sets_for_a_block_and_restores_after_an_error():
    first = get_policy()
    with pytest.raises(RuntimeError, match="inside"):
        with blas_policy(solve=2):
            assert get_policy()["solve"] == 2
            with blas_policy({"solve": None}):
                assert get_policy()["solve"] is None
            assert get_policy()["solve"] == 2
            raise RuntimeError("inside")
    assert get_policy() == first


@pytest.mark.parametrize("counts, pattern", [
    ({"qrr": 1}, r"operation must be one of .*'qrr'"),
    ({"qr": 0}, r"qr must be a positive integer or None; got 0"),
    ({"qr": 1.5}, r"qr must be a positive integer or None; got 1.5"),
    ({"qr": True}, r"qr must be a positive integer or None; got True"),
    ({"qr": "2"}, r"qr must be a positive integer or None; got '2'"),
])
def test_bad_counts_are_named_and_leave_the_policy_unchanged(counts, pattern):
    first = get_policy()
    with pytest.raises(ValidationError, match=pattern):
        set_policy(**counts)
    assert get_policy() == first


def test_an_unknown_operation_is_named():
    with pytest.raises(ValidationError, match=r"operation must be one of .*got 'fft'"):
        blas_threads("fft")


def _policy_with_env(value):
    env = {**os.environ, ENV_VAR: value}
    code = "from ffid.util.blas import get_policy; print(sorted(get_policy().items()))"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)


def test_the_environment_variable_sets_every_operation_or_some():
    every = _policy_with_env("2")
    assert every.returncode == 0, every.stderr
    assert every.stdout.strip() == str(sorted((o, 2) for o in OPERATIONS))
    some = _policy_with_env("covariance=2, qr=none")
    assert some.returncode == 0, some.stderr
    expected = {**DEFAULT_POLICY, "covariance": 2, "qr": None}
    assert some.stdout.strip() == str(sorted(expected.items()))


@pytest.mark.parametrize("value, pattern", [
    ("0", r"FFID_BLAS_THREADS must be a positive integer or 'none'; got '0'"),
    ("two", r"FFID_BLAS_THREADS must be a positive integer or 'none'; got 'two'"),
    ("fft=2", r"FFID_BLAS_THREADS must be a count or operation=count pairs .*got 'fft=2'"),
    ("qr=x", r"FFID_BLAS_THREADS's qr must be a positive integer or 'none'; got 'x'"),
])
def test_a_bad_environment_variable_is_named(value, pattern):
    out = _policy_with_env(value)
    assert out.returncode != 0
    assert "ValidationError" in out.stderr
    assert re.search(pattern, out.stderr), out.stderr


def test_a_fit_gives_the_same_estimate_whatever_the_policy_and_restores_the_threads(two_threads):
    import ffid

    rng = np.random.default_rng(0)
    u = rng.standard_normal(400)
    y = np.convolve(u, 0.5 ** np.arange(10))[:400] + 0.1 * rng.standard_normal(400)
    before = _blas_threads()
    default = ffid.fit_fir(u, y, n_ac=5, n_c=20, kernel=ffid.TC(), tune="ml")
    cov_default = default.cov
    with blas_policy({o: None for o in OPERATIONS}):
        free = ffid.fit_fir(u, y, n_ac=5, n_c=20, kernel=ffid.TC(), tune="ml")
        cov_free = free.cov
    assert _blas_threads() == before
    np.testing.assert_allclose(free.coef, default.coef, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(cov_free, cov_default, rtol=1e-6, atol=1e-12)
