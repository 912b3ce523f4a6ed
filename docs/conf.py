"""Sphinx configuration of ffid's documentation (``make docs``; ``docs/index.md``).

The Markdown pages of docs/ are read as they are (MyST-Parser); the API reference is
generated from the docstrings (numpydoc), the case-study figures by a short run of
``ffid reproduce`` and the gallery from ``examples/`` (sphinx-gallery), all at build time
(``docs/_ext/ffid_docs.py``).
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# Document the work tree's ffid even when another one is installed.
sys.path.insert(0, str(HERE.parent / "src"))
sys.path.insert(0, str(HERE / "_ext"))

import ffid  # noqa: E402

project = "ffid"
author = "ffid developers"
copyright = "ffid developers"  # noqa: A001
release = ffid.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "ffid_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# _build also holds the case-study runs (docs/_build/cases), whose results.md the case
# pages include: they are not pages of their own.
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.md5", "auto_examples/*.py"]
templates_path = ["_templates"]

# Markdown: anchors for the "#section" links of the existing pages.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# API reference: one page per public object, from the modules' __all__.
autosummary_generate = True
autosummary_ignore_module_all = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc Parameters sections give the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    # ffid's plotting functions return matplotlib Figures that pyplot does not manage.
    "image_scrapers": ("matplotlib", "ffid_docs.figure_scraper"),
    "abort_on_example_error": True,
    "download_all_examples": False,
    "show_memory": False,
    "remove_config_comments": True,
}

html_theme = "alabaster"
html_title = f"ffid {release}"
html_theme_options = {"description": "identification for feedforward", "fixed_sidebar": True,
                      "page_width": "1160px", "sidebar_width": "240px"}
html_static_path: list[str] = []
