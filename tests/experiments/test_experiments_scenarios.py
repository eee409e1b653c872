"""The paper scenarios fly (shortened where noted) and land within physical and published bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments import FlightConditions
from experiments.papers import bena, chirarattananon
from experiments.papers.paper_values import PAPER
from experiments.papers.scenarios import SCENARIOS, reproduce_rows

#: Still air; still air and the true state.
STILL = FlightConditions(disturbances="none")
IDEAL = FlightConditions(sensing="ideal", disturbances="none")

CM, DEG = 100.0, 180.0 / math.pi


@pytest.fixture(scope="module")
def hover_result():
    return bena.hover(duration=4.0, seeds=(0, 1))


def test_bena_hover_holds_position_and_attitude(hover_result):
    r = hover_result
    assert not r.crashed
    assert len(r.logs) == 2
    m = r.metrics
    # Same order as the paper's hover (2.9/2.3/1.1 cm, 7.0/4.2/9.6 deg): within a few cm / deg.
    for axis in "xyz":
        assert 0 < m[f"rms_{axis}"].ours < 5.0
    for angle in ("roll", "pitch", "yaw"):
        assert 0 < m[f"rms_{angle}"].ours < 15.0
    # The paper's numbers ride along with ours, in the same unit.
    assert m["rms_x"].paper.value == 2.9 and m["rms_x"].unit == m["rms_x"].paper.unit == "cm"


def test_hover_rows_carry_every_paper_metric(hover_result):
    rows = reproduce_rows([hover_result])
    keys = {"scenario", "robot", "controller", "metric", "unit", "ours", "paper", "calibrated"}
    assert all(set(row) == keys for row in rows)
    by_metric = {row["metric"]: row for row in rows}
    for name, value in PAPER["bena_hover"].items():
        assert by_metric[name]["paper"] == value.value
        assert by_metric[name]["ours"] == pytest.approx(hover_result.metrics[name].ours)


@pytest.mark.integration
def test_without_disturbances_the_error_is_sensing_alone(hover_result):
    quiet = bena.hover(duration=2.0, seeds=(0,), conditions=STILL)
    ideal = bena.hover(duration=2.0, seeds=(0,), conditions=IDEAL)
    assert ideal.sensing == "ideal"
    err = lambda r: np.linalg.norm([r.metrics[f"rms_{a}"].value for a in "xyz"])  # noqa: E731
    # Starting at rest on the set point, a perfect measurement leaves nothing to correct.
    assert err(ideal) < 1e-6
    assert err(ideal) < err(quiet) < 0.1 * err(hover_result)


def test_yaw_steps_are_fast_and_within_the_torque_limit():
    # Without the arena's random torque the physics bound below is exact.
    r = bena.yaw_steps(hold=1.0, conditions=STILL)
    assert not r.crashed
    m = r.metrics
    # Paper: ~200 ms per 90-deg turn. Bound: well under the 1-s hold, slower than instantaneous.
    assert 30.0 < m["turn_time_90"].ours < 800.0
    assert m["rise_time"].ours < m["turn_time_90"].ours + 1e-9
    # A rigid body cannot spin up faster than its largest yaw torque allows: J_zz * psi'' <= tau.
    from experiments.flights import make_robot

    bee = make_robot("bee++")
    assert m["peak_yaw_acc"].value * bee.inertia[2, 2] <= 1.2 * bee.max_torque[2]
    assert r.logs[0].t[-1] == pytest.approx(4.0, abs=1e-3)


def test_yaw_drifts_without_yaw_control():
    r = bena.yaw_off(duration=4.0)
    m = r.metrics
    # Fig. 7: with psi_d = psi nothing pulls the yaw back against the arena's random yaw torque.
    assert m["rms_yaw_angle_off"].value > 2 * m["rms_yaw_angle_on"].value
    assert m["yaw_drift"].value >= m["rms_yaw_angle_off"].value * 0.99
    assert len(r.extra["logs_on"]) == len(r.logs) == 1


def test_yaw_sine_tracks():
    r = bena.yaw_sine(duration=3.0)
    assert not r.crashed
    assert 0.0 < r.metrics["rms_yaw"].ours < 30.0  # paper: 7.1 deg


def test_yaw_pointing_keeps_the_target_in_view():
    r = bena.yaw_pointing(duration=4.0)
    assert not r.crashed
    m = r.metrics
    assert m["rms_yaw"].ours < 45.0  # inside a 90-deg field of view (Sec. IV-E)
    # Misalignment at a ~10-cm focal length is 10 cm * sin(error), never more than 10 cm * error.
    assert m["rms_focal_misalignment"].value <= 0.1 * 1.2 * m["rms_yaw"].value
    assert "regulation_logs" in r.extra


def test_infinity_yaw_on_and_off_both_fly():
    on = bena.infinity(yaw="track", duration=3.0)
    off = bena.infinity(yaw="off", duration=3.0)
    assert on.scenario == "bena_infinity_yaw_on" and off.scenario == "bena_infinity_yaw_off"
    for r in (on, off):
        assert not r.crashed
        assert r.metrics["rms_y"].ours < 10.0  # the path spans +-10 cm in y
    with pytest.raises(ValueError, match="yaw"):
        bena.infinity(yaw="sideways")


@pytest.mark.integration
def test_robobee_hover_and_trajectory():
    h = chirarattananon.hover(flight=1, duration=3.0, settle=1.0)
    assert not h.crashed and h.robot == "robobee"
    assert all(h.metrics[f"rms_{a}"].ours < 5.0 for a in "xyz")
    t = chirarattananon.trajectory(2.0)
    assert not t.crashed
    assert t.scenario == "robobee_trajectory_2.0s"
    assert all(t.metrics[f"rms_{a}"].ours < 5.0 for a in "xyz")
    with pytest.raises(ValueError, match="flight"):
        chirarattananon.hover(flight=3)


@pytest.mark.integration
def test_robobee_minimum_torque_trajectory_meets_the_end_conditions_and_flies():
    traj = chirarattananon.paper_trajectory(1.5, "min_torque")
    np.testing.assert_allclose(traj(traj.times), chirarattananon.WAYPOINTS, atol=1e-6)
    for d in range(1, 5):  # Sec. IV: first four derivatives zero at both ends
        np.testing.assert_allclose(traj(traj.times[[0, -1]], derivative=d), 0.0, atol=1e-5)
    r = chirarattananon.trajectory(1.5, method="min_torque")
    assert r.scenario == "robobee_trajectory_1.5s_min_torque" and not r.crashed
    assert r.metrics["rms_x"].paper.value == 0.84  # Table I row 4
    with pytest.raises(ValueError, match="method"):
        chirarattananon.paper_trajectory(1.0, "min_fuel")


def test_every_paper_table_has_a_scenario():
    assert set(PAPER) <= set(SCENARIOS)


@pytest.mark.integration
def test_compare_api_reports_breakdowns_and_skips_untracked_yaw():
    from experiments.compare import compare

    r = compare(robots=["bee++"], controllers=["cascaded", "adaptive"],
                families=["infinity", "yaw_sine"],
                levels={"infinity": (1.0, 8.0), "yaw_sine": (4.0,)}, seeds=(0,))
    assert {p for p in r.pairs} == {("bee++", "cascaded"), ("bee++", "adaptive")}
    # The single-loop controller leaves yaw free: flown on infinity only.
    assert not r.series("bee++", "adaptive", "yaw_sine")
    assert any("yaw" in why for _, c, why in r.skipped if c == "adaptive")
    gentle, hard = r.series("bee++", "cascaded", "infinity")
    assert gentle.aggressiveness < hard.aggressiveness
    assert gentle.crash_rate == 0.0 and gentle.rms_error < r.threshold("bee++", "cascaded",
                                                                         "infinity")
    d = r.to_dict()
    assert len(d["flights"]) == 5 and d["units"]["position_error"] == "m"


def test_compare_defaults_to_every_registered_controller():
    from experiments.cli import build_parser
    from experiments.registry import controller, controller_names

    args = build_parser().parse_args(["compare"])
    assert "cascaded-adaptive" in args.controllers and tuple(args.controllers) == controller_names()
    assert controller("cascaded-adaptive").tracks_yaw is False


@pytest.mark.integration
def test_sweep_is_reproducible_and_perturbs_the_robot():
    from experiments.sweep import sweep

    kw = dict(robot="bee++", controller="cascaded", family_name="infinity", level=2.0,
              samples=2, vary={"mass": 0.1}, seed=3, workers=1)
    a, b = sweep(**kw), sweep(**kw)
    assert [s.rms_position for s in a.summaries] == [s.rms_position for s in b.summaries]
    factors = [dict(s.spec.perturbation)["mass"] for s in a.summaries]
    assert factors[0] != factors[1] and all(0.9 <= f <= 1.1 for f in factors)
    assert a.statistics()["n"] == 2
    with pytest.raises(ValueError, match="vary"):
        sweep(vary={"mass": 1.5}, samples=1)
