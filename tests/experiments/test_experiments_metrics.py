"""experiments.metrics, paths and paper values against analytic truth (no flights)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from experiments import metrics as M
from experiments.compare_result import ComparePoint, _first_level
from experiments.papers.paper_values import PAPER
from experiments.paths import FAMILIES


def test_first_order_step_rise_and_turn_time():
    tau, size = 0.05, math.pi / 2
    t = np.linspace(0.0, 3.0, 300001)
    yaw = np.where(t >= 1.0, size * (1 - np.exp(-(t - 1.0) / tau)), 0.0)
    (s,) = M.step_responses(t, yaw, (0.0, 1.0), (0.0, size), 3.0)
    assert s.rise_time == pytest.approx(tau * math.log(9.0), abs=2e-5)
    assert s.turn_time == pytest.approx(tau * math.log(10.0), abs=2e-5)
    assert s.overshoot == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=20, deadline=None)
@given(zeta=st.floats(0.15, 0.9), wn=st.floats(10.0, 60.0), size=st.sampled_from([-1.5, 1.5]))
def test_second_order_step_overshoot(zeta, wn, size):
    t = np.linspace(0.0, 2.0, 200001)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    resp = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    (s,) = M.step_responses(t, size * resp, (0.0, 0.0), (0.0, size), 2.0)
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert s.overshoot == pytest.approx(expected, rel=1e-3, abs=1e-5)


def test_pointing_yaw_matches_atan2():
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(50, 3)) * 0.05
    point = np.array([0.1, 0.02, 0.15])
    expected = np.arctan2(point[1] - pos[:, 1], point[0] - pos[:, 0])
    np.testing.assert_allclose(M.pointing_yaw_series(pos, point), expected, atol=1e-12)


def test_pointing_errors_of_a_constant_heading_error():
    t = np.linspace(0, 1, 101)
    err = math.radians(11.0)
    pos = np.tile([0.0, 0.0, 0.15], (t.size, 1))
    log = SimpleNamespace(t=t, position=pos, euler=np.column_stack([0 * t, 0 * t, -err + 0 * t]))
    rms_err, focal = M.pointing_errors(log, np.array([0.10, 0.0, 0.15]))
    assert rms_err == pytest.approx(err)
    # Bena et al. 2022, Sec. IV-E: 11 deg at a 10-cm focal length is about 1.9 cm.
    assert focal == pytest.approx(0.10 * math.sin(err))
    assert 0.018 < focal < 0.020


def test_peak_rate_and_acceleration_of_a_sine():
    t = np.linspace(0, 2 * math.pi, 200001)
    log = SimpleNamespace(t=t, angular_velocity=np.column_stack([0 * t, 0 * t, 3 * np.sin(2 * t)]))
    rate, acc = M.peak_yaw_rate_and_acceleration(log)
    assert rate == pytest.approx(3.0, rel=1e-6)
    assert acc == pytest.approx(6.0, rel=1e-4)


@pytest.mark.parametrize("omega", [1.0, 2.5, 4.0])
def test_infinity_aggressiveness_is_peak_of_analytic_acceleration(omega):
    t = np.linspace(0, 2 * math.pi / omega, 400001)
    acc = np.column_stack([-0.1 * omega**2 * np.sin(omega * t),
                           -0.2 * omega**2 * np.sin(2 * omega * t)])
    expected = np.linalg.norm(acc, axis=1).max()
    assert FAMILIES["infinity"].aggressiveness(omega, samples=20001) == pytest.approx(
        expected, rel=1e-3)


def test_yaw_sine_aggressiveness_is_amplitude_times_omega_squared():
    for omega in (4.0, 12.0):
        assert FAMILIES["yaw_sine"].aggressiveness(omega, samples=40001) == pytest.approx(
            math.pi / 4 * omega**2, rel=1e-4)


def test_waypoint_family_grows_as_the_inverse_square_of_time():
    fam = FAMILIES["waypoints"]
    # Same waypoints in half the time: accelerations scale by 4 (time scaling of a polynomial).
    assert fam.aggressiveness(0.5, samples=20001) == pytest.approx(
        4 * fam.aggressiveness(1.0, samples=20001), rel=2e-2)
    with pytest.raises(ValueError, match="level"):
        fam.build(-1.0)


def test_min_snap_trajectory_meets_the_papers_end_conditions():
    from experiments.papers.chirarattananon import WAYPOINTS, min_snap_trajectory

    traj = min_snap_trajectory(1.5)
    np.testing.assert_allclose(traj(traj.times), WAYPOINTS, atol=1e-9)
    for d in range(1, 5):  # Chirarattananon et al. 2014, Sec. IV: first four derivatives zero
        np.testing.assert_allclose(traj(traj.times[[0, -1]], derivative=d), 0.0, atol=1e-7)


def _pt(level, agg, err, crash):
    return ComparePoint("bee++", "cascaded", "infinity", level, agg, err, err, 0.0, 0.0, crash, 3)


def test_first_level_is_first_level_over_threshold_or_crashing():
    series = [_pt(1, 0.2, 0.005, 0.0), _pt(2, 0.8, 0.01, 0.0), _pt(3, 1.9, 0.04, 0.0)]
    assert _first_level(series, 0.03) == 3
    series[1] = _pt(2, 0.8, float("nan"), 2 / 3)
    assert _first_level(series, 0.03) == 2
    assert _first_level(series[:1], 0.03) is None
    assert _first_level(series, math.inf) == 2  # crashes only


def test_paper_values_have_units_and_sources():
    for scenario, metrics in PAPER.items():
        for name, v in metrics.items():
            assert v.unit in {"cm", "deg", "ms", "deg/s", "rad/s^2", "1e-7 N m"}, (scenario, name)
            assert "2014" in v.source or "2022" in v.source
            assert math.isfinite(v.value) and v.value > 0
