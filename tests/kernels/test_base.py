"""Declared hyperparameters, their bounds and validation, and the sum of kernels (ffid.kernels.base)."""

from __future__ import annotations

import numpy as np
import pytest

from ffid.kernels import DC, OBF, SS, TC, Ridge, Sum, TwoSided
from ffid.regression import LagWindow
from ffid.util.validation import ValidationError
from tests.kernels.cases import KERNELS, OBF_POLES, WINDOWS, pair


def test_hyperparameter_kinds_and_fixed_flags() -> None:
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["dc-negative-corr"].hyperparameters}
    assert kinds == {
        "scale": ("positive", False),
        "decay": ("unit", False),
        "corr": ("correlation", False),
    }
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["tc-fixed"].hyperparameters}
    assert kinds == {"scale": ("positive", True), "decay": ("unit", True)}
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["obf-mixed"].hyperparameters}
    assert kinds == {"scale": ("positive", False), "poles": ("poles", True)}
    kinds = {h.name: (h.kind, h.fixed) for h in KERNELS["obf-free-poles"].hyperparameters}
    assert kinds == {"scale": ("positive", False), "poles": ("poles", False)}
    assert dict((h.name, h.bounds) for h in KERNELS["obf-free-poles"].hyperparameters)["poles"] == (0.1, 0.95)


def test_default_bounds_widen_to_contain_the_start() -> None:
    hp = {h.name: h for h in TC(scale=1e12, decay=0.99995).hyperparameters}
    assert hp["scale"].bounds[0] <= 1e12 <= hp["scale"].bounds[1]
    assert hp["decay"].bounds[0] <= 0.99995 <= hp["decay"].bounds[1] < 1.0
    assert {h.name: h.bounds for h in TC().hyperparameters} == {"scale": (1e-10, 1e10), "decay": (1e-4, 0.9999)}


# ------------------------------------------------------------------ Sum


LONG = LagWindow(40, 60)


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
