"""One BLAS thread for a block of code, the setting restored after it (ffid.util.blas)."""

import pytest
from threadpoolctl import threadpool_info

from ffid.util.blas import one_blas_thread


def _blas_threads():
    return [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def test_one_blas_thread_inside_and_the_setting_restored_after():
    before = _blas_threads()
    assert before, "numpy's BLAS is loaded"
    with one_blas_thread():
        assert [n for _, n in _blas_threads()] == [1] * len(before)
    assert _blas_threads() == before


def test_the_setting_is_restored_after_an_error():
    before = _blas_threads()
    with pytest.raises(RuntimeError, match="inside"):
        with one_blas_thread():
            raise RuntimeError("inside")
    assert _blas_threads() == before
