"""MIMO closed loops: against the SISO loop on a diagonal system, and the algebra of T, S, PS."""

from __future__ import annotations

import numpy as np
import pytest

from ffid.feedforward import (
    MIMOTrackingResult,
    UnstableLoopError,
    apply_fir,
    closed_loop,
    mimo_closed_loop,
    mimo_stable_inverse,
    simulate,
    stable_inverse,
)
from ffid.regression.window import NonCausalFIR
from ffid.systems import MIMOSystem
from ffid.util.validation import ValidationError

P1 = ([0.02, 0.018], [1.0, -1.9, 0.905])
P2 = ([0.01, 0.009], [1.0, -1.8, 0.81])
C1 = ([5.0, -4.5], [1.0, -0.2])
C2 = ([8.0, -7.0], [1.0, -0.1])


def _reference(n: int = 120) -> np.ndarray:
    t = np.arange(n)
    r = np.zeros((n, 2))
    r[:, 0] = np.clip((t - 10) / 40, 0, 1) ** 2 * (3 - 2 * np.clip((t - 10) / 40, 0, 1))
    r[:, 1] = np.sin(np.pi * np.clip((t - 30) / 60, 0, 1)) ** 2
    return r


def test_diagonal_loop_equals_the_siso_loops() -> None:
    loop = mimo_closed_loop(MIMOSystem.diagonal([P1, P2]), [C1, C2])
    siso = [closed_loop(P1, C1), closed_loop(P2, C2)]
    r = _reference()
    inv = mimo_stable_inverse(loop.T, n_ac=30, n_c=80)
    res = simulate(loop, r, feedforward=inv, settle=7)
    assert isinstance(res, MIMOTrackingResult) and res.e.shape == (r.shape[0] + 30 + 80 + 7, 2)
    for i in range(2):
        ref = simulate(siso[i], r[:, i], feedforward=stable_inverse(*siso[i].T, n_ac=30, n_c=80), settle=7)
        np.testing.assert_array_equal(res.t, ref.t)
        np.testing.assert_allclose(res.e[:, i], ref.e, rtol=0, atol=1e-11)
        np.testing.assert_allclose(res.y[:, i], ref.y, rtol=0, atol=1e-11)
        assert res.measures()[i] == pytest.approx(ref.measures(), rel=1e-8)
    # without feedforward, likewise
    plain = simulate(loop, r)
    np.testing.assert_allclose(plain.e[:, 1], simulate(siso[1], r[:, 1]).e, atol=1e-12)


def test_closed_loop_transfer_matrices_satisfy_their_definitions() -> None:
    # a full (coupled) plant and a diagonal controller
    plant = MIMOSystem.from_transfer_functions([[P1, ([0.004], [1.0, -0.7])], [([0.003], [1.0, -0.6]), P2]])
    loop = mimo_closed_loop(plant, [C1, C2])
    w = np.linspace(0.01, np.pi, 17)
    p = plant.frequency_response(w)
    c = loop.controller.frequency_response(w)
    eye = np.eye(2)
    s = np.linalg.inv(eye + p @ c)
    np.testing.assert_allclose(loop.S.frequency_response(w), s, atol=1e-10)
    np.testing.assert_allclose(loop.T.frequency_response(w), s @ p @ c, atol=1e-10)
    np.testing.assert_allclose(loop.PS.frequency_response(w), s @ p, atol=1e-10)


def test_plant_input_feedforward_with_the_plant_inverse_tracks_exactly() -> None:
    plant = MIMOSystem.from_transfer_functions([[P1, ([0.004], [1.0, -0.7])], [([0.003], [1.0, -0.6]), P2]])
    loop = mimo_closed_loop(plant, [C1, C2])
    r = _reference()
    # the coupling gives the plant a transmission zero at -1.59 (outside): preview of 80 samples
    inv = mimo_stable_inverse(plant, n_ac=80, n_c=500)
    assert inv.anticausal_poles.size == 1 and -1.6 < inv.anticausal_poles[0].real < -1.55
    # y = T r + PS P^-1 r = (T + S) r = r
    res = simulate(loop, r, feedforward=inv, at="input", settle=5)
    assert res.at == "input"
    assert np.max(np.abs(res.e)) < 1e-9
    # serial feedforward with T^-1 likewise
    ser = simulate(loop, r, feedforward=mimo_stable_inverse(loop.T, n_ac=80, n_c=500), settle=5)
    assert np.max(np.abs(ser.e)) < 1e-9
    # and a precomputed feedforward signal gives the same run
    ff = apply_fir(mimo_stable_inverse(loop.T, n_ac=80, n_c=500), r)
    np.testing.assert_array_equal(simulate(loop, r, feedforward=ff, settle=5).e, ser.e)


def test_output_noise_enters_through_s() -> None:
    loop = mimo_closed_loop(MIMOSystem.diagonal([P1, P2]), [C1, C2])
    r = _reference(60)
    res = simulate(loop, r, noise_variance=0.01, rng=3)
    clean = simulate(loop, r)
    np.testing.assert_allclose(res.y - clean.y, loop.S.simulate(res.v), atol=1e-12)
    axis = res.axis(0)
    np.testing.assert_array_equal(axis.e, res.e[:, 0])


def test_unstable_loop_and_bad_input() -> None:
    with pytest.raises(UnstableLoopError, match="must be stable"):
        mimo_closed_loop(MIMOSystem.diagonal([P1, P2]), [([-50.0], [1.0]), C2])
    loop = mimo_closed_loop(MIMOSystem.diagonal([P1, P2]), [C1, C2])
    with pytest.raises(ValidationError, match=r"r must have shape \(N, 2\)"):
        simulate(loop, np.zeros(10))
    with pytest.raises(ValidationError, match="at must be one of|at must be"):
        simulate(loop, np.zeros((10, 2)), at="output")
    with pytest.raises(ValidationError, match="with 2 outputs"):
        simulate(loop, np.zeros((10, 2)), feedforward=NonCausalFIR(lags=np.arange(-1, 2), coef=np.ones((1, 2, 3))))
    with pytest.raises(ValidationError, match="controller must be 2 x 2"):
        mimo_closed_loop(MIMOSystem.diagonal([P1, P2]), MIMOSystem.diagonal([C1]))
    with pytest.raises(ValidationError, match="at must be 'reference' for a SISO loop"):
        simulate(closed_loop(P1, C1), np.zeros(10), at="input")
    with pytest.raises(ValidationError, match="axis index"):
        simulate(loop, np.zeros((10, 2))).axis(2)
