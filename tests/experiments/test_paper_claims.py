"""The RoboBee paper's claim scenario (Chirarattananon et al. 2014), the as-flown Bee++ set-up
(Bena et al. 2022), the paper's numbers compared like for like, and which reproduce rows are
calibrations rather than predictions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments import FlightConditions
from experiments.papers import bena, claim
from experiments.papers.paper_values import CALIBRATED, PAPER, paper_value
from experiments.papers.scenarios import SCENARIOS
from microflight import MicroflightError


@pytest.mark.integration
def test_claim_scenario_single_loop_wins_slow_and_breaks_first_fast(tmp_path):
    from experiments.figures import save, scenario_figures

    r = claim.claim(durations=(1.0, 0.4), seeds=(0,))
    m = r.metrics
    # Sec. II-C: at the paper's 1.0-s flight the single loop tracks better than the cascade.
    assert m["rms_single_1s"].value < m["rms_cascaded_1s"].value
    assert m["ratio_1s"].value == pytest.approx(m["rms_cascaded_1s"].value
                                                / m["rms_single_1s"].value)
    # 10 cm in 0.4 s: the single loop's rate feedforward flips the robot; the cascade survives.
    assert m["crashed_single_0.4s"].value == 1.0 and m["crashed_cascaded_0.4s"].value == 0.0
    assert [row["winner"] for row in r.extra["table"]] == ["single", "cascaded"]
    assert m["claim_holds_down_to"].value == 1.0 and m["claim_first_fails"].value == 0.4
    text = claim.claim_table(r)
    assert "stops holding at 0.4 s" in text and "100% crashed" in text
    rows = r.rows()
    assert {row["metric"] for row in rows} == set(m)  # crashes are metrics, not a crash row
    assert not any(row["calibrated"] for row in rows)
    (stem, fig), = scenario_figures(r).items()
    assert save(fig, tmp_path / f"{stem}.png").stat().st_size > 0


def test_claim_is_in_reproduce():
    assert "robobee_claim" in SCENARIOS


def test_as_flown_bee_configuration_is_the_default():
    flown = bena._controller("as-flown")
    full = bena._controller("full")
    # Sec. IV-A: gyroscopic term off; angular-acceleration reference from eq. (18).
    assert flown.gyroscopic is False and flown.feedforward == "yaw"
    assert full.gyroscopic is True and full.feedforward == "flatness"
    r = bena.hover(duration=2.0, seeds=(0,), configuration="full")
    assert not r.crashed
    with pytest.raises(MicroflightError, match="configuration"):
        bena.hover(duration=1.0, seeds=(0,), configuration="printed")


def test_yaw_step_numbers_are_like_the_papers():
    r = bena.yaw_steps(hold=1.0, conditions=FlightConditions(disturbances="none"),
                       seeds=(0,))
    m = r.metrics
    # average rate over a turn = step / turn time, below the peak rate
    assert m["avg_yaw_rate"].value == pytest.approx(
        (math.pi / 2) / m["turn_time_90"].value, rel=0.05)
    assert m["avg_yaw_rate"].value < m["peak_yaw_rate"].value
    assert m["max_turn_time"].value >= m["turn_time_90"].value
    assert {"rise_time", "overshoot", "peak_yaw_rate", "rms_yaw_settled"} <= set(m)  # kept
    # the paper's torque estimate: J_zz x peak yaw acceleration (4e-9 x 143 = 5.7e-7 N m)
    assert m["step_yaw_torque"].value == pytest.approx(4e-9 * m["peak_yaw_acc"].value, rel=0.01)
    pv = paper_value("bena_yaw_steps", "step_yaw_torque")
    assert pv.value * 1e-7 == pytest.approx(4e-9 * PAPER["bena_yaw_steps"]["peak_yaw_acc"].value,
                                            rel=0.01)
    # the paper's yaw control error is over the whole flight, transitions included
    assert m["rms_yaw_tracking"].value > m["rms_yaw_settled"].value


def test_calibrated_rows_are_paper_rows_and_flagged():
    for scenario, metric in CALIBRATED:
        assert paper_value(scenario, metric) is not None, (scenario, metric)
    r = bena.hover(duration=1.0, seeds=(0,))
    flags = {row["metric"]: row["calibrated"] for row in r.rows()}
    assert flags["rms_roll"] and flags["rms_z"] and not flags["rms_x"]


def test_drift_paper_value_is_fig7():
    pv = paper_value("bena_yaw_off", "yaw_drift")
    assert pv.value == 900.0 and "Fig. 7" in pv.source
    assert np.isclose(paper_value("bena_hover", "rms_yaw_table_i").value, 9.0)


def test_prediction_summary_counts_only_uncalibrated_paper_rows():
    from experiments.results import prediction_summary

    row = dict(scenario="s", robot="r", controller="c", unit="cm")
    rows = [dict(row, metric="a", ours=1.2, paper=1.0, calibrated=False),   # within 30 %
            dict(row, metric="b", ours=1.4, paper=1.0, calibrated=False),   # outside
            dict(row, metric="c", ours=None, paper=1.0, calibrated=False),  # crashed: outside
            dict(row, metric="d", ours=1.0, paper=1.0, calibrated=True),    # a fit
            dict(row, metric="e", ours=1.0, paper=None, calibrated=False)]  # no paper value
    assert prediction_summary(rows) == (1, 3)

