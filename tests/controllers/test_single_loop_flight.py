"""Closed-loop flights of the single-loop adaptive controller (Chirarattananon et al. 2014, Sec. V).

Default realistic sensing (500-Hz motion capture, 12-ms latency, noise, filtered derivatives) and
the RoboBee's true offsets; the controller starts from zero estimates (a cold start: harder than
the paper, whose estimates were tuned over "several 5-second flights", Sec. V-B).  Bounds are the
RMS errors of Table I (the stricter of the two hover rows for hover).

Three-waypoint trajectories: the paper does not print the waypoints; we use the same as
``experiments.papers.chirarattananon``: [0, 0, 10] -> [5, 5, 12] -> [10, 0, 10] cm, middle point at
half
time, 1 s of hover before and after, first four derivatives zero at both ends (Sec. IV), and the
RMS over the maneuver +- 0.5 s (Table I caption text, Sec. V-C).
"""

from __future__ import annotations

import numpy as np
import pytest

import plant
import trajgen
from controllers.single_loop import SingleLoopAdaptive, sliding_variables
from trajgen import references

WAYPOINTS = np.array([[0.0, 0.0, 0.10], [0.05, 0.05, 0.12], [0.10, 0.0, 0.10]])
PAD = 1.0
#: Table I of Chirarattananon et al. 2014 (cm): X, Y, Z.
TABLE_I = {
    "hover": np.minimum([0.72, 0.70, 0.15], [1.25, 0.57, 0.12]),
    2.0: np.array([0.93, 0.57, 0.10]),
    1.5: np.array([0.84, 0.82, 0.13]),
    1.0: np.array([1.24, 1.01, 0.16]),
}


@pytest.fixture(scope="module")
def robobee():
    return plant.robobee()


@pytest.fixture(scope="module")
def controller(robobee):
    return SingleLoopAdaptive(robobee)


def _simulate(*args, **kw):
    """``plant.simulate`` interpreted: each flight length here is flown once, so a JIT compile
    (``compile=None`` compiles flights of 2 s and more) would cost more than it saves."""
    return plant.simulate(*args, compile=False, **kw)


def _min_snap(duration):
    times = PAD + duration * np.linspace(0.0, 1.0, 3)
    return trajgen.min_snap(WAYPOINTS, times, end_derivatives=4, degree=9)


@pytest.mark.integration
@pytest.mark.parametrize(
    "offsets",
    [None, dict(torque_offset=(-1.0e-7, 1.2e-7, -4e-8), misalignment=(-0.02, 0.035),
                thrust_offset=-0.4)],
    ids=["default-offsets", "other-offsets"],
)
def test_hover_table1_and_estimates_converge(controller, offsets):
    robot = plant.robobee(**(offsets or {}))
    log = _simulate(robot, controller, references.hover(WAYPOINTS[0]), 6.0, seed=1)
    assert not log.crashed, log.crash_reason
    rms = 100 * log.rms_position_error()  # whole flight, cold-start transient included
    assert np.all(rms <= TABLE_I["hover"]), rms
    # estimates averaged over the last 2 s (with realistic sensing they wander by a few %)
    est = controller.estimates(log.controller_state[log.t >= 4.0].mean(axis=0))
    assert est["thrust_offset"] == pytest.approx(robot.thrust_offset, rel=0.05)
    assert est["misalignment"] == pytest.approx(np.array(robot.misalignment), rel=0.05)
    assert est["torque_offset"] == pytest.approx(np.array(robot.torque_offset), rel=0.05)


@pytest.mark.integration
@pytest.mark.parametrize("duration", [2.0, 1.5, 1.0])
def test_three_waypoint_trajectory_table1(robobee, controller, duration):
    log = _simulate(robobee, controller, _min_snap(duration), duration + 2 * PAD, seed=0)
    assert not log.crashed, log.crash_reason
    rms = 100 * log.rms_position_error(PAD - 0.5, PAD + duration + 0.5)
    assert np.all(rms <= TABLE_I[duration]), rms
    # it really flew the path: the middle waypoint is passed within 1 cm
    k = np.argmin(np.abs(log.t - (PAD + duration / 2)))
    assert np.linalg.norm(log.position[k] - WAYPOINTS[1]) < 0.01


@pytest.mark.integration
def test_yaw_rate_driven_to_zero_yaw_angle_not_regulated(controller, robobee):
    """S_tau,3 = w_z: an initial yaw of 0.5 rad (reference 0) and yaw rate 2 rad/s are not undone;
    the yaw rate decays and the yaw angle settles wherever the rate reached zero."""
    log = _simulate(robobee, controller, references.hover(WAYPOINTS[0]), 2.0, seed=0,
                         initial_attitude=(0.0, 0.0, 0.5), initial_angular_velocity=(0, 0, 2.0))
    assert not log.crashed
    assert abs(log.angular_velocity[-500:, 2]).max() < 0.1  # from 2 rad/s
    assert abs(log.angular_velocity[-500:, 2].mean()) < 0.01
    yaw_end = log.euler[-1, 2]
    assert yaw_end > 0.5  # it turned further (no yaw-angle feedback) ...
    assert np.ptp(log.euler[-500:, 2]) < 0.02  # ... and stays there
    assert np.all(100 * log.rms_position_error(1.0, 2.0) < 1.0)


@pytest.mark.integration
def test_warm_start_from_previous_flight(controller, robobee):
    log = _simulate(robobee, controller, references.hover(WAYPOINTS[0]), 3.0, seed=2)
    warm = controller.with_estimates(controller.estimates(log.controller_state[-1]))
    xc0 = warm.initial_state(_hover_measurement(WAYPOINTS[0]), np.zeros(22))
    assert xc0[1] == pytest.approx(robobee.thrust_offset, rel=0.05)
    assert xc0[4:7] == pytest.approx(np.array(robobee.torque_offset), rel=0.05)
    with pytest.raises(ValueError, match="estimates"):
        controller.with_estimates({"thrust_offset": 0.1})


@pytest.mark.integration
def test_delay_margin_of_default_gains():
    """The design claim of controllers.single_loop.gains: the RoboBee loop still flies with the
    12-ms latency raised by 50 % (arena torque disturbance of experiments.lab included)."""
    robot = plant.robobee(sensing=plant.Sensing(latency=0.018))
    dist = plant.Disturbances(random_torque_std=(6.5e-8, 6.5e-8, 3.25e-8))
    log = _simulate(robot, SingleLoopAdaptive(robot), references.hover(WAYPOINTS[0]), 3.0,
                         seed=0, disturbances=dist)
    assert not log.crashed, log.crash_reason
    assert np.all(100 * log.rms_position_error(1.0, 3.0) < 1.5)


@pytest.mark.integration
def test_flies_bee_plus_plus():
    bee = plant.bee_plus_plus()
    ctrl = SingleLoopAdaptive(bee)
    assert ctrl.rate == bee.controller_rate
    log = _simulate(bee, ctrl, _min_snap(1.5), 3.5, seed=0)
    assert not log.crashed, log.crash_reason
    assert np.all(100 * log.rms_position_error() < 1.0)


@pytest.mark.integration
def test_non_adaptive_law_on_an_exact_robot(robobee):
    """Sec. III-A/B: with no offsets in the robot the non-adaptive law holds the set point;
    with the RoboBee's offsets it still flies (no crash) but drifts (no integral action)."""
    ctrl = SingleLoopAdaptive(robobee, adaptive=False)
    assert ctrl.n_state == 1
    exact = plant.robobee(torque_offset=(0.0, 0.0, 0.0), misalignment=(0.0, 0.0),
                          thrust_offset=0.0)
    log = _simulate(exact, ctrl, references.hover(WAYPOINTS[0]), 3.0, seed=0)
    assert not log.crashed
    assert np.all(100 * log.rms_position_error() < 0.05)
    log = _simulate(robobee, ctrl, references.hover(WAYPOINTS[0]), 3.0, seed=0)
    assert not log.crashed
    assert 100 * np.max(log.rms_position_error()) > 1.0


@pytest.mark.integration
def test_lyapunov_decreases_with_ideal_sensing(robobee, controller):
    """Eq. (24)-(28): along an ideal-sensing flight V (with the true offsets) never increases
    (sampled every 10 ms), collapses, and the estimates reach the true offsets."""
    log = _simulate(robobee, controller, references.hover(WAYPOINTS[0]), 3.0, seed=0,
                         sensing="ideal")
    assert not log.crashed
    V = controller.lyapunov_function().map(log.t.size)
    a = np.array([robobee.thrust_offset, *robobee.misalignment])
    tau = np.array(robobee.torque_offset)
    v = np.asarray(V(log.controller_state.T, log.measurement.T, log.reference.T, a, tau)).ravel()
    v = v[::10]
    assert np.all(np.diff(v) <= 1e-12 * v[0])
    assert v[-1] < 1e-4 * v[0]
    est = controller.estimates(log.controller_state[-1])
    assert est["thrust_offset"] == pytest.approx(robobee.thrust_offset, rel=1e-3)
    assert est["misalignment"] == pytest.approx(np.array(robobee.misalignment), rel=1e-3)
    assert est["torque_offset"] == pytest.approx(np.array(robobee.torque_offset), rel=1e-3)
    s_g, s_t = sliding_variables(controller, log.controller_state, log.measurement, log.reference)
    assert s_g.shape == (log.t.size,) and s_t.shape == (log.t.size, 3)
    assert abs(s_g[-1]) < 1e-4 and np.abs(s_t[-1]).max() < 1e-4


def test_protocol_and_state(robobee, controller):
    assert isinstance(controller, plant.Controller)
    assert controller.rate == robobee.controller_rate == 10000.0
    assert controller.step_function() is controller.step_function()
    f = controller.step_function()
    assert f.name() == "step" and f.size1_in(0) == controller.n_state == 31
    assert f.size1_out(1) == 4
    assert len(controller.state_names) == controller.n_state


def _hover_measurement(p):
    y = np.zeros(16)
    y[0:3] = p
    y[9] = 1.0
    return y


def test_sliding_variables_at_rest(controller):
    """At rest, level, Gamma^ = g, error d: S_G = L2 d_z, S_tau = [-l3 d_y/g, l3 d_x/g, 0]."""
    r = np.zeros(22)
    r[0:3] = WAYPOINTS[0]
    d = np.array([0.01, -0.02, 0.005])
    y = _hover_measurement(WAYPOINTS[0] + d)
    xc = controller.initial_state(y, r)
    s_g, s_t = sliding_variables(controller, xc, y, r)
    g = controller.gains
    assert s_g == pytest.approx(g.Lam[1] * d[2])
    assert s_t == pytest.approx([-g.lam[2] * d[1] / 9.81, g.lam[2] * d[0] / 9.81, 0.0])


def test_garbage_measurement_fails_loudly(controller):
    r = np.zeros(22)
    y = _hover_measurement(WAYPOINTS[0])
    xc = controller.initial_state(y, r)
    bad = y.copy()
    bad[11] = np.nan
    xn, u = controller.step_function()(xc, bad, r)
    assert np.all(np.isnan(np.asarray(u))) and np.all(np.isnan(np.asarray(xn)))
    bad[11] = np.inf
    _, u = controller.step_function()(xc, bad, r)
    assert np.all(np.isnan(np.asarray(u)))
    with pytest.raises(ValueError, match="y"):
        controller.step(xc, bad, r)
    with pytest.raises(ValueError, match="y0"):
        controller.initial_state(bad, r)
    with pytest.raises(ValueError, match="r"):
        controller.step(xc, y, np.zeros(5))


def test_bad_arguments(robobee):
    with pytest.raises(ValueError, match="gains"):
        SingleLoopAdaptive(robobee, gains={"lam": 1})
    with pytest.raises(ValueError, match="adaptive"):
        SingleLoopAdaptive(robobee, adaptive="yes")
    with pytest.raises(ValueError, match="rate"):
        SingleLoopAdaptive(robobee, rate=-1.0)
    with pytest.raises(ValueError, match="robot"):
        SingleLoopAdaptive(object())
