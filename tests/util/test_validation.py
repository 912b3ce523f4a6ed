"""The helpers every layer shares: seeded generators, read-only copies, renamed keywords
(ffid.util.validation)."""

import warnings

import numpy as np
import pytest

from ffid.util.validation import as_rng, readonly, renamed_keyword

# ------------------------------------------------------------------ as_rng


def test_as_rng_returns_a_generator_as_is():
    gen = np.random.default_rng(5)
    assert as_rng(gen) is gen


@pytest.mark.parametrize("seed", [0, 7, np.int64(7), np.uint32(123)], ids=["0", "7", "int64", "uint32"])
def test_as_rng_seeds_with_an_integer(seed):
    got = as_rng(seed).standard_normal(5)
    np.testing.assert_array_equal(got, np.random.default_rng(int(seed)).standard_normal(5))


def test_as_rng_without_a_seed_gives_a_fresh_generator():
    a, b = as_rng(None), as_rng(None)
    assert isinstance(a, np.random.Generator) and a is not b


@pytest.mark.parametrize("bad, kind", [
    (True, "bool"), (np.bool_(False), "bool"), (1.5, "float"), ("seed", "str"),
    (np.random.RandomState(0), "RandomState"), ([1, 2], "list"),
])
def test_as_rng_refuses_other_types_naming_them(bad, kind):
    with pytest.raises(TypeError, match=rf"^rng must be a numpy.random.Generator, an int seed or None; got {kind}$"):
        as_rng(bad)
    with pytest.raises(TypeError, match=rf"^seed must be a numpy.random.Generator, an int seed or None; got {kind}$"):
        as_rng(bad, "seed")


# ------------------------------------------------------------------ readonly


def test_readonly_of_none_is_none():
    assert readonly(None) is None


@pytest.mark.parametrize("a", [np.arange(6.0).reshape(2, 3), [1.0, 2.0], np.zeros(0)], ids=["2-D", "list", "empty"])
def test_readonly_is_a_read_only_copy(a):
    out = readonly(a)
    np.testing.assert_array_equal(out, np.asarray(a))
    assert not out.flags.writeable
    assert out is not a and not np.shares_memory(out, np.asarray(a))
    if out.size:
        with pytest.raises(ValueError, match="read-only"):
            out[(0,) * out.ndim] = 1.0


def test_readonly_copy_does_not_follow_the_original():
    a = np.arange(4.0)
    out = readonly(a)
    a[0] = 99.0
    assert out[0] == 0.0
    again = readonly(out)  # a read-only input is copied as well
    assert again is not out and not again.flags.writeable


# ------------------------------------------------------------------ renamed_keyword


def _f(compression="auto", **extra):
    """A function whose keyword `compression` was formerly called `method`."""
    return renamed_keyword(extra, "method", "compression", compression, "auto", where="f")


def test_renamed_keyword_without_the_old_name_returns_the_new_value_silently():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _f() == "auto"
        assert _f(compression="qr") == "qr"


def test_renamed_keyword_old_name_warns_at_the_callers_line_and_is_used():
    with pytest.warns(DeprecationWarning, match=r"^f: the keyword 'method' is deprecated; use 'compression'$") as rec:
        assert _f(method="gram") == "gram"
    assert rec[0].filename == __file__  # stacklevel: the caller of f, not f


def test_renamed_keyword_old_name_with_the_new_one_at_its_default_is_the_old_value():
    with pytest.warns(DeprecationWarning):
        assert _f(compression="auto", method="qr") == "qr"


def test_renamed_keyword_both_names_is_a_type_error():
    with pytest.warns(DeprecationWarning), \
            pytest.raises(TypeError, match=r"^f\(\) got both 'method' and 'compression'; give 'compression' only$"):
        _f(compression="qr", method="gram")


def test_renamed_keyword_unknown_names_are_a_type_error():
    with pytest.raises(TypeError, match=r"^f\(\) got an unexpected keyword argument 'bar'$"):
        _f(foo=1, bar=2, method="qr")  # the first unknown name in sorted order
