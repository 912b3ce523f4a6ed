"""Exact stable inversion of square MIMO systems (state space and frequency response)."""

from __future__ import annotations

import numpy as np
import pytest

from ffid.feedforward import apply_fir, inverse_fir_from_frf, mimo_stable_inverse, stable_inverse
from ffid.systems import MIMOSystem, mimo_system
from ffid.util.validation import ValidationError

#: det G has the zero 1.3 (outside): every entry of G^-1 has that anti-causal pole
COUPLED = [[([1.0], [1, -0.5]), ([0.5], [1, -0.9])], [([1.0], [1, -0.5]), ([1.0], [1, -0.5])]]
#: relative degrees 1 and 2, a zero outside (1.5) and one inside (-0.3)
T1 = ([0.5, -0.75], [1.0, -1.2, 0.5])
T2 = ([0.3, 0.09], [1.0, -0.6, 0.1, 0.0])


def test_diagonal_system_gives_the_siso_inverses() -> None:
    sys = MIMOSystem.diagonal([T1, T2])
    inv = mimo_stable_inverse(sys, n_ac=40, n_c=40)
    assert inv.coef.shape == (2, 2, 81)
    assert inv.preview == (1, 2)
    np.testing.assert_allclose(inv.coef[0, 0], stable_inverse(*T1, n_ac=40, n_c=40).coef, rtol=0, atol=1e-12)
    np.testing.assert_allclose(inv.coef[1, 1], stable_inverse(*T2, n_ac=40, n_c=40).coef, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(inv.coef[0, 1], 0.0)
    np.testing.assert_allclose(np.sort(inv.anticausal_poles.real), [1.5], rtol=1e-10)


def test_coupled_inverse_times_system_is_identity() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED)
    inv = mimo_stable_inverse(g, n_ac=120, n_c=120)
    np.testing.assert_allclose(inv.anticausal_poles, [1.3], rtol=1e-10)
    w = np.linspace(0.0, np.pi, 33)
    product = inv.frequency_response(w) @ g.frequency_response(w)
    np.testing.assert_allclose(product, np.broadcast_to(np.eye(2), product.shape), atol=1e-10)
    # the shared anti-causal pole: every entry decays as 1.3^-n into preview
    for i in range(2):
        for j in range(2):
            far = inv.coef[i, j, :40]
            ratios = far[1:] / far[:-1]
            np.testing.assert_allclose(ratios, 1.3, rtol=1e-6)
    # in the time domain: P^-1 applied to y = P u gives u back wherever the preview of
    # 120 samples stays inside the record of y
    rng = np.random.default_rng(5)
    u = np.zeros((300, 2))
    u[100:150] = rng.standard_normal((50, 2))
    y = g.simulate(u)
    back = apply_fir(inv, y, clip=True).values
    np.testing.assert_allclose(back[:180], u[:180], atol=1e-9)


def test_frf_route_agrees_with_state_space() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED)
    ss = mimo_stable_inverse(g, n_ac=60, n_c=60)
    frf = mimo_stable_inverse(g, n_ac=60, n_c=60, method="frf")
    np.testing.assert_allclose(frf.coef, ss.coef, atol=1e-12)
    assert frf.method == "frf" and ss.method == "state-space"
    assert 0.0 <= ss.omitted_energy < 1e-12


def test_inverse_fir_from_frf_closed_form() -> None:
    # G = 1 - 2 z^-1 (scalar): G^-1 = -sum_{n>=1} 2^-n z^n (anti-causal)
    size = 256
    w = 2 * np.pi * np.arange(size) / size
    frf = (1 - 2 * np.exp(-1j * w))[:, None, None]
    h = inverse_fir_from_frf(frf, n_ac=5, n_c=2)
    np.testing.assert_allclose(h[0, 0], [-(2.0**-k) for k in range(5, 0, -1)] + [0.0, 0.0, 0.0], atol=1e-14)


def test_singular_decoupling_matrix_is_refused_by_state_space_route() -> None:
    # both outputs see only the sum of the inputs first: E = [[1, 1], [1, 1]]
    a = np.diag([0.5, 0.2])
    b = np.array([[1.0, 1.0], [1.0, -1.0]])
    c = np.array([[1.0, 0.0], [1.0, 0.0]])
    sys = mimo_system(a, b, c, np.zeros((2, 2)))
    with pytest.raises(ValidationError, match="singular decoupling matrix"):
        mimo_stable_inverse(sys, n_ac=5, n_c=5)


def test_zero_on_the_unit_circle_is_refused() -> None:
    sys = MIMOSystem.diagonal([([1.0, 1.0], [1.0, -0.5]), ([1.0], [1.0, -0.5])])
    with pytest.raises(ValidationError, match="no roots on the unit circle"):
        mimo_stable_inverse(sys, n_ac=5, n_c=5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_ac": -1, "n_c": 3}, "n_ac must be"),
        ({"n_ac": 3, "n_c": 3, "method": "svd"}, "method must be"),
        ({"n_ac": 3, "n_c": 3, "method": "frf", "n_fft": 4}, "n_fft must be at least"),
    ],
)
def test_bad_arguments(kwargs, match) -> None:
    with pytest.raises(ValidationError, match=match):
        mimo_stable_inverse(MIMOSystem.from_transfer_functions(COUPLED), **kwargs)


def test_non_square_and_bad_frf() -> None:
    rect = mimo_system(np.zeros((1, 1)), np.ones((1, 2)), np.ones((1, 1)))
    with pytest.raises(ValidationError, match="must be square"):
        mimo_stable_inverse(rect, n_ac=2, n_c=2)
    with pytest.raises(ValidationError, match=r"frf must have shape \(L, m, m\)"):
        inverse_fir_from_frf(np.ones((8, 2, 3)), n_ac=1, n_c=1)
    with pytest.raises(ValidationError, match="invertible at every frequency"):
        inverse_fir_from_frf(np.zeros((8, 1, 1)), n_ac=1, n_c=1)
    with pytest.raises(ValidationError, match="at most the number of frequencies"):
        inverse_fir_from_frf(np.ones((8, 1, 1)), n_ac=4, n_c=4)


def test_frf_route_inverts_where_the_decoupling_matrix_is_singular() -> None:
    # both rows start with the Markov row [1, 1], yet det P = (z - 0.5)^-3: P^-1 is the polynomial
    # [[(z-.5)^2 + (z-.5), -(z-.5)^2], [-(z-.5)^2, (z-.5)^2]] (taps down to lag -2)
    g = ([1.0], [1.0, -0.5])
    g2 = ([1.0, 0.5], [1.0, -1.0, 0.25])    # 1/(z-.5) + 1/(z-.5)^2 = (z + 0.5)/(z-.5)^2
    sys = MIMOSystem.from_transfer_functions([[g, g], [g, g2]])
    with pytest.raises(ValidationError, match="singular decoupling matrix"):
        mimo_stable_inverse(sys, n_ac=4, n_c=4)
    inv = mimo_stable_inverse(sys, n_ac=4, n_c=4, method="frf")
    # (z - .5)^2 = z^2 - z + .25: lags -2, -1, 0; plus (z - .5) on entry [0, 0]
    lag = {k: i for i, k in enumerate(inv.lags)}
    np.testing.assert_allclose(inv.coef[1, 1, [lag[-2], lag[-1], lag[0]]], [1.0, -1.0, 0.25], atol=1e-12)
    np.testing.assert_allclose(inv.coef[0, 0, [lag[-2], lag[-1], lag[0]]], [1.0, 0.0, -0.25], atol=1e-12)
    np.testing.assert_allclose(inv.coef[0, 1, [lag[-2], lag[-1], lag[0]]], [-1.0, 1.0, -0.25], atol=1e-12)
    assert inv.omitted_energy < 1e-20
