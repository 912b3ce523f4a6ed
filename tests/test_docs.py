"""The documentation site (`make docs`): the built pages, opened in headless Chromium.

These tests read ``docs/_build/html``, so they are marked ``docs`` and left out of the
default run; ``make docs-test`` builds the docs and runs them (``pytest -m docs``). They
skip, saying why, when Sphinx or Chromium is missing or the docs are not built.
"""

import importlib
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

pytestmark = pytest.mark.docs

DOCS = Path(__file__).resolve().parents[1] / "docs"
HTML = DOCS / "_build" / "html"
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def html():
    pytest.importorskip("sphinx", reason="Sphinx is not installed (pip install -e '.[docs]'; make docs does)")
    if not (HTML / "index.html").exists():
        pytest.skip(f"the docs are not built ({HTML} has no index.html): run `make docs-test`")
    return HTML


@pytest.fixture(scope="module")
def site():
    """The generator of the API pages, docs/_ext/ffid_docs.py."""
    pytest.importorskip("sphinx", reason="Sphinx is not installed (pip install -e '.[docs]'; make docs does)")
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        yield importlib.import_module("ffid_docs")
    finally:
        sys.path.remove(str(DOCS / "_ext"))


def _dump_dom(pages, tmp):
    """The DOM Chromium builds for each page (paths under the built site), in parallel."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); the browser check is skipped")

    def one(i_page):
        i, page = i_page
        proc = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp}/p{i}",
             "--dump-dom", (HTML / page).resolve().as_uri()],
            capture_output=True, text=True, timeout=120,
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        return proc.stdout

    with ThreadPoolExecutor(2) as pool:
        return dict(zip(pages, pool.map(one, enumerate(pages))))


def _text(dom):
    """The visible text of a DOM, roughly: tags dropped, whitespace folded."""
    return " ".join(re.sub(r"<[^>]+>", " ", re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.S)).split())


def _images(dom, page):
    """The files of the <img> elements of a page, as paths in the built site."""
    return [(HTML / page).parent / src for src in re.findall(r'<img\b[^>]*\bsrc="([^"]+)"', dom)]


def test_index_links_every_page_and_the_api_page_documents_fit_fir(html, tmp_path):
    dom = _dump_dom(["index.html", "api/ffid.html", "api/generated/ffid.estimation.fit_fir.html"], tmp_path)
    index = dom["index.html"]
    links = set(re.findall(r'href="([^"#]+)', index))
    # every Markdown page of docs/ (the toctree takes them by glob), the case studies, the
    # gallery and the API reference
    pages = {f"{p.stem}.html" for p in DOCS.glob("*.md") if p.stem != "index"}
    assert pages <= links, f"pages missing from the index: {sorted(pages - links)}"
    assert {"cases/case1.html", "cases/case2.html", "auto_examples/index.html", "api/index.html"} <= links
    assert "identification for feedforward" in _text(index)

    # the page of the package lists fit_fir and links to where it is documented
    assert 'href="generated/ffid.estimation.fit_fir.html#ffid.estimation.fit_fir"' in dom["api/ffid.html"]
    # ... and that page documents it: its signature, its summary line and its parameters
    page = dom["api/generated/ffid.estimation.fit_fir.html"]
    assert re.search(r'<dt\b[^>]*\bid="ffid\.estimation\.fit_fir"', page), "no object description of fit_fir"
    import ffid

    summary = ffid.fit_fir.__doc__.strip().splitlines()[0]
    text = _text(page)
    assert "".join(summary.replace("``", "").split()) in "".join(text.split())
    assert "Parameters" in text and "Returns" in text
    for name in ("n_ac, n_c", "kernel", "noise_variance", "tune"):
        assert re.search(rf"<strong>{re.escape(name)}</strong>", page), f"parameter {name!r} not documented"


def test_case_study_and_gallery_pages_show_the_figures_made_at_build_time(html, tmp_path):
    pages = ["cases/case1.html", "cases/case2.html", "auto_examples/plot_preactuation.html"]
    dom = _dump_dom(pages, tmp_path)
    expect = {"cases/case1.html": {"fig4_impulse.png", "fig5_bode.png", "fit_boxplot.png"},
              "cases/case2.html": {"fig6_tracking.png", "fig7_feedforward.png", "fig7_feedforward_second_task.png"},
              "auto_examples/plot_preactuation.html": {"sphx_glr_plot_preactuation_001.png",
                                                       "sphx_glr_plot_preactuation_002.png"}}
    for page in pages:
        images = _images(dom[page], page)
        assert expect[page] <= {p.name for p in images}, page
        for path in images:
            assert path.read_bytes()[:8] == PNG, f"{path} is not a PNG"
    # the results table of the run is on the page
    assert "LS" in _text(dom["cases/case1.html"]) and "| estimator |" not in dom["cases/case1.html"]
    assert "<table" in dom["cases/case1.html"] and "<table" in dom["cases/case2.html"]


def test_every_public_name_is_documented_once(html, site):
    """Each name of a public module's __all__ has one object description, on its owner's page."""
    ids: dict[str, int] = {}
    for page in (HTML / "api" / "generated").glob("*.html"):
        for anchor in re.findall(r'<dt\b[^>]*\bid="([^"]+)"', page.read_text(encoding="utf-8")):
            ids[anchor] = ids.get(anchor, 0) + 1
    for page in (HTML / "api").glob("ffid*.html"):  # the constants
        for anchor in re.findall(r'<dt\b[^>]*\bid="([^"]+)"', page.read_text(encoding="utf-8")):
            ids[anchor] = ids.get(anchor, 0) + 1
    missing, twice = [], []
    for mod_name in site.MODULES:
        mod = importlib.import_module(mod_name)
        for name in mod.__all__:
            if name.startswith("__"):
                continue
            target = f"{site.owner_of(name, getattr(mod, name))}.{name}"
            count = ids.get(target, 0)
            (missing if count == 0 else twice if count > 1 else []).append(target)
    assert not missing, f"public names without documentation: {missing}"
    assert not twice, f"public names documented more than once: {twice}"


def test_owner_of_a_name_is_the_lowest_layer_module_that_exports_it(site):
    from sphinx.errors import ExtensionError

    import ffid
    from ffid import signals

    assert site.owner_of("fit_fir", ffid.fit_fir) == "ffid.estimation"
    assert site.owner_of("apply_fir", signals.apply_fir) == "ffid.signals"  # also in feedforward and ffid
    assert site.owner_of("ValidationError", ffid.ValidationError) == "ffid"  # defined in ffid.util
    with pytest.raises(ExtensionError, match="'apply_fir' is in no __all__"):
        site.owner_of("apply_fir", ffid.fit_fir)  # the name, but another object
