"""ffid.util.workspace: scratch arrays handed out again only when nothing refers to them."""

import numpy as np
import pytest

from ffid.util.workspace import Workspace


def test_an_array_comes_back_only_when_nothing_refers_to_it():
    work = Workspace()
    a = work.empty((4, 3))
    assert a.flags.f_contiguous and a.shape == (4, 3) and a.dtype == np.float64
    b = work.empty((4, 3))
    assert b is not a
    view = a[1:, :2]
    first = id(a)
    del a
    c = work.empty((4, 3))  # `a` is still referred to by its view; `b` by b
    assert id(c) != first and c is not b
    del view, c
    assert id(work.empty((4, 3))) == first


def test_shape_and_order_must_match():
    work = Workspace()
    a = work.empty((3, 3), "C")
    kept = id(a)
    del a
    f = work.empty((3, 3), "F")
    assert id(f) != kept and f.flags.f_contiguous
    del f
    assert id(work.empty((3, 3), "C")) == kept
    assert work.empty((2, 3)).shape == (2, 3)


def test_keep_bounds_the_pool_and_clear_empties_it():
    work = Workspace(keep=2)
    held = [work.empty((2, 2)) for _ in range(4)]
    assert len(work) == 2 and len(held) == 4
    work.clear()
    assert len(work) == 0
    with pytest.raises(ValueError, match="keep"):
        Workspace(keep=-1)


def test_zeros_and_copy():
    work = Workspace()
    z = work.empty((3, 2))
    z.fill(7.0)
    del z
    np.testing.assert_array_equal(work.zeros((3, 2)), np.zeros((3, 2)))
    src = np.arange(6.0).reshape(2, 3)  # C order in, Fortran order out
    out = work.copy(src)
    assert out.flags.f_contiguous
    np.testing.assert_array_equal(out, src)
