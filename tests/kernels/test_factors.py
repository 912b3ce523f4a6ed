"""The factor forms a kernel states for the solvers (ffid.kernels.factors)."""

import numpy as np
import pytest

import ffid
from ffid import LagWindow, ValidationError, fit_fir
from ffid.kernels.factors import Diagonalised, UpperTriangular
from tests.common import U, Y
from tests.kernels.cases import KERNELS, ExplicitKernel, cases, has_upper, kernels


@pytest.mark.parametrize("n_ac, n_c", [(0, 0), (0, 4), (3, 0), (5, 7), (40, 30)])
@pytest.mark.parametrize("name", [c.id for c in cases(where=has_upper)])
def test_upper_factor_reproduces_the_kernel_matrix(n_ac, n_c, name):
    """The UpperTriangular factor form: upper triangular, L L^T = D (closed forms against kernel.matrix)."""
    kernel = KERNELS[name]
    w = LagWindow(n_ac, n_c)
    upper = _upper_form(kernel, w)
    factor = upper.matrix()
    d = kernel.matrix(w)
    assert np.array_equal(np.tril(factor, -1), np.zeros_like(d))
    np.testing.assert_allclose(factor @ factor.T, d, rtol=1e-12, atol=1e-15 * np.abs(d).max())
    x = np.random.default_rng(4).standard_normal((w.n_theta, 3))
    np.testing.assert_allclose(upper.left_multiply(x), factor @ x, rtol=1e-12,
                               atol=1e-14 * np.abs(factor @ x).max())
    a = np.asfortranarray(x.T @ np.eye(w.n_theta))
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
