"""TC, DC, SS and Ridge against their closed forms (ffid.kernels.standard).

Conventions (module docstring of :mod:`ffid.kernels`): lags ``k = -n_ac, ..., n_c``
in increasing order; on a two-sided window TC/DC/SS use the index ``m = k``
on the causal lags ``k >= 1`` and ``m = 1 - k`` on the lags ``k <= 0`` (so the
direct term belongs to the anti-causal block), with zero covariance between
the two blocks.
"""
from __future__ import annotations

import numpy as np
import pytest

from ffid.kernels import DC, SS, TC, Kernel, Ridge
from ffid.regression import LagWindow
from tests.kernels.cases import blocks, kernel_params, kernels, one_sided

# Hand-written index maps: lags -n_ac..n_c -> (block, m); block 0 = anti-causal (k <= 0, m = 1 - k),
# block 1 = causal (k >= 1, m = k).


HAND_WINDOWS = [
    # LagWindow(2, 3): lags -2, -1, 0 | 1, 2, 3
    (LagWindow(2, 3), [0, 0, 0, 1, 1, 1], [3, 2, 1, 1, 2, 3]),
    # LagWindow(0, 2): lag 0 | 1, 2
    (LagWindow(0, 2), [0, 1, 1], [1, 1, 2]),
    # LagWindow(3, 0): lags -3, -2, -1, 0
    (LagWindow(3, 0), [0, 0, 0, 0], [4, 3, 2, 1]),
    # LagWindow(1, 1): lags -1, 0 | 1
    (LagWindow(1, 1), [0, 0, 1], [2, 1, 1]),
    # LagWindow(0, 0): lag 0
    (LagWindow(0, 0), [0], [1]),
]


hand_params = pytest.mark.parametrize(
    "window, block, m", HAND_WINDOWS, ids=[f"w{w.n_ac}_{w.n_c}" for w, _, _ in HAND_WINDOWS]
)


def expected(block: list[int], m: list[int], entry) -> np.ndarray:
    n = len(m)
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if block[i] == block[j]:
                out[i, j] = entry(m[i], m[j])
    return out


def test_tc_literal_matrix() -> None:
    # TC(1, 0.5) on LagWindow(2, 3), written out: anti-causal m = 3, 2, 1; causal m = 1, 2, 3.
    d = TC(scale=1.0, decay=0.5).matrix(LagWindow(2, 3))
    ac = [[0.125, 0.125, 0.125], [0.125, 0.25, 0.25], [0.125, 0.25, 0.5]]
    c = [[0.5, 0.25, 0.125], [0.25, 0.25, 0.125], [0.125, 0.125, 0.125]]
    want = np.zeros((6, 6))
    want[:3, :3] = ac
    want[3:, 3:] = c
    np.testing.assert_allclose(d, want, rtol=1e-15, atol=0)


@hand_params
def test_tc_closed_form(window: LagWindow, block: list[int], m: list[int]) -> None:
    c, lam = 2.5, 0.6
    want = expected(block, m, lambda i, j: c * lam ** max(i, j))
    np.testing.assert_allclose(TC(scale=c, decay=lam).matrix(window), want, rtol=1e-14, atol=0)


@hand_params
@pytest.mark.parametrize("rho", [0.4, -0.7, 0.0])
def test_dc_closed_form(window: LagWindow, block: list[int], m: list[int], rho: float) -> None:
    c, lam = 0.8, 0.7
    want = expected(block, m, lambda i, j: c * lam ** ((i + j) / 2) * rho ** abs(i - j))
    got = DC(scale=c, decay=lam, corr=rho).matrix(window)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=0)


def test_dc_negative_corr_signs() -> None:
    d = DC(scale=1.0, decay=0.5, corr=-0.5).matrix(LagWindow(2, 3))
    # neighbouring lags within a block are negatively correlated; lag distance 2 positive
    assert d[3, 4] < 0 and d[3, 5] > 0
    assert d[0, 1] < 0 and d[0, 2] > 0
    np.testing.assert_allclose(d[3, 4], -0.5 * 0.5 ** 1.5, rtol=1e-15)


@hand_params
def test_ss_closed_form(window: LagWindow, block: list[int], m: list[int]) -> None:
    c, lam = 1.3, 0.75

    def entry(i: int, j: int) -> float:
        mx = max(i, j)
        return c * (lam ** (i + j + mx) / 2 - lam ** (3 * mx) / 6)

    got = SS(scale=c, decay=lam).matrix(window)
    np.testing.assert_allclose(got, expected(block, m, entry), rtol=1e-13, atol=0)


def test_ss_single_entry_by_hand() -> None:
    # lag 0 -> m = 1: c * (lam^3 / 2 - lam^3 / 6) = c * lam^3 / 3
    d = SS(scale=3.0, decay=0.5).matrix(LagWindow(0, 0))
    np.testing.assert_allclose(d, [[0.125]], rtol=1e-15)


@kernel_params()
@pytest.mark.parametrize("window", [LagWindow(2, 3), LagWindow(6, 9), LagWindow(1, 1)], ids=str)
def test_cross_blocks_exactly_zero(kernel: Kernel, window: LagWindow) -> None:
    ac, c = blocks(window)
    d = kernel.matrix(window)
    assert np.all(d[np.ix_(ac, c)] == 0.0)
    assert np.all(d[np.ix_(c, ac)] == 0.0)
    f = kernel.factor(window)
    # every factor column lives in one block only
    in_ac = np.any(f[ac] != 0, axis=0)
    in_c = np.any(f[c] != 0, axis=0)
    assert not np.any(in_ac & in_c)


def test_one_sided_kernels_are_reflection_symmetric() -> None:
    # On LagWindow(n, n - 1) the anti-causal block at m = n..1 is the causal block
    # at m = 1..n reversed (same one-sided kernel on both sides).
    window = LagWindow(5, 6)
    for kernel in kernels(where=one_sided):
        d = kernel.matrix(window)
        ac = d[:6, :6]
        c = d[6:, 6:]  # m = 1..6
        np.testing.assert_array_equal(ac[::-1, ::-1], c)


def test_ridge() -> None:
    window = LagWindow(2, 3)
    np.testing.assert_array_equal(Ridge(0.3).matrix(window), 0.3 * np.eye(6))
    np.testing.assert_allclose(Ridge(0.3).factor(window), np.sqrt(0.3) * np.eye(6), rtol=1e-15)


def test_factor_of_singular_kernel_is_low_rank() -> None:
    # TC with a tiny decay is singular on a long window (decay^m underflows to 0); its
    # factor drops the directions without prior variance and still reproduces D.
    k = TC(1.0, 0.01)
    window = LagWindow(10, 200)
    d = k.matrix(window)
    f = k.factor(window)
    assert f.shape[1] < window.n_theta
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * np.linalg.norm(d)


def test_tc_factor_keeps_small_prior_variances() -> None:
    # Weights far below the largest (here down to 1e-20 of it) are kept: on a large
    # regressor they are not negligible against the noise (Case II data).
    k = TC(1.0, 0.01)
    window = LagWindow(10, 10)
    f = k.factor(window)
    assert f.shape[1] == window.n_theta
    d = k.matrix(window)
    np.testing.assert_allclose(f @ f.T, d, rtol=1e-12, atol=0)


def test_dc_factor_is_exact_where_the_eigendecomposition_dropped_directions():
    """DC's closed-form factor keeps every direction: on a window where D spans more than 12
    decades of eigenvalues (which the eigendecomposition factor would truncate), L L^T = D."""
    kernel = DC(1.0, 0.5, 0.9)
    w = LagWindow(60, 60)
    d = kernel.matrix(w)
    eig = np.linalg.eigvalsh(d)
    assert eig[-1] / max(eig[0], 1e-300) > 1e12
    factor = kernel.factor(w)
    assert factor.shape == (w.n_theta, w.n_theta)
    np.testing.assert_allclose(factor @ factor.T, d, rtol=1e-12, atol=1e-15 * np.abs(d).max())
