"""apply_fir and convolution_std for MIMO filters: against a direct loop of SISO apply_fir."""

from __future__ import annotations

import numpy as np
import pytest

from ffid.regression.window import NonCausalFIR
from ffid.signals import apply_fir, as_mimo_fir, convolution_std
from ffid.systems import fir_frequency_response
from ffid.util.validation import ValidationError


def _filter(rng: np.random.Generator, p: int = 2, m: int = 3, n_ac: int = 4, n_c: int = 6) -> NonCausalFIR:
    coef = rng.standard_normal((p, m, n_ac + n_c + 1))
    return NonCausalFIR(lags=np.arange(-n_ac, n_c + 1), coef=coef)


@pytest.mark.parametrize("clip", [False, True])
def test_mimo_apply_fir_is_the_sum_of_siso_entries(clip: bool) -> None:
    rng = np.random.default_rng(1)
    filt = _filter(rng)
    x = rng.standard_normal((40, 3))
    ff = apply_fir(filt, x, clip=clip)
    assert ff.values.shape == ((40,) if clip else (50,)) + (2,)
    for i in range(2):
        expected = sum(apply_fir(filt.coef[i, j], x[:, j], n_ac=4, clip=clip).values for j in range(3))
        np.testing.assert_allclose(ff.values[:, i], expected, rtol=0, atol=1e-12)
    siso = apply_fir(filt.coef[0, 0], x[:, 0], n_ac=4, clip=clip)
    np.testing.assert_array_equal(ff.t, siso.t)


def test_mimo_pre_actuation_per_axis() -> None:
    # output 0 previews input 1 by 3 samples; output 1 is a pure delay of input 0
    coef = np.zeros((2, 2, 7))
    coef[0, 1, 0] = 2.0     # lag -3
    coef[1, 0, 5] = 1.0     # lag +2
    x = np.zeros((10, 2))
    x[0, 0] = 1.0
    x[0, 1] = 1.0
    ff = apply_fir(coef, x, n_ac=3)
    assert ff.t[0] == -3
    np.testing.assert_array_equal(ff.pre_actuation[:, 0], [2.0, 0.0, 0.0])
    np.testing.assert_array_equal(ff.pre_actuation[:, 1], 0.0)
    np.testing.assert_array_equal(ff.on([2])[0], [0.0, 1.0])


def test_one_by_one_mimo_gives_the_siso_numbers() -> None:
    rng = np.random.default_rng(2)
    coef = rng.standard_normal(9)
    r = rng.standard_normal(30)
    siso = apply_fir(coef, r, n_ac=3)
    mimo = apply_fir(coef[None, None, :], r[:, None], n_ac=3)
    np.testing.assert_array_equal(mimo.values[:, 0], siso.values)


def test_mimo_std_matches_direct_quadratic_form() -> None:
    rng = np.random.default_rng(3)
    p, m, n_ac, n_c, n = 2, 2, 2, 3, 15
    n_theta = n_ac + n_c + 1
    coef = rng.standard_normal((p, m, n_theta))
    x = rng.standard_normal((n, m))
    covs = []
    for _ in range(p):
        g = rng.standard_normal((m * n_theta, m * n_theta + 2))
        covs.append(g @ g.T / 10)
    ff = apply_fir(coef, x, n_ac=n_ac, cov=np.stack(covs))
    # phi_t holds x_j(t - k), k = -n_ac..n_c, input by input
    t = ff.t
    lags = np.arange(-n_ac, n_c + 1)
    for i in range(p):
        for row, ti in enumerate(t):
            phi = np.concatenate([[x[ti - k, j] if 0 <= ti - k < n else 0.0 for k in lags] for j in range(m)])
            assert ff.std[row, i] == pytest.approx(np.sqrt(phi @ covs[i] @ phi), rel=1e-10, abs=1e-12)
    # convolution_std of one output's covariance on the (N, m) signal agrees
    np.testing.assert_allclose(convolution_std(x, covs[1]), ff.std[:, 1], rtol=1e-12)
    assert ff.clip().std.shape == (n, p)


def test_mimo_frequency_response_layout() -> None:
    rng = np.random.default_rng(4)
    filt = _filter(rng)
    w = np.linspace(0, np.pi, 5)
    resp = fir_frequency_response(filt.coef, filt.lags, w)
    assert resp.shape == (5, 2, 3)
    np.testing.assert_allclose(resp[:, 1, 2], fir_frequency_response(filt.coef[1, 2], filt.lags, w), rtol=1e-13)


@pytest.mark.parametrize(
    ("filt", "r", "kwargs", "match"),
    [
        (np.zeros((2, 2, 5)), np.zeros((10, 3)), {"n_ac": 1}, r"r must have shape \(N, 2\)"),
        (np.zeros((2, 2, 5)), np.zeros(10), {"n_ac": 1}, r"r must have shape \(N, 2\)"),
        (np.zeros((2, 2, 5)), np.zeros((10, 2)), {}, "n_ac must be given"),
        (np.zeros((2, 2, 5)), np.zeros((10, 2)), {"n_ac": 5}, "n_ac must be at most"),
        (np.zeros((2, 2, 5)), np.zeros((10, 2)), {"n_ac": 1, "cov": np.eye(10)}, r"cov must have shape \(2, 10, 10\)"),
    ],
)
def test_mimo_bad_input(filt, r, kwargs, match) -> None:
    with pytest.raises(ValidationError, match=match):
        apply_fir(filt, r, **kwargs)


def test_as_mimo_fir_checks_lags() -> None:
    bad = NonCausalFIR(lags=np.arange(1, 6), coef=np.zeros((2, 2, 5)))
    with pytest.raises(ValidationError, match="contiguous window"):
        as_mimo_fir(bad)
    with pytest.raises(ValidationError, match=r"shape \(p, m, n_theta\)"):
        as_mimo_fir(np.zeros((2, 0, 5)), n_ac=0)
