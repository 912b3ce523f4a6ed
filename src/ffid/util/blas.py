"""BLAS threads per operation: a documented, overridable policy (docs/threads.md).

ffid's heavy operations work on ``n_theta``-sized triangles and thin blocks. On a
small machine a second OpenBLAS thread gains little there when the machine is idle
and collapses when it is not: measured on 2 cores under a competing load, the QR
compression of a 3000 x 1002 regressor took 8.7 s on two threads against 0.36 s on
one (docs/threads.md has the table of every operation). One thread also makes the
results independent of the thread count: threaded BLAS sums in an order that depends
on it, and the tuners' decisions amplify that rounding (issue 18).

Each operation has a thread count in the policy (:data:`OPERATIONS`,
:data:`DEFAULT_POLICY`): :func:`blas_threads` runs a block of code with it and
restores the previous setting after it. A count is a ceiling: a block inside one that
runs on fewer threads (a Monte Carlo run, a user's ``threadpool_limits(1)``,
``OPENBLAS_NUM_THREADS=1``) keeps the fewer. ``None`` leaves the count as found.

The policy is changed by :func:`set_policy` (or :func:`blas_policy` for a block of
code), or, for a whole process, by the environment variable ``FFID_BLAS_THREADS``,
read at the first use: an integer or ``none`` for every operation (``2``), or
``operation=count`` pairs separated by commas (``covariance=2,qr=none``); operations
it does not name keep their default.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections.abc import Iterator, Mapping
from typing import Any, Optional

from ffid.util.validation import ValidationError

__all__ = [
    "OPERATIONS",
    "DEFAULT_POLICY",
    "ENV_VAR",
    "blas_threads",
    "blas_policy",
    "get_policy",
    "set_policy",
    "one_blas_thread",
]

#: The operations of the policy: the QR compression of the regressor (``qr``), the
#: FFT Gram statistics (``gram``), the solves of the tuning and fit routes, one per
#: evaluation (``solve``), the posterior covariance (``covariance``), the Hessians
#: of the hyperparameters' uncertainty (``hessian``), the kernels' eigen / Cholesky
#: factors (``factor``) and the frequency response and its band (``frequency_response``).
OPERATIONS: tuple[str, ...] = ("qr", "gram", "solve", "covariance", "hessian", "factor", "frequency_response")

#: The thread count of each operation unless changed (measurements: docs/threads.md).
DEFAULT_POLICY: Mapping[str, Optional[int]] = {
    "qr": 1,
    "gram": 1,
    "solve": 1,
    "covariance": 1,
    "hessian": 1,
    "factor": 1,
    "frequency_response": 1,
}

#: The environment variable read at the first use of the policy.
ENV_VAR = "FFID_BLAS_THREADS"

_lock = threading.Lock()
_policy: dict[str, Optional[int]] | None = None


@functools.cache
def _controller() -> Any:
    # Built once (it inspects the loaded libraries); numpy's and scipy's BLAS are loaded by then,
    # since ffid's solvers import scipy.linalg at module level.
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _count(value: Any, name: str) -> Optional[int]:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValidationError(f"{name} must be a positive integer or None; got {value!r}")
    return int(value)


def _parse_count(text: str, where: str) -> Optional[int]:
    text = text.strip()
    if text.lower() == "none":
        return None
    try:
        return _count(int(text), where)
    except ValueError:
        raise ValidationError(f"{where} must be a positive integer or 'none'; got {text!r}") from None


def _from_env(value: str) -> dict[str, Optional[int]]:
    """The policy that ``FFID_BLAS_THREADS=value`` gives (module docstring)."""
    policy = dict(DEFAULT_POLICY)
    value = value.strip()
    if not value:
        return policy
    if "=" not in value:
        count = _parse_count(value, ENV_VAR)
        return {op: count for op in OPERATIONS}
    for item in value.split(","):
        op, sep, count = item.partition("=")
        op = op.strip()
        if not sep or op not in OPERATIONS:
            raise ValidationError(f"{ENV_VAR} must be a count or operation=count pairs with operations "
                                  f"in {OPERATIONS}; got {value!r}")
        policy[op] = _parse_count(count, f"{ENV_VAR}'s {op}")
    return policy


def _current() -> dict[str, Optional[int]]:
    global _policy
    with _lock:
        if _policy is None:
            _policy = _from_env(os.environ.get(ENV_VAR, ""))
        return _policy


def get_policy() -> dict[str, Optional[int]]:
    """The thread count of each operation (a copy: change it with :func:`set_policy`)."""
    return dict(_current())


def set_policy(policy: Mapping[str, Optional[int]] | None = None, /, **counts: Optional[int]) -> dict[str, Optional[int]]:
    """Set the thread counts of some operations; returns the policy before.

    Parameters
    ----------
    policy : mapping, optional
        Counts by operation, e.g. the return value of an earlier call (to restore it).
        ``"default"`` is not a key: use :data:`DEFAULT_POLICY` for the defaults.
    **counts : int or None
        Counts by operation, applied after `policy`: a positive integer, or None to leave
        the thread count as found. Operations not named keep their count.

    Returns
    -------
    dict
        The policy before the call.

    Examples
    --------
    >>> from ffid.util.blas import set_policy
    >>> before = set_policy(covariance=2)
    >>> _ = set_policy(before)
    """
    given = {**(dict(policy) if policy is not None else {}), **counts}
    for op, count in given.items():
        if op not in OPERATIONS:
            raise ValidationError(f"operation must be one of {OPERATIONS}; got {op!r}")
        _count(count, op)
    before = get_policy()
    with _lock:
        assert _policy is not None
        _policy.update(given)
    return before


@contextlib.contextmanager
def blas_policy(policy: Mapping[str, Optional[int]] | None = None, /, **counts: Optional[int]) -> Iterator[None]:
    """:func:`set_policy` for a block of code: the policy before is restored after it."""
    before = set_policy(policy, **counts)
    try:
        yield
    finally:
        set_policy(before)


def _limit(count: Optional[int]) -> Any:
    if count is None:
        return contextlib.nullcontext()
    blas = _controller().select(user_api="blas")
    found = [lib.num_threads for lib in blas.lib_controllers]
    target = min([count, *found])  # a ceiling: never more threads than found in any library
    if all(n == target for n in found):
        return contextlib.nullcontext()
    return blas.limit(limits=target)


def blas_threads(operation: str) -> Any:
    """A context manager that runs its block with the policy's BLAS threads for `operation`.

    Parameters
    ----------
    operation : str
        One of :data:`OPERATIONS`.

    Returns
    -------
    context manager
        Limits the BLAS libraries to the policy's count (never raising a count found
        lower) and restores the setting found when the block ends, also on an error.
    """
    count = _current().get(operation, ...)
    if count is ...:
        raise ValidationError(f"operation must be one of {OPERATIONS}; got {operation!r}")
    return _limit(count)  # type: ignore[arg-type]


def one_blas_thread() -> Any:
    """A context manager that runs its block with one BLAS thread, whatever the policy."""
    return _limit(1)
