"""Block kernels for several inputs (ffid.kernels.blocks): Repeated, BlockDiagonal, block_kernel."""

import json

import numpy as np
import pytest
import scipy.linalg

from ffid import LagWindow, ValidationError
from ffid.kernels import DC, OBF, TC, BlockDiagonal, Repeated, block_kernel, kernel_from_dict
from tests.kernels.cases import case_params

W = LagWindow(3, 5)


@case_params(where=lambda c: hasattr(c.kernel, "n_blocks"), blocks=True)
def test_matrix_is_the_block_diagonal_of_the_blocks(case):
    k = case.kernel
    want = scipy.linalg.block_diag(*[b.matrix(W) for b in k.blocks])
    np.testing.assert_array_equal(k.matrix(W), want)
    n = W.n_theta
    d = k.matrix(W)
    for a in range(k.n_blocks):
        for b in range(k.n_blocks):
            if a != b:
                assert not np.any(d[a * n:(a + 1) * n, b * n:(b + 1) * n])


def test_repeated_shares_the_hyperparameters_and_block_diagonal_prefixes_them():
    r = Repeated(TC(scale=2.0, decay=0.7), 3)
    assert [h.name for h in r.hyperparameters] == ["scale", "decay"]
    moved = r.with_params(decay=0.5)
    assert moved.kernel.decay == 0.5 and moved.n_blocks == 3
    b = BlockDiagonal((TC(1.0, 0.9), DC(0.5, 0.6, 0.2)))
    assert [h.name for h in b.hyperparameters] == ["b0__scale", "b0__decay", "b1__scale", "b1__decay", "b1__corr"]
    moved = b.with_params(b1__corr=-0.3, b0__scale=4.0)
    assert moved.blocks[1].corr == -0.3 and moved.blocks[0].scale == 4.0 and moved.blocks[1].scale == 0.5


def test_gradients_of_shared_hyperparameters_sum_over_the_blocks():
    r = Repeated(TC(scale=2.0, decay=0.7), 2)
    g = r.matrix_gradient(W)["decay"]
    one = TC(scale=2.0, decay=0.7).matrix_gradient(W)["decay"]
    np.testing.assert_array_equal(g, scipy.linalg.block_diag(one, one))
    form = r.factor_form(W)
    np.testing.assert_array_equal(form.gradients["decay"], np.tile(TC(2.0, 0.7).factor_form(W).gradients["decay"], 2))


def test_block_kernel_from_a_kernel_given_once():
    k = TC()
    assert block_kernel(k, 1) is k
    assert block_kernel(k, 2) == Repeated(k, 2)
    assert block_kernel(k, 2, per_pair=True) == BlockDiagonal((k, k))
    assert block_kernel(Repeated(k, 2), 2) == Repeated(k, 2)
    with pytest.raises(ValidationError, match="kernel has 3 blocks but the data have 2 inputs"):
        block_kernel(Repeated(k, 3), 2)
    with pytest.raises(ValidationError, match="n_inputs must be an integer >= 1; got 0"):
        block_kernel(k, 0)


def test_bad_blocks_are_refused():
    with pytest.raises(ValidationError, match="blocks must be a non-empty sequence of kernels"):
        BlockDiagonal(())
    with pytest.raises(TypeError, match=r"blocks\[1\] must be a Kernel; got str"):
        BlockDiagonal((TC(), "tc"))
    with pytest.raises(TypeError, match="kernel must be a Kernel; got float"):
        Repeated(1.0, 2)
    with pytest.raises(ValidationError, match="n_blocks must be an integer >= 1"):
        Repeated(TC(), 0)


def test_json_round_trip_of_nested_blocks():
    k = BlockDiagonal((OBF([0.6, 1.3], scale=0.5), Repeated(TC(1.0, 0.8), 1)))
    d = json.loads(json.dumps(k.to_dict()))
    assert d["name"] == "BlockDiagonal" and [b["name"] for b in d["blocks"]] == ["OBF", "Repeated"]
    assert kernel_from_dict(d) == k
