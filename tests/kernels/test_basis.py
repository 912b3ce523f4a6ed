"""Real non-causal orthonormal basis functions (paper eq. 6-7; ffid.kernels.basis)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from ffid.util.validation import ValidationError
from ffid.kernels.basis import _statespace_realization, orthonormal_basis, split_poles

METHODS = ("statespace", "kautz")

# Paper Case I kernel poles (section VI-A), each pair repeated twice; the
# anti-causal ones are given by their location outside the unit circle
# (paper note 2).
CASE_I = [0.895 + 0.285j, 0.895 - 0.285j] * 2 + [1.054 + 0.153j, 1.054 - 0.153j] * 2


def pair(r: float, angle: float) -> list[complex]:
    p = r * np.exp(1j * angle)
    return [p, np.conj(p)]


def ortho_error(Psi: np.ndarray) -> float:
    return float(np.abs(Psi.T @ Psi - np.eye(Psi.shape[1])).max())


def kernel(Psi: np.ndarray) -> np.ndarray:
    return Psi @ Psi.conj().T


def random_poles(rng: np.random.Generator) -> list[complex]:
    """A random conjugate-closed pole set with real/complex, inside/outside
    poles and occasional repetitions."""
    poles: list[complex] = []
    for _ in range(rng.integers(1, 6)):
        r = rng.uniform(0.2, 0.9)
        if rng.random() < 0.5:
            r = 1.0 / r  # outside the unit circle
        if rng.random() < 0.3:
            new = [complex(r * rng.choice([-1.0, 1.0]))]
        else:
            new = pair(r, rng.uniform(0.05, np.pi - 0.05))
        poles += new * int(rng.integers(1, 4))
    return poles


# --------------------------------------------------------------------------
# split_poles
# --------------------------------------------------------------------------


def test_split_poles_location_convention():
    xi_s, xi_u = split_poles([0.5, 2.0 + 1.0j, 2.0 - 1.0j, -4.0, 0.3 - 0.2j, 0.3 + 0.2j])
    np.testing.assert_allclose(xi_s, [0.5, 0.3 + 0.2j, 0.3 - 0.2j], rtol=0, atol=1e-15)
    q = 1.0 / (2.0 - 1.0j)  # upper member of 1/p for the pair 2 +- 1i
    np.testing.assert_allclose(xi_u, [q, np.conj(q), -0.25], rtol=0, atol=1e-15)
    # Each complex value is followed by its exact conjugate.
    assert xi_u[1] == np.conj(xi_u[0]) and xi_u[0].imag > 0
    assert xi_s[2] == np.conj(xi_s[1])
    assert np.all(np.abs(xi_u) < 1)


def test_split_poles_empty():
    xi_s, xi_u = split_poles([])
    assert xi_s.shape == (0,) and xi_u.shape == (0,)
    assert xi_s.dtype == np.complex128 and xi_u.dtype == np.complex128


# --------------------------------------------------------------------------
# Shapes, supports, column order
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_shape_and_supports(method):
    n_ac, n_c, n_inf = 7, 9, 2
    poles = [0.8, 1.25] + pair(0.9, 0.4) + pair(1.3, 1.1)
    Psi = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, n_inf=n_inf, construction=method)
    n_anti, n_caus = n_inf + 3, 3
    assert Psi.shape == (n_ac + n_c + 1, n_anti + n_caus)
    assert Psi.dtype == np.float64
    lags = np.arange(-n_ac, n_c + 1)
    # Anti-causal columns first, and zero at k >= 1 (exactly).
    assert np.all(Psi[lags >= 1, :n_anti] == 0.0)
    # Causal columns last, and zero at k <= 0 (exactly).
    assert np.all(Psi[lags <= 0, n_anti:] == 0.0)
    # Every function is non-trivial on the window.
    assert np.all(np.abs(Psi).max(axis=0) > 0.1)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("extra", [[], [1.5, -3.0] + pair(1.2, 0.7)])
def test_at_infinity_functions_are_unit_impulses(method, extra):
    n_ac, n_c, n_inf = 5, 4, 3
    Psi = orthonormal_basis(extra + [0.5], n_ac=n_ac, n_c=n_c, n_inf=n_inf, construction=method)
    lags = np.arange(-n_ac, n_c + 1)
    for j in range(n_inf):
        expected = (lags == -j).astype(float)
        np.testing.assert_array_equal(Psi[:, j], expected)


@pytest.mark.parametrize("method", METHODS)
def test_only_at_infinity(method):
    Psi = orthonormal_basis([], n_ac=3, n_c=2, n_inf=2, construction=method)
    expected = np.zeros((6, 2))
    expected[3, 0] = 1.0  # k = 0
    expected[2, 1] = 1.0  # k = -1
    np.testing.assert_array_equal(Psi, expected)


@pytest.mark.parametrize("method", METHODS)
def test_first_order_closed_form(method):
    """phi_c(k) = sqrt(1-a^2) a^(k-1), k >= 1; phi_ac(k) = sqrt(1-x^2) x^(-k),
    k <= 0, for x = 1/p (the expansion of sqrt(1-x^2)/(1 - x z), eq. 6)."""
    a, p = 0.7, -2.5
    x = 1.0 / p
    n = 30
    Psi = orthonormal_basis([a, p], n_ac=n, n_c=n, construction=method)
    k = np.arange(-n, n + 1)
    anti = np.where(k <= 0, np.sqrt(1 - x**2) * x ** (-np.minimum(k, 0)), 0.0)
    caus = np.where(k >= 1, np.sqrt(1 - a**2) * a ** (np.maximum(k, 1) - 1), 0.0)
    np.testing.assert_allclose(Psi[:, 0], anti, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Psi[:, 1], caus, rtol=0, atol=1e-15)


def test_zero_length_sides():
    Psi = orthonormal_basis([0.5, 2.0], n_ac=0, n_c=0)
    # Only k = 0: the anti-causal function of 2.0 has value sqrt(1 - 1/4) there.
    np.testing.assert_allclose(Psi, [[np.sqrt(0.75), 0.0]], rtol=0, atol=1e-15)


# --------------------------------------------------------------------------
# Orthonormality over long windows
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "poles, n_inf",
    [
        pytest.param(CASE_I, 2, id="case-I+inf2"),
        pytest.param(
            [0.9, -0.5, 0.0, 1.1, -2.0, 1.5] + pair(0.8, 2.0) + pair(1.3, 0.5), 1, id="mixed-real"
        ),
        pytest.param(pair(0.93, 0.6) * 8, 0, id="causal-pair-x8"),
        pytest.param(pair(1 / 0.93, 0.6) * 8 + [0.85] * 8, 0, id="anticausal-pair-x8+real-x8"),
    ],
)
def test_orthonormal_long_window(method, poles, n_inf):
    Psi = orthonormal_basis(poles, n_ac=3000, n_c=3000, n_inf=n_inf, construction=method)
    assert Psi.shape[1] == len(poles) + n_inf
    assert ortho_error(Psi) < 1e-12


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("side", ["causal", "anticausal"])
def test_orthonormal_pole_near_unit_circle(method, side):
    """Radius 0.999: the energy outside the window is ~0.999^(2n); 60000 lags
    on the pole's side make it negligible, a short window does not."""
    r = 0.999 if side == "causal" else 1 / 0.999
    poles = pair(r, 0.05) + [0.5 if side == "causal" else 2.0]
    long = 60000
    n_ac, n_c = (10, long) if side == "causal" else (long, 10)
    Psi = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, construction=method)
    assert ortho_error(Psi) < 1e-12
    # The restriction to a short window is not orthonormal (documented).
    short = orthonormal_basis(poles, n_ac=500, n_c=500, construction=method)
    assert ortho_error(short) > 1e-3


@pytest.mark.parametrize("poles", [CASE_I, [0.3, -0.99] + pair(0.99, 2.5) + pair(1.7, 0.3) * 3])
def test_statespace_realization_is_input_normal(poles):
    """[A B] has orthonormal rows (controllability Gramian I), poles of A = xi."""
    for xi in split_poles(poles):
        A, B = _statespace_realization(xi)
        AB = np.column_stack([A, B])
        np.testing.assert_allclose(AB @ AB.T, np.eye(xi.size), rtol=0, atol=1e-14)
        # Eigenvalues of A are the parameters (compared through the
        # characteristic polynomial: repeated eigenvalues are ill-conditioned).
        np.testing.assert_allclose(np.poly(A), np.poly(xi).real, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------
# Kernel D = Psi Psi^T (eq. 7)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "poles, n_inf", [(CASE_I, 2), ([0.9] * 3 + pair(1.2, 1.0) * 2, 3), ([], 4)]
)
def test_kernel_rank(method, poles, n_inf):
    Psi = orthonormal_basis(poles, n_ac=200, n_c=200, n_inf=n_inf, construction=method)
    D = kernel(Psi)
    assert np.linalg.matrix_rank(D) == len(poles) + n_inf


def test_methods_agree_case_I():
    kw = dict(n_ac=200, n_c=200, n_inf=2)
    D_ss = kernel(orthonormal_basis(CASE_I, construction="statespace", **kw))
    D_k = kernel(orthonormal_basis(CASE_I, construction="kautz", **kw))
    assert np.abs(D_ss - D_k).max() < 1e-12


@pytest.mark.parametrize("seed", range(8))
def test_methods_agree_random(seed):
    rng = np.random.default_rng(seed)
    poles = random_poles(rng)
    kw = dict(
        n_ac=int(rng.integers(0, 300)),
        n_c=int(rng.integers(0, 300)),
        n_inf=int(rng.integers(0, 3)),
    )
    D_ss = kernel(orthonormal_basis(poles, construction="statespace", **kw))
    D_k = kernel(orthonormal_basis(poles, construction="kautz", **kw))
    assert np.abs(D_ss - D_k).max() < 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_kernel_invariant_to_pole_order(seed):
    rng = np.random.default_rng(100 + seed)
    poles = random_poles(rng) + [0.5]
    # Permute single poles; as_poles re-pairs the conjugates.
    perm = rng.permutation(len(poles))
    shuffled = [poles[i] for i in perm]
    kw = dict(n_ac=150, n_c=150, n_inf=1)
    D1 = kernel(orthonormal_basis(poles, **kw))
    D2 = kernel(orthonormal_basis(shuffled, construction="kautz", **kw))
    assert np.abs(D1 - D2).max() < 1e-12


# --------------------------------------------------------------------------
# Independent references: complex Takenaka--Malmquist functions
# --------------------------------------------------------------------------


def complex_tm_causal(xi: np.ndarray, n: int) -> np.ndarray:
    """Complex TM functions of eq. (6), k > 0, with the corrected all-pass of
    paper note 3, prod_{m<k} (1 - conj(xi_m) z)/(z - xi_m); values at lags
    1..n, by complex lfilter (coefficients in z^-1)."""
    out = np.empty((n, xi.size), dtype=complex)
    sig = np.zeros(n + 1, dtype=complex)
    sig[0] = 1.0
    for j, x in enumerate(xi):
        a = [1.0, -x]
        # sqrt(1-|x|^2)/(z - x) = sqrt(1-|x|^2) z^-1 / (1 - x z^-1)
        out[:, j] = scipy.signal.lfilter([0.0, np.sqrt(1 - abs(x) ** 2)], a, sig)[1:]
        # (1 - conj(x) z)/(z - x) = (z^-1 - conj(x)) / (1 - x z^-1)
        sig = scipy.signal.lfilter([-np.conj(x), 1.0], a, sig)
    return out


def complex_tm_basis(poles, n_ac: int, n_c: int, n_inf: int) -> np.ndarray:
    xi_s, xi_u = split_poles(poles)
    xi_ac = np.concatenate([np.zeros(n_inf), xi_u])
    Psi = np.zeros((n_ac + n_c + 1, xi_ac.size + xi_s.size), dtype=complex)
    Psi[: n_ac + 1, : xi_ac.size] = complex_tm_causal(xi_ac, n_ac + 1)[::-1]
    Psi[n_ac + 1 :, xi_ac.size :] = complex_tm_causal(xi_s, n_c)
    return Psi


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", [None, 0, 1, 2, 3])
def test_matches_complex_takenaka_malmquist(method, seed):
    if seed is None:
        poles, n_inf = CASE_I, 2
    else:
        rng = np.random.default_rng(200 + seed)
        poles, n_inf = random_poles(rng) + [0.6], int(rng.integers(0, 3))
    n_ac, n_c = 250, 250
    Pc = complex_tm_basis(poles, n_ac, n_c, n_inf)
    Pr = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, n_inf=n_inf, construction=method)
    Dc = kernel(Pc)
    assert np.abs(Dc.imag).max() < 1e-12
    assert np.abs(Dc - kernel(Pr)).max() < 1e-12


def test_matches_eq6_frequency_domain():
    """Evaluate eq. (6) (both branches, conjugated all-passes of paper note 3)
    on the unit circle and invert with an FFT: an independent check of the
    lag convention and of the anti-causal time reversal."""
    xi_s, xi_u = split_poles(CASE_I + [0.5, -1.6])
    xi_u = np.concatenate([[0.0, 0.0], xi_u])  # n_inf = 2, zeros first
    N = 2**15
    z = np.exp(2j * np.pi * np.arange(N) / N)
    cols = []
    ap = np.ones(N, dtype=complex)
    for x in xi_u:  # k <= 0 branch
        cols.append(np.sqrt(1 - abs(x) ** 2) / (1 - x * z) * ap)
        ap = ap * (z - np.conj(x)) / (1 - x * z)
    ap = np.ones(N, dtype=complex)
    for x in xi_s:  # k > 0 branch
        cols.append(np.sqrt(1 - abs(x) ** 2) / (z - x) * ap)
        ap = ap * (1 - np.conj(x) * z) / (z - x)
    # h(k) = (1/N) sum_w Psi(e^{iw}) e^{iwk}: the coefficient of z^-k.
    H = np.fft.ifft(np.array(cols), axis=1).T
    n_ac, n_c = 300, 300
    lags = np.arange(-n_ac, n_c + 1)
    Pc = H[lags % N]
    Pr = orthonormal_basis(CASE_I + [0.5, -1.6], n_ac=n_ac, n_c=n_c, n_inf=2)
    assert np.abs(kernel(Pc) - kernel(Pr)).max() < 1e-12
    # The at-infinity functions are the impulses at k = 0 and k = -1.
    np.testing.assert_allclose(Pc[:, :2], Pr[:, :2], rtol=0, atol=1e-12)


# --------------------------------------------------------------------------
# Span: rational systems with poles among the basis poles are reproduced
# --------------------------------------------------------------------------


def two_sided_response(lags: np.ndarray) -> np.ndarray:
    """Bounded two-sided impulse response of
    1/(z - 0.8) + 0.5/(z - 0.8)^2 + 1/((z - p)(z - conj p)) - 1/(z + 2) + 2 + 3 z
    with p = 1.3 e^{0.7i}: poles inside expand causally, poles outside
    anti-causally, the polynomial part gives taps at k = 0 and k = -1."""
    k = lags
    h = np.zeros(k.size)
    c = k >= 1
    h[c] += 0.8 ** (k[c] - 1)
    c2 = k >= 2
    h[c2] += 0.5 * (k[c2] - 1) * 0.8 ** (k[c2] - 2)
    a = k <= 0
    # r/(z - q) with |q| > 1 = -r sum_{j>=0} q^-(j+1) z^j: value -r q^-(1-k), k <= 0.
    p = 1.3 * np.exp(0.7j)
    r = 1.0 / (p - np.conj(p))
    h[a] += (-r * p ** (-(1.0 - k[a])) - np.conj(r) * np.conj(p) ** (-(1.0 - k[a]))).real
    h[a] -= -((-2.0) ** (-(1.0 - k[a])))
    h[k == 0] += 2.0
    h[k == -1] += 3.0
    return h


@pytest.mark.parametrize("method", METHODS)
def test_span_reproduces_rational_system(method):
    n_ac, n_c = 400, 400
    lags = np.arange(-n_ac, n_c + 1)
    h = two_sided_response(lags)
    poles = [0.8, 0.8, -2.0] + pair(1.3, 0.7)
    Psi = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, n_inf=2, construction=method)
    coef, *_ = np.linalg.lstsq(Psi, h, rcond=None)
    assert np.abs(Psi @ coef - h).max() < 1e-10
    # Without the double pole or without the improper part, it is not.
    for bad_poles, bad_inf in [([0.8, -2.0] + pair(1.3, 0.7), 2), (poles, 1)]:
        Psi = orthonormal_basis(bad_poles, n_ac=n_ac, n_c=n_c, n_inf=bad_inf, construction=method)
        coef, *_ = np.linalg.lstsq(Psi, h, rcond=None)
        assert np.abs(Psi @ coef - h).max() > 1e-3


# --------------------------------------------------------------------------
# Property test
# --------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_ac=st.integers(0, 40),
    n_c=st.integers(0, 40),
    n_inf=st.integers(0, 3),
)
def test_property_shapes_supports_and_methods(seed, n_ac, n_c, n_inf):
    rng = np.random.default_rng(seed)
    poles = random_poles(rng)  # never empty
    xi_s, xi_u = split_poles(poles)
    n_anti = n_inf + xi_u.size
    Ps = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, n_inf=n_inf)
    Pk = orthonormal_basis(poles, n_ac=n_ac, n_c=n_c, n_inf=n_inf, construction="kautz")
    assert Ps.shape == Pk.shape == (n_ac + n_c + 1, n_anti + xi_s.size)
    assert np.all(np.isfinite(Ps))
    assert np.all(Ps[n_ac + 1 :, :n_anti] == 0) and np.all(Ps[: n_ac + 1, n_anti:] == 0)
    # On a finite window the restriction has Gram matrix <= I.
    assert np.linalg.eigvalsh(Ps.T @ Ps).max() < 1 + 1e-12
    assert np.abs(kernel(Ps) - kernel(Pk)).max() < 1e-12


# --------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "poles, kwargs, pattern",
    [
        ([1.0], {}, r"poles must lie off the unit circle"),
        ([np.exp(0.3j), np.exp(-0.3j)], {}, r"poles must lie off the unit circle"),
        ([0.5 + 0.2j], {}, r"poles must come in complex-conjugate pairs"),
        ([0.5, np.nan], {}, r"poles must be finite"),
        ([0.5], {"n_inf": -1}, r"n_inf must be a non-negative integer; got -1"),
        ([0.5], {"n_inf": 1.5}, r"n_inf must be a non-negative integer"),
        ([0.5], {"n_ac": -2}, r"n_ac must be a non-negative integer; got -2"),
        ([0.5], {"n_c": -1}, r"n_c must be a non-negative integer; got -1"),
        ([0.5], {"construction": "fft"}, r"construction must be one of 'statespace', 'kautz'; got 'fft'"),
        ([], {}, r"poles and n_inf must give at least one basis function"),
        ([], {"n_inf": 0}, r"got no poles and n_inf=0"),
    ],
)
def test_errors(poles, kwargs, pattern):
    kw = dict(n_ac=5, n_c=5) | kwargs
    with pytest.raises(ValidationError, match=pattern):
        orthonormal_basis(poles, **kw)


@pytest.mark.parametrize("poles", [[1.0], [0.5 + 0.2j], [np.inf]])
def test_split_poles_errors(poles):
    with pytest.raises(ValidationError, match=r"^poles must"):
        split_poles(poles)


# --------------------------------------------------------------------------
# Poles near the unit circle, repeated poles (issue 7)
# --------------------------------------------------------------------------


def _gram_error(psi):
    return np.abs(psi.T @ psi - np.eye(psi.shape[1])).max()


@pytest.mark.parametrize("radius", [0.999, 0.9999])
@pytest.mark.parametrize("method", ["statespace", "kautz"])
def test_poles_near_the_unit_circle_are_orthonormal_on_a_long_window(radius, method):
    """Decision: no error and no warning for a short window (the kernel is the
    restriction of the infinite-axis kernel, basis.py Notes); on a window long
    enough for the tail, ``|xi|^(2 n) < 1e-15``, the functions are orthonormal."""
    poles = [radius, radius * np.exp(0.3j), radius * np.exp(-0.3j), 1 / radius]
    n = int(np.ceil(np.log(1e-15) / (2 * np.log(radius)))) + 200  # ~17 k / 173 k lags
    psi = orthonormal_basis(poles, n_ac=n, n_c=n, construction=method)
    assert np.all(np.isfinite(psi))
    assert _gram_error(psi) < 1e-9
    # on a short window: finite, and the energy of each function is at most one
    short = orthonormal_basis(poles, n_ac=20, n_c=20, construction=method)
    assert np.all(np.isfinite(short)) and np.all(np.sum(short**2, axis=0) <= 1 + 1e-12)


@pytest.mark.parametrize("method", ["statespace", "kautz"])
def test_a_pole_pair_repeated_eight_times(method):
    pair = [0.8 * np.exp(0.4j), 0.8 * np.exp(-0.4j)]
    psi = orthonormal_basis(pair * 8 + [0.6] * 8, n_ac=0, n_c=600, construction=method)
    assert psi.shape == (601, 24)
    assert _gram_error(psi) < 1e-10
    other = orthonormal_basis(pair * 8 + [0.6] * 8, n_ac=0, n_c=600,
                              construction="kautz" if method == "statespace" else "statespace")
    np.testing.assert_allclose(psi @ psi.T, other @ other.T, atol=1e-10)
