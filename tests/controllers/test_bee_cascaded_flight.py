"""Closed-loop flights of BeeCascaded in the simulator, against the numbers of Bena et al. 2022.

Default realistic sensing (500-Hz motion capture, 6-ms latency, noise, filtered derivatives) and
the default disturbances (the Bee++'s parasitic ISP force).  Each bound is the paper's figure
(Sec. IV-C..F, Table II); the simulator is kinder than the lab (no tether or airflow), so these
are the floor a correct implementation must clear, not a claim of matching the lab.
"""

from __future__ import annotations

import numpy as np
import pytest

import plant
from controllers import BeeCascaded
from plant._disturbances import Disturbances
from plant._simulator import simulate
from trajgen import references as R

HOVER = (0.0, 0.0, 0.15)


@pytest.fixture(scope="module")
def bee():
    return plant.bee_plus_plus()


@pytest.fixture(scope="module")
def track(bee):
    return BeeCascaded(bee)


@pytest.fixture(scope="module")
def off(bee):
    return BeeCascaded(bee, yaw="off")


def _ok(log):
    assert not log.crashed, log.crash_reason
    assert np.all(np.isfinite(log.position))


@pytest.mark.integration
def test_hover_rms_below_paper(bee, track):
    """Sec. IV-C: hover at [0, 0, 15] cm, RMS 2.9 / 2.3 / 1.1 cm, yaw 9.6 deg."""
    log = simulate(bee, track, R.hover(HOVER), 8.0, seed=1)
    _ok(log)
    rms = log.rms_position_error(t0=2.0)
    assert np.all(rms < np.array([2.9, 2.3, 1.1]) * 1e-2), rms
    assert np.degrees(log.rms_yaw_error(t0=2.0)) < 9.6
    np.testing.assert_allclose(log.position[-1], HOVER, atol=5e-3)


def _rise_time(t, psi, t_step, start, target, t_end):
    m = (t >= t_step) & (t < t_end)
    frac = (psi[m] - start) / (target - start)
    reached = np.nonzero(frac >= 0.9)[0]
    return (t[m][reached[0]] - t_step if reached.size else np.inf), frac.max() - 1


@pytest.mark.integration
def test_yaw_steps_fast_with_little_overshoot(bee, track):
    """Sec. IV-D, Fig. 8(a): 0, 90, 0, -90 deg steps; 90 deg in ≈ 0.2 s, minor overshoot."""
    angles = np.radians([0.0, 90.0, 0.0, -90.0])
    ref = R.hover(HOVER, yaw=R.yaw_steps([0.0, 1.0, 2.0, 3.0], angles))
    log = simulate(bee, track, ref, 4.0, seed=2)
    _ok(log)
    psi = log.euler[:, 2]
    for k in (1, 2, 3):
        t90, overshoot = _rise_time(log.t, psi, float(k), angles[k - 1], angles[k], k + 1.0)
        assert t90 <= 0.3, (k, t90)
        assert overshoot < 0.1, (k, overshoot)
    assert np.all(log.rms_position_error(t0=0.5) < np.array([2.9, 2.3, 1.1]) * 1e-2)


@pytest.mark.integration
def test_yaw_sine_rms_below_paper(bee, track):
    """Sec. IV-D, eq. 19: psi_d = pi/4 sin 4t, RMS 7.1 deg."""
    log = simulate(bee, track, R.hover(HOVER, yaw=R.yaw_sine()), 6.0, seed=3)
    _ok(log)
    assert np.degrees(log.rms_yaw_error(t0=1.0)) < 7.1


@pytest.mark.integration
def test_yaw_pointing_rms_below_paper(bee, track):
    """Sec. IV-E, eq. 20: point b1 at [10, 0, 15] cm (from t = 0.5 s here), RMS 11 deg.

    Started 5 cm off the hover point so that the pointing yaw (-27 deg at t = 0, -6.4 deg at
    t = 0.5 s) really moves while the robot flies back; the RMS includes that transient.
    """
    ref = R.hover(HOVER, yaw=R.yaw_pointing((0.10, 0.0, 0.15), t_on=0.5))
    log = simulate(bee, track, ref, 6.0, seed=4, position_offset=(0.0, -0.05, 0.0))
    _ok(log)
    assert np.degrees(log.rms_yaw_error(t0=0.5)) < 11.0
    # The reference is eq. 20 of the measured position: it did move.
    assert np.ptp(log.reference_yaw[log.t >= 0.5]) > np.radians(5)
    assert abs(log.euler[-1, 2]) < np.radians(2)


@pytest.mark.integration
@pytest.mark.parametrize("mode,bound", [("off", (1.7, 1.9, 0.5)), ("track", (3.3, 3.5, 0.8))])
def test_infinity_rms_below_table2(bee, track, off, mode, bound):
    """Sec. IV-F, eq. 21 and Table II, without and with yaw control."""
    ctrl = off if mode == "off" else track
    log = simulate(bee, ctrl, R.infinity(), 2 * np.pi + 1.0, seed=5)
    _ok(log)
    rms = log.rms_position_error(t0=1.0)
    assert np.all(rms < np.array(bound) * 1e-2), rms


@pytest.mark.integration
def test_yaw_off_drifts_under_torque_while_track_holds(bee, track, off):
    """Fig. 7: with psi_d = psi a yaw torque disturbance makes yaw drift; tracking holds it.

    A constant 5e-8 N m yaw torque (7 % of the yaw authority at hover): in "off" mode only the
    rate damping resists, so yaw runs at ≈ tau / kw_z (0.4 rad/s); "track" holds it within
    2 tau / kq_z < 1 deg.
    """
    dist = Disturbances(torque=(0.0, 0.0, 5e-8))
    log_off = simulate(bee, off, R.hover(HOVER), 5.0, seed=6, disturbances=dist)
    log_tr = simulate(bee, track, R.hover(HOVER), 5.0, seed=6, disturbances=dist)
    _ok(log_off)
    _ok(log_tr)
    drift = log_off.euler[-1, 2] - log_off.euler[0, 2]
    expected = 5e-8 / off.gains.kw[2] * 5.0
    assert drift > 0.5 * expected and drift > np.radians(45)
    assert np.max(np.abs(log_tr.euler[log_tr.t > 1.0, 2])) < np.radians(3)


@pytest.mark.integration
def test_real_time_configuration_of_the_paper(bee):
    """Sec. IV-A: gyroscopic term off and eq.-18 feedforward still track the yaw sine."""
    ctrl = BeeCascaded(bee, feedforward="yaw", gyroscopic=False)
    log = simulate(bee, ctrl, R.hover(HOVER, yaw=R.yaw_sine()), 6.0, seed=7)
    _ok(log)
    assert np.degrees(log.rms_yaw_error(t0=1.0)) < 7.1


@pytest.mark.integration
def test_flies_the_robobee():
    """Either controller flies either robot: BeeCascaded hovers the RoboBee and tracks ∞."""
    rb = plant.robobee()
    ctrl = BeeCascaded(rb)
    log = simulate(rb, ctrl, R.infinity(), 8.0, seed=8)
    _ok(log)
    assert np.all(log.rms_position_error(t0=3.0) < 1e-2)


def test_garbage_measurement_crashes_the_flight_loudly(bee, track):
    """A non-finite initial measurement is refused (ValueError), not flown as NaNs."""
    y = np.zeros(16)
    y[9] = 1.0
    y[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        track.initial_state(y, np.zeros(22))


@pytest.mark.integration
def test_hover_in_the_laboratory_disturbances_within_paper_spread(bee, track):
    """With the Bee++'s arena model (``robot.arena``: random torques sized to the order of the
    paper's hover, ``plant.parameters.BEE_ARENA_TORQUE_STD``), the hover stays within the
    paper's mean + one standard deviation over five flights: 2.9±1.3 / 2.3±0.6 / 1.1±0.4 cm and
    yaw 9.6±0.8 deg (Sec. IV-C).  Roll and pitch are not asserted: their RMS is what the
    disturbance size was fitted to, not a property of the controller."""
    log = simulate(bee, track, R.hover(HOVER), 12.0, seed=11,
                   disturbances=bee.arena_disturbances())
    _ok(log)
    rms = log.rms_position_error(t0=2.0)
    assert np.all(rms < np.array([4.2, 2.9, 1.5]) * 1e-2), rms
    assert np.degrees(log.rms_yaw_error(t0=2.0)) < 10.4
