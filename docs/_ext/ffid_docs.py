"""Sphinx extension of ffid's documentation: what is generated when the docs are built.

* ``docs/api/*.rst``: one page per public module, listing the names of its ``__all__``.
  An object that several modules export (``ffid.fit_fir`` is ``ffid.estimation.fit_fir``)
  is documented once, on the page of the lowest-layer module that exports it
  (:data:`OWNERS`), and the other pages link there.
* ``docs/_build/cases/case1`` and ``case2``: the case studies' figures and tables, made by
  ``ffid reproduce`` (:data:`CASE_RUNS`) in two processes while the gallery runs; the case
  pages (``docs/cases/``) show them. A run is repeated only when a source file of ffid is
  newer than its results.
* :func:`figure_scraper`: sphinx-gallery collects the figures ffid's plotting functions
  return (matplotlib Figures that pyplot does not manage).

Nothing generated here is committed (``docs/.gitignore``).
"""

from __future__ import annotations

import importlib
import inspect
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.ext import autosummary
from sphinx.errors import ExtensionError, PycodeError
from sphinx.pycode import ModuleAnalyzer

#: The public modules of the API reference, in the order of its index.
MODULES: tuple[str, ...] = (
    "ffid", "ffid.estimation", "ffid.kernels", "ffid.regression", "ffid.feedforward",
    "ffid.signals", "ffid.plotting", "ffid.report", "ffid.io",
)
#: Which module's page documents an object several modules export: the first in this
#: order (lowest layer first, docs/architecture.md) that exports it.
OWNERS: tuple[str, ...] = (
    "ffid.signals", "ffid.regression", "ffid.kernels", "ffid.estimation", "ffid.feedforward",
    "ffid.io", "ffid.plotting", "ffid.report", "ffid",
)
#: The case-study runs (arguments of ``ffid``) and the folder under docs/_build/cases each writes.
CASE_RUNS: dict[str, tuple[str, ...]] = {
    "case1": ("reproduce", "case1", "--runs", "4", "--seed", "0"),
    "case2": ("reproduce", "case2", "--seed", "0"),
}

_running: dict[str, tuple[subprocess.Popen[bytes], Path, Any, float]] = {}  # case -> process, folder, log, start
_scraped: dict[str, set[int]] = {}  # example file -> ids of the figures already saved


# ------------------------------------------------------------------ API pages


def owner_of(name: str, obj: object) -> str:
    """The module whose API page documents ``obj``, exported as ``name``."""
    for mod_name in OWNERS:
        mod = importlib.import_module(mod_name)
        if name in getattr(mod, "__all__", ()) and getattr(mod, name) is obj:
            return mod_name
    raise ExtensionError(f"{name!r} is in no __all__ of {OWNERS}")  # pragma: no cover


def _heading(text: str, char: str) -> str:
    return f"{text}\n{char * len(text)}\n"


def public_names(mod_name: str) -> dict[str, list[str]]:
    """The names of a module's ``__all__`` by the module whose page documents them."""
    mod = importlib.import_module(mod_name)
    by_owner: dict[str, list[str]] = {}
    for name in mod.__all__:
        if not name.startswith("__"):
            by_owner.setdefault(owner_of(name, getattr(mod, name)), []).append(name)
    return by_owner


def own_objects(mod_name: str) -> list[str]:
    """The classes and functions documented on a module's page, each on a page of its own."""
    mod = importlib.import_module(mod_name)
    return [n for n in public_names(mod_name).get(mod_name, [])
            if inspect.isclass(getattr(mod, n)) or inspect.isroutine(getattr(mod, n))]


def api_page(mod_name: str) -> str:
    """The reST of one module's API page."""
    by_owner = public_names(mod_name)
    lines = [_heading(f"``{mod_name}``", "="), f".. automodule:: {mod_name}", "   :no-members:", ""]
    objects = own_objects(mod_name)
    data = [n for n in by_owner.pop(mod_name, []) if n not in objects]
    if objects:
        lines += [f".. currentmodule:: {mod_name}", "", ".. autosummary::", "   :toctree: generated",
                  "   :nosignatures:", ""]
        lines += [f"   {n}" for n in objects] + [""]
    if data:
        lines += [_heading("Constants", "-"), f".. currentmodule:: {mod_name}", ""]
        for name in data:
            lines += data_entry(mod_name, name)
    if by_owner:
        lines += [_heading("Also exported here", "-"), "Documented with the module that exports them",
                  "from a lower layer.", ""]
        lines += [".. currentmodule:: None", "", ".. autosummary::", "   :nosignatures:", ""]
        lines += [f"   {owner}.{n}" for owner in OWNERS for n in by_owner.get(owner, [])] + [""]
    return "\n".join(lines)


def data_entry(mod_name: str, name: str) -> list[str]:
    """A ``py:data`` entry for a constant, with the ``#:`` comment where it is defined."""
    obj = getattr(importlib.import_module(mod_name), name)
    doc: list[str] = []
    for sub in sorted(m for m in sys.modules if m == mod_name or m.startswith(mod_name + ".")):
        if getattr(sys.modules[sub], name, None) is obj:
            try:
                doc = ModuleAnalyzer.for_module(sub).find_attr_docs().get(("", name), []) or doc
            except PycodeError:  # pragma: no cover (a module without source)
                pass
    value = repr(obj)
    lines = [f".. py:data:: {name}"]
    if len(value) <= 100:
        lines.append(f"   :value: {value}")
    return lines + [""] + [f"   {line}" if line else "" for line in doc] + [""]


def api_index() -> str:
    lines = [_heading("API reference", "="),
             "Generated from the docstrings. Each page lists a module's public names (its ``__all__``);",
             "an object exported by several modules is documented once, with the lowest-layer module",
             "that exports it (:doc:`../architecture`). Lags, shapes, edges and poles: :doc:`../conventions`.",
             "", ".. toctree::", "   :maxdepth: 1", ""]
    lines += [f"   {m}" for m in MODULES]
    return "\n".join(lines) + "\n"


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def write_api_pages(app: Sphinx, config: Any) -> None:
    api = Path(app.srcdir) / "api"
    _write_if_changed(api / "index.rst", api_index())
    for mod_name in MODULES:
        _write_if_changed(api / f"{mod_name}.rst", api_page(mod_name))
    # Remove the stubs of names no longer documented there (autosummary only adds).
    stubs = {f"{mod_name}.{name}" for mod_name in MODULES for name in own_objects(mod_name)}
    for stub in (api / "generated").glob("*.rst"):
        if stub.stem not in stubs:
            stub.unlink()


# ------------------------------------------------------------------ case studies


def _newest_source() -> float:
    src = Path(importlib.import_module("ffid").__file__).parent
    return max(p.stat().st_mtime for p in src.rglob("*.py"))


def start_case_runs(app: Sphinx, config: Any) -> None:
    """Start ``ffid reproduce`` for each case whose results are missing or older than ffid."""
    cases = Path(app.srcdir) / "_build" / "cases"
    cases.mkdir(parents=True, exist_ok=True)
    newest = _newest_source()
    path = [str(Path(app.srcdir).parent / "src"), os.environ.get("PYTHONPATH", "")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in path if p))
    for case, args in CASE_RUNS.items():
        stamp = cases / case / ".done"
        if stamp.exists() and stamp.stat().st_mtime >= newest:
            continue
        tmp = Path(tempfile.mkdtemp(prefix=f".{case}-", dir=cases))
        log = open(tmp.with_suffix(".log"), "w+b")  # noqa: SIM115 (closed in finish_case_runs)
        cmd = [sys.executable, "-m", "ffid", *args, "--out", str(tmp / case)]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, env=env)
        _running[case] = (proc, tmp, log, time.time())


def finish_case_runs(app: Sphinx, env: Any, docnames: list[str]) -> None:
    """Wait for the case runs and move each result into docs/_build/cases/<case>."""
    cases = Path(app.srcdir) / "_build" / "cases"
    failed = []
    for case, (proc, tmp, log, start) in list(_running.items()):
        rc = proc.wait()
        del _running[case]
        log.seek(0)
        err = log.read().decode(errors="replace")
        log.close()
        Path(log.name).unlink()
        if rc != 0:
            failed.append(f"ffid {' '.join(CASE_RUNS[case])} exited with {rc}:\n{err[-3000:]}")
            shutil.rmtree(tmp)
            continue
        (tmp / case / ".done").touch()
        os.utime(tmp / case / ".done", (start, start))  # a source edited during the run is newer
        shutil.rmtree(cases / case, ignore_errors=True)
        (tmp / case).rename(cases / case)
        shutil.rmtree(tmp)
    if failed:
        raise ExtensionError("\n".join(failed))


# ------------------------------------------------------------------ gallery


def figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    """Save the matplotlib Figures a gallery block left in its variables, once each."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    seen = _scraped.setdefault(str(block_vars["src_file"]), set())
    paths = []
    for value in list(block_vars["example_globals"].values()):
        if isinstance(value, Figure) and id(value) not in seen:
            seen.add(id(value))
            path = next(block_vars["image_path_iterator"])
            value.savefig(path, dpi=100)
            paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


def stop_case_runs(app: Sphinx, exception: BaseException | None) -> None:
    """At the end of a build that failed before the case runs were collected: stop them."""
    for case, (proc, tmp, log, _) in list(_running.items()):
        proc.terminate()
        proc.wait()
        log.close()
        Path(log.name).unlink(missing_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)
        del _running[case]


def setup(app: Sphinx) -> dict[str, Any]:
    # The one-line summaries of the API tables end at the first full stop; docstrings cite
    # "paper eq. (7)", which is not one.
    autosummary.WELL_KNOWN_ABBREVIATIONS = (*autosummary.WELL_KNOWN_ABBREVIATIONS, "eq.", "eqs.")
    app.connect("config-inited", write_api_pages)
    app.connect("config-inited", start_case_runs)
    app.connect("env-before-read-docs", finish_case_runs)
    app.connect("build-finished", stop_case_runs)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
