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
        if line.startswith("actuator limits"):  # the limits summary follows the rows
            break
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


# -- the reproduce table ------------------------------------------------------------------------
# The README's table comes from a full `microflight reproduce` (minutes of flights); what in it does
# not depend on the flights -- its rows, the paper column, the calibrated flags, the counts in the
# text -- is checked against the code and the pinned quick run (tests/data/reproduce_quick.json,
# the same rows with shortened flights); the count of predictions within 30 % against the table's
# own numbers.
REPRO = re.search(r"Output of `\.venv/bin/microflight reproduce` \((\d+) scenarios.*?the (\d+) "
                  r"`robobee_claim` rows, elided here.*?\n```\n(.*?)```", README, flags=re.S)
PINNED = Path(__file__).resolve().parent / "data" / "reproduce_quick.json"


def _reproduce_table() -> tuple[list[dict], str]:
    """The README's reproduce rows (claim rows elided) and the block's last line."""
    assert REPRO, "README: the reproduce output block is missing"
    lines = REPRO.group(3).rstrip("\n").splitlines()
    head, dashes = lines[0], lines[1]
    spans = [m.span() for m in re.finditer(r"-+", dashes)]
    names = [head[a:b].strip() for a, b in spans]
    rows = []
    for line in lines[2:lines.index("...")]:  # the claim rows and table follow the "..."
        cells = [line[a:b if i < len(spans) - 1 else None].strip()
                 for i, (a, b) in enumerate(spans)]
        rows.append(dict(zip(names, cells, strict=True)))
    return rows, lines[-1].strip()


def _number(cell: str) -> float | None:
    return None if cell == "-" else float(cell)


def test_readme_reproduce_rows_paper_values_and_flags_are_the_codes():
    import json

    rows, _ = _reproduce_table()
    pinned = [r for r in json.loads(PINNED.read_text()) if r["scenario"] != "robobee_claim"]
    keys = ("scenario", "robot", "controller", "metric", "unit")
    assert [tuple(r[k] for k in keys) for r in rows] == [tuple(r[k] for k in keys)
                                                        for r in pinned]
    for ours, code in zip(rows, pinned, strict=True):
        assert _number(ours["paper"]) == (None if code["paper"] is None
                                          else round(code["paper"], 2)), ours
        assert (ours["calibrated"] == "yes") == code["calibrated"], ours


def test_readme_reproduce_counts_are_the_codes():
    import json

    from experiments.papers import SCENARIOS
    from experiments.papers import claim as claim_module

    assert int(REPRO.group(1)) == len(SCENARIOS)
    quick = [r for r in json.loads(PINNED.read_text()) if r["scenario"] == "robobee_claim"]

    def per_duration(metric: str) -> bool:
        head, _, tail = metric.rpartition("_")
        return bool(head) and re.fullmatch(r"\d+(\.\d+)?s", tail) is not None

    per = {r["metric"].rpartition("_")[0] for r in quick if per_duration(r["metric"])}
    summary = [r for r in quick if not per_duration(r["metric"])]
    assert int(REPRO.group(2)) == len(per) * len(claim_module.DURATIONS) + len(summary)
    flights = re.search(r"the claim scenario's (\d+) flights", README)
    # each duration: every seed, the single loop and the cascade
    assert int(flights.group(1)) == len(claim_module.DURATIONS) * len(claim_module.SEEDS) * 2


def test_readme_prediction_count_follows_from_its_table():
    """The count the table ends with (and the text repeats) is what its rows give, up to the
    rounding of the printed "ours" (a row within half a printed digit of the 30 % edge may go
    either way)."""
    rows, last = _reproduce_table()
    counted = re.fullmatch(r"(\d+) of (\d+) predictions .*", last)
    assert counted, last
    within, n = map(int, counted.groups())
    assert f"**{within} of the {n} predictions lie within ± 30 %" in README
    preds = [r for r in rows if r["paper"] != "-" and r["calibrated"] != "yes"]
    assert len(preds) == n
    sure = maybe = 0
    for r in preds:
        paper = float(r["paper"])
        if r["ours"] == "-":
            continue
        ours, digits = float(r["ours"]), len(r["ours"].partition(".")[2])
        half = 0.5 * 10.0 ** -digits
        far, near = abs(ours - paper) + half, max(abs(ours - paper) - half, 0.0)
        sure += far <= 0.3 * abs(paper)
        maybe += near <= 0.3 * abs(paper)
    assert sure <= within <= maybe, (sure, within, maybe)
