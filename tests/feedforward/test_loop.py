"""Closed-loop simulation with serial feedforward and closed-loop experiments (ffid.loop)."""

import numpy as np
import pytest
import scipy.signal

from ffid.cases.printer import printer_controller, printer_plant
from ffid.feedforward import apply_fir
from ffid.feedforward.inversion import stable_inverse
from ffid.feedforward.loop import ClosedLoopNoiseWarning, UnstableLoopError, closed_loop, closed_loop_experiment, fit_inverse_model, simulate, tracking_measures
from ffid.regression import LagWindow, RegressionData

# P = g (z - 1.5)/(z (z - 0.5)), C = k with k g = -0.3:
# T = -0.3 (z - 1.5)/(z^2 - 0.8 z + 0.45) (poles 0.4 +- 0.54i), one zero outside.
PLANT = ([-0.3, 0.45], [1.0, -0.5, 0.0])
CONTROLLER = ([1.0], [1.0])


def _loop():
    return closed_loop(PLANT, CONTROLLER)


def test_T_and_S_closed_form():
    loop = _loop()
    np.testing.assert_allclose(loop.T[0], [-0.3, 0.45], atol=1e-15)
    np.testing.assert_allclose(loop.T[1], [1.0, -0.8, 0.45], atol=1e-15)
    np.testing.assert_allclose(loop.S[0], [1.0, -0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(loop.S[1], loop.T[1])
    assert loop.order == 2 and loop.relative_degree == 1
    np.testing.assert_allclose(loop.zeros, [1.5])


def test_T_plus_S_is_one_for_the_printer():
    loop = closed_loop(printer_plant(), printer_controller())
    w = np.linspace(1e-3, np.pi, 400)
    z = np.exp(1j * w)
    s = np.polyval(loop.S[0], z) / np.polyval(loop.S[1], z)
    np.testing.assert_allclose(loop.T_response(w) + s, 1.0, atol=1e-9)


def test_unstable_loop_is_rejected():
    with pytest.raises(UnstableLoopError, match=r"must be stable .* \|p\| = 2"):
        closed_loop(([1.0], [1.0, -1.0]), ([3.0], [1.0]))      # pole at 1 - 3 = -2
    with pytest.raises(UnstableLoopError, match="T must be stable"):
        closed_loop(T=([1.0], [1.0, -1.1]))


def test_simulation_without_feedforward_is_T_r():
    loop = _loop()
    r = np.random.default_rng(1).standard_normal(60)
    res = simulate(loop, r)
    np.testing.assert_array_equal(res.t, np.arange(60))
    np.testing.assert_allclose(res.y, scipy.signal.lfilter([0.0, -0.3, 0.45], [1.0, -0.8, 0.45], r))
    np.testing.assert_allclose(res.e, r - res.y)


def test_serial_feedforward_against_explicit_impulse_response():
    loop = _loop()
    rng = np.random.default_rng(2)
    r = rng.standard_normal(40)
    coef = rng.standard_normal(7)                     # lags -3..3
    res = simulate(loop, r, feedforward=apply_fir(coef, r, n_ac=3), settle=20)
    np.testing.assert_array_equal(res.t, np.arange(-3, 40 + 3 + 20))
    # y(t) = sum_j h_T(j) r_ff(t - j), h_T from scipy's dimpulse, r_ff by explicit sums
    h = scipy.signal.dimpulse((loop.T[0], loop.T[1], 1.0), n=res.t.size)[1][0].ravel()
    r_ff = np.zeros(res.t.size)
    for i, t in enumerate(res.t):
        for k, c in zip(range(-3, 4), coef):
            if 0 <= t - k < r.size:
                r_ff[i] += c * r[t - k]
    y = np.array([sum(h[j] * r_ff[i - j] for j in range(i + 1)) for i in range(res.t.size)])
    np.testing.assert_allclose(res.r_ff, r_ff, atol=1e-12)
    np.testing.assert_allclose(res.y, y, atol=1e-12)
    r_ext = np.zeros(res.t.size)
    r_ext[3:43] = r
    np.testing.assert_allclose(res.e, r_ext - y, atol=1e-12)


def test_exact_inverse_as_feedforward_tracks_perfectly():
    loop = _loop()
    t = np.arange(300)
    r = np.sin(2 * np.pi * t / 100) * np.hanning(300)
    inv = stable_inverse(*loop.T)
    res = simulate(loop, r, feedforward=inv, settle=50)
    assert res.norm2 < 1e-9 * np.linalg.norm(r)
    assert np.any(np.abs(res.r_ff[res.t < 0]) > 1e-6)        # it acts before r starts
    none = simulate(loop, r)
    assert none.norm2 > 0.1 * np.linalg.norm(r)


def test_output_noise_enters_through_S_as_in_a_sample_by_sample_loop():
    plant, controller = printer_plant(), printer_controller()
    loop = closed_loop(plant, controller)
    rng = np.random.default_rng(4)
    n = 600
    r = np.concatenate([np.zeros(50), np.linspace(0, 1, 200), np.ones(350)])
    v = 1e-3 * rng.standard_normal(n)
    res = simulate(loop, r, v=v)
    # independent: y = P u + v, u = C (r - y), both difference equations stepped by hand
    (bp, ap), (bc, ac) = plant, controller
    bp = np.concatenate([np.zeros(ap.size - bp.size), bp]) / ap[0]
    ap = ap / ap[0]
    bc = np.concatenate([np.zeros(ac.size - bc.size), bc]) / ac[0]
    ac = ac / ac[0]
    u = np.zeros(n)
    yp = np.zeros(n)      # P u (noise-free part)
    y = np.zeros(n)
    efb = np.zeros(n)
    for t in range(n):
        yp[t] = sum(bp[j] * u[t - j] for j in range(1, bp.size) if t - j >= 0) - sum(
            ap[j] * yp[t - j] for j in range(1, ap.size) if t - j >= 0)
        y[t] = yp[t] + v[t]
        efb[t] = r[t] - y[t]
        u[t] = sum(bc[j] * efb[t - j] for j in range(bc.size) if t - j >= 0) - sum(
            ac[j] * u[t - j] for j in range(1, ac.size) if t - j >= 0)
    np.testing.assert_allclose(res.y, y, atol=1e-9 * np.max(np.abs(y)))
    assert res.v is not None and np.array_equal(res.v, v)


def test_noise_variance_draws_are_seeded():
    loop = _loop()
    r = np.ones(30)
    a = simulate(loop, r, noise_variance=0.1, rng=5)
    b = simulate(loop, r, noise_variance=0.1, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.allclose(a.y, simulate(loop, r).y)


def test_tracking_measures_closed_form():
    e = np.array([0.0, 3.0, -4.0, 0.0])
    m = tracking_measures(e, [False, True, True, False])
    assert m == {"norm2": 5.0, "max_abs": 4.0, "rms_motion": pytest.approx(np.sqrt(12.5))}
    loop = closed_loop(T=([1.0], [1.0]))          # T = 1: perfect tracking
    r = np.concatenate([np.zeros(5), np.linspace(0, 1, 5), np.ones(5)])
    res = simulate(loop, r)
    np.testing.assert_array_equal(np.flatnonzero(res.motion), np.arange(5, 10))  # rest at 5, arrived at 9
    assert res.measures() == {"norm2": 0.0, "max_abs": 0.0, "rms_motion": 0.0}


# ------------------------------------------------------ closed-loop experiments


def test_experiment_noise_settings():
    loop = _loop()
    r = np.random.default_rng(6).standard_normal(4000)
    a = closed_loop_experiment(loop, r, noise="reference", noise_variance=0.25, rng=1)
    np.testing.assert_allclose(a.y, simulate(loop, r).y, atol=1e-12)
    assert np.var(a.r_measured - r) == pytest.approx(0.25, rel=0.1)
    assert not a.biased_backward_regression
    b = closed_loop_experiment(loop, r, noise="loop", noise_variance=0.25, rng=1)
    np.testing.assert_array_equal(b.r_measured, r)
    v = np.sqrt(0.25) * np.random.default_rng(1).standard_normal(r.size)
    np.testing.assert_allclose(b.y - a.y, scipy.signal.lfilter(loop.S[0], loop.S[1], v), atol=1e-12)
    assert b.biased_backward_regression


def _wald_and_dc(exp, theta0, n_ac, n_c):
    """LS on the backward regression: Wald statistic of theta0 and the DC-gain z-score."""
    data = RegressionData.from_signals(exp.y, exp.r_measured, LagWindow(n_ac, n_c))
    from ffid import estimate

    res = estimate(data)
    delta = res.coef - theta0
    r = data.R_phi                      # Cov_LS = s2 (R^T R)^-1
    wald = float(np.sum((r @ delta) ** 2) / res.noise_variance)
    ones = np.linalg.solve(r.T, np.ones(delta.size))
    se_dc = np.sqrt(res.noise_variance * ones @ ones)
    return wald, float((res.coef.sum() - theta0.sum()) / se_dc)


def test_backward_regression_is_biased_when_noise_enters_through_the_loop():
    """Errors-in-variables: LS is consistent with noise on r (paper setting), biased with y = T r + S v.

    With a white reference of 20000 samples the LS estimate in the paper's setting
    passes a chi-square test against the true T^-1 (Wald statistic ~ chi2(n_theta));
    with the same noise entering through the loop the statistic is orders of magnitude
    larger and the DC gain is many standard errors off. The test fails if the bias is absent.
    """
    loop = _loop()
    n_ac, n_c = 40, 5
    theta0 = stable_inverse(*loop.T, n_ac=n_ac, n_c=n_c).coef     # tail < 1e-7
    n_theta = n_ac + n_c + 1
    r = np.random.default_rng([7, 0]).standard_normal(20000)
    paper = closed_loop_experiment(loop, r, noise="reference", noise_variance=0.1, rng=np.random.default_rng([7, 1]))
    machine = closed_loop_experiment(loop, r, noise="loop", noise_variance=0.1, rng=np.random.default_rng([7, 1]))
    wald_a, z_a = _wald_and_dc(paper, theta0, n_ac, n_c)
    wald_b, z_b = _wald_and_dc(machine, theta0, n_ac, n_c)
    sd = np.sqrt(2 * n_theta)
    assert wald_a < n_theta + 5 * sd and abs(z_a) < 4
    assert wald_b > 20 * n_theta and abs(z_b) > 10


def test_fit_inverse_model_warns_for_loop_noise_only():
    loop = _loop()
    r = np.random.default_rng(8).standard_normal(3000)
    paper = closed_loop_experiment(loop, r, noise="reference", noise_variance=0.1, rng=1)
    res = fit_inverse_model(paper, n_ac=20, n_c=5)           # no warning (warnings are errors)
    machine = closed_loop_experiment(loop, r, noise="loop", noise_variance=0.1, rng=1)
    with pytest.warns(ClosedLoopNoiseWarning, match="errors-in-variables"):
        biased = fit_inverse_model(machine, n_ac=20, n_c=5)
    theta0 = stable_inverse(*loop.T, n_ac=20, n_c=5).coef
    assert np.linalg.norm(biased.coef) < np.linalg.norm(theta0)
    assert np.linalg.norm(res.coef - theta0) < np.linalg.norm(biased.coef - theta0)


@pytest.mark.parametrize(
    "call, exc, pattern",
    [
        (lambda: closed_loop(([1.0, 0.0, 0.0], [1.0, 0.5]), ([1.0], [1.0])), ValueError,
         r"plant must be proper \(deg num <= deg den\)"),
        (lambda: closed_loop(PLANT), ValueError, "plant and controller must both be given"),
        (lambda: closed_loop(PLANT, CONTROLLER, T=PLANT), ValueError, "either plant and controller, or T"),
        (lambda: closed_loop(([1.0],), CONTROLLER), ValueError, r"plant must be a \(num, den\) pair"),
        (lambda: closed_loop(([1.0], [0.0]), CONTROLLER), ValueError, "plant den must have at least one nonzero coefficient"),
        (lambda: closed_loop(([1.0, 0.0], [1.0, 0.5]), ([-1.0], [1.0])), ValueError,
         r"must be well posed \(1 \+ P\(inf\) C\(inf\) != 0\)"),
        (lambda: simulate("loop", [1.0]), TypeError, "loop must be a ClosedLoop"),
        (lambda: simulate(_loop(), [1.0, 2.0], v=[1.0]), ValueError, "v must have one sample per simulation step"),
        (lambda: simulate(closed_loop(T=([1.0], [1.0, 0.5])), [1.0], noise_variance=1.0), ValueError,
         "noise through the loop needs S"),
        (lambda: simulate(_loop(), [1.0], noise_variance=-1.0), ValueError, "noise_variance must be >= 0"),
        (lambda: closed_loop_experiment(_loop(), [1.0], noise="output", noise_variance=1.0), ValueError,
         "noise must be one of 'reference', 'loop'"),
        (lambda: closed_loop_experiment(_loop(), [1.0], noise="loop", noise_variance=-2.0), ValueError,
         "noise_variance must be a finite number >= 0"),
        (lambda: fit_inverse_model([], n_ac=1, n_c=1), TypeError, "experiment must be a ClosedLoopExperiment"),
    ],
)
def test_bad_input(call, exc, pattern):
    with pytest.raises(exc, match=pattern):
        call()
