"""Exact stable inversion and ZPETC (ffid.inversion)."""

import numpy as np
import pytest
import scipy.signal

from ffid.cases.printer import printer_loop
from ffid.feedforward import apply_fir
from ffid.feedforward.inversion import relative_degree, stable_inverse, zpetc
from ffid.systems import frequency_response


def _moderate_T():
    """Order 5, relative degree 1, zeros 1.6 and -1.4 (outside), 0.6 +- 0.3i (inside); DC gain 1."""
    zeros = [1.6, -1.4, 0.6 + 0.3j, 0.6 - 0.3j]
    poles = [0.5, 0.8 + 0.2j, 0.8 - 0.2j, 0.3, -0.2]
    num = np.real(np.poly(zeros))
    den = np.real(np.poly(poles))
    num = num * np.polyval(den, 1.0) / np.polyval(num, 1.0)
    return num, den


def _apply_T(num, den, x):
    b = np.concatenate([np.zeros(den.size - num.size), num])
    return scipy.signal.lfilter(b, den, x)


# ------------------------------------------------------------ stable inverse


def test_closed_form_anticausal_and_causal():
    # T = 1 - 2 z^-1 = (z - 2)/z: T^-1 = z/(z - 2) = -sum_{n>=1} 2^-n z^n (anti-causal)
    inv = stable_inverse([1.0, -2.0], [1.0, 0.0], n_ac=6, n_c=2)
    expected = np.concatenate([-(0.5 ** np.arange(6, 0, -1)), [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(inv.coef, expected, atol=1e-15)
    np.testing.assert_array_equal(inv.lags, np.arange(-6, 3))
    # T = 1 - 0.5 z^-1: T^-1 = sum_k 0.5^k z^-k (causal)
    inv = stable_inverse([1.0, -0.5], [1.0, 0.0], n_ac=2, n_c=5)
    np.testing.assert_allclose(inv.coef, np.concatenate([[0, 0], 0.5 ** np.arange(6)]), atol=1e-15)


def test_T_applied_to_its_stable_inverse_is_a_unit_impulse_to_1e_9():
    num, den = _moderate_T()
    inv = stable_inverse(num, den)                # window from tol = 1e-20
    assert inv.omitted_energy <= 1e-20
    out = _apply_T(num, den, np.concatenate([inv.coef, np.zeros(200)]))
    delta = np.zeros(out.size)
    delta[inv.n_ac] = 1.0
    assert np.max(np.abs(out - delta)) < 1e-9
    assert inv.anticausal_poles.size == 2 and inv.causal_poles.size == 2


def test_printer_inverse_is_a_unit_impulse_relative_to_its_taps():
    # The printer's T^-1 has taps of order 1e5 (two sampling zeros far outside the unit
    # circle); the partial fractions reproduce it to ~1e-12 relative, so the check is relative.
    num, den = printer_loop().T
    inv = stable_inverse(num, den, tol=1e-40)
    out = _apply_T(num, den, inv.coef)
    delta = np.zeros(out.size)
    delta[inv.n_ac] = 1.0
    assert np.max(np.abs(out - delta)) < 1e-9 * np.max(np.abs(inv.coef))
    assert inv.relative_degree == 2 and inv.anticausal_poles.size == 3


def test_window_from_tolerance_is_the_smallest():
    num, den = _moderate_T()
    tol = 1e-12
    inv = stable_inverse(num, den, tol=tol)
    long = stable_inverse(num, den, n_ac=400, n_c=400)
    e = long.coef**2
    total = e.sum()
    c = 400
    anti_tail = lambda n: e[: c - n].sum() / total
    caus_tail = lambda n: e[c + n + 1:].sum() / total
    assert anti_tail(inv.n_ac) <= tol / 2 < anti_tail(inv.n_ac - 1)
    assert caus_tail(inv.n_c) <= tol / 2 < caus_tail(inv.n_c - 1)
    assert inv.omitted_energy == pytest.approx(anti_tail(inv.n_ac) + caus_tail(inv.n_c), rel=1e-6)
    # the given window gives the same taps as the long one
    np.testing.assert_allclose(inv.coef, long.coef[c - inv.n_ac: c + inv.n_c + 1], atol=1e-14)


def test_dtft_of_inverse_is_one_over_T():
    num, den = _moderate_T()
    inv = stable_inverse(num, den, tol=1e-30)
    w = np.linspace(0.0, np.pi, 513)
    np.testing.assert_allclose(inv.frequency_response(w) * frequency_response(num, den, w), 1.0,
                               atol=1e-9)


def test_relative_degree_gives_preview_taps():
    # T = z^-2 (1 - 0.5 z^-1)^-1 ... T = 1/(z^2 - 0.5 z): T^-1 = z^2 - 0.5 z, taps at lags -2, -1
    inv = stable_inverse([1.0], [1.0, -0.5, 0.0], n_ac=4, n_c=2)
    np.testing.assert_allclose(inv.coef, [0, 0, 1.0, -0.5, 0, 0, 0], atol=1e-14)
    assert relative_degree([1.0], [1.0, -0.5, 0.0]) == 2 == inv.relative_degree
    # chosen windows never cut the preview
    assert stable_inverse([1.0], [1.0, -0.5, 0.0]).n_ac >= 2


@pytest.mark.parametrize(
    "num, den, kwargs, pattern",
    [
        ([1.0, -1.0], [1.0, 0.5], {}, "no roots on the unit circle"),
        ([0.0, 0.0], [1.0], {}, "num must have at least one nonzero coefficient"),
        ([1.0, 0.5], [1.0], {"n_ac": 3}, "n_ac and n_c must be given together"),
        ([1.0, 0.5], [1.0], {"tol": 0.0}, "tol must be a positive finite number"),
        ([1.0, 0.5], [1.0], {"n_ac": -1, "n_c": 0}, "n_ac must be a non-negative integer"),
        ([1.0, -0.9999999], [1.0], {}, "does not decay"),
    ],
)
def test_bad_input(num, den, kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        stable_inverse(num, den, **kwargs)


# ------------------------------------------------------------------- ZPETC


def test_zpetc_closed_form():
    # T = 2 z^-2 - z^-1 = (2 - z)/z^2 (zero at 2, unit DC gain): F = 2 z^2 - z and
    # T F = 5 - 2 (z + 1/z), i.e. 5 - 4 cos(w) on the unit circle.
    zp = zpetc([-1.0, 2.0], [1.0, 0.0, 0.0], n_ac=4, n_c=3)
    np.testing.assert_allclose(zp.coef, [0, 0, 2.0, -1.0, 0, 0, 0, 0], atol=1e-14)
    assert zp.preview == 2
    w = np.linspace(0, np.pi, 64)
    tf = frequency_response([-1.0, 2.0], [1.0, 0.0, 0.0], w) * zp.frequency_response(w)
    np.testing.assert_allclose(tf, 5 - 4 * np.cos(w), atol=1e-13)


def test_zpetc_has_zero_phase_and_unit_dc_gain():
    num, den = _moderate_T()
    zp = zpetc(num, den, tol=1e-30)
    w = np.linspace(0.0, np.pi, 1001)
    t = frequency_response(num, den, w)
    rational = t * frequency_response(zp.num, zp.den, w)
    fir = t * zp.frequency_response(w)
    for tf in (rational, fir):
        assert np.max(np.abs(np.angle(tf))) < 1e-9
        assert np.all(tf.real > 0)
        assert abs(tf[0] - 1.0) < 1e-9
    # T F = |Bu(e^{iw})|^2 / Bu(1)^2 with Bu = (z - 1.6)(z + 1.4)
    bu = (np.exp(1j * w) - 1.6) * (np.exp(1j * w) + 1.4)
    np.testing.assert_allclose(rational.real, np.abs(bu) ** 2 / ((1 - 1.6) * (1 + 1.4)) ** 2, rtol=1e-9)
    assert zp.preview == 1 + 2
    np.testing.assert_allclose(np.sort(zp.unacceptable_zeros.real), [-1.4, 1.6])


def test_zpetc_of_minimum_phase_model_is_the_exact_inverse():
    num = np.real(np.poly([0.5, -0.3]))
    den = np.real(np.poly([0.9, 0.2, 0.1]))
    zp = zpetc(num, den, n_ac=5, n_c=60)
    inv = stable_inverse(num, den, n_ac=5, n_c=60)
    np.testing.assert_allclose(zp.coef, inv.coef, atol=1e-12)
    assert zp.unacceptable_zeros.size == 0


def test_zpetc_radius_treats_close_zeros_as_unacceptable():
    num, den = _moderate_T()
    zp = zpetc(num, den, radius=0.5, n_ac=30, n_c=60)
    assert zp.unacceptable_zeros.size == 4
    w = np.linspace(0.0, np.pi, 101)
    tf = frequency_response(num, den, w) * frequency_response(zp.num, zp.den, w)
    assert np.max(np.abs(np.angle(tf))) < 1e-9


def test_zpetc_on_the_printer():
    num, den = printer_loop().T
    zp = zpetc(num, den, n_ac=500, n_c=500)
    assert zp.preview == 2 + 3
    w = np.linspace(0.0, np.pi, 1001)
    tf = frequency_response(num, den, w) * frequency_response(zp.num, zp.den, w)
    # coefficient-form polynomials with roots near z = 1 lose ~1e-8 at low frequencies
    assert np.max(np.abs(np.angle(tf))) < 1e-6
    assert abs(tf[0] - 1.0) < 1e-6
    # applied as feedforward: same length of preview as the exact inverse's window
    ff = apply_fir(zp, np.ones(10))
    assert ff.t[0] == -500
