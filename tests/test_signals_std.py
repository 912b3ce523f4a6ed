"""The standard deviation of a feedforward signal under the covariance of its filter
(FeedforwardSignal.std, ffid.signals.convolution_std)."""

import pickle

import numpy as np
import pytest

import ffid
import ffid.signals
from ffid.feedforward import apply_fir
from ffid.kernels import TC
from ffid.signals import convolution_std
from tests.common import U, Y


def _direct_std(r, cov, n_ac, t):
    """sqrt(diag(Phi_r Cov Phi_r^T)) with Phi_r formed row by row: phi_t = r(t - k), k = -n_ac..n_c."""
    lags = np.arange(-n_ac, cov.shape[0] - n_ac)
    phi = np.zeros((t.size, lags.size))
    for i, ti in enumerate(t):
        for j, k in enumerate(lags):
            if 0 <= ti - k < r.size:
                phi[i, j] = r[ti - k]
    return np.sqrt(np.clip(np.diag(phi @ cov @ phi.T), 0.0, None))


def _psd(rng, n, rank):
    a = rng.standard_normal((n, rank))
    return a @ a.T


class _Filter:
    """A filter object with lags, coef and a covariance that counts its reads."""

    def __init__(self, coef, n_ac, cov):
        self.coef = np.asarray(coef, dtype=float)
        self.lags = np.arange(-n_ac, self.coef.size - n_ac)
        self._cov = cov
        self.reads = 0

    @property
    def cov(self):
        self.reads += 1
        return self._cov


@pytest.mark.parametrize("n_ac, n_c, rank", [(0, 0, 1), (3, 4, 8), (3, 4, 2), (0, 6, 7), (5, 0, 3), (6, 9, 16)])
def test_equals_the_direct_diagonal_of_phi_cov_phi(n_ac, n_c, rank):
    rng = np.random.default_rng([31, n_ac, n_c, rank])
    n = n_ac + n_c + 1
    cov = _psd(rng, n, min(rank, n))  # full rank when rank >= n, else low rank
    r = rng.standard_normal(37)
    ff = apply_fir(rng.standard_normal(n), r, n_ac=n_ac, cov=cov)
    want = _direct_std(r, cov, n_ac, ff.t)
    np.testing.assert_allclose(ff.std, want, rtol=1e-10, atol=1e-12 * want.max())
    np.testing.assert_allclose(convolution_std(r, cov), want, rtol=1e-10, atol=1e-12 * want.max())
    clipped = apply_fir(ff.values[:n], r, n_ac=n_ac, cov=cov, clip=True)  # any coefficients: std ignores them
    np.testing.assert_array_equal(clipped.t, np.arange(r.size))
    np.testing.assert_array_equal(clipped.std, ff.std[n_ac:n_ac + r.size])
    np.testing.assert_array_equal(ff.clip().std, ff.std[(ff.t >= 0) & (ff.t < r.size)])


def test_zero_covariance_and_zero_reference_give_zero_std():
    ff = apply_fir([1.0, 2.0, 3.0], np.arange(5.0), n_ac=1, cov=np.zeros((3, 3)))
    np.testing.assert_array_equal(ff.std, np.zeros(7))
    np.testing.assert_array_equal(ff.lower(), ff.values)
    np.testing.assert_array_equal(convolution_std(np.zeros(4), np.eye(2)), np.zeros(5))


def test_a_diagonal_covariance_has_a_closed_form():
    # Cov = diag(s): var(t) = sum_k s_k r(t - k)^2, the convolution of r^2 with s
    rng = np.random.default_rng(5)
    s = rng.uniform(0.1, 2.0, 6)
    r = rng.standard_normal(30)
    np.testing.assert_allclose(convolution_std(r, np.diag(s)), np.sqrt(np.convolve(r**2, s)), rtol=1e-12)


def test_blocks_of_columns_give_the_same_std(monkeypatch):
    rng = np.random.default_rng(8)
    cov = _psd(rng, 9, 9)
    r = rng.standard_normal(200)
    whole = convolution_std(r, cov)
    monkeypatch.setattr(ffid.signals, "_BLOCK_BYTES", 1)  # one column per block
    np.testing.assert_allclose(convolution_std(r, cov), whole, rtol=1e-12)


def test_monte_carlo_draws_of_theta_have_that_std():
    rng = np.random.default_rng(12)
    n_ac, n = 2, 6
    cov = _psd(rng, n, 3) / 3
    coef = rng.standard_normal(n)
    r = np.sin(np.linspace(0, 3, 25))
    ff = apply_fir(coef, r, n_ac=n_ac, cov=cov)
    thetas = rng.multivariate_normal(coef, cov, size=4000, method="eigh")
    draws = np.array([np.convolve(r, th) for th in thetas])
    np.testing.assert_allclose(draws.mean(axis=0), ff.values, atol=4 * ff.std.max() / np.sqrt(4000))
    np.testing.assert_allclose(draws.std(axis=0), ff.std, rtol=0.06, atol=1e-12)


def test_a_fitted_result_gives_its_std_lazily():
    res = ffid.fit_fir(U, Y, n_ac=2, n_c=4, kernel=TC(scale=1.0, decay=0.6), noise_variance=0.01)
    r = np.cos(np.linspace(0, 4, 60))
    ff = res.feedforward(r)
    np.testing.assert_allclose(ff.std, _direct_std(r, res.cov, 2, ff.t), rtol=1e-10)
    filt = _Filter(res.coef, 2, res.cov)
    lazy = apply_fir(filt, r)
    assert filt.reads == 0  # applying the filter does not touch its covariance
    np.testing.assert_allclose(lazy.std, ff.std, rtol=1e-12)
    assert filt.reads == 1 and lazy.std is lazy.std  # read once, then kept
    # an explicit covariance replaces the filter's own
    np.testing.assert_allclose(apply_fir(res, r, cov=4 * res.cov).std, 2 * ff.std, rtol=1e-12)


def test_a_model_without_covariance_has_no_std_and_no_band():
    import dataclasses

    ls = ffid.fit_fir(U, Y, n_ac=1, n_c=2)   # least squares has its covariance: a band like any other
    ff_ls = apply_fir(ls, np.ones(10))
    np.testing.assert_allclose(ff_ls.std, _direct_std(np.ones(10), ls.cov, 1, ff_ls.t), rtol=1e-9)
    res = dataclasses.replace(ls, cov_source=None, band_method=None)   # as read from a file without it
    ff = apply_fir(res, np.ones(10))
    assert res.cov is None and ff.std is None and ff.std_on([0, 1]) is None
    assert "std" not in ff.to_dict()
    with pytest.raises(ValueError, match="no standard deviation: its filter has no covariance.*--save-cov"):
        ff.lower()
    assert apply_fir([1.0, 2.0], [1.0], n_ac=0).std is None  # an array without cov=


def test_band_edges_to_dict_and_pickle():
    cov = np.diag([0.25, 1.0])
    ff = apply_fir([1.0, 2.0], [1.0, -1.0, 2.0], n_ac=1, cov=cov)
    want = np.sqrt(np.convolve([1.0, 1.0, 4.0], [0.25, 1.0]))
    np.testing.assert_allclose(ff.std, want, rtol=1e-12)
    np.testing.assert_allclose(ff.upper(), ff.values + 1.96 * want, rtol=1e-12)
    np.testing.assert_allclose(ff.lower(3.0), ff.values - 3.0 * want, rtol=1e-12)
    np.testing.assert_allclose(ff.std_on([-2, -1, 2, 3]), [0.0, want[0], want[-1], 0.0], rtol=1e-12)
    assert ff.to_dict()["std"] == ff.std.tolist()
    back = pickle.loads(pickle.dumps(ff))
    np.testing.assert_array_equal(back.std, ff.std)
    with pytest.raises(ValueError):
        ff.std[0] = 1.0  # read-only
    with pytest.raises(ValueError, match="band must be a positive finite number; got -1"):
        ff.upper(-1)


@pytest.mark.parametrize(
    "cov, pattern",
    [
        (np.eye(2), r"cov must be an 3x3 matrix \(n_theta of the filter\); got shape \(2, 2\)"),
        (np.ones(3), r"cov must be an 3x3 matrix .*got shape \(3,\)"),
        (np.triu(np.ones((3, 3))), "cov must be symmetric"),
        (np.diag([1.0, -0.5, 1.0]), "cov must be positive semi-definite; got an eigenvalue -0.5"),
        (-np.eye(3), "cov must be positive semi-definite"),
        (np.full((3, 3), np.nan), "cov must be finite"),
    ],
)
def test_bad_covariances_are_rejected(cov, pattern):
    with pytest.raises(ValueError, match=pattern):
        apply_fir([1.0, 2.0, 3.0], [1.0, 2.0], n_ac=1, cov=cov)


def test_convolution_std_checks_its_arguments():
    with pytest.raises(ValueError, match=r"cov must be a non-empty square matrix; got shape \(2, 3\)"):
        convolution_std([1.0], np.ones((2, 3)))
    with pytest.raises(ValueError, match="rtol must be a positive finite number"):
        convolution_std([1.0], np.eye(2), rtol=0)
    # a larger rtol drops the small direction: what is left is the large one
    np.testing.assert_allclose(convolution_std([1.0], np.diag([1.0, 1e-6]), rtol=1e-3), [1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("rank", [1, 3, 9])
def test_the_factor_reproduces_the_covariance_with_as_many_columns_as_its_rank(rank):
    cov = _psd(np.random.default_rng([2, rank]), 9, rank)
    c = ffid.signals._covariance_factor(cov, "cov")
    assert c.shape == (9, rank)  # Cholesky when positive definite, else the eigenvectors kept
    np.testing.assert_allclose(c @ c.T, cov, atol=1e-12 * np.abs(cov).max())
