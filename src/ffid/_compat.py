"""Module paths of earlier releases, kept importable for one release with a DeprecationWarning.

ffid's flat modules moved into packages that show its layers
(``docs/architecture.md``). ``import ffid.structure`` and
``from ffid.tuning import tune_kernel`` still work: :func:`install` puts a
finder on :data:`sys.meta_path` that answers the old names with a module whose
attributes are looked up, by name, in the new modules listed in :data:`MOVED`.
This is the only place that knows the old names.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from typing import Any, Sequence

__all__ = ["MOVED", "install"]

#: Old module -> the new modules that hold its public names (searched in this order).
MOVED: dict[str, tuple[str, ...]] = {
    "ffid.structure": ("ffid.regression",),
    "ffid.gram": ("ffid.regression.gram",),
    "ffid.basis": ("ffid.kernels.basis",),
    "ffid.solvers": ("ffid.estimation.solvers",),
    "ffid.evidence": ("ffid.estimation.evidence",),
    "ffid.tuning": ("ffid.estimation.tuning", "ffid.estimation.polesearch", "ffid.estimation.results"),
    "ffid.polefit": ("ffid.estimation.polesearch", "ffid.estimation.realization", "ffid.estimation.frf",
                     "ffid.estimation.results"),
    "ffid.modelfile": ("ffid.io.modelfile",),
    "ffid.datafiles": ("ffid.io.datafiles",),
    "ffid.inversion": ("ffid.feedforward.inversion",),
    "ffid.loop": ("ffid.feedforward.loop",),
}


class _MovedModule(types.ModuleType):
    """Stands for an old module path; public attributes come from the new modules."""

    def __init__(self, name: str, targets: Sequence[str]) -> None:
        super().__init__(name, f"Moved: {name} is now {', '.join(targets)}.")
        self.__targets = tuple(targets)

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        for target in self.__targets:
            module = importlib.import_module(target)
            if hasattr(module, attr):
                return getattr(module, attr)
        raise AttributeError(f"module {self.__name__!r} (moved to {', '.join(self.__targets)}) has no attribute {attr!r}")

    def __dir__(self) -> list[str]:
        names: set[str] = set()
        for target in self.__targets:
            names.update(getattr(importlib.import_module(target), "__all__", ()))
        return sorted(names)


class _Loader(importlib.abc.Loader):
    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        return _MovedModule(spec.name, MOVED[spec.name])

    def exec_module(self, module: types.ModuleType) -> None:
        new = ", ".join(MOVED[module.__name__])
        warnings.warn(f"{module.__name__} is deprecated; import from {new} (or from ffid)",
                      DeprecationWarning, stacklevel=2)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if fullname in MOVED:
            return importlib.machinery.ModuleSpec(fullname, _Loader())
        return None


def install() -> None:
    """Put the finder of the old module paths on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
