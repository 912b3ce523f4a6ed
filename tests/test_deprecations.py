"""Deprecated spellings of the last release warn and still work (keywords through
:func:`ffid.util.validation.renamed_keyword`, attributes by properties).

Each row of ``RENAMED`` calls a function with the old keyword and with the new
one: the old spelling must warn with a :class:`DeprecationWarning` that names
both, and give the same result. Giving both spellings is a :class:`TypeError`.
(``pyproject.toml`` turns every warning into an error, so the warnings are
caught with :func:`pytest.warns`.) Old module paths: ``test_architecture.py``.
"""

import re

import numpy as np
import pytest

from ffid import KernelFIR, LagWindow, RegressionData, fit_fir
from ffid.estimation.tuning import tune_kernel
from ffid.kernels.basis import orthonormal_basis
from tests.kernels.cases import KERNELS


def _signals(seed=9, n=200):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    return u, np.convolve(u, [0.4, 1.0, 0.3])[1:n + 1] + 0.05 * rng.standard_normal(n)


U, Y = _signals()
W = LagWindow(2, 3)
DATA = RegressionData.from_signals(U, Y, W)
POLES = [0.6 + 0.3j, 0.6 - 0.3j, 1.5]


def _fit(**kw):
    return fit_fir(U, Y, n_ac=2, n_c=3, kernel=KERNELS["tc"], noise_variance=0.01, **kw).coef


def _data(**kw):
    return RegressionData.from_signals(U, Y, W, **kw).R


def _tune(**kw):
    res = tune_kernel(DATA, KERNELS["tc"], **kw)
    return res.criterion, res.value


def _basis(**kw):
    return orthonormal_basis(POLES, n_ac=3, n_c=4, **kw)


def _estimator(**kw):
    est = KernelFIR(n_ac=2, n_c=3, noise_variance=0.01, **kw)
    return est.compression, est.get_params()["compression"], est.fit(U, Y).coef_


#: (id, call, where, old keyword, new keyword, a value other than the default, another value)
RENAMED = [
    ("fit_fir", _fit, "fit_fir", "method", "compression", "gram", "qr"),
    ("RegressionData.from_signals", _data, "RegressionData.from_signals", "method", "compression", "gram", "qr"),
    ("tune_kernel", _tune, "tune_kernel", "method", "criterion", "gcv", "ml"),
    ("orthonormal_basis", _basis, "orthonormal_basis", "method", "construction", "kautz", "statespace"),
    ("KernelFIR", _estimator, "KernelFIR", "method", "compression", "gram", "qr"),
]
renamed = pytest.mark.parametrize("call, where, old, new, value, other", [r[1:] for r in RENAMED],
                                  ids=[r[0] for r in RENAMED])


def _equal(a, b):
    if isinstance(a, tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _equal(x, y)
    else:
        np.testing.assert_array_equal(a, b)


@renamed
def test_the_old_keyword_warns_and_gives_the_same_result(call, where, old, new, value, other):
    message = f"{where}: the keyword '{old}' is deprecated; use '{new}'"
    with pytest.warns(DeprecationWarning, match="^" + re.escape(message) + "$"):
        got = call(**{old: value})
    _equal(got, call(**{new: value}))


@renamed
def test_the_old_and_the_new_keyword_together_are_a_type_error(call, where, old, new, value, other):
    message = f"{where}() got both '{old}' and '{new}'; give '{new}' only"
    with pytest.warns(DeprecationWarning), pytest.raises(TypeError, match="^" + re.escape(message) + "$"):
        call(**{old: other, new: value})  # `value` is never the default: it counts as given


@renamed
def test_an_unknown_keyword_is_still_a_type_error(call, where, old, new, value, other):
    with pytest.raises(TypeError, match=re.escape(f"{where}() got an unexpected keyword argument 'metod'")):
        call(metod=value)


def test_regression_data_method_is_compression():
    for compression in ("qr", "gram"):
        data = RegressionData.from_signals(U, Y, W, compression=compression)
        with pytest.warns(DeprecationWarning, match=r"^RegressionData\.method is deprecated; use "
                                                    r"RegressionData\.compression$"):
            assert data.method == compression


def test_fir_result_method_is_estimator():
    for kernel, estimator in ((None, "ls"), (KERNELS["tc"], "rels")):
        res = fit_fir(U, Y, n_ac=2, n_c=3, kernel=kernel, noise_variance=0.01)
        assert res.estimator == estimator
        with pytest.warns(DeprecationWarning, match=r"^FIRResult\.method is deprecated; use FIRResult\.estimator$"):
            assert res.method == estimator


def test_tuning_result_method_is_criterion():
    for criterion in ("ml", "gcv"):
        res = tune_kernel(DATA, KERNELS["tc"], criterion=criterion)
        with pytest.warns(DeprecationWarning,
                          match=r"^TuningResult\.method is deprecated; use TuningResult\.criterion$"):
            assert res.method == criterion == res.criterion


def test_the_deprecated_spellings_are_not_the_documented_ones():
    """The new names are what get_params and results report (nothing writes the old ones)."""
    assert "method" not in KernelFIR(n_ac=1, n_c=1).get_params()
    assert "compression" in KernelFIR(n_ac=1, n_c=1).get_params()
    res = fit_fir(U, Y, n_ac=2, n_c=3, kernel=KERNELS["tc"], tune="ml")
    assert "method" not in res.to_dict() and "method" not in res.tuning.to_dict()
    assert res.tuning.to_dict()["criterion"] == "ml"
