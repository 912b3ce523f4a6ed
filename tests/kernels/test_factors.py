"""The factor forms a kernel states for the solvers (ffid.kernels.factors)."""

import numpy as np
import pytest
import scipy.linalg

import ffid
from ffid import LagWindow, ValidationError, fit_fir
from ffid.kernels import OBF, Repeated, Ridge
from ffid.kernels.factors import Dense, Diagonalised, LowRank, UpperTriangular, eig_factor
from tests.common import U, Y
from tests.kernels.cases import CASES, KERNELS, ExplicitKernel, case_params, cases, has_upper, kernels


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (0, 4), (3, 0), (5, 7), (40, 30)])
@pytest.mark.parametrize("name", [c.id for c in cases(where=has_upper, blocks=True)])
def test_upper_factor_reproduces_the_kernel_matrix(n_ac, n_c, name):
    """The UpperTriangular factor form: upper triangular, L L^T = D (closed forms against kernel.matrix)."""
    kernel = CASES[name].kernel
    w = LagWindow(n_ac, n_c)
    upper = _upper_form(kernel, w)
    factor = upper.matrix()
    d = kernel.matrix(w)
    assert np.array_equal(np.tril(factor, -1), np.zeros_like(d))
    np.testing.assert_allclose(factor @ factor.T, d, rtol=1e-12, atol=1e-15 * np.abs(d).max())
    n = d.shape[0]
    x = np.random.default_rng(4).standard_normal((n, 3))
    np.testing.assert_allclose(upper.left_multiply(x), factor @ x, rtol=1e-12,
                               atol=1e-14 * np.abs(factor @ x).max())
    a = np.asfortranarray(x.T @ np.eye(n))
    upper.right_multiply(a)
    np.testing.assert_allclose(a, x.T @ factor, rtol=1e-12, atol=1e-14 * np.abs(x.T @ factor).max())


def _upper_form(kernel, w):
    """The kernel's upper-triangular factor form (itself, or the one a Diagonalised form carries), or None."""
    form = kernel.factor_form(w)
    if isinstance(form, Diagonalised):
        return form.upper
    return form if isinstance(form, UpperTriangular) else None


def test_kernels_without_a_closed_form_factor_have_none():
    w = LagWindow(4, 5)
    for kernel in kernels(where=lambda c: not has_upper(c)):
        assert _upper_form(kernel, w) is None


# ------------------------------------------------- the eigendecomposition factor (Dense form)


def test_a_kernel_that_is_not_psd_falls_back_with_a_warning():
    n = LagWindow(1, 3).n_theta
    d = np.eye(n)
    d[0, 0] = -0.5  # not a covariance
    with pytest.warns(ffid.NumericalWarning, match="not positive semi-definite.*negative directions are dropped"):
        res = fit_fir(U, Y, n_ac=1, n_c=3, kernel=ExplicitKernel(d), noise_variance=0.01)
    assert np.all(np.isfinite(res.coef)) and res.coef[0] == 0.0


def test_a_kernel_with_nan_entries_is_an_error():
    d = np.eye(5)
    d[1, 2] = np.nan
    with pytest.raises(ValidationError, match="the kernel matrix must be finite"):
        fit_fir(U, Y, n_ac=1, n_c=3, kernel=ExplicitKernel(d), noise_variance=0.01)


# ------------------------------------------------- UpperTriangular: generators against the formed factor


def _by_definition(n, blocks):
    """``L[i, l] = pre_i (rho_{i+1} ... rho_l) post_l`` for ``i <= l`` within each block, zero elsewhere."""
    out = np.zeros((n, n))
    for lo, hi, pre, rho, post in blocks:
        for i in range(hi - lo):
            for ell in range(i, hi - lo):
                p = 1.0 if pre is None else pre[i]
                out[lo + i, lo + ell] = p * np.prod(rho[i + 1: ell + 1]) * post[ell]
    return out


def _random_blocks(rng):
    """Three blocks: general generators (rho of both signs, one zero), pre None with all-ones rho, a 1x1."""
    rho = rng.uniform(-1.0, 1.0, 5)
    rho[3] = 0.0
    return [
        (0, 5, rng.uniform(0.5, 2.0, 5), rho, rng.uniform(0.5, 2.0, 5)),
        (5, 9, None, np.ones(4), rng.uniform(0.5, 2.0, 4)),
        (9, 10, rng.uniform(0.5, 2.0, 1), rng.uniform(-1.0, 1.0, 1), rng.uniform(0.5, 2.0, 1)),
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_upper_triangular_matrix_and_products_against_the_definition(seed):
    rng = np.random.default_rng(seed)
    blocks = _random_blocks(rng)
    upper = UpperTriangular(blocks)
    assert upper.n == 10
    want = _by_definition(10, blocks)
    assert not np.any(np.tril(want, -1))
    np.testing.assert_allclose(upper.matrix(), want, rtol=1e-14, atol=0)
    for x in (rng.standard_normal(10), rng.standard_normal((10, 3))):
        before = x.copy()
        np.testing.assert_allclose(upper.left_multiply(x), want @ x, rtol=1e-13, atol=1e-14)
        np.testing.assert_array_equal(x, before)  # not in place
    a = np.asfortranarray(rng.standard_normal((4, 10)))
    ref = a @ want
    upper.right_multiply(a)  # in place
    np.testing.assert_allclose(a, ref, rtol=1e-13, atol=1e-14)


def test_upper_triangular_without_blocks_is_empty():
    upper = UpperTriangular([])
    assert upper.n == 0 and upper.matrix().shape == (0, 0)


def _block_diag(*blocks):
    n = sum(b.shape[0] for b in blocks)
    out, at = np.zeros((n, n)), 0
    for b in blocks:
        out[at:at + b.shape[0], at:at + b.shape[0]] = b
        at += b.shape[0]
    return out


ONES = [np.triu(np.ones((k, k))) for k in (3, 2, 1, 4)]


@pytest.mark.parametrize("f, spans", [
    (_block_diag(*ONES), [(0, 3), (3, 5), (5, 6), (6, 10)]),
    (np.triu(np.ones((5, 5))), [(0, 5)]),
    (np.eye(4), [(0, 1), (1, 2), (2, 3), (3, 4)]),
], ids=["four blocks", "one block", "identity"])
def test_all_ones_recognises_block_diagonal_all_ones_triangles(f, spans):
    upper = UpperTriangular.all_ones(f)
    assert upper is not None
    assert [(lo, hi) for lo, hi, *_ in upper.blocks] == spans
    assert all(pre is None and np.all(rho == 1.0) and np.all(post == 1.0) for _, _, pre, rho, post in upper.blocks)
    np.testing.assert_array_equal(upper.matrix(), f)


def _with(f, i, j, value):
    f = f.copy()
    f[i, j] = value
    return f


@pytest.mark.parametrize("f", [
    np.tril(np.ones((4, 4))),                          # lower triangle
    np.ones((3, 3)),                                   # full
    _with(np.triu(np.ones((4, 4))), 0, 2, 2.0),        # an entry other than one
    _with(np.triu(np.ones((4, 4))), 1, 3, 0.0),        # a hole in the triangle
    _with(_block_diag(*ONES[:2]), 0, 4, 1.0),          # a one outside the blocks
    _with(np.triu(np.ones((3, 3))), 2, 0, 1.0),        # below the diagonal
    np.triu(np.ones((4, 4)))[[1, 0, 2, 3]],            # rows permuted
    np.zeros((3, 3)),
], ids=["lower", "full", "two", "hole", "outside blocks", "below diagonal", "permuted", "zero"])
def test_all_ones_refuses_every_other_matrix(f):
    assert UpperTriangular.all_ones(f) is None


# ------------------------------------------------- Dense, LowRank


class _OwnFactor(ExplicitKernel):
    """A kernel with its own factor (a Cholesky factor), counting what is formed."""

    def __init__(self, d):
        super().__init__(d)
        self.calls = {"matrix": 0, "factor": 0}

    def matrix(self, window):
        self.calls["matrix"] += 1
        return self.d

    def factor(self, window):
        self.calls["factor"] += 1
        return np.linalg.cholesky(self.d)


def _spd(seed, n=5):
    a = np.random.default_rng(seed).standard_normal((n, n))
    return a @ a.T + n * np.eye(n)


def test_dense_form_uses_the_kernels_factor_formed_on_request_once():
    kernel = _OwnFactor(_spd(1))
    w = LagWindow(2, 2)
    form = kernel.factor_form(w)
    assert isinstance(form, Dense)
    assert kernel.calls == {"matrix": 0, "factor": 0}
    np.testing.assert_array_equal(form.matrix(), np.linalg.cholesky(kernel.d))
    assert form.matrix() is form.factor
    assert kernel.calls == {"matrix": 0, "factor": 1}
    np.testing.assert_array_equal(form.d, kernel.d)
    assert form.d is form.d  # kept: formed once
    assert kernel.calls == {"matrix": 1, "factor": 1}


def test_dense_form_without_a_factor_takes_the_eigendecomposition():
    v = np.random.default_rng(2).standard_normal((6, 2))
    d = v @ v.T  # rank two
    form = Dense(lambda: d)
    np.testing.assert_array_equal(form.factor, eig_factor(d))
    assert form.factor.shape == (6, 2)
    np.testing.assert_allclose(form.factor @ form.factor.T, d, rtol=1e-12, atol=1e-14)
    # the default of Kernel.factor_form is that form, with the kernel's factor
    kernel = ExplicitKernel(d)
    np.testing.assert_array_equal(kernel.factor_form(LagWindow(2, 3)).matrix(), eig_factor(d))


def test_eig_factor_of_an_empty_matrix():
    assert eig_factor(np.zeros((0, 0))).shape == (0, 0)


@case_params(where=lambda c: c.form is LowRank, blocks=True)
def test_low_rank_scale_of_and_unit(case):
    """OBF and Ridge: D = scale B B^T with B the basis (the identity); sums and block factors: no scale."""
    w = LagWindow(4, 6)
    kernel = case.kernel
    form = kernel.factor_form(w)
    if isinstance(kernel, Repeated) and isinstance(kernel.kernel, (OBF, Ridge)):
        assert form.scale_of == "scale"  # one scale shared by the blocks: D = scale blkdiag(B, B) blkdiag(B, B)^T
        np.testing.assert_array_equal(form.unit, scipy.linalg.block_diag(*[kernel.kernel.factor_form(w).unit] * 2))
        np.testing.assert_allclose(form.factor, np.sqrt(kernel.kernel.scale) * form.unit, rtol=1e-15, atol=0)
    elif isinstance(kernel, (OBF, Ridge)):
        assert form.scale_of == "scale"
        unit = kernel.basis(w) if isinstance(kernel, OBF) else np.eye(w.n_theta)
        np.testing.assert_array_equal(form.unit, unit)
        np.testing.assert_allclose(form.factor, np.sqrt(kernel.scale) * unit, rtol=1e-15, atol=0)
    else:
        assert form.scale_of is None and form.unit is None
    assert form.matrix() is form.factor


def test_low_rank_scale_of_and_unit_go_together():
    f = np.eye(3)
    with pytest.raises(ValueError, match="scale_of and unit go together"):
        LowRank(f, scale_of="scale")
    with pytest.raises(ValueError, match="scale_of and unit go together"):
        LowRank(f, unit=f)
    assert LowRank(f).scale_of is None


@pytest.mark.parametrize("block", [1, 2, 512])
def test_all_ones_reads_rows_in_the_given_order_a_block_at_a_time(block):
    f = np.zeros((6, 6))
    f[:3, :3] = np.triu(np.ones((3, 3)))
    f[3:, 3:] = np.triu(np.ones((3, 3)))
    rows = np.array([2, 1, 0, 3, 4, 5])
    shuffled = np.empty_like(f)
    shuffled[rows] = f  # the rows of f in the order `rows` are f again
    upper = UpperTriangular.all_ones(shuffled, rows, block=block)
    assert upper is not None and [(lo, hi) for lo, hi, *_ in upper.blocks] == [(0, 3), (3, 6)]
    np.testing.assert_array_equal(upper.matrix(), shuffled[rows])
    assert UpperTriangular.all_ones(shuffled, block=block) is None  # not in its own order
    broken = shuffled.copy()
    broken[rows[5], 0] = 1.0  # below the diagonal in the last block of rows
    assert UpperTriangular.all_ones(broken, rows, block=block) is None
