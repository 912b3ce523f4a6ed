"""Applying a non-causal FIR to a finite reference, and the fit measure (ffid.signals)."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ffid
from ffid.cases.case1 import fit_percent as case1_fit_percent
from ffid.feedforward import FeedforwardSignal, apply_fir
from ffid.regression import LagWindow, regressor
from ffid.signals import fit_percent


def _brute_force(coef, n_ac, r, t):
    """sum_k theta_k r(t - k), r zero outside 0..N-1, by explicit loops."""
    lags = np.arange(-n_ac, coef.size - n_ac)
    out = np.zeros(t.size)
    for i, ti in enumerate(t):
        for k, c in zip(lags, coef):
            s = ti - k
            if 0 <= s < r.size:
                out[i] += c * r[s]
    return out


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (3, 0), (0, 4), (5, 7), (12, 2)])
def test_equals_regression_phi_theta_on_the_reference_axis(n_ac, n_c):
    rng = np.random.default_rng([11, n_ac, n_c])
    r = rng.standard_normal(40)
    coef = rng.standard_normal(n_ac + n_c + 1)
    window = LagWindow(n_ac, n_c)
    ff = apply_fir(coef, r, n_ac=n_ac)
    phi_theta = regressor(r, window, edges="zero") @ coef
    np.testing.assert_allclose(ff.on(np.arange(r.size)), phi_theta, rtol=0, atol=1e-12)
    clipped = apply_fir(coef, r, n_ac=n_ac, clip=True)
    np.testing.assert_array_equal(clipped.t, np.arange(r.size))
    np.testing.assert_allclose(clipped.values, phi_theta, rtol=0, atol=1e-12)
    assert clipped.clipped and clipped.pre_actuation.size == 0 and clipped.tail.size == 0


@pytest.mark.parametrize("n_ac, n_c", [(3, 0), (0, 4), (5, 7)])
def test_extended_axis_equals_independent_convolution(n_ac, n_c):
    rng = np.random.default_rng([12, n_ac, n_c])
    r = rng.standard_normal(25)
    coef = rng.standard_normal(n_ac + n_c + 1)
    ff = apply_fir(coef, r, n_ac=n_ac)
    np.testing.assert_array_equal(ff.t, np.arange(-n_ac, r.size + n_c))
    # an explicit double sum, and numpy's full convolution indexed by t = j - n_ac
    np.testing.assert_allclose(ff.values, _brute_force(coef, n_ac, r, ff.t), atol=1e-12)
    full = np.convolve(coef, r)
    np.testing.assert_allclose(ff.values, full, atol=1e-12)
    assert ff.pre_actuation.size == n_ac and ff.tail.size == n_c
    # zero outside the extended axis
    outside = np.array([-n_ac - 3, -n_ac - 1, r.size + n_c, r.size + n_c + 5])
    np.testing.assert_allclose(_brute_force(coef, n_ac, r, outside), 0.0, atol=1e-14)
    np.testing.assert_array_equal(ff.on(outside), 0.0)


@settings(max_examples=40, deadline=None)
@given(n_ac=st.integers(0, 6), n_c=st.integers(0, 6), n=st.integers(1, 30), seed=st.integers(0, 2**31))
def test_property_shapes_and_regression_identity(n_ac, n_c, n, seed):
    rng = np.random.default_rng(seed)
    r = rng.standard_normal(n)
    coef = rng.standard_normal(n_ac + n_c + 1)
    ff = apply_fir(coef, r, n_ac=n_ac)
    assert ff.values.shape == ff.t.shape == (n + n_ac + n_c,)
    assert (ff.t[0], ff.t[-1]) == (-n_ac, n - 1 + n_c)
    np.testing.assert_allclose(ff.clip().values, regressor(r, LagWindow(n_ac, n_c)) @ coef, atol=1e-12)
    # linear in r, and the sum over the extended axis is F(1) * sum(r)
    np.testing.assert_allclose(ff.values.sum(), coef.sum() * r.sum(), atol=1e-10)


def test_pure_preview_shifts_the_reference_earlier():
    # theta_{-2} = 1: r_tilde(t) = r(t + 2), the whole reference two samples early
    r = np.array([0.0, 1.0, 3.0, 2.0])
    ff = apply_fir([1.0, 0.0, 0.0], r, n_ac=2)
    np.testing.assert_array_equal(ff.t, np.arange(-2, 4))
    np.testing.assert_array_equal(ff.values, [0.0, 1.0, 3.0, 2.0, 0.0, 0.0])
    np.testing.assert_array_equal(ff.time(dt=0.5), ff.t * 0.5)


def test_from_a_fitted_result_matches_predict():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(300)
    y = np.convolve(u, [0.5, 1.0, -0.25])[1:301] + 0.01 * rng.standard_normal(300)
    res = ffid.fit_fir(u, y, n_ac=2, n_c=3)
    r = rng.standard_normal(50)
    ff = apply_fir(res, r)
    assert (ff.n_ac, ff.n_c) == (2, 3)
    np.testing.assert_allclose(ff.clip().values, res.predict(r, edges="zero"), atol=1e-12)


def test_result_is_read_only_and_serialisable():
    ff = apply_fir([1.0, 2.0], [1.0, 1.0], n_ac=1)
    assert isinstance(ff, FeedforwardSignal)
    with pytest.raises(ValueError):
        ff.values[0] = 5.0
    d = ff.to_dict()
    assert d["t"] == [-1, 0, 1] and d["values"] == [1.0, 3.0, 2.0]


class _Lags:
    def __init__(self, lags, coef):
        self.lags = np.asarray(lags)
        self.coef = np.asarray(coef, dtype=float)


@pytest.mark.parametrize(
    "filt, kwargs, exc, pattern",
    [
        ([1.0, 2.0], {}, ValueError, "n_ac must be given"),
        ([1.0, 2.0], {"n_ac": 2}, ValueError, r"n_ac must be at most len\(coef\) - 1 = 1; got 2"),
        ([1.0, 2.0], {"n_ac": -1}, ValueError, "n_ac must be a non-negative integer; got -1"),
        (_Lags([0, 1], [1.0, 2.0]), {"n_ac": 0}, ValueError, "n_ac must not be given"),
        (_Lags([1, 2], [1.0, 2.0]), {}, ValueError, "contiguous window"),
        (_Lags([-1, 1], [1.0, 2.0]), {}, ValueError, "contiguous window"),
        ([np.nan, 1.0], {"n_ac": 0}, ValueError, "coef must be finite"),
    ],
)
def test_bad_filters_are_rejected(filt, kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        apply_fir(filt, [1.0, 2.0, 3.0], **kwargs)


def test_bad_reference_and_clip():
    with pytest.raises(ValueError, match="r must be 1-D"):
        apply_fir([1.0], np.ones((2, 2)), n_ac=0)
    with pytest.raises(TypeError, match="clip must be a bool"):
        apply_fir([1.0], [1.0], n_ac=0, clip="yes")


def test_fir_result_feedforward_method_equals_apply_fir():
    import ffid
    from ffid.feedforward import apply_fir

    rng = np.random.default_rng(21)
    u = rng.standard_normal(120)
    y = np.convolve(u, [0.5, 1.0, 0.25])[1:121]
    res = ffid.fit_fir(u, y, n_ac=2, n_c=3, kernel=ffid.TC(), noise_variance=0.01)
    r = rng.standard_normal(40)
    a, b = res.feedforward(r), apply_fir(res, r)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.t[0] == -2 and a.t[-1] == 39 + 3
    np.testing.assert_allclose(res.feedforward(r, clip=True).values, res.predict(r), rtol=1e-12, atol=1e-14)


# ------------------------------------------------------------------ fit_percent


def test_fit_percent_closed_form():
    """The paper's coefficient fit, ffid.signals.fit_percent(truth, estimate, centred=False)."""
    from ffid.signals import fit_percent as coefficient_fit

    truth = np.array([3.0, 4.0])
    assert coefficient_fit(truth, truth, centred=False) == 100.0
    assert coefficient_fit(truth, np.zeros(2), centred=False) == 0.0
    assert coefficient_fit(truth, truth + [0.0, 2.5], centred=False) == pytest.approx(50.0)
    with pytest.warns(DeprecationWarning, match="centred=False"):
        assert case1_fit_percent(truth + [0.0, 2.5], truth) == pytest.approx(50.0)


def _reference_and_estimate(seed=17, n=60):
    rng = np.random.default_rng(seed)
    ref = 3.0 + rng.standard_normal(n)
    return ref, ref + 0.2 * rng.standard_normal(n)


def test_fit_percent_centred_against_its_closed_form():
    ref, est = _reference_and_estimate()
    want = 100.0 * (1.0 - np.sqrt(np.sum((ref - est) ** 2)) / np.sqrt(np.sum((ref - ref.mean()) ** 2)))
    assert fit_percent(ref, est) == pytest.approx(want, rel=1e-13)
    assert fit_percent(ref, ref) == 100.0
    assert fit_percent(ref, np.full_like(ref, ref.mean())) == pytest.approx(0.0, abs=1e-12)
    # by hand: den = ||[-1, 0, 1]|| = sqrt(2), num = ||[2, 0, -2]|| = sqrt(8): 100 (1 - 2) = -100
    assert fit_percent([1.0, 2.0, 3.0], [3.0, 2.0, 1.0]) == pytest.approx(-100.0, rel=1e-14)
    # list input and any shape
    assert fit_percent(ref.reshape(6, 10), est.reshape(6, 10)) == pytest.approx(want, rel=1e-13)


def test_fit_percent_not_centred_against_its_closed_form():
    ref, est = _reference_and_estimate(18)
    want = 100.0 * (1.0 - np.linalg.norm(ref - est) / np.linalg.norm(ref))
    assert fit_percent(ref, est, centred=False) == pytest.approx(want, rel=1e-13)
    # by hand: ||[3, 4]|| = 5, ||[0, 1]|| = 1: 100 (1 - 1/5) = 80
    assert fit_percent([3.0, 4.0], [3.0, 3.0], centred=False) == pytest.approx(80.0, rel=1e-14)
    # a constant reference has a fit without centring
    assert fit_percent([2.0, 2.0], [2.0, 1.0], centred=False) == pytest.approx(100.0 * (1 - 1 / np.sqrt(8)))


@pytest.mark.parametrize("reference, centred", [
    ([2.0, 2.0, 2.0], True), ([0.0, 0.0, 0.0], True), ([0.0, 0.0, 0.0], False), ([5.0], True),
], ids=["constant", "zero", "zero, not centred", "one sample"])
def test_fit_percent_is_none_without_a_denominator(reference, centred):
    assert fit_percent(reference, np.arange(len(reference), dtype=float), centred=centred) is None


@pytest.mark.parametrize("reference, estimate, shapes", [
    (np.ones(3), np.ones(2), "(3,) and (2,)"),
    (np.ones((2, 3)), np.ones(6), "(2, 3) and (6,)"),
    (np.ones(3), 1.0, "(3,) and ()"),
])
def test_fit_percent_needs_equal_shapes(reference, estimate, shapes):
    with pytest.raises(ffid.ValidationError,
                       match=re.escape(f"reference and estimate must have the same shape; got {shapes}")):
        fit_percent(reference, estimate)
