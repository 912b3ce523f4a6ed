"""Kernels as JSON-ready data: the one form, :meth:`ffid.kernels.Kernel.to_dict`, and back.

A kernel is written as its constructor arguments with its class ``name``
(poles as ``[re, im]`` pairs, parts of composite kernels nested), the form
model files store (``docs/model-file.md``). :func:`kernel_from_dict` rebuilds
it exactly; a new kernel class is added to :data:`KERNELS` to be readable.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from ffid.kernels.base import Kernel, Sum
from ffid.kernels.blocks import BlockDiagonal, Repeated
from ffid.kernels.obf import OBF
from ffid.kernels.standard import DC, SS, TC, Ridge
from ffid.kernels.twosided import TwoSided
from ffid.util.validation import ValidationError

__all__ = ["KERNELS", "KernelDictError", "kernel_to_dict", "kernel_from_dict"]

#: Kernel classes by the ``name`` written to a file.
KERNELS: dict[str, type[Kernel]] = {
    cls.__name__: cls for cls in (OBF, TC, DC, SS, Ridge, TwoSided, Sum, Repeated, BlockDiagonal)
}


class KernelDictError(ValidationError):
    """A kernel description is not an object, names no known kernel or has a bad parameter."""


def kernel_to_dict(kernel: Kernel) -> dict[str, Any]:
    """``kernel.to_dict()``, for a kernel class that :func:`kernel_from_dict` can read back."""
    if not isinstance(kernel, Kernel) or not dataclasses.is_dataclass(kernel):
        raise TypeError(f"kernel must be a ffid kernel; got {type(kernel).__name__}")
    name = type(kernel).__name__
    if name not in KERNELS:
        raise TypeError(f"kernel {name} cannot be written to a file; known kernels are {sorted(KERNELS)}")
    return kernel.to_dict()


def _from_json(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    return value


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and x == x and abs(x) != float("inf")


def _short(value: Any) -> str:
    try:
        text = json.dumps(value) if not isinstance(value, str) else repr(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _poles(value: Any, where: str) -> tuple[complex, ...]:
    ok = isinstance(value, list) and all(
        isinstance(p, list) and len(p) == 2 and all(_is_real(x) for x in p) for p in value
    )
    if not ok:
        raise KernelDictError(f"{where} must be a list of [real, imag] pairs; got {_short(value)}")
    return tuple(complex(re, im) for re, im in value)


def kernel_from_dict(data: Any, *, where: str = "kernel") -> Kernel:
    """Rebuild a kernel from :meth:`Kernel.to_dict` output; raises :class:`KernelDictError`.

    `where` names the description in messages (a file and field, say).
    """
    if not isinstance(data, dict):
        raise KernelDictError(f"{where} must be an object with a 'name'; got {type(data).__name__}")
    name = data.get("name")
    if name not in KERNELS:
        raise KernelDictError(f"{where}: unknown kernel name {name!r}; expected one of {', '.join(sorted(KERNELS))}")
    cls = KERNELS[name]
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - fields - {"name"})
    if unknown:
        raise KernelDictError(f"{where}: kernel {name} has no parameter {unknown[0]!r}; its parameters are {sorted(fields)}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "name":
            continue
        if isinstance(value, dict):
            kwargs[key] = kernel_from_dict(value, where=f"{where}.{key}")
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            kwargs[key] = tuple(kernel_from_dict(v, where=f"{where}.{key}[{i}]") for i, v in enumerate(value))
        elif key == "poles":
            kwargs[key] = _poles(value, f"{where}.poles")
        else:
            kwargs[key] = _from_json(value)
    try:
        return cls(**kwargs)
    except (ValidationError, TypeError) as exc:
        raise KernelDictError(f"{where}: {exc}") from None
