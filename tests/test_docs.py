"""The documentation site builds with no warning (quick mode: the check ``make test`` runs).

Sphinx runs with ``-W`` (warnings are errors) and ``-n`` (every cross-reference must resolve) over
the same pages as ``make docs`` -- user guide, notebooks, API reference from every docstring --
with ``MICROFLIGHT_DOCS_QUICK=1``: the notebooks are rendered without executing them and no flight
is flown for the reproduce and animation pages. A docstring that does not parse, a reference to a
renamed function or a README section the guide includes that was renamed fails here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.integration
def test_docs_build_quick_without_warnings(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_nb")
    pytest.importorskip("numpydoc")
    pytest.importorskip("pydata_sphinx_theme")
    env = dict(os.environ, MICROFLIGHT_DOCS_QUICK="1", MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q", "-E", "-b", "html",
         str(ROOT / "docs"), str(tmp_path / "html")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-6000:]
    html = tmp_path / "html"
    # the pages exist: landing page, a notebook, the API of each package, the generated pages
    for page in ("index.html", "generated/notebooks/01_trajectories.html",
                 "generated/api.html", "generated/api/plant.FlightLog.html",
                 "reproducing.html", "flights.html"):
        assert (html / page).is_file(), page
    api = (html / "generated/api.html").read_text()
    for name in ("trajgen.min_snap", "plant.simulate", "controllers.BeeCascaded",
                 "experiments.compare", "microflight.MicroflightError"):
        assert name in api, name
    # The formulas are typeset by the MathJax the site ships, not one from a CDN that an offline
    # machine cannot reach (issue 27, L15: raw TeX offline); docs-check opens them in Chromium.
    with_math = [p for p in html.rglob("*.html") if 'class="math' in p.read_text()]
    assert html / "generated/notebooks/01_trajectories.html" in with_math
    for page in with_math:
        scripts = re.findall(r'<script[^>]*src="([^"]*mathjax[^"]*)"', page.read_text(), re.I)
        assert scripts and all("://" not in s for s in scripts), (page, scripts)
        local = (page.parent / scripts[0].split("?")[0]).resolve()
        assert local == (html / "_static/mathjax/tex-chtml.js").resolve() and local.is_file()
    fonts = html / "_static/mathjax/output/chtml/fonts/woff-v2"
    assert (fonts / "MathJax_Main-Regular.woff").is_file()


def test_docs_build_without_packaged_mathjax_names_the_install(monkeypatch):
    """No fallback to the CDN: a missing MathJax package fails the build with its install line."""
    pytest.importorskip("sphinx")
    from importlib import metadata

    monkeypatch.syspath_prepend(str(ROOT / "docs" / "_ext"))
    import offline_math
    from sphinx.errors import ExtensionError

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(offline_math.metadata, "distribution", missing)
    with pytest.raises(ExtensionError, match=r"sphinx-mathjax-offline.*pip install"):
        offline_math.mathjax_static_dir()


_EXECUTE = """
import sys
sys.path.insert(0, sys.argv[2])
import nbformat
from jupyter_cache.executors.utils import single_nb_execution  # what myst-nb's cache mode runs
if sys.argv[1] == "quiet":
    import quiet_kernels
    quiet_kernels.setup(None)
nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(6 * 7)")])
nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
result = single_nb_execution(nb, cwd=sys.argv[3], timeout=120, allow_errors=False)
assert result.err is None, result.exc_string
print(nb.cells[0].outputs[0]["text"].strip())
"""


@pytest.mark.integration
@pytest.mark.parametrize("mode", ["quiet", "default"])
def test_notebook_execution_in_the_docs_build_is_quiet(mode, tmp_path):
    # issue 27 L11: `make docs` printed one "[IPKernelApp] WARNING ... without encryption" line
    # per executed notebook; the docs' kernels get manager-provisioned CurveZMQ keys, as the
    # warning itself recommends
    pytest.importorskip("jupyter_cache")
    pytest.importorskip("ipykernel")
    proc = subprocess.run([sys.executable, "-c", _EXECUTE, mode, str(ROOT / "docs" / "_ext"),
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split()[-1] == "42"  # the cell ran, encrypted or not
    if mode == "quiet":
        import zmq

        if not zmq.has("curve"):
            pytest.skip("pyzmq without CurveZMQ: the kernels cannot be encrypted")
        assert "WARNING" not in proc.stderr, proc.stderr
    else:  # the control: the warning this fixes (absent from an ipykernel that never warned)
        import ipykernel

        if int(ipykernel.__version__.split(".")[0]) >= 7:
            assert "without encryption" in proc.stderr
