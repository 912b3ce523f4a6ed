"""ffid.util.inplace: blocked one-norm and mirror against numpy on whole matrices."""

import numpy as np
import pytest

from ffid.util.inplace import copy_upper, mirror, one_norm


@pytest.mark.parametrize("n", [0, 1, 5, 513, 1030])
@pytest.mark.parametrize("order", ["C", "F"])
def test_mirror_both_ways(n, order):
    rng = np.random.default_rng(n)
    a = np.array(rng.standard_normal((n, n)), order=order)
    up = a.copy(order=order)
    mirror(up, "upper", block=256)
    np.testing.assert_array_equal(up, np.triu(a) + np.triu(a, 1).T)
    lo = a.copy(order=order)
    mirror(lo, "lower", block=7)
    np.testing.assert_array_equal(lo, np.tril(a) + np.tril(a, -1).T)
    with pytest.raises(ValueError, match="source"):
        mirror(a, "left")


@pytest.mark.parametrize("shape", [(0, 0), (1, 1), (6, 4), (300, 700)])
def test_one_norm(shape):
    a = np.random.default_rng(1).standard_normal(shape)
    expected = np.linalg.norm(a, 1) if a.size else 0.0
    assert one_norm(a, block=7) == expected


@pytest.mark.parametrize("n", [0, 1, 9, 600])
def test_copy_upper_into_a_larger_array(n):
    rng = np.random.default_rng(2)
    src = np.asfortranarray(rng.standard_normal((n, n)))
    dst = np.full((n + 1, n + 1), 7.0, order="F")
    copy_upper(dst, src, block=256)
    np.testing.assert_array_equal(dst[:n, :n], np.triu(src))
    assert np.all(dst[n, :] == 7.0) and np.all(dst[:, n] == 7.0)


def test_is_upper():
    from ffid.util.inplace import is_upper

    a = np.triu(np.random.default_rng(3).standard_normal((700, 700)))
    assert is_upper(a, block=256) and is_upper(np.zeros((0, 0)))
    a[650, 3] = 1e-300
    assert not is_upper(a, block=256)
    b = np.triu(np.ones((5, 5)))
    b[2, 1] = 1.0
    assert not is_upper(b, block=2)
