"""Pinned regression of ``microflight reproduce --quick --json`` (issue 22, item 5).

Every other test checks behaviour against independent truth; this one only pins the numbers, so
that a change of any reproduced figure is a deliberate one: the seeds, the noise, a model, a gain
or a metric that moves a row shows here, row by row, next to the stored value.

The stored rows are ``tests/data/reproduce_quick.json``, regenerated after a deliberate change by

    .venv/bin/microflight reproduce --quick --json --workers 1 > tests/data/reproduce_quick.json

(say why in the commit).  Tolerance: ``ours`` within a relative 1e-6 (absolute 1e-9 in the row's
unit) of the stored value, missing values (a crashed flight's RMS) missing in both, every other
field equal.  The flights are seeded and came out bit for bit the same on one machine with 1 or 2
workers, a fresh compile cache, and interpreted (no C compiler on the PATH); the tolerance leaves
room for the last bits another compiler or libm may change, and is far below the seed-to-seed
spread of the rows (percents), so no real change hides in it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

PINNED = Path(__file__).resolve().parents[1] / "data" / "reproduce_quick.json"
REGENERATE = ".venv/bin/microflight reproduce --quick --json --workers 1 > " \
             "tests/data/reproduce_quick.json"
REL_TOL, ABS_TOL = 1e-6, 1e-9
KEY = ("scenario", "robot", "controller", "metric")


def _differences(pinned: list[dict], now: list[dict]) -> list[str]:
    """One line per row that differs beyond the tolerance (empty: the same numbers)."""
    key = lambda row: tuple(row[k] for k in KEY)  # noqa: E731
    old, new = {key(r): r for r in pinned}, {key(r): r for r in now}
    out = [f"row {k} gone" for k in old.keys() - new.keys()]
    out += [f"row {k} new: {new[k]['ours']!r}" for k in new.keys() - old.keys()]
    for k in old.keys() & new.keys():
        a, b = old[k], new[k]
        for field in a.keys() | b.keys():
            if field == "ours":
                continue
            if a.get(field) != b.get(field):
                out.append(f"{k}: {field} {a.get(field)!r} -> {b.get(field)!r}")
        x, y = a["ours"], b["ours"]
        if (x is None) != (y is None) or (
                x is not None and not math.isclose(x, y, rel_tol=REL_TOL, abs_tol=ABS_TOL)):
            out.append(f"{k}: ours {x!r} -> {y!r} [{a['unit']}]")
    return sorted(out)


def test_differences_name_each_changed_row_and_tolerate_the_last_bits():
    row = {"scenario": "s", "robot": "r", "controller": "c", "metric": "m", "unit": "cm",
           "ours": 2.0, "paper": 2.9, "calibrated": False}
    assert _differences([row], [dict(row, ours=2.0 * (1 + 1e-9))]) == []
    assert _differences([row], [dict(row, ours=2.0 * (1 + 1e-5))]) == [
        f"('s', 'r', 'c', 'm'): ours 2.0 -> {2.0 * (1 + 1e-5)!r} [cm]"]
    assert _differences([row], [dict(row, ours=None)]) == ["('s', 'r', 'c', 'm'): ours 2.0 -> "
                                                           "None [cm]"]
    assert _differences([row], [dict(row, paper=3.0)]) == [
        "('s', 'r', 'c', 'm'): paper 2.9 -> 3.0"]
    assert _differences([row], []) == ["row ('s', 'r', 'c', 'm') gone"]


@pytest.mark.integration
def test_reproduce_quick_json_is_the_pinned_file(capsys):
    from experiments.cli import main

    assert main(["reproduce", "--quick", "--json", "--workers", "1"]) == 0
    now = json.loads(capsys.readouterr().out)
    pinned = json.loads(PINNED.read_text())
    diff = _differences(pinned, now)
    assert not diff, (f"{len(diff)} reproduced rows changed; if deliberate, regenerate with "
                      f"`{REGENERATE}` and say why in the commit:\n  " + "\n  ".join(diff))
