"""The package's import structure: layers, no cycles, no private names across modules.

Parses every module of ``src/ffid`` (imports inside functions included) and
checks what ``docs/architecture.md`` states:

* every import goes to the same layer or one below it (data flow one way);
* there is no import cycle;
* no module imports a private name (``_x``) of another module, and inside a
  package, modules import their siblings by their own path, not through the
  package's ``__init__`` (which imports them).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import ffid

SRC = Path(ffid.__file__).parent

#: The layers, lowest first; a module may import only from its own layer or lower ones.
LAYERS: list[tuple[str, ...]] = [
    ("ffid._version", "ffid.util"),
    ("ffid.systems", "ffid.signals", "ffid.periodic", "ffid.montecarlo", "ffid.interop", "ffid.frequency_band"),
    ("ffid.regression",),
    ("ffid.kernels",),
    ("ffid.estimation",),
    ("ffid.feedforward",),
    ("ffid.io", "ffid.plotting", "ffid.report"),
    ("ffid.cases",),
    ("ffid.cli", "ffid.__main__"),
    ("ffid", "ffid._compat"),
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, str | None, int]]:
    """``(module imported, name imported from it or None, line)`` for every ffid import."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module != "ffid" and not module.startswith("ffid."):
                continue
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                if sub in MODULES:  # "from ffid.x import y" where y is a module
                    found.append((sub, None, node.lineno))
                else:
                    found.append((module, alias.name, node.lineno))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "ffid" or alias.name.startswith("ffid."):
                    found.append((alias.name, None, node.lineno))
    return found


#: The figure layer, which a result's ``plot`` method may import (below).
FIGURE_MODULES = ("ffid.plotting", "ffid.report")


def _plot_method_lines(path: Path) -> set[int]:
    """Lines of the imports inside functions named ``plot`` (a result's ``.plot()`` method)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return {node.lineno for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef) and fn.name == "plot"
            for node in ast.walk(fn) if isinstance(node, (ast.Import, ast.ImportFrom))}


def _deferred_figure_import(name: str, target: str, line: int) -> bool:
    """The one exception to the layers: a result's ``plot`` method imports the figure layer when
    called (python-control's pattern, docs/architecture.md); it is never imported at import time."""
    return target in FIGURE_MODULES and line in PLOT_LINES[name]


PLOT_LINES = {name: _plot_method_lines(path) for name, path in MODULES.items()}
GRAPH = {name: [(t, a, line) for t, a, line in _imports(name, path) if not _deferred_figure_import(name, t, line)]
         for name, path in MODULES.items()}
ALL_IMPORTS = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    best, depth = None, -1
    for i, members in enumerate(LAYERS):
        for m in members:
            if (module == m or module.startswith(m + ".")) and m.count(".") > depth:
                best, depth = i, m.count(".")
    assert best is not None, f"{module} is in no layer of LAYERS; add it"
    return best


def test_every_module_is_parsed_and_in_a_layer():
    assert len(MODULES) > 30
    for name in MODULES:
        _layer(name)


def test_imports_go_down_the_layers():
    bad = []
    for name, imports in GRAPH.items():
        for target, _, line in imports:
            if _layer(target) > _layer(name):
                bad.append(f"{name}:{line} imports {target} (layer {_layer(target)} above {_layer(name)})")
    assert not bad, "\n".join(bad)


def _cycle() -> list[str] | None:
    edges = {name: sorted({t for t, _, _ in imports if t in MODULES and t != name}) for name, imports in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in edges[node]:
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_no_import_cycle_counting_imports_inside_functions():
    cycle = _cycle()
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_plot_methods_import_only_the_figure_layer_and_only_when_called():
    """The exception is narrow: inside a function named ``plot``, and only ffid.plotting/ffid.report."""
    excepted = [(name, t, line) for name, imports in ALL_IMPORTS.items() for t, _, line in imports
                if _deferred_figure_import(name, t, line)]
    assert {name for name, _, _ in excepted} >= {"ffid.estimation.results", "ffid.estimation.validation"}
    # an import of the figure layer anywhere else still counts
    assert not _deferred_figure_import("ffid.estimation.results", "ffid.plotting", 1)


def test_the_cycle_check_finds_a_cycle():
    """The check itself: a sibling imported through its package's __init__ is a cycle."""
    GRAPH["ffid.kernels.obf"].append(("ffid.kernels", "Kernel", 0))
    try:
        assert _cycle() is not None
    finally:
        GRAPH["ffid.kernels.obf"].pop()


def test_no_private_name_is_imported_across_modules():
    bad = []
    for name, imports in GRAPH.items():
        for target, attr, line in imports:
            if attr is not None and attr.startswith("_") and not attr.startswith("__") and target != name:
                bad.append(f"{name}:{line} imports {attr} from {target}")
    assert not bad, "\n".join(bad)


def test_private_modules_are_used_only_inside_their_package():
    bad = []
    for name, imports in GRAPH.items():
        for target, _, line in imports:
            parts = target.split(".")
            for i, part in enumerate(parts):
                if part.startswith("_") and not part.startswith("__") and part != "_version":
                    owner = ".".join(parts[:i])
                    if not (name == owner or name.startswith(owner + ".")):
                        bad.append(f"{name}:{line} imports {target}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("old, new, attr", [
    ("ffid.structure", "ffid.regression", "LagWindow"),
    ("ffid.tuning", "ffid.estimation.tuning", "tune_kernel"),
    ("ffid.tuning", "ffid.estimation.polesearch", "select_obf_structure"),
    ("ffid.polefit", "ffid.estimation.frf", "frf_estimate"),
    ("ffid.polefit", "ffid.estimation.polesearch", "find_obf_kernel"),
    ("ffid.modelfile", "ffid.io.modelfile", "load_model"),
    ("ffid.inversion", "ffid.feedforward.inversion", "zpetc"),
    ("ffid.loop", "ffid.feedforward.loop", "closed_loop"),
    ("ffid.basis", "ffid.kernels.basis", "orthonormal_basis"),
    ("ffid.gram", "ffid.regression.gram", "regression_statistics"),
])
def test_old_module_paths_still_work_with_a_deprecation_warning(old, new, attr):
    import importlib
    import sys

    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=old.replace(".", r"\.")):
        module = importlib.import_module(old)
    assert getattr(module, attr) is getattr(importlib.import_module(new), attr)
    with pytest.raises(AttributeError, match="no attribute"):
        getattr(module, "no_such_name")


def test_public_spellings_of_the_issue_keep_working():
    import ffid.kernels

    for name in ("fit_fir", "KernelFIR", "OBF", "TC", "apply_fir", "load_model", "save_model",
                 "stable_inverse", "zpetc"):
        assert callable(getattr(ffid, name))
    assert ffid.kernels.OBF is ffid.OBF and ffid.kernels.TC is ffid.TC
