"""Sphinx configuration of the documentation site: the guides in docs/, a tutorial, the controller guide
and the API reference from the docstrings. Built offline: ``python -m sphinx -W docs/site docs/_build``."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))

project = "spacecapture"
author = "the spacecapture developers"
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]
# the guides link to files of the repository (campaign folders, examples) that are not pages of the site
suppress_warnings = ["myst.xref_missing", "myst.header"]
myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
html_theme = "alabaster"
html_theme_options = {"show_powered_by": False}
html_show_sphinx = False
# nothing is fetched when a page is read: no MathJax (equations are written in Unicode), no remote asset
# a block without a language is plain text (Sphinx would highlight it as Python); long lines wrap
highlight_language = "none"
html_static_path = ["_static"]
html_css_files = ["wrap.css"]
