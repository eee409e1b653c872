"""The hypothesis section of ``microflight reproduce``: every candidate flies the
paper's scenarios in --quick, its rows stay out of the prediction count, and the verdict applies
the ± 30 % rule to the paper's numbers."""

from __future__ import annotations

import json
import math

import pytest

from experiments.cli import main
from experiments.papers import hypotheses as H
from experiments.papers.paper_values import CALIBRATED
from experiments.results import prediction_summary


@pytest.mark.integration
def test_every_candidate_flies_in_quick_and_stays_out_of_the_count(capsys):
    calibrated = dict(CALIBRATED)
    code = main(["reproduce", "--quick", "--hypotheses", "--json", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 0
    rows = json.loads(out)
    assert {r["hypothesis"] for r in rows} == {h.name for h in H.HYPOTHESES}
    for h in H.HYPOTHESES:
        mine = {r["metric"]: r for r in rows if r["hypothesis"] == h.name}
        assert set(mine) == {m[0] for m in H.METRICS}
        assert mine["crashed"]["ours"] == 0
        assert mine["rms_roll"]["ours"] > 0 and mine["inf_on_y"]["ours"] > 0
        assert mine["yaw_drift"]["ours"] > 0
    assert prediction_summary(rows) == (0, 0)  # tests of causes, not predictions
    assert dict(CALIBRATED) == calibrated  # nothing was re-sized


def test_unknown_candidate_is_one_line(capsys):
    code = main(["reproduce", "--hypotheses", "moonbeam"])
    assert code == 2
    assert "moonbeam" in capsys.readouterr().err


def test_verdict_applies_the_30_percent_rule_and_the_ordering():
    paper = H._paper()
    assert paper["on_over_off_x"] == 3.3 / 1.7 and paper["roll_over_pitch"] == 7.0 / 4.2
    near = {k: v for k, v in paper.items()}
    near["yaw_drift"] = 0.75 * 900  # inside ± 30 %
    far = {k: 0.5 * v for k, v in paper.items()}  # every number 50 % low
    far["on_over_off_x"] = far["on_over_off_y"] = far["on_over_off_z"] = 1.2
    off = dict(far, on_over_off_z=0.9)
    for r in (near, far, off):
        r.update(drift_ramp_r2=0.5, saturated_on=0.0, crashed=0.0)
    result = {"paper": paper, "results": {"near": near, "far": far, "off": off},
              "hypotheses": [], "quick": False}
    v = dict(H.verdicts(result))
    assert v["Fig. 7 drift magnitude"] == ["near"]
    assert v["Table II ordering (yaw on worse on every axis)"] == ["near", "far"]
    assert v["Table II ratios"] == ["near"]
    assert not math.isnan(paper["yaw_drift"])
    text = H.hypotheses_table(result)
    assert "Fig. 7 drift magnitude: near" in text
