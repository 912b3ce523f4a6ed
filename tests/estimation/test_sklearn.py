"""KernelFIR in scikit-learn: nested kernel parameters, clone, GridSearchCV, score, estimator checks.

KernelFIR takes signals (a 1-D input record), not a feature matrix, so of
``sklearn.utils.estimator_checks`` only the checks that do not feed it 2-D
feature matrices apply; those are run here. (``check_estimators_unfitted``
wants scikit-learn's own NotFittedError class, which ffid cannot raise without
depending on scikit-learn; :func:`test_unfitted_use_raises_not_fitted_error`
checks ffid's, a ValueError and AttributeError like it.)
"""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

sklearn = pytest.importorskip("sklearn")

from sklearn.base import clone  # noqa: E402
from sklearn.model_selection import GridSearchCV, KFold  # noqa: E402
from sklearn.utils import estimator_checks  # noqa: E402

from ffid import TC, KernelFIR, TwoSided, ValidationError, fit_fir  # noqa: E402
from ffid.estimation.fit import NotFittedError  # noqa: E402

THETA = np.array([0.3, 1.0, 0.5, -0.2, 0.1])  # lags -1..3


def _data(n=400, seed=0, noise=0.1):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    padded = np.concatenate([np.zeros(3), u, np.zeros(1)])
    # y(t) = sum_k theta_k u(t - k), k = -1..3
    y = sum(THETA[j] * padded[3 - k: 3 - k + n] for j, k in enumerate(range(-1, 4)))
    return u, y + noise * rng.standard_normal(n)


def _estimator(**kw):
    return KernelFIR(n_ac=2, n_c=6, kernel=TC(scale=1.0, decay=0.8), noise_variance=0.01, **kw)


def test_get_params_deep_exposes_the_kernel_hyperparameters():
    est = _estimator()
    shallow = est.get_params(deep=False)
    deep = est.get_params(deep=True)
    assert "kernel__scale" not in shallow
    assert {k: v for k, v in deep.items() if not k.startswith("kernel__")} == shallow
    assert deep["kernel__scale"] == 1.0 and deep["kernel__decay"] == 0.8
    two = KernelFIR(n_ac=2, n_c=3, kernel=TwoSided(causal=TC(2.0, 0.7), anticausal=TC(0.5, 0.6)))
    assert two.get_params()["kernel__causal__scale"] == 2.0
    assert two.get_params()["kernel__anticausal__decay"] == 0.6
    assert "kernel__scale" not in KernelFIR(n_ac=1, n_c=1).get_params()  # least squares: no kernel


def test_set_params_replaces_the_kernel_by_a_copy_with_the_values():
    kernel = TC(scale=1.0, decay=0.8)
    est = KernelFIR(n_ac=2, n_c=6, kernel=kernel)
    assert est.set_params(kernel__scale=3.0, n_c=4) is est
    assert est.kernel == TC(scale=3.0, decay=0.8) and est.n_c == 4
    assert kernel.scale == 1.0  # kernels are immutable: the given one is unchanged
    with pytest.raises(ValidationError, match="unknown hyperparameter 'nope' for TC"):
        est.set_params(kernel__nope=1.0)
    with pytest.raises(ValidationError, match="unknown parameter 'nope' for KernelFIR"):
        est.set_params(nope=1.0)
    with pytest.raises(ValidationError, match="kernel__scale needs a Kernel; got kernel=None"):
        KernelFIR(n_ac=1, n_c=1).set_params(kernel__scale=1.0)


def test_clone_shares_the_immutable_kernel_and_copies_the_rest():
    est = _estimator(rng=np.random.default_rng(3))
    twin = clone(est)
    assert twin is not est and type(twin) is KernelFIR
    assert twin.kernel is est.kernel  # Kernel.__sklearn_clone__: immutable, so shared
    assert twin.get_params(deep=False).keys() == est.get_params(deep=False).keys()
    assert twin.rng is not est.rng  # a generator is deep-copied, so the clone draws the same numbers
    assert twin.rng.standard_normal() == est.rng.standard_normal()
    u, y = _data()
    np.testing.assert_array_equal(twin.fit(u, y).coef_, est.fit(u, y).coef_)


def test_score_is_r2_on_held_out_data():
    u, y = _data(seed=1)
    u2, y2 = _data(seed=2)
    est = _estimator().fit(u, y)
    y_hat = est.predict(u2)
    r2 = 1.0 - np.sum((y2 - y_hat) ** 2) / np.sum((y2 - y2.mean()) ** 2)
    assert est.score(u2, y2) == pytest.approx(r2, rel=1e-13)
    assert 0.9 < est.score(u2, y2) < 1.0
    # edges="valid": y is compared on the rows t = n_c .. N-1-n_ac of the fit's convention
    valid = KernelFIR(n_ac=2, n_c=6, kernel=TC(1.0, 0.8), noise_variance=0.01, edges="valid").fit(u, y)
    rows = y2[6: y2.size - 2]
    r2v = 1.0 - np.sum((rows - valid.predict(u2)) ** 2) / np.sum((rows - rows.mean()) ** 2)
    assert valid.score(u2, y2) == pytest.approx(r2v, rel=1e-13)
    with pytest.raises(ValidationError, match="not constant"):
        est.score(u2, np.ones_like(y2))


def test_grid_search_over_kernel_hyperparameters_matches_a_manual_search():
    u, y = _data(seed=4, noise=0.3)
    grid = {"kernel__scale": [0.01, 1.0, 100.0], "kernel__decay": [0.3, 0.8]}
    folds = KFold(3)
    search = GridSearchCV(_estimator(), grid, cv=folds).fit(u, y)
    manual = {}
    for scale in grid["kernel__scale"]:
        for decay in grid["kernel__decay"]:
            scores = []
            for train, test in folds.split(u):
                est = _estimator().set_params(kernel__scale=scale, kernel__decay=decay)
                scores.append(est.fit(u[train], y[train]).score(u[test], y[test]))
            manual[(scale, decay)] = np.mean(scores)
    best = max(manual, key=manual.get)
    assert (search.best_params_["kernel__scale"], search.best_params_["kernel__decay"]) == best
    assert search.best_score_ == pytest.approx(manual[best], rel=1e-12)
    assert search.best_estimator_.kernel == TC(scale=best[0], decay=best[1])


def test_fit_does_not_form_the_covariance():
    u, y = _data()
    est = _estimator().fit(u, y)
    assert "cov" not in est.result_.__dict__  # formed on first access only
    cov = est.cov_
    assert cov is est.result_.cov and cov.shape == (9, 9)
    ref = fit_fir(u, y, n_ac=2, n_c=6, kernel=TC(1.0, 0.8), noise_variance=0.01).cov
    np.testing.assert_array_equal(cov, ref)


def test_unfitted_use_raises_not_fitted_error():
    est = _estimator()
    for call in (lambda: est.predict(np.ones(5)), lambda: est.cov_, lambda: est.score(np.ones(5), np.ones(5))):
        with pytest.raises(NotFittedError, match="not fitted yet"):
            call()
    # the same exception is a ValueError and AttributeError (scikit-learn), and a RuntimeError (earlier ffid)
    assert issubclass(NotFittedError, (ValueError)) and issubclass(NotFittedError, AttributeError)
    assert issubclass(NotFittedError, RuntimeError)


def test_fitted_estimator_pickles():
    u, y = _data()
    est = _estimator().fit(u, y)
    back = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(back.predict(u), est.predict(u))
    np.testing.assert_array_equal(back.cov_, est.cov_)


@pytest.mark.parametrize("check", [
    "check_estimator_cloneable",
    "check_estimator_repr",
    "check_get_params_invariance",
    "check_set_params",
    "check_no_attributes_set_in_init",
    "check_parameters_default_constructible",
    "check_mixin_order",
])
def test_scikit_learn_estimator_checks_that_apply(check):
    with warnings.catch_warnings():
        # the checks set parameters to odd values on purpose and may warn about them
        warnings.simplefilter("ignore", UserWarning)
        getattr(estimator_checks, check)("KernelFIR", _estimator())
