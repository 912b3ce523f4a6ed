"""BLAS threads for ffid's compressed solvers.

The solvers work on ``n_theta``-sized triangles and thin blocks, where a
second OpenBLAS thread on this kind of machine costs more than it gives
(measured, 2 cores: LAPACK ``dtpqrt`` at ``n = 1001`` in 28.7 ms on one thread
and 33.9 ms on two; an OBF tuning step at Case II size 10 ms against 22 ms).
:func:`one_blas_thread` limits them to one for a block of code and restores
the previous setting after it.
"""

from __future__ import annotations

import functools
from typing import Any


@functools.cache
def _controller() -> Any:
    # Built once (it inspects the loaded libraries); numpy's and scipy's BLAS are loaded by then,
    # since ffid's solvers import scipy.linalg at module level.
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread() -> Any:
    """A context manager that runs its block with one BLAS thread."""
    return _controller().limit(limits=1, user_api="blas")
