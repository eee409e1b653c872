"""Sphinx configuration of the microflight documentation (``make docs``).

``MICROFLIGHT_DOCS_QUICK=1`` (used by ``tests/test_docs.py`` and ``make test``) builds the same
pages without executing the notebooks and without flying the reproduce/compare runs or drawing the
animations, so that a broken docstring, link or reference fails fast; ``make docs`` is the full
build (notebooks executed through jupyter-cache under ``docs/_build``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS / "_ext"))

import matplotlib  # noqa: E402

import microflight  # noqa: E402

# This process draws the generated figures off screen (the kernels' backend: microflight_docs).
matplotlib.use("Agg")

QUICK = os.environ.get("MICROFLIGHT_DOCS_QUICK", "") not in ("", "0")

project = "microflight"
author = "the microflight developers"
copyright = "microflight developers, MIT licence"
release = version = microflight.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "offline_math",  # sphinx.ext.mathjax with a MathJax copied into the site (no CDN)
    "numpydoc",
    "myst_nb",
    "microflight_docs",
    "quiet_kernels",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "Thumbs.db", ".DS_Store"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# -- every reference must resolve (-W turns a broken one into an error) ------------------------
nitpicky = True
# References into other projects cannot resolve offline (no intersphinx download at build time);
# our own names must all resolve.
nitpick_ignore_regex = [
    ("py:.*", r"(numpy|np|casadi|ca|scipy|matplotlib|pandas|pathlib|collections|typing|"
              r"dataclasses|argparse|concurrent|dask|distributed|os|enum|abc|control|"
              r"pyarrow|types|io|datetime|logging|threading)(\..*)?"),
    ("py:.*", r"(Sym|SX|MX|DM|Figure|Axes|Path|Generator|ArrayLike|NDArray|Callable|Iterable|"
              r"Sequence|Mapping|Any|Self|Literal|Iterator|TypeAlias|array_like|array-like|"
              r"optional|callable|sequence|iterable|mapping|scalar|default|of|or|shape)"),
    ("py:class", r"(int|float|str|bool|dict|list|tuple|set|bytes|object|type|None|complex|"
                 r"ValueError|Exception|RuntimeError|TypeError|KeyError|Warning|UserWarning)"),
    # private names (a leading underscore) are documented nowhere by design
    ("py:.*", r"(.*\.)?_[A-Za-z].*"),
]
suppress_warnings = ["mystnb.unknown_mime_type"]

# -- API reference: autosummary of each package's __all__ ---------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = False  # a package's __all__ is its public API
autosummary_imported_members = False  # modules without __all__: only what they define
autodoc_default_options = {"members": True, "inherited-members": False, "show-inheritance": True}
autodoc_typehints = "none"  # types are written in the numpydoc sections
autodoc_member_order = "bysource"
# defaults as written (``families=FAMILIES``), not their repr (a dict of dataclasses that the
# signature parser read as class names)
autodoc_preserve_defaults = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- notebooks (myst-nb) -------------------------------------------------------------------------
nb_execution_mode = "off" if QUICK else "cache"
nb_execution_cache_path = str(DOCS / "_build" / ".jupyter_cache")
nb_execution_timeout = 900
nb_execution_in_temp = True
nb_execution_raise_on_error = True
nb_execution_show_tb = True
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# -- HTML ------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = "microflight"
html_static_path = ["_static"]
html_favicon = "_static/favicon.svg"
html_logo = "_static/favicon.svg"
# light by default: an empty stored mode makes the theme log a console error (docs-check)
html_context = {"default_mode": "light"}
# single pages without a section: no empty "Section Navigation" sidebar
html_sidebars = {p: [] for p in ("getting_started", "flights", "reproducing", "building_the_docs")}
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
    "secondary_sidebar_items": ["page-toc"],
    "header_links_before_dropdown": 4,
    "logo": {"text": "microflight"},
}
html_last_updated_fmt = None

microflight_docs_quick = QUICK
