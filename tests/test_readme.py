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
