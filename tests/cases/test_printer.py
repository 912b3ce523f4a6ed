"""The printer-like benchmark system standing in for the paper's printer (paper note 10)."""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from ffid.cases.printer import (
    PrinterParameters,
    printer_controller,
    printer_loop,
    printer_markdown,
    printer_mechanics,
    printer_modes,
    printer_plant,
)
from ffid.systems import frequency_response

DOCS = Path(__file__).resolve().parents[2] / "docs" / "printer.md"


@pytest.fixture(scope="module")
def loop():
    return printer_loop()


def test_T_is_tenth_order_with_unit_dc_gain(loop):
    assert loop.order == 10
    assert loop.relative_degree == 2
    assert abs(np.polyval(loop.T[0], 1.0) / np.polyval(loop.T[1], 1.0) - 1.0) < 1e-9


def test_exactly_three_zeros_outside_the_unit_circle(loop):
    zeros = loop.zeros
    assert zeros.size == 8
    assert int(np.sum(np.abs(zeros) > 1)) == 3
    # none close to the circle: the inverse decays on both sides
    assert np.min(np.abs(np.abs(zeros) - 1)) > 0.01


def test_closed_loop_is_stable(loop):
    assert np.max(np.abs(loop.poles)) < 1
    # and the loop is reasonably damped: sensitivity peak below 6 dB
    w = np.linspace(1e-4, np.pi, 20000)
    s = 1 - loop.T_response(w)
    assert np.max(np.abs(s)) < 2.0


def test_impulse_response_starts_in_the_negative_direction(loop):
    h = scipy.signal.dimpulse((loop.T[0], loop.T[1], 1e-3), n=400)[1][0].ravel()
    significant = np.flatnonzero(np.abs(h) > 1e-6 * np.max(np.abs(h)))
    assert h[significant[0]] < 0
    # and it stays negative for a while before the motion reverses (non-minimum phase)
    first_positive = np.flatnonzero(h > 1e-6 * np.max(np.abs(h)))[0]
    assert first_positive - significant[0] >= 5 and np.min(h[:first_positive]) < -1e-3 * np.max(h)


def test_modes_lightly_damped_between_20_and_300_hz_with_alternating_signs():
    modes = printer_modes()
    flex = modes[1:]
    assert len(flex) == 3
    assert all(20 <= m["frequency_hz"] <= 300 for m in flex)
    assert all(0.005 < m["damping_ratio"] < 0.05 for m in flex)
    signs = np.sign([m["modal_coefficient"] for m in modes])
    np.testing.assert_array_equal(signs, [1, -1, 1, -1])
    # rigid body 1/M (in mm/N/s^2)
    assert modes[0]["modal_coefficient"] == pytest.approx(1e3 / PrinterParameters().total_mass)


def test_continuous_plant_has_one_right_half_plane_zero():
    m, d, k, b, c = printer_mechanics()
    n = 4
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, d)]])
    bb = np.concatenate([np.zeros(n), np.linalg.solve(m, b)])[:, None]
    cc = np.concatenate([c, np.zeros(n)])[None, :]
    # transmission zeros: finite generalised eigenvalues of the Rosenbrock pencil
    pencil = np.block([[a, bb], [cc, np.zeros((1, 1))]])
    e = np.zeros_like(pencil)
    e[: 2 * n, : 2 * n] = np.eye(2 * n)
    z = scipy.linalg.eigvals(pencil, e)
    z = z[np.isfinite(z)]
    assert int(np.sum(z.real > 0)) == 1


def test_modal_zoh_equals_zoh_of_the_full_state_space():
    m, d, k, b, c = printer_mechanics()
    n = 4
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, d)]])
    bb = np.concatenate([np.zeros(n), np.linalg.solve(m, b)])[:, None]
    cc = np.concatenate([c, np.zeros(n)])[None, :]
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((a, bb, cc, np.zeros((1, 1))), 1e-3, method="zoh")
    w = np.linspace(0.01, np.pi - 0.01, 300)
    z = np.exp(1j * w)
    direct = np.array([(cd @ np.linalg.solve(zi * np.eye(2 * n) - ad, bd))[0, 0] for zi in z])
    num, den = printer_plant()
    np.testing.assert_allclose(frequency_response(num, den, w), direct, rtol=1e-7)
    # exact double integrator
    assert np.polyval(den, 1.0) == pytest.approx(0.0, abs=1e-14)
    assert np.sum(np.abs(np.roots(den) - 1) < 1e-6) == 2


def test_controller_crossover_and_strict_properness():
    num, den = printer_controller()
    assert num.size < den.size                    # strictly proper: no zero at z = -1
    assert np.all(np.abs(np.roots(num)) < 1)
    p = PrinterParameters()
    # rigid-body loop crosses 0 dB at the design crossover
    wc = 2 * np.pi * p.crossover_hz * p.dt
    pn, pd = printer_plant()
    loop_gain = frequency_response(pn, pd, [wc]) * frequency_response(num, den, [wc])
    assert abs(loop_gain[0]) == pytest.approx(1.0, rel=0.15)


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="k_yaw must be a positive finite number; got -1.0"):
        PrinterParameters(k_yaw=-1.0)


def test_docs_table_is_the_computed_one():
    text = DOCS.read_text(encoding="utf-8")
    assert printer_markdown() in text
