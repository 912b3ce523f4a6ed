"""Kernels as JSON-ready data and back (ffid.kernels.serialize, Kernel.to_dict)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ffid.kernels import OBF, TC, Sum, TwoSided, kernel_from_dict
from tests.kernels.cases import KERNELS, cases


@pytest.mark.parametrize("name", [c.id for c in cases(where=lambda c: not isinstance(c.kernel, (Sum, TwoSided)))])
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
    s = KERNELS["sum-obf-tc"]
    d = json.loads(json.dumps(s.to_dict()))
    assert d["name"] == "Sum"
    assert d["k1"]["name"] == "OBF" and d["k2"]["name"] == "TC"
    t = KERNELS["two-sided-tc-dc"]
    d = json.loads(json.dumps(t.to_dict()))
    assert d["name"] == "TwoSided"
    assert d["causal"]["name"] == "TC" and d["anticausal"]["name"] == "DC"
    assert d["anticausal"]["corr"] == -0.3


def test_to_dict_is_strict_json_for_fixed_scale() -> None:
    json.dumps(TC(scale_bounds="fixed").to_dict(), allow_nan=False)
