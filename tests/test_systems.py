"""Tests for ffid.systems: ZOH discretisation, frequency and two-sided impulse responses.

Every formula is checked against a closed form or an independent computation:
the two-sided impulse response is compared with the inverse FFT of the
frequency response sampled on a fine grid (``_fft_reference`` below), with
scipy.signal.dimpulse / lfilter for causal systems, and with the defining
difference equation ``den(q) h = num(q) delta``.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid.util.validation import ValidationError
from ffid.systems import (
    as_transfer_function,
    c2d_zoh,
    fir_frequency_response,
    frequency_response,
    impulse_response_dtft,
    two_sided_impulse_response,
)

# ---------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------


def _fft_reference(num, den, *, n_ac, n_c, m=2**16):
    """Two-sided impulse response by inverse FFT of H on an M-point grid.

    h_k = (1/M) sum_m H(e^{i 2 pi m/M}) e^{i 2 pi m k/M} + aliasing terms
    h_{k +- M}, ..., which are negligible once the response has decayed over
    M/2 lags. Independent of partial fractions: only polyval is used.
    """
    z = np.exp(2j * np.pi * np.arange(m) / m)
    H = np.polyval(num, z) / np.polyval(den, z)
    h = np.fft.ifft(H)
    lags = np.arange(-n_ac, n_c + 1)
    return h[lags % m]


def _rel_err(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b))


def _case1_continuous(zeta1=0.1, zeta2=0.2):
    """Case I of the paper (section VI-A): T^-1(s) = prod w_i^2/(s^2 + 2 zeta_i w_i s + w_i^2)."""
    w1 = 2 * np.pi * 1.0
    w2 = -2 * np.pi * 0.5  # negative natural frequency: right-half-plane pair
    num = np.array([w1**2 * w2**2])
    den = np.convolve([1.0, 2 * zeta1 * w1, w1**2], [1.0, 2 * zeta2 * w2, w2**2])
    return num, den


def _case1_discrete(zeta1=0.1, zeta2=0.2):
    # paper note 1: the sampling time is 0.05 s, not the printed 0.02 s.
    return c2d_zoh(*_case1_continuous(zeta1, zeta2), 0.05)


def _sorted_poles(p):
    p = np.asarray(p)
    return p[np.lexsort((p.imag, p.real))]


# ---------------------------------------------------------------------------
# c2d_zoh
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("zetas", "expected"),
    [
        # Paper, section VI-A: 0.922 +- 0.298i in D and 1.020 +- 0.158i in E.
        ((0.1, 0.2), [0.922 + 0.298j, 0.922 - 0.298j, 1.020 + 0.158j, 1.020 - 0.158j]),
        # Doubled damping: the paper's kernel poles (paper note 1).
        ((0.2, 0.4), [0.895 + 0.285j, 0.895 - 0.285j, 1.054 + 0.153j, 1.054 - 0.153j]),
    ],
)
def test_case1_poles_match_paper(zetas, expected):
    numd, dend = _case1_discrete(*zetas)
    poles = _sorted_poles(np.roots(dend))
    np.testing.assert_allclose(poles, _sorted_poles(expected), rtol=0, atol=5e-4)


def test_case1_poles_match_notes_to_four_decimals():
    _, dend = _case1_discrete()
    expected = [0.9221 + 0.2980j, 0.9221 - 0.2980j, 1.0197 + 0.1582j, 1.0197 - 0.1582j]
    np.testing.assert_allclose(
        _sorted_poles(np.roots(dend)), _sorted_poles(expected), rtol=0, atol=5e-5
    )


def test_case1_zoh_poles_are_exp_of_continuous_poles_and_dc_gain_kept():
    num, den = _case1_continuous()
    numd, dend = c2d_zoh(num, den, 0.05)
    assert dend[0] == 1.0
    # ZOH maps poles as exp(s dt) ...
    np.testing.assert_allclose(
        _sorted_poles(np.roots(dend)), _sorted_poles(np.exp(np.roots(den) * 0.05)), atol=1e-12
    )
    # ... and preserves the static gain G(0) = num(0)/den(0) = 1.
    assert np.polyval(numd, 1.0) / np.polyval(dend, 1.0) == pytest.approx(1.0, rel=1e-10)
    # Relative degree 4 continuous -> strictly proper discrete (deg numd = 3).
    assert numd.size == 4


def test_c2d_zoh_first_order_closed_form():
    # G(s) = a/(s + a)  ->  G(z) = (1 - e^{-a dt}) / (z - e^{-a dt}).
    a, dt = 3.0, 0.1
    numd, dend = c2d_zoh([a], [1.0, a], dt)
    e = math.exp(-a * dt)
    np.testing.assert_allclose(dend, [1.0, -e], rtol=1e-14)
    # The numerically zero leading coefficient from cont2discrete is trimmed.
    np.testing.assert_allclose(numd, [1.0 - e], rtol=1e-12)


def test_c2d_zoh_normalises_den_and_handles_degenerate_cases():
    numd, dend = c2d_zoh([2.0], [2.0, 6.0], 0.1)  # same as 1/(s + 3)
    numd2, dend2 = c2d_zoh([1.0], [1.0, 3.0], 0.1)
    np.testing.assert_allclose(numd, numd2, rtol=1e-14)
    np.testing.assert_allclose(dend, dend2, rtol=1e-14)
    np.testing.assert_array_equal(c2d_zoh([3.0], [2.0], 0.1)[0], [1.5])  # static gain
    np.testing.assert_array_equal(c2d_zoh([3.0], [2.0], 0.1)[1], [1.0])
    np.testing.assert_array_equal(c2d_zoh([0.0], [1.0, 1.0], 0.1)[0], [0.0])
    # Biproper system: direct feedthrough survives.
    numd, dend = c2d_zoh([1.0, 2.0], [1.0, 1.0], 0.2)  # 1 + 1/(s+1)
    e = math.exp(-0.2)
    np.testing.assert_allclose(np.polyval(numd, 1.0) / np.polyval(dend, 1.0), 2.0, rtol=1e-12)
    np.testing.assert_allclose(numd, [1.0, -e + (1 - e)], rtol=1e-12)


# ---------------------------------------------------------------------------
# frequency_response and impulse_response_dtft
# ---------------------------------------------------------------------------


def test_frequency_response_closed_form_and_unit():
    # H(z) = 1/(z - 0.5): H(1) = 2, H(-1) = -1/1.5; w in rad/sample, so w = pi/2 is z = i.
    w = np.array([0.0, np.pi / 2, np.pi])
    H = frequency_response([1.0], [1.0, -0.5], w)
    np.testing.assert_allclose(H, [2.0, 1.0 / (1j - 0.5), -1.0 / 1.5], rtol=1e-14, atol=1e-15)
    # Shape of w is kept.
    assert frequency_response([1.0], [1.0, -0.5], np.zeros((2, 3))).shape == (2, 3)
    # Improper H(z) = z: e^{iw}.
    np.testing.assert_allclose(frequency_response([1.0, 0.0], [1.0], w), np.exp(1j * w))


def test_impulse_response_dtft_closed_form():
    rng = np.random.default_rng(11)
    w = rng.uniform(-np.pi, np.pi, size=(4, 5))
    # A single tap at lag k is e^{-iwk}.
    for k in (-3, 0, 7):
        np.testing.assert_allclose(
            impulse_response_dtft([1.0], [k], w), np.exp(-1j * w * k), rtol=1e-14
        )
    # Against an explicit double loop.
    h = rng.standard_normal(9)
    lags = np.arange(-4, 5)
    direct = np.array([[sum(h[i] * np.exp(-1j * wij * lags[i]) for i in range(9)) for wij in row]
                       for row in w])
    np.testing.assert_allclose(impulse_response_dtft(h, lags, w), direct, rtol=1e-12)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    taps=st.lists(st.floats(-10, 10), min_size=1, max_size=12),
    shift=st.integers(-50, 50),
    w=st.floats(-np.pi, np.pi),
)
def test_impulse_response_dtft_shift_property(taps, shift, w):
    # Shifting all lags by s multiplies the DTFT by e^{-iws}.
    lags = np.arange(len(taps))
    a = impulse_response_dtft(taps, lags + shift, w)
    b = np.exp(-1j * w * shift) * impulse_response_dtft(taps, lags, w)
    assert a.shape == ()
    assert abs(a - b) <= 1e-9 * (1 + np.sum(np.abs(taps)))


# ---------------------------------------------------------------------------
# two_sided_impulse_response
# ---------------------------------------------------------------------------


def test_closed_forms_causal_anticausal_improper():
    # 1/(z - 2) = -1/2 sum_{n>=0} (z/2)^n: h_{-n} = -2^{-(n+1)}, zero for k > 0.
    h = two_sided_impulse_response([1.0], [1.0, -2.0], n_ac=5, n_c=3)
    lags = np.arange(-5, 4)
    expected = np.where(lags <= 0, -(2.0 ** (lags - 1.0)), 0.0)
    np.testing.assert_allclose(h, expected, rtol=1e-14, atol=0)
    # z^2/(z - 0.5) = z / (1 - 0.5 z^-1): h_k = 0.5^{k+1} for k >= -1 (one tap of preview).
    h = two_sided_impulse_response([1.0, 0.0, 0.0], [1.0, -0.5], n_ac=4, n_c=6)
    lags = np.arange(-4, 7)
    expected = np.where(lags >= -1, 0.5 ** (lags + 1.0), 0.0)
    np.testing.assert_allclose(h, expected, rtol=1e-14, atol=1e-16)
    # 1/(z - p)^2 with |p| < 1: h_t = (t - 1) p^{t-2} for t >= 2.
    p = 0.7
    h = two_sided_impulse_response([1.0], np.poly([p, p]), n_ac=2, n_c=30)
    t = np.arange(-2, 31)
    expected = np.where(t >= 2, (t - 1) * p ** (t - 2.0), 0.0)
    np.testing.assert_allclose(h, expected, rtol=1e-12, atol=1e-15)


def test_case1_dtft_matches_frequency_response():
    numd, dend = _case1_discrete()
    n_ac = n_c = 2000
    h = two_sided_impulse_response(numd, dend, n_ac=n_ac, n_c=n_c)
    assert h.shape == (n_ac + n_c + 1,)
    assert h.dtype == np.float64
    w = np.linspace(0.0, np.pi, 258)[1:-1]  # 256 frequencies in (0, pi)
    H = frequency_response(numd, dend, w)
    D = impulse_response_dtft(h, np.arange(-n_ac, n_c + 1), w)
    assert _rel_err(D, H) < 1e-9
    # The response is genuinely two-sided (poles on both sides of the circle).
    assert np.max(np.abs(h[:n_ac])) > 1e-3 * np.max(np.abs(h))
    assert np.max(np.abs(h[n_ac + 1:])) > 1e-3 * np.max(np.abs(h))


def test_improper_with_poles_inside_and_outside_matches_fft():
    # Degree 4 over degree 2: polynomial part z^2 + ... gives taps at lags -2, -1, 0.
    num = np.array([1.0, 0.3, -0.2, 0.5, 0.1])
    den = np.poly([0.5, -1.6])
    n_ac, n_c = 60, 60
    h = two_sided_impulse_response(num, den, n_ac=n_ac, n_c=n_c)
    ref = _fft_reference(num, den, n_ac=n_ac, n_c=n_c)
    assert np.max(np.abs(ref.imag)) < 1e-12
    np.testing.assert_allclose(h, ref.real, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    # Independent split: polynomial part k(z) = z^2 + c1 z + c0 adds exactly k at lags -2..0.
    k, rem = np.polydiv(num, den)
    h_proper = two_sided_impulse_response(rem, den, n_ac=n_ac, n_c=n_c)
    np.testing.assert_allclose(h[n_ac - 2:n_ac + 1] - h_proper[n_ac - 2:n_ac + 1], k, atol=1e-12)
    np.testing.assert_allclose(np.delete(h, [n_ac - 2, n_ac - 1, n_ac]),
                               np.delete(h_proper, [n_ac - 2, n_ac - 1, n_ac]), atol=1e-13)


def test_polynomial_part_outside_window_is_dropped():
    # H(z) = z^3: a single tap at lag -3, outside a window with n_ac = 2.
    np.testing.assert_array_equal(
        two_sided_impulse_response([1.0, 0, 0, 0], [1.0], n_ac=2, n_c=2), np.zeros(5)
    )
    np.testing.assert_array_equal(
        two_sided_impulse_response([2.0, 0, 0, 0], [1.0], n_ac=3, n_c=1), [2.0, 0, 0, 0, 0]
    )


REPEATED = {
    "double inside, triple outside": (
        [1.0, -0.2, 0.3],
        np.poly([0.6, 0.6, 1.5, 1.5, 1.5, -0.4]),
    ),
    "triple inside, double outside, improper": (
        [2.0, 1.0, 0.3, 0.1, 1.0, 1.0, 1.0, 0.5],
        np.poly([-0.7, -0.7, -0.7, 1.3, 1.3, 0.2]),
    ),
    "double complex pair inside, triple complex pair outside": (
        [1.0, 0.5],
        np.real(np.poly([0.6 + 0.5j, 0.6 - 0.5j] * 2 + [1.2 + 1.0j, 1.2 - 1.0j] * 3)),
    ),
    "triple complex pair inside, double real outside": (
        [1.0, 0.2, -0.1],
        np.real(np.poly([0.7 + 0.4j, 0.7 - 0.4j] * 3 + [-2.0, -2.0])),
    ),
}


@pytest.mark.parametrize("case", list(REPEATED))
def test_repeated_poles_match_fft(case):
    num, den = REPEATED[case]
    n_ac, n_c = 120, 120
    h = two_sided_impulse_response(num, den, n_ac=n_ac, n_c=n_c)
    ref = _fft_reference(num, den, n_ac=n_ac, n_c=n_c)
    assert _rel_err(h, ref) < 1e-9


def test_repeated_poles_against_difference_equation():
    # den(q) h = num(q) delta must hold at every lag whose stencil fits in the window.
    num, den = REPEATED["double inside, triple outside"]
    _check_difference_equation(num, den, n=80)


def _check_difference_equation(num, den, *, n):
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    nd = den.size - 1  # deg den
    m = num.size - 1  # deg num
    h = two_sided_impulse_response(num, den, n_ac=n, n_c=n)
    # sum_i den[i] z^{nd-i} H(z) = sum_j num[j] z^{m-j}; coefficient of z^{-k}:
    # sum_i den[i] h_{k+nd-i} = num[k+m] (zero unless 0 <= k+m <= m).
    ks = np.arange(-n, n - nd + 1)
    lhs = np.array([sum(den[i] * h[k + nd - i + n] for i in range(nd + 1)) for k in ks])
    rhs = np.array([num[k + m] if 0 <= k + m <= m else 0.0 for k in ks])
    scale = np.max(np.abs(h)) * np.sum(np.abs(den))
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-11 * scale)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_random_systems_satisfy_difference_equation_and_match_fft(seed):
    rng = np.random.default_rng(seed)
    n_in, n_out = rng.integers(0, 4, size=2)
    radii_in = rng.uniform(0.1, 0.9, size=n_in)
    radii_out = rng.uniform(1.15, 3.0, size=n_out)
    poles = []
    for r in np.concatenate([radii_in, radii_out]):
        if rng.random() < 0.5:
            poles.append(r * (1 if rng.random() < 0.5 else -1))
        else:
            a = rng.uniform(0.2, 3.0)
            poles += [r * np.exp(1j * a), r * np.exp(-1j * a)]
    den = np.real(np.poly(poles)) if poles else np.array([1.0])
    num = rng.standard_normal(rng.integers(1, den.size + 3))
    _check_difference_equation(num, den, n=50)
    h = two_sided_impulse_response(num, den, n_ac=50, n_c=50)
    ref = _fft_reference(num, den, n_ac=50, n_c=50)
    assert _rel_err(h, ref) < 1e-9


def test_causal_stable_system_matches_dimpulse_and_lfilter():
    num = np.array([0.5, -0.3, 0.2])
    den = np.real(np.poly([0.8, 0.6 + 0.3j, 0.6 - 0.3j]))
    n = 100
    h = two_sided_impulse_response(num, den, n_ac=10, n_c=n)
    np.testing.assert_array_equal(h[:10], 0.0)  # nothing at negative lags
    (ref_dimp,) = scipy.signal.dimpulse((num, den, 1.0), n=n + 1)[1]
    np.testing.assert_allclose(h[10:], ref_dimp.ravel(), rtol=0, atol=1e-13)
    b = np.concatenate([np.zeros(den.size - num.size), num])  # same degree, z^-1 form
    impulse = np.zeros(n + 1)
    impulse[0] = 1.0
    np.testing.assert_allclose(h[10:], scipy.signal.lfilter(b, den, impulse), rtol=0, atol=1e-13)


def test_large_window_near_unit_circle_is_finite_and_accurate():
    poles = [
        0.999, 0.999 * np.exp(0.3j), 0.999 * np.exp(-0.3j),
        1.001, 1.001 * np.exp(2.0j), 1.001 * np.exp(-2.0j),
    ]
    den = np.real(np.poly(poles))
    num = np.array([1.0, 0.0, 0.5])
    n = 10_000
    h = two_sided_impulse_response(num, den, n_ac=n, n_c=n)
    assert h.shape == (2 * n + 1,)
    assert np.all(np.isfinite(h))
    # 0.999^(2^18) ~ e^-262: the FFT reference has no visible aliasing.
    ref = _fft_reference(num, den, n_ac=n, n_c=n, m=2**18)
    assert _rel_err(h, ref) < 1e-8


def test_zero_numerator_gives_zeros():
    np.testing.assert_array_equal(
        two_sided_impulse_response([0.0, 0.0], [1.0, -2.0], n_ac=2, n_c=2), np.zeros(5)
    )


def test_unreliable_partial_fractions_are_rejected_not_wrong():
    # Multiplicity 8: the computed roots scatter by eps**(1/8) ~ 1e-2 and
    # scipy.signal.residue cannot group them; a wrong expansion must not be returned.
    den = np.poly([2.0] * 8)
    with pytest.raises(ValidationError, match="den"):
        two_sided_impulse_response([1.0], den, n_ac=5, n_c=5)


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------

BAD_INPUTS = [
    pytest.param(
        lambda: two_sided_impulse_response([1.0], np.real(np.poly([np.exp(0.4j), np.exp(-0.4j)])),
                                           n_ac=3, n_c=3),
        ValidationError, r"den must have no roots on the unit circle", id="pole on unit circle",
    ),
    pytest.param(
        lambda: two_sided_impulse_response([1.0], [1.0, -1.0], n_ac=3, n_c=3),
        ValidationError, r"den must have no roots on the unit circle", id="pole at z = 1",
    ),
    pytest.param(
        lambda: two_sided_impulse_response([1.0], [1.0, -0.5], n_ac=3, n_c=-1),
        ValidationError, r"n_c must be a non-negative integer; got -1", id="negative n_c",
    ),
    pytest.param(
        lambda: two_sided_impulse_response([1.0], [1.0, -0.5], n_ac=2.5, n_c=3),
        ValidationError, r"n_ac must be a non-negative integer; got 2\.5", id="non-integer n_ac",
    ),
    pytest.param(
        lambda: two_sided_impulse_response([1.0], [0.0, 0.0], n_ac=1, n_c=1),
        ValidationError, r"den must have at least one nonzero coefficient", id="zero den",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0], [1.0, 1.0], 0.0),
        ValidationError, r"dt must be a positive finite number; got 0\.0", id="dt zero",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0], [1.0, 1.0], -0.05),
        ValidationError, r"dt must be a positive finite number; got -0\.05", id="dt negative",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0], [1.0, 1.0], float("inf")),
        ValidationError, r"dt must be a positive finite number", id="dt infinite",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0, 0.0, 0.0], [1.0, 1.0], 0.1),
        ValidationError, r"num must not have a higher degree than den.*proper", id="improper",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0, np.nan], [1.0, 1.0], 0.1),
        ValidationError, r"num must be finite", id="nan num",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0], [[1.0, 1.0]], 0.1),
        ValidationError, r"den must be 1-D", id="2-D den",
    ),
    pytest.param(
        lambda: c2d_zoh([1.0], [0.0, 0.0], 0.1),
        ValidationError, r"den must have at least one nonzero coefficient", id="zero den c2d",
    ),
    pytest.param(
        lambda: frequency_response([1.0], [1.0, -1.0], [0.0]),
        ValidationError, r"w must not hit a root of den", id="w at a pole",
    ),
    pytest.param(
        lambda: frequency_response([1.0], [1.0, -0.5], [np.nan]),
        ValidationError, r"w must be finite", id="nan w",
    ),
    pytest.param(
        lambda: impulse_response_dtft([1.0, 2.0], [0], [0.0]),
        ValidationError, r"lags must be 1-D with the same length as h", id="lags length",
    ),
    pytest.param(
        lambda: impulse_response_dtft([1.0], [0.5], [0.0]),
        ValidationError, r"lags must be integers", id="fractional lags",
    ),
]


@pytest.mark.parametrize(("call", "exc", "pattern"), BAD_INPUTS)
def test_bad_inputs(call, exc, pattern):
    with pytest.raises(exc, match=pattern):
        call()


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        two_sided_impulse_response([1.0], [1.0, -0.5], 3, 3)  # type: ignore[misc]


# ---------------------------------------------------------------------------
# as_transfer_function: the one check of (num, den)
# ---------------------------------------------------------------------------


TF_BAD = [
    pytest.param(dict(num="1 2", den=[1.0]), TypeError, "num must be a 1-D array of real numbers; got str", id="text num"),
    pytest.param(dict(num=[1.0], den=b"12"), TypeError, "den must be a 1-D array of real numbers; got bytes", id="bytes den"),
    pytest.param(dict(num=[1.0, None], den=[1.0]), TypeError, "num must contain real numbers; got dtype object",
                 id="object num"),
    pytest.param(dict(num=[True, False], den=[1.0]), TypeError, "num must contain real numbers; got dtype bool",
                 id="bool num"),
    pytest.param(dict(num=[1.0], den=[1.0, 0.5j]), ValidationError, "den must be real-valued; got complex dtype complex128",
                 id="complex den"),
    pytest.param(dict(num=[[1.0, 2.0]], den=[1.0]), ValidationError, "num must be 1-D; got an array of shape (1, 2)",
                 id="2-D num"),
    pytest.param(dict(num=[1.0, np.inf], den=[1.0]), ValidationError, "num must be finite; got inf at index 1",
                 id="inf num"),
    pytest.param(dict(num=[1.0], den=[0.0, 0.0, 0.0]), ValidationError,
                 "den must have at least one nonzero coefficient; got all zeros (length 3)", id="zero den"),
    pytest.param(dict(num=[0.0, 0.0], den=[1.0], zero_num=False), ValidationError,
                 "num must have at least one nonzero coefficient; got all zeros (length 2)", id="zero num refused"),
    pytest.param(dict(num=[1.0, 0.0, 0.0], den=[1.0, 0.5], proper=True), ValidationError,
                 "must be proper (deg num <= deg den) to be simulated causally; got deg num = 2 > deg den = 1",
                 id="improper"),
    pytest.param(dict(num=[1.0, np.nan], den=[1.0], name="plant"), ValidationError,
                 "plant num must be finite; got nan at index 1", id="named part"),
    pytest.param(dict(num=[1.0, 0.0], den=[1.0], name="plant", proper=True), ValidationError,
                 "plant must be proper (deg num <= deg den)", id="named improper"),
]


@pytest.mark.parametrize(("kwargs", "exc", "message"), TF_BAD)
def test_as_transfer_function_refuses_bad_parts(kwargs, exc, message):
    with pytest.raises(exc, match="^" + re.escape(message)):
        as_transfer_function(**kwargs)


@pytest.mark.parametrize(("num", "den", "want_num", "want_den"), [
    ([0.0, 0.0, 1.0, 2.0], [0.0, 1.0, 0.5], [1.0, 2.0], [1.0, 0.5]),  # exact leading zeros trimmed
    ([1.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0], [2.0, 0.0, 0.0]),        # trailing zeros are powers of z: kept
    ([1e-300, 1.0], [1.0], [1e-300, 1.0], [1.0]),                      # only exact zeros are trimmed
    (2, 4.0, [2.0], [4.0]),                                            # a scalar is one coefficient
    ([1, 2], (3, 4), [1.0, 2.0], [3.0, 4.0]),                          # integers become floats
], ids=["leading zeros", "trailing zeros", "tiny kept", "scalars", "integers"])
def test_as_transfer_function_trims_leading_zeros_only(num, den, want_num, want_den):
    n, d = as_transfer_function(num, den)
    assert n.dtype == d.dtype == np.float64 and n.ndim == d.ndim == 1
    np.testing.assert_array_equal(n, want_num)
    np.testing.assert_array_equal(d, want_den)


def test_as_transfer_function_zero_numerator_and_properness():
    n, d = as_transfer_function([0.0, 0.0, 0.0], [1.0, -0.5])
    np.testing.assert_array_equal(n, [0.0])
    np.testing.assert_array_equal(d, [1.0, -0.5])
    # proper: equal degrees are accepted, and a zero numerator is proper
    for num in ([1.0, 2.0], [0.0, 0.0, 0.0]):
        as_transfer_function(num, [1.0, -0.5], proper=True)
    n, _ = as_transfer_function([0.0, 1.0, 2.0, 3.0], [1.0, 0.1, 0.2], proper=True)  # deg 2 after trimming
    np.testing.assert_array_equal(n, [1.0, 2.0, 3.0])


# ---------------------------------------------------------------------------
# fir_frequency_response
# ---------------------------------------------------------------------------


def _direct_dtft(coef, lags, w):
    return np.array([sum(c * np.exp(-1j * wi * k) for c, k in zip(coef, lags)) for wi in np.ravel(w)])


@pytest.mark.parametrize("lags", [np.arange(-3, 6), np.arange(0, 4), np.arange(-5, 1)], ids=["two-sided", "causal",
                                                                                             "anti-causal"])
def test_fir_frequency_response_is_the_direct_sum(lags):
    rng = np.random.default_rng(len(lags))
    coef = rng.standard_normal(lags.size)
    w = np.linspace(-np.pi, np.pi, 33)
    np.testing.assert_allclose(fir_frequency_response(coef, lags, w), _direct_dtft(coef, lags, w),
                               rtol=1e-13, atol=1e-13)
    # any shape of w, the response has its shape
    grid = w[:32].reshape(4, 8)
    got = fir_frequency_response(coef, lags, grid)
    assert got.shape == (4, 8)
    np.testing.assert_allclose(got.ravel(), _direct_dtft(coef, lags, grid), rtol=1e-13, atol=1e-13)


def test_fir_frequency_response_in_hz_with_fs():
    rng = np.random.default_rng(3)
    lags = np.arange(-2, 4)
    coef = rng.standard_normal(lags.size)
    fs = 50.0
    f = np.linspace(0.0, fs / 2, 11)
    np.testing.assert_allclose(fir_frequency_response(coef, lags, f, fs=fs),
                               _direct_dtft(coef, lags, 2 * np.pi * f / fs), rtol=1e-13, atol=1e-13)
    # at the Nyquist frequency e^{-i pi k} = (-1)^k; at 0 the sum of the taps
    assert fir_frequency_response(coef, lags, [fs / 2], fs=fs)[0] == pytest.approx(np.sum(coef * (-1.0) ** lags))
    assert fir_frequency_response(coef, lags, [0.0], fs=fs)[0] == pytest.approx(coef.sum())


@pytest.mark.parametrize(("kwargs", "exc", "message"), [
    (dict(w=[0.1, np.nan]), ValidationError, "w must be finite; got nan"),
    (dict(w="fast"), TypeError, "w must be an array of real numbers; got str"),
    (dict(w=[0.1], fs=0.0), ValidationError, "fs must be a positive finite number; got 0.0"),
    (dict(w=[0.1], fs=-50.0), ValidationError, "fs must be a positive finite number; got -50.0"),
])
def test_fir_frequency_response_refuses_bad_frequencies(kwargs, exc, message):
    with pytest.raises(exc, match=re.escape(message)):
        fir_frequency_response([1.0, 0.5], [0, 1], **kwargs)
