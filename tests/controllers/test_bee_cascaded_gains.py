"""Gain design (controllers.design, controllers.cascaded.gains) and the BeeCascaded step."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

import plant
from controllers import BeeCascaded, BeeCascadedGains, default_gains
from controllers import design as D
from plant import signals as sg

ROBOTS = [plant.bee_plus_plus(), plant.robobee()]


def test_place_gives_requested_poles():
    m = 95e-6
    poles = D.pid_poles(6.0, 0.8, 0.3)
    kp, ki, kd = D.integral_pd_gains_place(m, poles)
    # m s^3 + kd s^2 + kp s + ki = 0 (closed loop of m e'' = -(kp e + ki ∫e + kd e')).
    got = np.sort_complex(np.roots([m, kd, kp, ki]))
    np.testing.assert_allclose(got, np.sort_complex(poles), rtol=1e-8)


def test_lqr_matches_riccati_solution():
    m = 80e-6
    q, r = (100.0, 400.0, 1.0), 1e-2
    kp, ki, kd = D.integral_pd_gains_lqr(m, q, r)
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0.0]])
    B = np.array([[0], [0], [1.0]])
    P = scipy.linalg.solve_continuous_are(A, B, np.diag(q), np.array([[r]]))
    K = (B.T @ P / r).ravel()
    np.testing.assert_allclose([ki, kp, kd], m * K, rtol=1e-6)


def test_quaternion_pd_gains_natural_frequency_and_damping():
    J = 2.5e-9
    kq, kw = D.quaternion_pd_gains(J, 30.0, 0.8)
    # J s^2 + kw s + kq/2 (n_e = theta/2).
    wn = np.sqrt(kq / 2 / J)
    assert wn == pytest.approx(30.0, rel=1e-9)
    assert kw / (2 * J * wn) == pytest.approx(0.8, rel=1e-9)


def test_delayed_loop_check_matches_analytic_limits():
    """x' = u, u_k = -k x_{k-n}: stable iff k dt < 2 (n = 0) or k dt < 1 (n = 1)."""
    dt = 1e-3
    A, B = np.zeros((1, 1)), np.ones((1, 1))
    assert D.delayed_loop_check(A, B, [[1.9 / dt]], dt, 0.0).stable
    assert not D.delayed_loop_check(A, B, [[2.1 / dt]], dt, 0.0).stable
    assert D.delayed_loop_check(A, B, [[0.95 / dt]], dt, dt).stable
    assert not D.delayed_loop_check(A, B, [[1.05 / dt]], dt, dt).stable


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_default_gains_keep_a_delay_margin(robot):
    """Every default loop stays stable with >= 5 ms on top of the robot's sensing delay."""
    s = robot.sensing
    # latency + mean sample-and-hold + first-order filter lag of the angular velocity.
    delay = s.latency + 0.5 / s.rate + 1 / (2 * np.pi * s.angular_velocity_cutoff)
    g = default_gains(robot)
    J = np.diag(robot.inertia)
    # Checked at 1 kHz for both (a ZOH at 2 or 10 kHz is closer still to continuous time; at
    # 10 kHz the delay line would be 170 samples deep).
    dt = 1e-3
    for i in range(3):
        check = D.delayed_loop_check(*D.attitude_loop_matrices(J[i], g.kq[i], g.kw[i]), dt, delay,
                                     max_margin=0.01)
        assert check.stable and check.delay_margin >= 5e-3, (i, check)
        pos = D.position_loop_matrices(robot.mass, g.kp[i], g.ki[i], g.kd[i])
        # The slow position loop is checked at the capture period, with 50 ms more delay
        # standing in for the attitude loop's lag.
        check = D.delayed_loop_check(*pos, 1 / s.rate, delay + 0.05, max_margin=0.01)
        assert check.stable and check.delay_margin >= 5e-3, (i, check)


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_time_scale_separation(robot):
    """Attitude poles at least 4x faster than the position poles (Bena et al., Sec. III-D)."""
    g = default_gains(robot)
    J = np.diag(robot.inertia)
    for i in range(2):
        pos = np.roots([robot.mass, g.kd[i], g.kp[i], g.ki[i]])
        att = np.roots([J[i], g.kw[i], g.kq[i] / 2])
        assert np.min(np.abs(att)) > 4 * np.max(np.abs(pos))


def test_controller_protocol_and_validation():
    rob = ROBOTS[0]
    c = BeeCascaded(rob)
    assert isinstance(c, plant.Controller)
    assert c.rate == rob.controller_rate and c.n_state == 3
    f = c.step_function()
    assert f is c.step_function()
    assert f.name() == "step" and f.n_in() == 3 and f.n_out() == 2
    assert f.size_in(1) == (sg.MEAS_DIM, 1) and f.size_out(1) == (sg.CMD_DIM, 1)
    with pytest.raises(ValueError, match="yaw"):
        BeeCascaded(rob, yaw="hold")
    with pytest.raises(ValueError, match="feedforward"):
        BeeCascaded(rob, feedforward="magic")
    with pytest.raises(ValueError, match="gains"):
        BeeCascaded(rob, gains=[1, 2, 3])
    with pytest.raises(ValueError, match="unknown"):
        BeeCascaded(rob, gains={"kx": 1.0})
    with pytest.raises(ValueError, match="kq"):
        BeeCascadedGains(*([(1.0, 1.0, 1.0)] * 3), (1.0, -1.0, 1.0), (1.0,) * 3, (1.0,) * 3)
    c2 = BeeCascaded(rob, gains={"kp": 0.01})
    assert c2.gains.kp == (0.01, 0.01, 0.01) and c2.gains.kd == c.gains.kd


def _meas(p=(0, 0, 0.15), q=(1, 0, 0, 0), v=(0, 0, 0), w=(0, 0, 0)):
    y = np.zeros(sg.MEAS_DIM)
    y[sg.MEAS_POS], y[sg.MEAS_VEL], y[sg.MEAS_QUAT], y[sg.MEAS_OMEGA] = p, v, q, w
    return y


def _ref(p=(0, 0, 0.15), psi=0.0):
    r = np.zeros(sg.REF_DIM)
    r[sg.REF_POS], r[sg.REF_YAW] = p, psi
    return r


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
@pytest.mark.parametrize("ff", ["flatness", "yaw", "none"])
def test_hover_equilibrium_command_is_weight(robot, ff):
    c = BeeCascaded(robot, feedforward=ff)
    xc, u = c.step_function()(np.zeros(3), _meas(), _ref())
    np.testing.assert_allclose(np.asarray(u).ravel(), [robot.mass * sg.GRAVITY, 0, 0, 0],
                               atol=1e-15)
    np.testing.assert_allclose(np.asarray(xc).ravel(), 0)


def test_tilted_thrust_is_projection_eq5():
    """f = f_a . b3: a robot rolled by 30 deg at the reference asks m g cos 30 deg (eq. 5)."""
    rob = ROBOTS[0]
    c = BeeCascaded(rob)
    a = np.radians(30)
    q = (np.cos(a / 2), np.sin(a / 2), 0, 0)
    _, u = c.step_function()(np.zeros(3), _meas(q=q), _ref())
    u = np.asarray(u).ravel()
    assert u[0] == pytest.approx(rob.mass * sg.GRAVITY * np.cos(a), rel=1e-12)
    assert u[1] < 0  # rolls back towards level
    assert abs(u[2]) < 1e-15 and abs(u[3]) < 1e-15


def test_integral_is_forward_euler_and_clamped():
    rob = ROBOTS[0]
    c = BeeCascaded(rob)
    step = c.step_function()
    xc, _ = step(np.zeros(3), _meas(p=(0.01, -0.02, 0.15)), _ref())
    np.testing.assert_allclose(np.asarray(xc).ravel(), np.array([-0.01, 0.02, 0]) / c.rate)
    big = 10 * np.asarray(c.gains.integral_limit)
    xc, _ = step(big, _meas(), _ref())
    np.testing.assert_allclose(np.asarray(xc).ravel(), c.gains.integral_limit)


def test_yaw_off_ignores_yaw_reference_and_track_follows_it():
    rob = ROBOTS[0]
    y = _meas()
    r = _ref(psi=np.radians(40))
    _, u_off = BeeCascaded(rob, yaw="off").step_function()(np.zeros(3), y, r)
    _, u_tr = BeeCascaded(rob, yaw="track").step_function()(np.zeros(3), y, r)
    assert abs(float(u_off[3])) < 1e-15
    assert float(u_tr[3]) > 0  # turns towards +40 deg


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_garbage_measurement_fails_loudly(bad):
    rob = ROBOTS[0]
    c = BeeCascaded(rob)
    for idx in (0, 4, 10, 15):
        y = _meas()
        y[idx] = bad
        xc, u = c.step_function()(np.zeros(3), y, _ref())
        assert np.all(np.isnan(np.asarray(u))) and np.all(np.isnan(np.asarray(xc)))
        with pytest.raises(ValueError, match="y0"):
            c.initial_state(y, _ref())
    with pytest.raises(ValueError, match="r0"):
        c.initial_state(_meas(), np.zeros(5))


def test_step_is_symbolic_for_jacobians():
    """The step can be differentiated by CasADi (the stability tools linearize it)."""
    c = BeeCascaded(ROBOTS[0])
    f = c.step_function()
    xc, y, r = ca.SX.sym("xc", 3), ca.SX.sym("y", sg.MEAS_DIM), ca.SX.sym("r", sg.REF_DIM)
    _, u = f(xc, y, r)
    Jf = ca.Function("J", [xc, y, r], [ca.jacobian(u, y)])
    Jv = np.asarray(Jf(np.zeros(3), _meas(), _ref()))
    assert np.all(np.isfinite(Jv))
    # d f / d z = -kp_z at hover (eq. 4 projected on b3 = n3).
    assert Jv[0, 2] == pytest.approx(-c.gains.kp[2], rel=1e-9)


def test_default_gains_are_looked_up_by_robot_class_never_by_name():
    """Regression: design_spec matched ``"robobee" in name`` and silently gave any other robot the
    Bee++ bandwidths. Now the class decides, and a class without a default raises."""
    from controllers.cascaded.gains import BEE_PLUS_PLUS_DESIGN, ROBOBEE_DESIGN, design_spec
    from microflight import MicroflightError

    assert design_spec(plant.robobee(name="Bee++ look-alike")) is ROBOBEE_DESIGN
    assert design_spec(plant.bee_plus_plus(name="robobee?")) is BEE_PLUS_PLUS_DESIGN
    stranger = plant.Robot(name="bee++", mass=1e-4, inertia=np.eye(3) * 1e-9,
                           controller_rate=1e3, sensing=plant.Sensing())
    with pytest.raises(MicroflightError, match="no default design .* for a Robot"):
        BeeCascaded(stranger)


def test_register_default_gains_for_a_new_robot_class():
    """A new robot class gets defaults through the public function; a subclass inherits them."""
    import dataclasses

    from controllers import BeeCascadedDesign, register_default_gains

    @dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
    class Stiff(plant.BeePlusPlus):
        pass

    @dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
    class StiffChild(Stiff):
        pass

    base = plant.bee_plus_plus()
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    spec = BeeCascadedDesign(position_bandwidth=3.0, altitude_bandwidth=4.0,
                             attitude_bandwidth=20.0, yaw_bandwidth=10.0)
    register_default_gains(BeeCascaded, Stiff, spec)
    for cls in (Stiff, StiffChild):
        g = default_gains(cls(**fields))
        # eq. 8 axis J theta'' = -(kq/2) theta - kw theta': natural frequency sqrt(kq / (2 J))
        assert np.sqrt(g.kq[2] / (2 * base.inertia[2, 2])) == pytest.approx(10.0, rel=1e-9)
    fixed = default_gains(base).replace(kp=1e-3)
    register_default_gains(BeeCascaded, StiffChild, fixed)
    assert default_gains(StiffChild(**fields)) is fixed
    assert default_gains(base).kp != fixed.kp  # the Bee++ itself is untouched
