"""The notebooks as a new user runs them: figures inline, files only under ``out/``, the
notebooks extra and its make target.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import os
import subprocess

import pytest
from _cli import (
    ROOT,
)


@pytest.mark.integration
def test_notebook_01_shows_figures_inline_and_writes_only_under_out(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    path = ROOT / "notebooks" / "01_trajectories.ipynb"
    nb = nbformat.read(path, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "matplotlib.use" not in code
    env_backend = os.environ.pop("MPLBACKEND", None)  # a notebook uses the kernel's inline one
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images, "no figure shown inline"
    written = [p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()]
    assert written and all(p.parts[0] == "out" for p in written), written


@pytest.mark.integration
def test_notebooks_extra_and_make_target():
    import shutil
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert any(d.startswith("jupyterlab") for d in extras["notebooks"])
    if shutil.which("make") is None:
        pytest.skip("make not installed")
    dry = subprocess.run(["make", "-n", "notebooks"], cwd=ROOT, capture_output=True, text=True)
    assert dry.returncode == 0, dry.stderr
    assert "'.[notebooks]'" in dry.stdout
    assert "env -u MPLBACKEND" in dry.stdout and "jupyter lab notebooks/" in dry.stdout
