"""Block-diagonal kernels from a causal and an anti-causal one-sided kernel (ffid.kernels.twosided)."""

from __future__ import annotations

import numpy as np

from ffid.kernels import DC, TC, Kernel, TwoSided
from ffid.regression import LagWindow
from tests.kernels.cases import WINDOWS, kernel_params, one_sided, window_params


def test_twosided_blocks() -> None:
    k = TwoSided(causal=TC(1, 0.5), anticausal=TC(2, 0.7))
    window = LagWindow(2, 3)
    d = k.matrix(window)
    m_ac = np.array([3, 2, 1])
    m_c = np.array([1, 2, 3])
    np.testing.assert_allclose(d[:3, :3], 2 * 0.7 ** np.maximum.outer(m_ac, m_ac), rtol=1e-15, atol=0)
    np.testing.assert_allclose(d[3:, 3:], 1 * 0.5 ** np.maximum.outer(m_c, m_c), rtol=1e-15, atol=0)
    assert np.all(d[:3, 3:] == 0) and np.all(d[3:, :3] == 0)


def test_twosided_direct_term_belongs_to_anticausal_block() -> None:
    k = TwoSided(causal=TC(1, 0.5), anticausal=TC(2, 0.7))
    d = k.matrix(LagWindow(0, 2))
    np.testing.assert_allclose(d[0, 0], 2 * 0.7, rtol=1e-15)
    np.testing.assert_allclose(d[1:, 1:], [[0.5, 0.25], [0.25, 0.25]], rtol=1e-15)
    d = k.matrix(LagWindow(0, 0))
    np.testing.assert_allclose(d, [[1.4]], rtol=1e-15)
    # no causal lags: only the anti-causal part
    np.testing.assert_array_equal(k.matrix(LagWindow(3, 0)), TC(2, 0.7).matrix(LagWindow(3, 0)))


@kernel_params(where=one_sided)
@window_params
def test_one_sided_equals_twosided_of_itself(kernel: Kernel, window: LagWindow) -> None:
    same = TwoSided(causal=kernel, anticausal=kernel)
    np.testing.assert_array_equal(kernel.matrix(window), same.matrix(window))
    f = kernel.factor(window)
    np.testing.assert_allclose(f @ f.T, same.matrix(window), rtol=0, atol=1e-12 * np.abs(same.matrix(window)).max())


def test_tc_equals_twosided_tc_tc() -> None:
    for window in WINDOWS.values():
        np.testing.assert_array_equal(
            TC(1.2, 0.75).matrix(window),
            TwoSided(causal=TC(1.2, 0.75), anticausal=TC(1.2, 0.75)).matrix(window),
        )


def test_twosided_hyperparameters_and_with_params() -> None:
    k = TwoSided(causal=TC(1.0, 0.5), anticausal=DC(2.0, 0.7, 0.3))
    assert [h.name for h in k.hyperparameters] == [
        "anticausal__scale",
        "anticausal__decay",
        "anticausal__corr",
        "causal__scale",
        "causal__decay",
    ]
    assert k.get_params()["causal__decay"] == 0.5
    assert k.get_params()["anticausal__corr"] == 0.3
    k2 = k.with_params(causal__decay=0.3)
    assert isinstance(k2, TwoSided)
    assert k2.causal == TC(1.0, 0.3)
    assert k2.anticausal == k.anticausal
    window = LagWindow(2, 3)
    d, d2 = k.matrix(window), k2.matrix(window)
    np.testing.assert_array_equal(d2[:3, :3], d[:3, :3])
    np.testing.assert_allclose(d2[3:, 3:], TC(1.0, 0.3).matrix(LagWindow(0, 3))[1:, 1:], rtol=1e-15)
