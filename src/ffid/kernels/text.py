"""Kernels as a reader writes them: poles as complex numbers by side, scales, decays.

``kernel_text(TwoSided(causal=TC(scale=0.5, decay=0.9), anticausal=TC(scale=0.2, decay=0.7)))`` is
``"TwoSided(causal: TC(scale 0.5, decay 0.9); anti-causal: TC(scale 0.2, decay 0.7))"``, and an
OBF kernel reads ``"OBF(causal poles 0.895 ± 0.285j (x2); anti-causal poles 1.054 ± 0.153j; scale 1)"``
(a conjugate pair once with ``±``, repeats counted, poles by location as in
``docs/conventions.md``). The text is for reports and tables; the exact form is
:meth:`ffid.kernels.base.Kernel.to_dict`.
"""

from __future__ import annotations

from typing import Any

from ffid.kernels.base import Kernel

__all__ = ["kernel_text", "poles_text"]

#: Significant digits of the numbers in the text.
DIGITS = 4


def _number(value: float) -> str:
    return f"{value:.{DIGITS}g}"


def _pole(p: complex) -> str:
    if p.imag == 0:
        return _number(p.real)
    return f"{_number(p.real)} ± {_number(abs(p.imag))}j"


def poles_text(poles: Any) -> str:
    """Poles by side: ``"causal poles 0.9 ± 0.2j (x2), 0.5; anti-causal poles 1.2"``.

    A conjugate pair is written once with ``±``; a pole (or pair) given several
    times is written once with its count. ``|p| < 1`` is causal, ``|p| > 1``
    anti-causal (``docs/conventions.md``).

    Examples
    --------
    >>> poles_text([0.9 + 0.2j, 0.9 - 0.2j, 0.5, 1.25])
    'causal poles 0.9 ± 0.2j, 0.5; anti-causal poles 1.25'
    """
    sides: dict[str, list[str]] = {"causal": [], "anti-causal": []}
    counts: dict[str, int] = {}
    for p in (complex(q) for q in poles):
        if p.imag < 0:
            continue  # the partner of the pair with p.imag > 0
        side = "causal" if abs(p) < 1 else "anti-causal"
        key = f"{side}:{_pole(p)}"
        if key not in counts:
            sides[side].append(key)
        counts[key] = counts.get(key, 0) + 1
    parts = []
    for side, keys in sides.items():
        if keys:
            shown = [k.split(":", 1)[1] + (f" (x{counts[k]})" if counts[k] > 1 else "") for k in keys]
            parts.append(f"{side} poles {', '.join(shown)}")
    return "; ".join(parts) if parts else "no poles"


def _describe(d: dict[str, Any]) -> str:
    name = d.get("name", "kernel")
    if name == "Sum":
        return " + ".join(_describe(v) for k, v in d.items() if isinstance(v, dict))
    if name == "Repeated":
        return f"{_describe(d['kernel'])} on each of {d['n_blocks']} inputs (shared)"
    if name == "BlockDiagonal":
        return "per input: " + " | ".join(f"input {j}: {_describe(b)}" for j, b in enumerate(d["blocks"]))
    parts = []
    for key, value in d.items():
        if key == "name" or value is None:
            continue
        if key == "poles":
            parts.append(poles_text(complex(re, im) for re, im in value))
        elif key.endswith("_bounds"):
            what = key.removesuffix("_bounds")
            parts.append(f"{what} fixed" if value == "fixed" else f"{what} in [{_number(value[0])}, {_number(value[1])}]")
        elif isinstance(value, dict):
            parts.append(f"{key.replace('anticausal', 'anti-causal')}: {_describe(value)}")
        elif isinstance(value, bool) or isinstance(value, str):
            parts.append(f"{key} {value}")
        elif isinstance(value, (int, float)):
            if key == "n_inf" and value == 0:
                continue
            parts.append(f"{key} {value if isinstance(value, int) else _number(value)}")
        else:
            parts.append(f"{key} {value}")
    return f"{name}({'; '.join(parts)})"


def kernel_text(kernel: Kernel | None) -> str:
    """One line for a kernel: its name, poles by side, scale, decay and the other parameters.

    None (no kernel) is ``"none (least squares)"``. Bounds are shown when given
    (``"poles fixed"``, ``"scale in [0.1, 10]"``).
    """
    if kernel is None:
        return "none (least squares)"
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a Kernel or None; got {type(kernel).__name__}")
    return _describe(kernel.to_dict())
