"""The two-axis stand-in: its transmission zero, its inverse, its loop and its experiment data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ffid.cases.twoaxis import (
    TwoAxisParameters,
    mimo_coefficient_fit,
    twoaxis_continuous_plant,
    twoaxis_experiment,
    twoaxis_inverse,
    twoaxis_loop,
    twoaxis_markdown,
    twoaxis_plant,
    twoaxis_tasks,
)
from ffid.feedforward import simulate
from ffid.regression import LagWindow, regressor
from ffid.systems import minimal_realization, mimo_system
from ffid.util.validation import ValidationError

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_transmission_zero_is_in_the_right_half_plane_and_in_no_entry() -> None:
    p = TwoAxisParameters()
    cont = mimo_system(*twoaxis_continuous_plant(p))
    zeros = cont.transmission_zeros()
    np.testing.assert_allclose(np.sort(zeros.real), [-350.0, 150.0], rtol=1e-8)
    assert p.transmission_zero_rad_s == pytest.approx(150.0)
    # no entry of P has a finite zero at all: a lag chain, or a gain times the drive
    for i in range(2):
        for j in range(2):
            entry = minimal_realization(mimo_system(cont.A, cont.B[:, [j]], cont.C[[i]], cont.D[[i]][:, [j]]))
            assert entry.transmission_zeros().size == 0
    # ZOH maps it to about exp(150 dt) (zeros, unlike poles, do not map exactly), outside the circle
    discrete = twoaxis_plant(p).transmission_zeros()
    assert np.any(np.isclose(discrete, np.exp(150.0 * p.dt), rtol=1e-4))
    assert np.sum(np.abs(discrete) > 1) == 1


def test_every_entry_of_the_inverse_shares_the_anticausal_pole() -> None:
    inv = twoaxis_inverse()
    outside = twoaxis_plant().transmission_zeros()
    z = float(outside[np.abs(outside) > 1][0].real)
    np.testing.assert_allclose(inv.anticausal_poles, [z], rtol=1e-9)
    assert inv.coef.shape == (2, 2, 201)
    for i in range(2):
        for j in range(2):
            preview = inv.coef[i, j, 20:80]             # lags -80..-21
            np.testing.assert_allclose(preview[1:] / preview[:-1], z, rtol=1e-6)
    # T^-1 T = I on the unit circle (on -100..100 up to the slow causal tail of the PD zero 0.909)
    loop = twoaxis_loop()
    w = np.linspace(0.0, np.pi, 25)
    for filt, tol in ((inv, 1e-5), (twoaxis_inverse(n_ac=300, n_c=300), 1e-10)):
        product = filt.frequency_response(w) @ loop.T.frequency_response(w)
        np.testing.assert_allclose(product, np.broadcast_to(np.eye(2), product.shape), atol=tol)


def test_exact_inverse_tracks_both_tasks() -> None:
    loop = twoaxis_loop()
    inv = twoaxis_inverse(n_ac=150, n_c=150)
    for r in twoaxis_tasks().values():
        assert r.shape[1] == 2 and np.all(r[0] == 0) and np.allclose(r[-1], 0.0)
        plain = simulate(loop, r)
        ff = simulate(loop, r, feedforward=inv)
        assert np.all(ff.norm2 < 1e-4 * plain.norm2)
        # pre-actuation: both axes' feedforward moves before the first move starts (0.2 s)
        before = (ff.t < 200)
        assert np.all(np.max(np.abs(ff.r_ff[before]), axis=0) > 1e-3) and np.all(r[:200] == 0)


def test_experiment_is_the_backward_regression_with_exact_truncation() -> None:
    ex = twoaxis_experiment(0)
    assert ex.y.shape == ex.r.shape == ex.r_measured.shape == (1000, 2)
    assert ex.theta.shape == (2, 2, 201) and (ex.n_ac, ex.n_c) == (100, 100)
    window = LagWindow(100, 100)
    phi = np.hstack([regressor(ex.y[:, j], window) for j in range(2)])
    # r = sum_j T^-1_ij y_j: exact on the window up to the truncated tails of T^-1
    np.testing.assert_allclose(phi @ ex.theta.reshape(2, -1).T, ex.r, atol=1e-4)
    # the noise is on the measured reference only, at the documented variance
    assert np.var(ex.r_measured - ex.r) == pytest.approx(ex.noise_variance, rel=0.1)
    # the same seed gives the same data; another seed other data
    np.testing.assert_array_equal(twoaxis_experiment(0).r_measured, ex.r_measured)
    assert not np.array_equal(twoaxis_experiment(1).y, ex.y)


def test_least_squares_reaches_about_two_thirds_coefficient_fit() -> None:
    # independent of ffid's estimators: lstsq on the stacked regressor, three seeds
    window = LagWindow(100, 100)
    fits = []
    for seed in range(3):
        ex = twoaxis_experiment(seed)
        phi = np.hstack([regressor(ex.y[:, j], window) for j in range(2)])
        theta_ls = np.linalg.lstsq(phi, ex.r_measured, rcond=None)[0].T.reshape(2, 2, 201)
        fits.append(ex.coefficient_fit(theta_ls))
    assert 62.0 < np.mean(fits) < 70.0


def test_coefficient_fit_is_over_all_pairs_stacked() -> None:
    theta = np.zeros((2, 2, 3))
    theta[0, 1] = [3.0, 0.0, 4.0]            # ||theta|| = 5
    est = theta.copy()
    est[1, 0, 1] = 1.0                        # error 1 in another pair
    assert mimo_coefficient_fit(theta, est) == pytest.approx(80.0)
    with pytest.raises(ValidationError, match=r"shape \(p, m, n_theta\)"):
        mimo_coefficient_fit(theta, est[:, :, :2])


def test_bad_parameters() -> None:
    with pytest.raises(ValidationError, match="cross_gain must be below 1"):
        TwoAxisParameters(cross_gain=1.5)
    with pytest.raises(ValidationError, match="kp"):
        TwoAxisParameters(kp=-1.0)
    with pytest.raises(ValidationError, match="noise_variance"):
        twoaxis_experiment(0, noise_variance=-1.0)


def test_docs_page_holds_the_computed_tables() -> None:
    text = (DOCS / "twoaxis.md").read_text()
    assert twoaxis_markdown() in text


def _tc_block(scale: float, decay: float, index: np.ndarray) -> np.ndarray:
    return scale * decay ** np.maximum.outer(index, index)


def _two_sided_tc(h: np.ndarray, n_side: int) -> np.ndarray:
    """Block-diagonal prior of one output row: per input a two-sided TC (anti-causal block on
    lags -n..0 with index 1 - k, causal block on 1..n with index k), log-scale / logit-decay."""
    blocks = []
    for j in range(h.size // 4):
        sa, la, sc, lc = np.exp(h[4 * j]), 1 / (1 + np.exp(-h[4 * j + 1])), np.exp(h[4 * j + 2]), 1 / (1 + np.exp(-h[4 * j + 3]))
        k = np.zeros((2 * n_side + 1, 2 * n_side + 1))
        k[: n_side + 1, : n_side + 1] = _tc_block(sa, la, np.arange(n_side + 1, 0, -1))
        k[n_side + 1:, n_side + 1:] = _tc_block(sc, lc, np.arange(1, n_side + 1))
        blocks.append(k)
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


@pytest.mark.slow
def test_reference_tc_ml_fit_of_the_experiment() -> None:
    """An independent TC-ML (numpy/scipy, not ffid's estimators): per output row, a two-sided TC
    per pair with its own hyperparameters, maximising the marginal likelihood (Gram form) with the
    noise variance from the LS residuals. Seed 0: the reference MIMO fits are to be checked against."""
    import scipy.linalg
    import scipy.optimize

    ex = twoaxis_experiment(0)
    window = LagWindow(100, 100)
    phi = np.hstack([regressor(ex.y[:, j], window) for j in range(2)])
    n = phi.shape[0]
    gram = phi.T @ phi
    est = np.zeros_like(ex.theta)
    for i in range(2):
        target = ex.r_measured[:, i]
        theta_ls = np.linalg.lstsq(phi, target, rcond=None)[0]
        s2 = float(np.sum((target - phi @ theta_ls) ** 2) / (n - phi.shape[1]))
        b, yy = phi.T @ target, float(target @ target)

        def nll(h: np.ndarray) -> float:
            k = _two_sided_tc(h, 100)
            try:
                lk = np.linalg.cholesky(k + 1e-12 * np.max(np.diag(k)) * np.eye(k.shape[0]))
                lm = np.linalg.cholesky(np.eye(k.shape[0]) + lk.T @ gram @ lk / s2)
            except np.linalg.LinAlgError:
                return 1e20
            c = scipy.linalg.solve_triangular(lm, lk.T @ b, lower=True)
            return 0.5 * (yy / s2 - (c @ c) / s2**2 + 2 * np.sum(np.log(np.diag(lm))) + n * np.log(s2))

        start = np.array([np.log(np.mean(theta_ls**2)), np.log(9.0)] * 4)
        h = scipy.optimize.minimize(nll, start, method="L-BFGS-B").x
        k = _two_sided_tc(h, 100)
        est[i] = (k @ np.linalg.solve(gram @ k + s2 * np.eye(k.shape[0]), b)).reshape(2, 201)
    assert ex.coefficient_fit(est) > 89.0
