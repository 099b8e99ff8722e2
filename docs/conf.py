"""Sphinx configuration of the robustid documentation.

Build with ``bash docs/build.sh`` (``sphinx-build -W -b html docs docs/_build/html``): every
warning is an error, and the gallery scripts in ``examples/`` are executed.
"""

from __future__ import annotations

import os
import sys

import matplotlib

matplotlib.use("Agg")

sys.path.insert(0, os.path.abspath(".."))
sys.path.insert(0, os.path.abspath("_ext"))

import robustid  # noqa: E402

project = "robustid"
author = "robustid developers"
copyright = "robustid developers"  # noqa: A001
version = release = robustid.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "matplotlib.sphinxext.plot_directive",
    "study_summary",
]

templates_path = ["_templates"]
# _static/*.rst are included by pages (the committed real-data table), not pages themselves.
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb", "_static/*.rst"]
source_suffix = {".rst": "restructuredtext"}
root_doc = "index"
default_role = "code"

# --- API reference -------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# numpydoc's docstring validation, as warnings (so errors under -W). The checks the whole
# API passes: structure and order of the sections, documented parameters that exist, in the
# signature's order, with types and capitalised, punctuated descriptions; Returns/See Also
# entries well formed. Not (yet): PR01 (every parameter documented: ~90 classes and methods
# fail it), RT01, SA01, ES01, EX01.
numpydoc_validation_checks: set[str] = {
    "GL01", "GL03", "GL05", "GL06", "GL07", "GL09", "GL10",
    "PR02", "PR03", "PR05", "PR06", "PR08", "PR09", "PR10",
    "RT02", "RT04", "RT05",
    "SA02", "SA03", "SA04",
    "SS03", "SS04",
    "YD01",
}

# No network at build time: no cross-project links.
intersphinx_mapping: dict = {}

# --- gallery ---------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("figure_scraper.scrape_figures", "matplotlib"),
    "matplotlib_animations": False,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "min_reported_time": 1,
    "reference_url": {"robustid": None},
}

# --- plot directive (theory page) ----------------------------------------------------
plot_include_source = True
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 110)]
plot_rcparams = {"figure.figsize": (7.0, 3.2), "figure.autolayout": True}

# --- HTML ----------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"robustid {release}"
# _static/css holds the stylesheet; the rest of _static is included by pages, not served.
html_static_path = ["_static/css"]
html_css_files = ["robustid.css"]
# Pages without sub-pages: no (empty) section navigation, the article gets its width.
html_sidebars = {
    page: []
    for page in (
        "index", "getting_started", "theory", "user_guide", "real_data", "thesis",
        "comparison", "changelog",
    )
}  # fmt: skip
html_theme_options = {
    "navbar_align": "left",
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "header_links_before_dropdown": 8,
}
html_context = {"default_mode": "light"}
html_show_sourcelink = False

# MathJax 3 is served from the built site, not a CDN, so the math is typeset offline too:
# docs/build.sh fetches the pinned release (npm) and copies its es5/ directory to
# _build/html/_static/mathjax after sphinx-build. A path relative to _static/.
mathjax_path = "mathjax/tex-chtml.js"
# An undefined macro is a TeX error (MathJax's mjx-merror, which docs/check_rendered.py
# reports), not red text that passes unnoticed.
mathjax3_config = {"tex": {"packages": {"[-]": ["noundefined"]}}}
