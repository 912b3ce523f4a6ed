"""Tests for ffid.kernels: prior covariances of non-causal FIR coefficients.

Conventions (module docstring of :mod:`ffid.kernels`): lags ``k = -n_ac, ..., n_c``
in increasing order; on a two-sided window TC/DC/SS use the index ``m = k``
on the causal lags ``k >= 1`` and ``m = 1 - k`` on the lags ``k <= 0`` (so the
direct term belongs to the anti-causal block), with zero covariance between
the two blocks.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ffid.kernels import kernel_from_dict
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid.util.validation import ValidationError
from ffid.kernels.basis import orthonormal_basis
from ffid.kernels import DC, OBF, SS, TC, Hyperparameter, Kernel, Ridge, Sum, TwoSided
from ffid.regression import LagWindow

KINDS = {"positive", "unit", "correlation", "poles"}


def pair(r: float, angle: float) -> list[complex]:
    """A complex-conjugate pair of radius `r`, upper member first."""
    p = r * np.exp(1j * angle)
    return [complex(p), complex(np.conj(p))]


# Causal pair + anti-causal pair + real causal and anti-causal poles + 2 poles at infinity.
OBF_POLES = pair(0.8, 0.4) + pair(1.3, 0.3) + [0.5, -1.6]
OBF_MIXED = OBF(poles=OBF_POLES, n_inf=2, scale=1.7)

KERNELS: dict[str, Kernel] = {
    "obf_mixed": OBF_MIXED,
    "obf_real": OBF(poles=[0.6, -0.3, 2.5], scale=0.4),
    "obf_inf_only": OBF(n_inf=3, scale=2.0),
    "obf_free_poles": OBF(poles=pair(0.7, 1.0) + [1.25], n_inf=1, poles_bounds=(0.1, 0.95)),
    "tc": TC(scale=2.0, decay=0.8),
    "tc_fixed": TC(scale=1.0, decay=0.7, scale_bounds="fixed", decay_bounds="fixed"),
    "dc_negative_corr": DC(scale=0.5, decay=0.7, corr=-0.6),
    "dc_positive_corr": DC(scale=1.5, decay=0.95, corr=0.9),
    "ss": SS(scale=3.0, decay=0.85),
    "ridge": Ridge(scale=0.3),
    "twosided_tc_dc": TwoSided(causal=TC(1.0, 0.6), anticausal=DC(2.0, 0.8, -0.3)),
    "sum_obf_tc": OBF(pair(0.8, 0.5), n_inf=1) + TC(0.5, 0.9),
}

WINDOWS = {
    "causal_only": LagWindow(0, 6),
    "anticausal_only": LagWindow(5, 0),
    "direct_only": LagWindow(0, 0),
    "both": LagWindow(4, 7),
    "both_long": LagWindow(12, 15),
}

kernel_params = pytest.mark.parametrize("kernel", list(KERNELS.values()), ids=list(KERNELS))
window_params = pytest.mark.parametrize("window", list(WINDOWS.values()), ids=list(WINDOWS))


def assert_symmetric_psd(d: np.ndarray) -> None:
    assert np.all(np.isfinite(d))
    scale = max(np.abs(d).max(), np.finfo(float).tiny)
    assert np.abs(d - d.T).max() <= 1e-14 * scale
    w = np.linalg.eigvalsh(d)
    assert w.min() >= -1e-12 * max(w.max(), 0.0)


def blocks(window: LagWindow) -> tuple[np.ndarray, np.ndarray]:
    return window.anticausal, window.causal


# ------------------------------------------------------------------ suite every kernel passes


@kernel_params
@window_params
def test_matrix_symmetric_psd(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    assert d.shape == (window.n_theta, window.n_theta)
    assert d.dtype == np.float64
    assert_symmetric_psd(d)


@kernel_params
@window_params
def test_factor_reproduces_matrix(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    f = kernel.factor(window)
    assert f.ndim == 2 and f.shape[0] == window.n_theta
    assert np.all(np.isfinite(f))
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * np.linalg.norm(d)


@kernel_params
@window_params
def test_hyperparameter_round_trip(kernel: Kernel, window: LagWindow) -> None:
    again = kernel.with_params(**kernel.get_params())
    assert type(again) is type(kernel)
    np.testing.assert_array_equal(again.matrix(window), kernel.matrix(window))
    np.testing.assert_array_equal(again.factor(window), kernel.factor(window))
    assert [h.name for h in again.hyperparameters] == [h.name for h in kernel.hyperparameters]
    assert [(h.bounds, h.fixed) for h in again.hyperparameters] == [
        (h.bounds, h.fixed) for h in kernel.hyperparameters
    ]


@kernel_params
def test_with_no_params_is_identity(kernel: Kernel) -> None:
    w = WINDOWS["both"]
    np.testing.assert_array_equal(kernel.with_params().matrix(w), kernel.matrix(w))


@kernel_params
def test_to_dict_is_json(kernel: Kernel) -> None:
    text = json.dumps(kernel.to_dict())
    back = json.loads(text)
    assert isinstance(back, dict)
    assert "name" in back


@pytest.mark.parametrize("name", ["tc", "dc_negative_corr", "ss", "ridge", "obf_mixed"])
def test_to_dict_values(name: str) -> None:
    kernel = KERNELS[name]
    back = json.loads(json.dumps(kernel.to_dict()))
    assert back["name"] == kernel.name
    # the constructor arguments: every hyperparameter's value, and its bounds as given
    for h in kernel.hyperparameters:
        if h.kind == "poles":
            got = np.array([complex(re, im) for re, im in back["poles"]])
            np.testing.assert_array_equal(got, h.value)
        else:
            assert back[h.name] == h.value
    rebuilt = kernel_from_dict(back)
    assert rebuilt == kernel
    assert [(h.name, h.kind, h.bounds, h.fixed) for h in rebuilt.hyperparameters] == \
        [(h.name, h.kind, h.bounds, h.fixed) for h in kernel.hyperparameters]
    if isinstance(kernel, OBF):
        assert back["n_inf"] == kernel.n_inf


def test_to_dict_composites() -> None:
    s = KERNELS["sum_obf_tc"]
    d = json.loads(json.dumps(s.to_dict()))
    assert d["name"] == "Sum"
    assert d["k1"]["name"] == "OBF" and d["k2"]["name"] == "TC"
    t = KERNELS["twosided_tc_dc"]
    d = json.loads(json.dumps(t.to_dict()))
    assert d["name"] == "TwoSided"
    assert d["causal"]["name"] == "TC" and d["anticausal"]["name"] == "DC"
    assert d["anticausal"]["corr"] == -0.3


@kernel_params
def test_hyperparameter_declarations(kernel: Kernel) -> None:
    hps = kernel.hyperparameters
    assert len(hps) >= 1
    names = [h.name for h in hps]
    assert len(set(names)) == len(names)
    assert set(kernel.get_params()) == set(names)
    for h in hps:
        assert isinstance(h, Hyperparameter)
        assert h.kind in KINDS
        assert isinstance(h.fixed, bool)
        low, high = h.bounds
        assert np.isfinite(low) and np.isfinite(high)  # strict JSON, finite transforms
        if h.fixed:
            assert low <= high
            continue
        assert low < high
        if h.kind == "poles":
            p = np.asarray(h.value)
            radii = np.where(np.abs(p) < 1, np.abs(p), 1 / np.abs(p))
            assert np.all((low <= radii) & (radii <= high))
        else:
            assert low <= h.value <= high


def test_hyperparameter_kinds_and_fixed_flags() -> None:
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["dc_negative_corr"].hyperparameters}
    assert kinds == {
        "scale": ("positive", False),
        "decay": ("unit", False),
        "corr": ("correlation", False),
    }
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["tc_fixed"].hyperparameters}
    assert kinds == {"scale": ("positive", True), "decay": ("unit", True)}
    kinds = {h.name: (h.kind, h.fixed) for h in OBF_MIXED.hyperparameters}
    assert kinds == {"scale": ("positive", False), "poles": ("poles", True)}
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["obf_free_poles"].hyperparameters}
    assert kinds == {"scale": ("positive", False), "poles": ("poles", False)}
    assert dict((h.name, h.bounds) for h in KERNELS["obf_free_poles"].hyperparameters)["poles"] == (0.1, 0.95)


# ------------------------------------------------------------------ closed forms of TC/DC/SS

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


@pytest.mark.parametrize(
    "kernel",
    [TC(1.0, 0.9), DC(1.0, 0.9, 0.8), DC(1.0, 0.9, -0.8), SS(1.0, 0.9),
     TwoSided(causal=SS(1.0, 0.9), anticausal=DC(1.0, 0.8, 0.5))],
    ids=["tc", "dc", "dc_neg", "ss", "twosided"],
)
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
    for kernel in (TC(1.0, 0.8), DC(1.0, 0.8, -0.4), SS(1.0, 0.8)):
        d = kernel.matrix(window)
        ac = d[:6, :6]
        c = d[6:, 6:]  # m = 1..6
        np.testing.assert_array_equal(ac[::-1, ::-1], c)


# ------------------------------------------------------------------ TwoSided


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


@pytest.mark.parametrize(
    "kernel",
    [TC(1.5, 0.8), DC(0.7, 0.9, -0.4), SS(2.0, 0.6)],
    ids=["tc", "dc", "ss"],
)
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


# ------------------------------------------------------------------ OBF

LONG = LagWindow(40, 60)


@pytest.mark.parametrize("name", ["obf_mixed", "obf_real", "obf_inf_only", "obf_free_poles"])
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


# ------------------------------------------------------------------ Sum


def test_sum_matrix_and_factor() -> None:
    k1 = OBF(OBF_POLES, n_inf=2, scale=1.7)
    k2 = TC(0.5, 0.9)
    s = k1 + k2
    assert isinstance(s, Sum)
    assert s.k1 is k1 and s.k2 is k2
    for window in (*WINDOWS.values(), LONG):
        np.testing.assert_array_equal(s.matrix(window), k1.matrix(window) + k2.matrix(window))
        np.testing.assert_array_equal(
            s.factor(window), np.hstack([k1.factor(window), k2.factor(window)])
        )


def test_sum_hyperparameter_names_and_with_params() -> None:
    k1 = OBF(pair(0.8, 0.5), n_inf=1, scale=1.0)
    k2 = TC(0.5, 0.9)
    s = k1 + k2
    assert [h.name for h in s.hyperparameters] == ["k1__scale", "k1__poles", "k2__scale", "k2__decay"]
    assert [h.kind for h in s.hyperparameters] == ["positive", "poles", "positive", "unit"]
    params = s.get_params()
    assert params["k1__scale"] == 1.0 and params["k2__decay"] == 0.9
    s2 = s.with_params(k1__scale=4.0)
    assert isinstance(s2, Sum)
    assert s2.k1.scale == 4.0
    np.testing.assert_array_equal(s2.k1.poles, k1.poles)
    assert s2.k1.n_inf == k1.n_inf
    assert s2.k2 == k2
    window = LagWindow(4, 7)
    np.testing.assert_allclose(
        s2.matrix(window), 4.0 * k1.matrix(window) + k2.matrix(window), rtol=1e-14, atol=1e-16
    )
    s3 = s.with_params(k2__decay=0.5, k2__scale=2.0)
    assert s3.k2 == TC(2.0, 0.5)
    np.testing.assert_array_equal(s3.k1.matrix(window), k1.matrix(window))


def test_nested_sum_names() -> None:
    s = (TC(1.0, 0.9) + DC(1.0, 0.8, 0.1)) + Ridge(0.2)
    names = [h.name for h in s.hyperparameters]
    assert names == [
        "k1__k1__scale",
        "k1__k1__decay",
        "k1__k2__scale",
        "k1__k2__decay",
        "k1__k2__corr",
        "k2__scale",
    ]
    s2 = s.with_params(k1__k2__corr=-0.5)
    assert s2.k1.k2 == DC(1.0, 0.8, -0.5)
    assert s2.k1.k1 == s.k1.k1 and s2.k2 == s.k2
    window = LagWindow(3, 3)
    np.testing.assert_allclose(
        s.matrix(window),
        TC(1.0, 0.9).matrix(window) + DC(1.0, 0.8, 0.1).matrix(window) + 0.2 * np.eye(7),
        rtol=1e-15,
    )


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


# ------------------------------------------------------------------ errors

BAD = [
    (lambda: TC(decay=1.0), ValidationError, r"decay must be a real number in \(0, 1\); got 1\.0"),
    (lambda: TC(decay=0), ValidationError, r"decay must be a real number in \(0, 1\); got 0"),
    (lambda: TC(decay=-0.1), ValidationError, r"decay must be a real number in \(0, 1\); got -0\.1"),
    (lambda: SS(decay=1.5), ValidationError, r"decay must be a real number in \(0, 1\)"),
    (lambda: DC(decay=0.0), ValidationError, r"decay must be a real number in \(0, 1\)"),
    (lambda: TC(decay="0.5"), ValidationError, r"decay must be a real number .*got '0\.5'"),
    (lambda: TC(scale=0.0), ValidationError, r"scale must be a real number in \(0, inf\); got 0\.0"),
    (lambda: TC(scale=-1.0), ValidationError, r"scale must be a real number in \(0, inf\); got -1\.0"),
    (lambda: TC(scale=float("nan")), ValidationError, r"scale must be a real number .*got nan"),
    (lambda: TC(scale=float("inf")), ValidationError, r"scale must be a real number .*got inf"),
    (lambda: TC(scale=True), ValidationError, r"scale must be a real number .*got True"),
    (lambda: DC(scale=0.0), ValidationError, r"scale must be"),
    (lambda: SS(scale=np.inf), ValidationError, r"scale must be"),
    (lambda: Ridge(scale=-2.0), ValidationError, r"scale must be"),
    (lambda: Ridge(scale=float("nan")), ValidationError, r"scale must be"),
    (lambda: OBF([0.5], scale=0.0), ValidationError, r"scale must be"),
    (lambda: OBF([0.5], scale=float("inf")), ValidationError, r"scale must be"),
    (lambda: TC(decay=0.9, decay_bounds=(0.1, 0.5)), ValidationError,
     r"decay_bounds \(0\.1, 0\.5\) must contain decay=0\.9"),
    (lambda: TC(scale=5.0, scale_bounds=(0.1, 1.0)), ValidationError,
     r"scale_bounds \(0\.1, 1\) must contain scale=5"),
    (lambda: DC(corr=0.5, corr_bounds=(-0.2, 0.2)), ValidationError, r"corr_bounds .* must contain corr=0\.5"),
    (lambda: Ridge(scale=2.0, scale_bounds=(3.0, 4.0)), ValidationError, r"scale_bounds .* must contain"),
    (lambda: OBF([0.5], scale=2.0, scale_bounds=(3.0, 4.0)), ValidationError, r"scale_bounds .* must contain"),
    (lambda: TC(decay_bounds=0.5), ValidationError, r"decay_bounds must be a \(low, high\) pair or 'fixed'"),
    (lambda: TC(decay_bounds=(0.1, 0.5, 0.95)), ValidationError,
     r"decay_bounds must be a \(low, high\) pair or 'fixed'"),
    (lambda: TC(decay_bounds=(0.1,)), ValidationError, r"decay_bounds must be a \(low, high\) pair"),
    (lambda: TC(scale_bounds="free"), ValidationError, r"scale_bounds must be a \(low, high\) pair or 'fixed'; got 'free'"),
    (lambda: TC(decay_bounds=("a", "b")), ValidationError, r"decay_bounds must be a \(low, high\) pair"),
    (lambda: TC(decay_bounds=(0.95, 0.1)), ValidationError, r"decay_bounds must be finite with 0 < low < high < 1; got \(0\.95, 0\.1\)"),
    (lambda: TC(decay_bounds=(0.1, 1.5)), ValidationError, r"decay_bounds must be finite with 0 < low"),
    (lambda: TC(decay_bounds=(0.0, 0.95)), ValidationError, r"decay_bounds must be finite with 0 < low"),
    (lambda: TC(scale_bounds=(0.1, float("inf"))), ValidationError, r"scale_bounds must be finite"),
    (lambda: DC(corr_bounds=(-1.5, 0.9)), ValidationError, r"corr_bounds must be finite with -1 < low"),
    (lambda: TC(scale_bounds=(-1.0, 10.0)), ValidationError, r"scale_bounds must be finite with 0 < low"),
    (lambda: Ridge(scale_bounds="fixd"), ValidationError, r"scale_bounds must be a \(low, high\) pair"),
    (lambda: DC(corr=1.5), ValidationError, r"corr must be a real number in \(-1, 1\); got 1\.5"),
    (lambda: DC(corr=-1.0), ValidationError, r"corr must be a real number in \(-1, 1\); got -1\.0"),
    (lambda: DC(corr=float("nan")), ValidationError, r"corr must be a real number"),
    (lambda: OBF(), ValidationError, r"OBF needs at least one pole or n_inf >= 1"),
    (lambda: OBF([], n_inf=0), ValidationError, r"OBF needs at least one pole or n_inf >= 1"),
    (lambda: OBF([1.0]), ValidationError, r"poles must lie off the unit circle"),
    (lambda: OBF([-1.0, 0.5]), ValidationError, r"poles must lie off the unit circle"),
    (lambda: OBF(pair(1.0, 0.3)), ValidationError, r"poles must lie off the unit circle"),
    (lambda: OBF([0.5 + 0.2j]), ValidationError, r"poles must come in complex-conjugate pairs"),
    (lambda: OBF([0.5 + 0.2j, 0.5 + 0.2j]), ValidationError, r"poles must come in complex-conjugate pairs"),
    (lambda: OBF([2.0 + 1.0j, 0.3]), ValidationError, r"poles must come in complex-conjugate pairs"),
    (lambda: OBF([np.nan]), ValidationError, r"poles must be finite"),
    (lambda: OBF(["a"]), TypeError, r"poles must contain numbers"),
    (lambda: OBF([0.5], n_inf=-1), ValidationError, r"n_inf must be a non-negative integer; got -1"),
    (lambda: OBF([0.5], n_inf=1.5), ValidationError, r"n_inf must be a non-negative integer; got 1\.5"),
    (lambda: OBF([0.5], poles_bounds=(0.5, 1.5)), ValidationError, r"poles_bounds must satisfy 0 <= low < high < 1"),
    (lambda: OBF([0.5], poles_bounds=(0.6, 0.9)), ValidationError,
     r"poles_bounds \(0\.6, 0\.9\) must contain the radii"),
    (lambda: OBF([4.0], poles_bounds=(0.5, 0.9)), ValidationError, r"must contain the radii .*0\.25"),
    (lambda: OBF([0.5], poles_bounds="free"), ValidationError, r"poles_bounds must be a \(low, high\) pair or 'fixed'"),
    (lambda: TC().with_params(foo=1.0), ValidationError, r"unknown hyperparameter 'foo' for TC"),
    (lambda: TC().with_params(scale_bounds=(1.0, 2.0)), ValidationError, r"unknown hyperparameter 'scale_bounds'"),
    (lambda: OBF([0.5]).with_params(n_inf=2), ValidationError, r"unknown hyperparameter 'n_inf' for OBF"),
    (lambda: Ridge().with_params(decay=0.5), ValidationError, r"unknown hyperparameter 'decay' for Ridge"),
    (lambda: (TC() + Ridge()).with_params(k3__scale=1.0), ValidationError, r"unknown hyperparameter 'k3__scale' for TC \+ Ridge; expected one of \['k1__scale', 'k1__decay', 'k2__scale'\]"),
    (lambda: (TC() + Ridge()).with_params(scale=1.0), ValidationError, r"unknown hyperparameter 'scale' for TC \+ Ridge"),
    (lambda: (TC() + Ridge()).with_params(k2__decay=0.5), ValidationError, r"unknown hyperparameter 'k2__decay' for TC \+ Ridge"),
    (lambda: TwoSided(TC(), TC()).with_params(decay=0.5), ValidationError,
     r"unknown hyperparameter 'decay' for TwoSided\(TC, TC\)"),
    (lambda: TC().with_params(decay=1.0), ValidationError, r"decay must be a real number in \(0, 1\)"),
    (lambda: TC(decay_bounds=(0.5, 0.95)).with_params(decay=0.2), ValidationError, r"decay_bounds .* must contain"),
    (lambda: TwoSided(causal=OBF([0.5]), anticausal=TC()), ValidationError,
     r"causal must be a one-sided kernel such as TC, DC or SS; got OBF"),
    (lambda: TwoSided(causal=TC(), anticausal=OBF([2.0])), ValidationError,
     r"anticausal must be a one-sided kernel such as TC, DC or SS; got OBF"),
    (lambda: TwoSided(causal=TC(), anticausal=Ridge()), ValidationError, r"anticausal must be a one-sided .*got Ridge"),
    (lambda: TwoSided(causal=TC() + TC(), anticausal=TC()), ValidationError, r"causal must be a one-sided .*got Sum"),
    (lambda: TwoSided(causal=TC(), anticausal=TwoSided(TC(), TC())), ValidationError, r"got TwoSided"),
    (lambda: Sum(TC(), 3), TypeError, r"k2 must be a Kernel; got int"),
    (lambda: Sum("TC", TC()), TypeError, r"k1 must be a Kernel; got str"),
    (lambda: Sum(TC(), np.eye(3)), TypeError, r"k2 must be a Kernel; got ndarray"),
    (lambda: TC() + 3, TypeError, r"unsupported operand"),
    (lambda: TC() + np.float64(1.0), TypeError, r"unsupported operand"),
]


@pytest.mark.parametrize("make, exc, match", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_input(make, exc, match: str) -> None:
    with pytest.raises(exc, match=match):
        make()


def test_validation_error_is_value_error() -> None:
    with pytest.raises(ValueError):
        TC(decay=1.0)


def test_unknown_name_in_sum_message_lists_full_names() -> None:
    with pytest.raises(ValidationError, match=r"expected one of \['k1__scale', 'k1__decay', 'k2__scale'\]"):
        (TC() + Ridge()).with_params(scale=1.0)
    with pytest.raises(ValidationError, match=r"expected one of \['scale', 'decay'\]"):
        TC().with_params(foo=1.0)


def test_fixed_bounds_and_with_params() -> None:
    k = TC(1.0, 0.7, decay_bounds="fixed")
    hp = {h.name: h for h in k.hyperparameters}
    assert hp["decay"].fixed and not hp["scale"].fixed
    k2 = k.with_params(decay=0.2)  # a fixed value may still be replaced explicitly
    assert k2.decay == 0.2 and k2.decay_bounds == "fixed"


# ------------------------------------------------- regressions of defects found in review


@pytest.mark.parametrize("bounds", [0.5, (0.1, 0.5, 0.9), "free"], ids=["scalar", "triple", "word"])
def test_obf_poles_bounds_not_a_pair(bounds) -> None:
    with pytest.raises(ValidationError, match=r"poles_bounds must be a \(low, high\) pair or 'fixed'"):
        OBF([0.3], poles_bounds=bounds)


def test_to_dict_is_strict_json_for_fixed_scale() -> None:
    json.dumps(TC(scale_bounds="fixed").to_dict(), allow_nan=False)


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
decays = st.floats(min_value=0.05, max_value=0.99)
corrs = st.floats(min_value=-0.95, max_value=0.95)
windows = st.builds(LagWindow, st.integers(0, 12), st.integers(0, 12))


@st.composite
def standard_kernels(draw) -> Kernel:
    kind = draw(st.sampled_from(["TC", "DC", "SS", "Ridge", "TwoSided"]))
    if kind == "TC":
        return TC(draw(scales), draw(decays))
    if kind == "DC":
        return DC(draw(scales), draw(decays), draw(corrs))
    if kind == "SS":
        return SS(draw(scales), draw(decays))
    if kind == "Ridge":
        return Ridge(draw(scales))
    one_sided = st.one_of(
        st.builds(TC, scales, decays), st.builds(DC, scales, decays, corrs), st.builds(SS, scales, decays)
    )
    return TwoSided(causal=draw(one_sided), anticausal=draw(one_sided))


@settings(deadline=None, max_examples=80)
@given(kernel=standard_kernels(), window=windows)
def test_property_standard_kernels_symmetric_psd(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    assert d.shape == (window.n_theta, window.n_theta)
    assert_symmetric_psd(d)
    ac, c = blocks(window)
    if not isinstance(kernel, Ridge):
        assert np.all(d[np.ix_(ac, c)] == 0.0)
    f = kernel.factor(window)
    assert np.all(np.isfinite(f))
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * np.linalg.norm(d)


@settings(deadline=None, max_examples=40)
@given(kernel=standard_kernels(), window=windows, factor=st.floats(0.1, 10.0))
def test_property_round_trip_and_scale(kernel: Kernel, window: LagWindow, factor: float) -> None:
    again = kernel.with_params(**kernel.get_params())
    np.testing.assert_array_equal(again.matrix(window), kernel.matrix(window))
    json.dumps(kernel.to_dict())
    if isinstance(kernel, (TC, DC, SS, Ridge)):
        scaled = kernel.with_params(scale=kernel.scale * factor)
        np.testing.assert_allclose(
            scaled.matrix(window), factor * kernel.matrix(window), rtol=1e-13, atol=1e-300
        )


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


def test_default_bounds_widen_to_contain_the_start() -> None:
    hp = {h.name: h for h in TC(scale=1e12, decay=0.99995).hyperparameters}
    assert hp["scale"].bounds[0] <= 1e12 <= hp["scale"].bounds[1]
    assert hp["decay"].bounds[0] <= 0.99995 <= hp["decay"].bounds[1] < 1.0
    assert {h.name: h.bounds for h in TC().hyperparameters} == {"scale": (1e-10, 1e10), "decay": (1e-4, 0.9999)}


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
