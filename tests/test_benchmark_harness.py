"""The benchmarks' shared harness: options, best-of-N timing, ratios and the JSON record; and
that every benchmark uses it and says how to run it."""

from __future__ import annotations

import ast
import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _harness():
    spec = importlib.util.spec_from_file_location("_harness", BENCHMARKS / "_harness.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["_harness"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_best_of_is_the_fastest_call_and_returns_the_result():
    harness = _harness()
    calls = []
    ticks = iter([0.0, 5.0, 10.0, 11.0, 20.0, 23.0])  # calls of 5 s, 1 s and 3 s
    seconds, result = harness.best_of(lambda: calls.append(1) or len(calls), 3,
                                      clock=lambda: next(ticks))
    assert seconds == 1.0 and result == 3 and len(calls) == 3


def test_record_computes_ratios_and_writes_json(tmp_path):
    harness = _harness()
    args = harness.parser("Doc.\n\nMore.").parse_args(["--quick", "--json",
                                                        str(tmp_path / "r.json")])
    record = harness.Record("demo", args)
    record.figure("base_s", 2.0, "s")
    assert record.figure("fast_s", 0.5, "s", baseline="base_s") == pytest.approx(0.25)
    record.data["rows"] = [{"n": 10}]
    record.write()
    out = json.loads((tmp_path / "r.json").read_text())
    assert out["benchmark"] == "demo" and out["options"] == {"quick": True}
    assert out["figures"][1] == {"name": "fast_s", "value": 0.5, "unit": "s",
                                 "baseline": "base_s", "ratio": 0.25}
    assert out["rows"] == [{"n": 10}] and out["machine"]["cpu_count"] >= 1
    with pytest.raises(KeyError):
        record.figure("orphan", 1.0, "s", baseline="never_recorded")


@pytest.mark.parametrize("path", sorted(p for p in BENCHMARKS.glob("*.py")
                                        if not p.name.startswith("_")), ids=lambda p: p.name)
def test_every_benchmark_uses_the_harness_and_names_its_run_line(path):
    source = path.read_text()
    doc = ast.get_docstring(ast.parse(source)) or ""
    assert re.search(rf"\.venv/bin/python benchmarks/{path.stem}\.py", doc), \
        f"{path.name}: its docstring gives no '.venv/bin/python benchmarks/{path.name}' line"
    assert "from _harness import" in source and "record.write()" in source, path.name
    assert re.fullmatch(r"[a-z]+(_[a-z]+)*", path.stem), path.name
