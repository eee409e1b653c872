"""The README's Python snippets run as written (the docs' user guide includes the same ones).

Each fenced ``python`` block of README.md is executed, in order, in a fresh namespace, in an empty
folder (like a fresh clone: nothing under ``out/`` exists beforehand). A snippet that rots — a
renamed function, a changed argument — fails here and not in a reader's terminal.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_readme_has_python_snippets():
    assert len(BLOCKS) >= 4


@pytest.mark.integration
@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_readme_snippet_runs(i, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    code = compile(BLOCKS[i], f"README.md[python block {i + 1}]", "exec")
    try:
        exec(code, {"__name__": f"readme_{i}"})
    finally:
        plt.close("all")
    # whatever the snippet says it writes under out/ exists afterwards
    for name in re.findall(r"\"(out/[^\"]+)\"", BLOCKS[i]):
        assert (tmp_path / name).exists(), name


def _notebook(path: Path, source: str) -> Path:
    import nbformat

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source)])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nbformat.write(nb, path)
    return path


@pytest.mark.integration
def test_readme_headless_notebook_command_runs(tmp_path):
    # issue 27 L12: the command the README gives to run a notebook headless exists in the dev
    # environment and does what the README says (runs the cells, fails on an error)
    import shlex
    import subprocess
    import sys

    pytest.importorskip("nbclient")
    cmd = re.search(r"`(\.venv/bin/jupyter execute [^`]+\.ipynb)`", README.read_text())
    assert cmd, "README: no `.venv/bin/jupyter execute ...` line"
    argv = shlex.split(cmd.group(1))
    jupyter = Path(sys.executable).parent / "jupyter"
    assert jupyter.exists(), jupyter
    (tmp_path / "notebooks").mkdir()
    good = _notebook(tmp_path / "notebooks" / "good.ipynb",
                     "from pathlib import Path\nPath('ran.txt').write_text(str(6 * 7))")
    bad = _notebook(tmp_path / "notebooks" / "bad.ipynb", "raise RuntimeError('boom')")
    for nb, ok in ((good, True), (bad, False)):
        run = subprocess.run([str(jupyter), *argv[1:-1], str(nb)], cwd=nb.parent,
                             capture_output=True, text=True, timeout=240)
        assert (run.returncode == 0) == ok, run.stderr[-2000:]
    assert (tmp_path / "notebooks" / "ran.txt").read_text() == "42"
