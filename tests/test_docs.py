"""The documentation site builds with no warning (quick mode: the check ``make test`` runs).

Sphinx runs with ``-W`` (warnings are errors) and ``-n`` (every cross-reference must resolve) over
the same pages as ``make docs`` -- user guide, notebooks, API reference from every docstring --
with ``MICROFLIGHT_DOCS_QUICK=1``: the notebooks are rendered without executing them and no flight
is flown for the reproduce and animation pages. A docstring that does not parse, a reference to a
renamed function or a README section the guide includes that was renamed fails here.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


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
