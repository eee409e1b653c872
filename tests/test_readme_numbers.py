"""The README's numbers of the default comparison follow from the code (issue 27, L14).

``make demo`` printed "204 flights" where the README said 216.  The flight count, the rows of the
degradation block and the peak accelerations printed in it are fixed by the registry, the path
families and the default seeds, not by the noise, so they are checked here against
:func:`experiments.compare.flight_plan` (what ``compare`` flies) and the families' own
``aggressiveness``, without flying; the levels and thresholds in the block come from flights and
are regenerated with the command the README names.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()
HEAD = re.search(r"Degradation and breakdown of the default run \((\d+) flights", README)
BLOCK = re.search(r"```\n(.*?)```", README[HEAD.start():] if HEAD else "", flags=re.S)
ROW = re.compile(r"^  (\S+)\s+(\S+)\s+(\S+)\s+\[\s*([\d.]+)(?: cm|°)\] degrades at (.+?)\s+"
                 r"breaks down at (.+)$")


def _rows():
    assert HEAD and BLOCK, "README: the default run's degradation block is missing"
    rows, skipped = [], []
    for line in BLOCK.group(1).splitlines():
        m = ROW.match(line)
        if m:
            rows.append(m.groups())
        elif line.strip():
            skipped.append(line.split(None, 2))
    return rows, skipped


def _default_pairs():
    from experiments.registry import controller, controller_names, robot_names

    return [(r, c) for r in robot_names() for c in controller_names() if controller(c).can_fly(r)]


def test_readme_flight_count_is_the_default_plan():
    from experiments.compare import DEFAULT_SEEDS, flight_plan
    from experiments.paths import FAMILIES

    rows, _ = _rows()
    flown = sorted({(r, c) for r, c, *_ in rows})
    assert flown == sorted(_default_pairs())  # every pair passed its hover in the README run
    assert int(HEAD.group(1)) == len(flight_plan(flown, tuple(FAMILIES), seeds=DEFAULT_SEEDS))


def test_readme_block_has_one_row_per_pair_and_family_flown():
    from experiments.compare import flight_plan
    from experiments.paths import FAMILIES

    rows, skipped = _rows()
    # one row per (robot, controller, family) flown, in the order compare flies them
    plan = list(dict.fromkeys((r, c, f) for r, c, f, _, _ in
                              flight_plan(_default_pairs(), tuple(FAMILIES))))
    assert [(r, c, f) for r, c, f, *_ in rows] == plan
    not_yaw = {(r, c) for r, c in _default_pairs() for f in FAMILIES
               if (r, c, f) not in plan}
    assert {(r, c) for r, c, _ in skipped} == not_yaw
    assert all("yaw family not flown" in why for *_, why in skipped)


@pytest.mark.parametrize("which", [4, 5])
def test_readme_block_accelerations_are_the_levels(which):
    from experiments.paths import family

    rows, _ = _rows()
    for row in rows:
        at = row[which].strip()
        if at == "-":
            continue
        level, acc = re.fullmatch(r"(\S+) \((\S+)\)", at).groups()
        fam = family(row[2])
        assert float(level) in fam.default_levels, row
        assert f"{fam.aggressiveness(float(level)):.3g}" == acc, row
