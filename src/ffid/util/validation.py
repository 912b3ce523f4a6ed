"""Input validation shared by every public entry point.

Every check raises :class:`ValidationError` (a :class:`ValueError`) or
:class:`TypeError` with a message of the form
``"<name> must be <requirement>; got <value>"``. Also here, because every layer
needs them: the seeded random generator (:func:`as_rng`), read-only copies of
arrays for immutable results (:func:`readonly`) and the one helper for renamed
keyword arguments (:func:`renamed_keyword`).
"""

from __future__ import annotations

import numbers
import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ValidationError",
    "NumericalWarning",
    "as_real_array",
    "require_excitation",
    "as_signal",
    "as_nonneg_int",
    "as_positive_float",
    "as_choice",
    "as_poles",
    "check_roots_off_circle",
    "pole_pairs",
    "as_rng",
    "readonly",
    "renamed_keyword",
    "memory_limit",
    "require_memory",
]

#: Distance from the unit circle below which a pole is rejected.
UNIT_CIRCLE_TOL = 1e-8


class ValidationError(ValueError):
    """Raised when an argument does not meet its documented requirement."""


class NumericalWarning(UserWarning):
    """A numerical fallback was taken; the message says which.

    Defined here so that every layer can warn; re-exported as ``ffid.NumericalWarning``.
    """


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _refuse_non_numeric(arr: NDArray[Any], name: str) -> None:
    """TypeError unless `arr` holds numbers: not objects, text, booleans, dates or durations.

    Booleans and ``timedelta64`` convert to float silently (True -> 1.0, a duration -> its
    count of units), which is almost never what was meant by a signal.
    """
    kind = arr.dtype.kind
    if arr.dtype == object or kind in "USVMmb":
        what = {"b": "booleans", "m": "durations", "M": "dates"}.get(kind, "")
        detail = f"{what} (dtype {arr.dtype})" if what else f"dtype {arr.dtype}"
        raise TypeError(f"{name} must contain real numbers; got {detail}")


def _from_pandas(x: Any, name: str) -> tuple[Any, str, Any]:
    """A pandas Series (or one-column DataFrame) as ``(values, name with the column, index)``.

    Anything else is returned as it is, with `name` and no index. pandas is never
    imported: a pandas object is recognised by its type's module.
    """
    if not type(x).__module__.startswith("pandas"):
        return x, name, None
    if hasattr(x, "columns"):  # a DataFrame
        columns = list(x.columns)
        if len(columns) != 1:
            example = f"; pass one column, e.g. {name}=df[{columns[0]!r}]" if columns else ""
            raise ValidationError(f"{name} must be one signal; got a DataFrame with {len(columns)} columns "
                                  f"{_short(columns)}{example}")
        x = x.iloc[:, 0]
    label = name if getattr(x, "name", None) is None else f"{name} (column {x.name!r})"
    if getattr(x.dtype, "kind", "O") in "iuf":  # numbers, nullable ones too: a missing value becomes NaN
        values = x.to_numpy(dtype=np.float64, na_value=np.nan)
    else:
        values = x.to_numpy()
    return values, label, x.index


def as_signal(x: ArrayLike, name: str, *, min_length: int = 1) -> NDArray[np.float64]:
    """Return `x` as a finite, real, 1-D float64 array of at least `min_length` samples.

    A pandas Series (or a one-column DataFrame) is taken by its values; messages
    name its column, and the index label of a sample that is not finite.
    """
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be a 1-D array of real numbers; got {type(x).__name__}")
    x, name, index = _from_pandas(x, name)
    try:
        arr = np.asarray(x)
    except Exception as exc:  # pragma: no cover - numpy rarely fails here
        raise TypeError(f"{name} must be array-like; got {type(x).__name__}") from exc
    _refuse_non_numeric(arr, name)
    if np.iscomplexobj(arr):
        raise ValidationError(f"{name} must be real-valued; got complex dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValidationError(f"{name} must be 1-D; got an array of shape {arr.shape}")
    if arr.size < min_length:
        raise ValidationError(
            f"{name} must have at least {min_length} samples; got {arr.size}"
        )
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        where = "" if index is None or index[bad] == bad else f" (index label {index[bad]!r})"
        raise ValidationError(
            f"{name} must be finite; got {arr[bad]} at index {bad}{where}"
        )
    return arr


def as_real_array(x: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return `x` as a finite, real float64 array of any shape (frequencies, grids)."""
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be an array of real numbers; got {type(x).__name__}")
    arr = np.asarray(x)
    _refuse_non_numeric(arr, name)
    if np.iscomplexobj(arr):
        raise ValidationError(f"{name} must be real-valued; got complex dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))[0]
        raise ValidationError(f"{name} must be finite; got {arr.ravel()[bad]} at flat index {int(bad)}")
    return arr


def require_excitation(r_phi: NDArray[np.float64], name: str = "u") -> None:
    """Refuse regression data whose regressor is identically zero.

    An all-zero input gives ``Phi = 0``: the data hold no information about
    ``F``. Least squares is undefined, and ReLS would silently return the
    prior mean (zero) with the prior as posterior, so this is an error, not a
    warning. (A *constant* non-zero input is different: with
    ``edges="valid"`` its columns are collinear and least squares cannot
    separate the lags, which the estimator reports with a
    :class:`NumericalWarning`, while ReLS separates them through the prior;
    with ``edges="zero"`` the edge transients of a step identify every lag.)
    """
    if r_phi.size and not np.any(r_phi):
        raise ValidationError(
            f"{name} must not be identically zero on the regression rows: Phi = 0 carries no "
            f"information about F; got an all-zero {name}"
        )


def as_nonneg_int(value: Any, name: str) -> int:
    """Return `value` as a Python int >= 0 (bools and non-integral floats rejected)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer() and not isinstance(value, bool):
            value = int(value)
        else:
            raise ValidationError(f"{name} must be a non-negative integer; got {_short(value)}")
    value = int(value)
    if value < 0:
        raise ValidationError(f"{name} must be a non-negative integer; got {value}")
    return value


def as_positive_float(value: Any, name: str) -> float:
    """Return `value` as a finite float > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValidationError(f"{name} must be a positive finite number; got {_short(value)}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValidationError(f"{name} must be a positive finite number; got {value}")
    return value


def as_choice(value: Any, name: str, choices: tuple[str, ...]) -> str:
    """Return `value` if it is one of `choices`."""
    if not isinstance(value, str) or value not in choices:
        options = ", ".join(repr(c) for c in choices)
        raise ValidationError(f"{name} must be one of {options}; got {_short(value)}")
    return value


def pole_pairs(poles: ArrayLike) -> list[list[float]]:
    """Poles as JSON-ready ``[re, im]`` pairs (the form kernels, model files and results use)."""
    return [[float(np.real(p)), float(np.imag(p))] for p in np.asarray(poles).ravel()]


def as_poles(poles: ArrayLike, name: str = "poles", *, conj_tol: float = 1e-9) -> NDArray[np.complex128]:
    """Validate a set of poles: finite, off the unit circle, closed under conjugation.

    Returns the poles as a complex array in which each complex pole is
    immediately followed by its exact conjugate (the partner is snapped to the
    exact conjugate), and real poles have a zero imaginary part.
    """
    arr = np.atleast_1d(np.asarray(poles))
    if arr.dtype == object or arr.dtype.kind in "USVMmb":
        raise TypeError(f"{name} must contain numbers; got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValidationError(f"{name} must be 1-D; got an array of shape {arr.shape}")
    arr = arr.astype(np.complex128)
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name} must be finite; got {_short(arr.tolist())}")
    mod = np.abs(arr)
    on_circle = np.abs(mod - 1.0) < UNIT_CIRCLE_TOL
    if np.any(on_circle):
        bad = arr[on_circle][0]
        raise ValidationError(
            f"{name} must lie off the unit circle (|p| != 1 within {UNIT_CIRCLE_TOL:g}); got {bad}"
        )
    scale = np.maximum(mod, 1.0)
    out: list[complex] = []
    remaining = list(range(arr.size))
    while remaining:
        i = remaining.pop(0)
        p = arr[i]
        if abs(p.imag) <= conj_tol * scale[i]:
            out.append(complex(p.real, 0.0))
            continue
        target = np.conj(p)
        best = None
        for j in remaining:
            if abs(arr[j] - target) <= 1e3 * conj_tol * scale[i]:
                best = j
                break
        if best is None:
            raise ValidationError(
                f"{name} must come in complex-conjugate pairs; {p} has no conjugate partner"
            )
        remaining.remove(best)
        upper = complex(p.real, abs(p.imag))
        out.extend([upper, upper.conjugate()])
    return np.asarray(out, dtype=np.complex128)


def check_roots_off_circle(roots: NDArray[np.complex128], name: str, *, why: str = "") -> None:
    """Raise if any of `roots` (of the polynomial `name`) lies on the unit circle.

    `why`, when given, says in the message what such a root would mean.
    """
    if roots.size == 0:
        return
    dist = np.abs(np.abs(roots) - 1.0)
    if np.any(dist < UNIT_CIRCLE_TOL):
        bad = complex(roots[np.argmin(dist)])
        reason = f"{why}; " if why else ""
        raise ValidationError(
            f"{name} must have no roots on the unit circle ({reason}||r| - 1| >= "
            f"{UNIT_CIRCLE_TOL:g}); got root {bad:.12g} with |r| = {abs(bad):.12g}"
        )


def as_rng(rng: Any, name: str = "rng") -> np.random.Generator:
    """A :class:`numpy.random.Generator` from a generator (returned as is), an int seed or None.

    Booleans are refused (``True`` is an int to Python, but never meant as seed 1).
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, (bool, np.bool_))):
        return np.random.default_rng(rng)
    raise TypeError(f"{name} must be a numpy.random.Generator, an int seed or None; got {type(rng).__name__}")


def readonly(a: Any) -> Any:
    """A read-only copy of the array `a` (None stays None), for the fields of immutable results."""
    if a is None:
        return None
    out = np.array(a, copy=True)
    out.setflags(write=False)
    return out


def renamed_keyword(extra: dict[str, Any], old: str, new: str, value: Any, default: Any, *, where: str) -> Any:
    """The value of keyword `new`, accepting its deprecated spelling `old` from `extra`.

    `extra` holds the function's other keyword arguments (``**kwargs``); any
    other name in it is a :class:`TypeError`, as for an unknown keyword.
    """
    unknown = sorted(set(extra) - {old})
    if unknown:
        raise TypeError(f"{where}() got an unexpected keyword argument {unknown[0]!r}")
    if old not in extra:
        return value
    warnings.warn(f"{where}: the keyword {old!r} is deprecated; use {new!r}", DeprecationWarning, stacklevel=3)
    if value is not default and value != default:
        raise TypeError(f"{where}() got both {old!r} and {new!r}; give {new!r} only")
    return extra[old]


def memory_limit() -> int:
    """Bytes of physical memory of this machine: an upper bound for one array (no swap).

    Falls back to the address space (``sys.maxsize``) where the size cannot be found.
    """
    import os
    import sys

    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return sys.maxsize


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"  # pragma: no cover


def require_memory(shape: tuple[int, ...], name: str, what: str, *, itemsize: int = 8) -> None:
    """Refuse an array of `shape` (of `itemsize`-byte numbers) larger than this machine's memory.

    Checked before allocating, so that an impossible size is a :class:`ValidationError` naming
    the argument (`name`, e.g. ``"n_ac + n_c + 1"``) and the size needed, not a
    :class:`MemoryError` deep inside numpy. `what` says which array it is.
    """
    need = float(itemsize)
    for s in shape:
        need *= float(s)
    limit = memory_limit()
    if need > limit:
        dims = " x ".join(str(int(s)) for s in shape)
        raise ValidationError(
            f"{name} must be small enough for {what} ({dims} numbers) to fit in memory; "
            f"it needs {_bytes(need)}, more than the {_bytes(limit)} of this machine"
        )
