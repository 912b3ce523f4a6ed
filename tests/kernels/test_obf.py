"""The paper's OBF kernel, eq. (7) (ffid.kernels.obf)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid.kernels import OBF, TC
from ffid.kernels.basis import orthonormal_basis
from ffid.regression import LagWindow
from ffid.util.validation import ValidationError
from tests.kernels.cases import KERNELS, OBF_POLES, WINDOWS, assert_symmetric_psd, blocks, cases, pair, window_params


OBF_MIXED = KERNELS["obf-mixed"]

LONG = LagWindow(40, 60)


@pytest.mark.parametrize("name", [c.id for c in cases(where=lambda c: isinstance(c.kernel, OBF))])
@window_params
def test_obf_matrix_is_scaled_gram_of_basis(name: str, window: LagWindow) -> None:
    k = KERNELS[name]
    assert isinstance(k, OBF)
    # the kernel uses the (faster) Kautz construction; D is the same for the state-space one
    psi = orthonormal_basis(k.poles, n_ac=window.n_ac, n_c=window.n_c, n_inf=k.n_inf, construction="kautz")
    want = k.scale * psi @ psi.T
    np.testing.assert_allclose(k.matrix(window), want, rtol=0, atol=1e-14 * np.abs(want).max())
    np.testing.assert_allclose(k.factor(window), np.sqrt(k.scale) * psi, rtol=1e-15, atol=0)
    ss = orthonormal_basis(k.poles, n_ac=window.n_ac, n_c=window.n_c, n_inf=k.n_inf, construction="statespace")
    np.testing.assert_allclose(k.matrix(window), k.scale * ss @ ss.T, rtol=0, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize(
    "poles, n_inf",
    [(OBF_POLES, 2), ([0.6, -0.3, 2.5], 0), ([], 3), (pair(0.7, 1.0) + [1.25], 1), (pair(0.9, 0.2) * 2, 1)],
    ids=["mixed", "real", "inf_only", "pair_real_ac", "repeated_pair"],
)
def test_obf_rank_and_factor_width(poles: list[complex], n_inf: int) -> None:
    k = OBF(poles, n_inf=n_inf, scale=0.9)
    n_funcs = len(poles) + n_inf
    assert np.linalg.matrix_rank(k.matrix(LONG)) == n_funcs
    for window in (*WINDOWS.values(), LONG):
        assert k.factor(window).shape == (window.n_theta, n_funcs)


def test_obf_scale_is_linear() -> None:
    a = OBF(OBF_POLES, n_inf=2, scale=1.0).matrix(LONG)
    b = OBF(OBF_POLES, n_inf=2, scale=3.5).matrix(LONG)
    np.testing.assert_allclose(b, 3.5 * a, rtol=1e-14, atol=1e-16)


# A conjugate-closed set with causal/anti-causal, real/complex and repeated poles.
P1 = pair(0.8, 0.4) + [0.5] + pair(0.6, 2.0) + [-0.3] + pair(1.3, 0.3) + [1.6] + pair(2.0, 1.2) + [0.5]


PERMUTATIONS = {
    "reversed": P1[::-1],
    "pairs_swapped": pair(2.0, 1.2)[::-1] + [-0.3, 1.6, 0.5] + pair(1.3, 0.3) + pair(0.6, 2.0)[::-1]
    + [0.5] + pair(0.8, 0.4),
    "random": None,
}


@pytest.mark.parametrize("which", list(PERMUTATIONS))
@pytest.mark.parametrize("window", [LagWindow(30, 40), LagWindow(3, 4)], ids=["long", "short"])
def test_obf_independent_of_pole_order(which: str, window: LagWindow) -> None:
    other = PERMUTATIONS[which]
    if other is None:
        rng = np.random.default_rng(20240607)
        other = [P1[i] for i in rng.permutation(len(P1))]
    a = OBF(P1, n_inf=1, scale=1.3).matrix(window)
    b = OBF(other, n_inf=1, scale=1.3).matrix(window)
    assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max()


def test_obf_conjugate_pair_order_irrelevant() -> None:
    p = 0.7 * np.exp(0.9j)
    q = 1.4 * np.exp(-0.5j)
    a = OBF([p, np.conj(p), q, np.conj(q)], n_inf=1)
    b = OBF([np.conj(p), p, np.conj(q), q], n_inf=1)
    np.testing.assert_allclose(b.matrix(LONG), a.matrix(LONG), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(a.poles, b.poles)


def test_obf_blocks_are_disjoint() -> None:
    # Causal functions live on k >= 1, anti-causal ones and the impulses on k <= 0.
    window = LagWindow(6, 8)
    d = OBF_MIXED.matrix(window)
    ac, c = blocks(window)
    assert np.all(d[np.ix_(ac, c)] == 0.0)
    causal_only = OBF(pair(0.8, 0.4) + [0.5]).matrix(window)
    assert np.all(causal_only[np.ix_(ac, ac)] == 0.0)
    inf_only = OBF(n_inf=2, scale=2.0).matrix(window)
    want = np.zeros((window.n_theta, window.n_theta))
    want[5, 5] = want[6, 6] = 2.0  # impulses at k = -1 and k = 0
    np.testing.assert_array_equal(inf_only, want)


def test_obf_poles_normalised() -> None:
    k = OBF([np.conj(0.5 + 0.3j), 0.5 + 0.3j, 2.0])
    np.testing.assert_array_equal(k.poles, [0.5 + 0.3j, 0.5 - 0.3j, 2.0])
    assert isinstance(k.poles, tuple) and all(type(p) is complex for p in k.poles)
    assert k.get_params()["scale"] == 1.0
    np.testing.assert_array_equal(k.get_params()["poles"], k.poles)


def test_obf_with_params_changes_poles_and_scale() -> None:
    k = OBF(pair(0.8, 0.4), n_inf=1, poles_bounds=(0.1, 0.95))
    k2 = k.with_params(poles=pair(0.6, 0.7), scale=2.0)
    assert k2.n_inf == 1 and k2.poles_bounds == (0.1, 0.95)
    np.testing.assert_allclose(
        k2.matrix(LONG), OBF(pair(0.6, 0.7), n_inf=1, scale=2.0).matrix(LONG), rtol=0, atol=1e-15
    )
    with pytest.raises(ValidationError, match="poles_bounds .* must contain the radii"):
        k.with_params(poles=[0.99])


@pytest.mark.parametrize("bounds", [0.5, (0.1, 0.5, 0.9), "free"], ids=["scalar", "triple", "word"])
def test_obf_poles_bounds_not_a_pair(bounds) -> None:
    with pytest.raises(ValidationError, match=r"poles_bounds must be a \(low, high\) pair or 'fixed'"):
        OBF([0.3], poles_bounds=bounds)


def test_obf_equality() -> None:
    assert OBF([0.5, 0.6], n_inf=1) == OBF([0.5, 0.6], n_inf=1)
    assert OBF([0.5, 0.6]) != OBF([0.5, 0.7])
    assert hash(OBF([0.5]) + TC()) == hash(OBF([0.5]) + TC())


def test_obf_get_params_does_not_alias_kernel_state() -> None:
    k = OBF([0.5, 0.6])
    before = k.matrix(LagWindow(0, 5))
    params = k.get_params()
    with pytest.raises(TypeError):  # poles are an immutable tuple
        params["poles"][0] = 0.9
    np.testing.assert_array_equal(k.matrix(LagWindow(0, 5)), before)


# ------------------------------------------------------------------ property tests


scales = st.floats(min_value=1e-3, max_value=1e3)


windows = st.builds(LagWindow, st.integers(0, 12), st.integers(0, 12))


@st.composite
def pole_sets(draw) -> list[complex]:
    poles: list[complex] = []
    for _ in range(draw(st.integers(1, 4))):
        r = draw(st.floats(0.1, 0.85))
        if draw(st.booleans()):
            r = 1.0 / r
        if draw(st.booleans()):
            poles.append(r * draw(st.sampled_from([-1.0, 1.0])))
        else:
            poles += pair(r, draw(st.floats(0.1, np.pi - 0.1)))
    return poles


@settings(deadline=None, max_examples=40)
@given(poles=pole_sets(), n_inf=st.integers(0, 2), scale=scales, window=windows, seed=st.integers(0, 2**32 - 1))
def test_property_obf_psd_and_order_invariant(
    poles: list[complex], n_inf: int, scale: float, window: LagWindow, seed: int
) -> None:
    k = OBF(poles, n_inf=n_inf, scale=scale)
    d = k.matrix(window)
    assert_symmetric_psd(d)
    f = k.factor(window)
    assert f.shape == (window.n_theta, len(poles) + n_inf)
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * max(np.linalg.norm(d), 1e-300)
    rng = np.random.default_rng(seed)
    shuffled = [poles[i] for i in rng.permutation(len(poles))]
    d2 = OBF(shuffled, n_inf=n_inf, scale=scale).matrix(window)
    assert np.abs(d2 - d).max() <= 1e-10 * max(np.abs(d).max(), 1e-300)
