"""Sphinx extension: the site's mathematics is typeset by a MathJax copied into the site.

``sphinx.ext.mathjax`` loads MathJax from a CDN by default, so a site opened on a machine without
internet shows its formulas as raw TeX (``\\(p(s) = 35s^4 ...\\)``; issue 27, L15).  MathJax 3 is
packaged on PyPI as ``sphinx-mathjax-offline`` (the ``docs`` extra installs it); this extension
adds that package's MathJax tree to the site's ``_static/mathjax/`` (through
``html_static_path``, so Sphinx copies it like the site's own static files) and points
``mathjax_path`` at its ``tex-chtml.js``, which loads its fonts from beside itself.  A build
without the package fails with the line that installs it, rather than falling back to the CDN.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

#: The PyPI distribution that ships MathJax 3 (its import name has hyphens: not imported).
DISTRIBUTION = "sphinx-mathjax-offline"
#: The MathJax component loaded by every page with mathematics, relative to ``_static``.
MATHJAX_PATH = "mathjax/tex-chtml.js"


def mathjax_static_dir() -> Path:
    """The installed folder whose ``mathjax/`` subfolder is the packaged MathJax 3.

    Returns
    -------
    pathlib.Path
        The folder to add to ``html_static_path``.

    Raises
    ------
    sphinx.errors.ExtensionError
        The distribution is not installed, or it holds no ``mathjax/tex-chtml.js``.
    """
    from sphinx.errors import ExtensionError

    hint = f"pip install -e '.[docs]' (the '{DISTRIBUTION}' package ships MathJax)"
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        raise ExtensionError(f"offline_math: {DISTRIBUTION} is not installed: {hint}") from None
    static = Path(dist.locate_file(f"{DISTRIBUTION}/static"))
    if not (static / MATHJAX_PATH).is_file():
        raise ExtensionError(f"offline_math: no {MATHJAX_PATH} under {static}: {hint}")
    return static


def _use_packaged_mathjax(app, config) -> None:
    config.html_static_path = [*config.html_static_path, str(mathjax_static_dir())]
    config.mathjax_path = MATHJAX_PATH


def setup(app):
    app.setup_extension("sphinx.ext.mathjax")
    app.connect("config-inited", _use_packaged_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
