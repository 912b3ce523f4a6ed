"""MIMO state-space systems: frequency and impulse responses, transmission zeros, simulation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from ffid.systems import MIMOSystem, as_mimo_system, frequency_response, minimal_realization, mimo_system
from ffid.util.validation import ValidationError

#: G = [[1/(z-.5), .5/(z-.9)], [1/(z-.5), 1/(z-.5)]]: det G = (0.5 z - 0.65) / ((z-.5)^2 (z-.9)), zero at 1.3
COUPLED = [[([1.0], [1, -0.5]), ([0.5], [1, -0.9])], [([1.0], [1, -0.5]), ([1.0], [1, -0.5])]]


def test_frequency_response_entries_are_the_transfer_functions() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED)
    w = np.linspace(0.0, np.pi, 9)
    resp = g.frequency_response(w)
    assert resp.shape == (9, 2, 2)
    for i in range(2):
        for j in range(2):
            np.testing.assert_allclose(resp[:, i, j], frequency_response(*COUPLED[i][j], w), rtol=1e-12)


def test_minimal_realization_drops_the_shared_pole_of_a_column() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED, minimal=False)
    assert g.order == 4
    small = minimal_realization(g)
    # column 0 is [1; 1]/(z - 0.5): one state; column 1 two distinct entries: two states
    assert small.order == 3
    w = np.linspace(0.1, 3.0, 7)
    np.testing.assert_allclose(small.frequency_response(w), g.frequency_response(w), rtol=1e-11)


def test_transmission_zero_closed_form() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED)
    zeros = g.transmission_zeros()
    np.testing.assert_allclose(zeros, [1.3], rtol=1e-10)
    # the determinant of G vanishes there (checked off the circle via the state-space resolvent)
    z = 1.3
    resolvent = g.C @ np.linalg.solve(z * np.eye(g.order) - g.A, g.B) + g.D
    assert abs(np.linalg.det(resolvent)) < 1e-10


def test_non_minimal_realization_shows_its_decoupling_zero() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED, minimal=False)
    # the repeated pole 0.5 of column 0 is uncontrollable in the stacking: an input decoupling zero
    np.testing.assert_allclose(np.sort(g.transmission_zeros().real), [0.5, 1.3], atol=1e-8)


def test_impulse_response_and_simulation_against_lfilter() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED)
    h = g.impulse_response(6)
    assert h.shape == (2, 2, 6)
    np.testing.assert_allclose(h[0, 1], [0.0, 0.5, 0.45, 0.405, 0.3645, 0.32805], rtol=1e-12)
    rng = np.random.default_rng(0)
    u = rng.standard_normal((80, 2))
    y = g.simulate(u)
    for i in range(2):
        expected = sum(scipy.signal.lfilter(np.r_[0.0, COUPLED[i][j][0]], COUPLED[i][j][1], u[:, j]) for j in range(2))
        np.testing.assert_allclose(y[:, i], expected, rtol=1e-11, atol=1e-12)


def test_diagonal_and_static_entries() -> None:
    g = MIMOSystem.diagonal([([1.0, -1.5], [1.0, -0.5, 0.06]), ([3.0], [1.0])])
    np.testing.assert_allclose(g.transmission_zeros(), [1.5], rtol=1e-10)
    np.testing.assert_allclose(g.D, [[0.0, 0.0], [0.0, 3.0]])


def test_scipy_state_space_round_trip() -> None:
    g = MIMOSystem.from_transfer_functions(COUPLED, dt=0.01)
    back = as_mimo_system(g.to_dlti())
    assert back.dt == 0.01
    np.testing.assert_allclose(back.A, g.A)
    with pytest.raises(ValidationError, match="discrete-time"):
        as_mimo_system(scipy.signal.StateSpace(-np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1))))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2))), "A must be a square matrix"),
        ((np.zeros((2, 2)), np.zeros((3, 1)), np.zeros((1, 2))), r"B must have shape \(2, m\)"),
        ((np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((1, 3))), r"C must have shape \(p, 2\)"),
        ((np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((2, 2))), r"D must have shape \(1, 1\)"),
    ],
)
def test_bad_state_space(args, match) -> None:
    with pytest.raises(ValidationError, match=match):
        mimo_system(*args)


def test_bad_transfer_function_matrix() -> None:
    with pytest.raises(ValidationError, match="every row of the same length"):
        MIMOSystem.from_transfer_functions([[([1.0], [1.0, 0.5])], []])
    with pytest.raises(ValidationError, match="proper"):
        MIMOSystem.from_transfer_functions([[([1.0, 0.0, 0.0], [1.0, 0.5])]])
    g = mimo_system(np.zeros((1, 1)), np.ones((1, 2)), np.ones((1, 1)))
    with pytest.raises(ValidationError, match="must be square"):
        g.transmission_zeros()
    with pytest.raises(ValidationError, match=r"u must have shape \(N, 2\)"):
        g.simulate(np.zeros(5))
