"""Gain design of the single-loop controller against analytic truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import plant
from controllers.single_loop.gains import (
    SingleLoopGains,
    bee_plus_plus_gains,
    default_gains,
    design_single_loop_gains,
    jerk_feedback_lqr,
    robobee_gains,
)
from microflight import MicroflightError


@settings(max_examples=10, deadline=None)
@given(st.floats(0.5, 200.0))
def test_lqr_is_third_order_butterworth(w):
    """LQR on the jerk-input triple integrator, Q = diag(w^6, 0, 0), R = 1: s^3+2ws^2+2w^2s+w^3."""
    k = jerk_feedback_lqr(w)
    assert k == pytest.approx([w**3, 2 * w**2, 2 * w], rel=1e-7)


def _design(**kw):
    args = dict(thrust_lag=100.0, position_bandwidth=5.0, altitude_bandwidth=7.0,
                attitude_bandwidth=45.0, yaw_bandwidth=15.0, estimation_rate=2.0,
                upsilon=np.array([1e-2, 1e-5, 1e-5]))
    args.update(kw)
    return design_single_loop_gains(np.diag([1.4e-9, 1.3e-9, 0.45e-9]), **args)


def test_design_closed_loop_poles():
    g = _design()
    # lateral: on S_tau = 0 the error obeys e''' + l1 e'' + l2 e' + l3 e = 0 (eq. 8)
    lat = np.sort_complex(np.roots([1.0, *g.lam]))
    w = 5.0
    want = np.sort_complex(w * np.array([-1.0, np.exp(2j * np.pi / 3), np.exp(-2j * np.pi / 3)]))
    assert lat == pytest.approx(want, abs=1e-9)
    # altitude: (s^2 + L1 s + L2)(s + K_G) is the same Butterworth at 7 rad/s
    alt = np.polymul([1.0, *g.Lam], [1.0, g.k_gamma])
    assert alt == pytest.approx([1.0, 14.0, 98.0, 343.0], rel=1e-9)
    # attitude rates K/J; offset pair J s^2 + K s + Psi with damping 0.7
    J = np.array([1.4e-9, 1.3e-9, 0.45e-9])
    assert g.k_tau / J == pytest.approx([45.0, 45.0, 15.0])
    for i in range(3):
        roots = np.roots([J[i], g.k_tau[i], g.psi[i]])
        zeta = -roots.real[0] / abs(roots[0])
        assert zeta == pytest.approx(0.7)
    assert g.upsilon * g.delta == pytest.approx(np.full(3, 2.0))


def test_default_gains_per_robot():
    rb, bee = plant.robobee(), plant.bee_plus_plus()
    g_rb, g_bee = default_gains(rb), default_gains(bee)
    assert g_rb.thrust_lag == rb.thrust_lag
    assert np.allclose(g_rb.k_tau, robobee_gains(rb).k_tau)
    assert np.allclose(g_bee.k_tau, bee_plus_plus_gains(bee).k_tau)
    for robot, g in ((rb, g_rb), (bee, g_bee)):
        w_att = g.k_tau[0] / robot.inertia[0, 0]
        assert w_att * robot.sensing.latency < 0.5  # phase lag of the latency alone at w_att
        assert w_att >= 4 * g.lam[0] / 2  # several times the position loop (lambda_1 = 2 w_lat)


def test_gain_validation():
    g = robobee_gains()
    with pytest.raises(ValueError, match="lam"):
        g.replace(lam=[1.0, -2.0, 3.0])
    with pytest.raises(ValueError, match="k_gamma"):
        g.replace(k_gamma=float("nan"))
    with pytest.raises(ValueError, match="a0"):
        g.replace(a0=[0.0, 1.0])
    with pytest.raises(ValueError, match="bandwidth"):
        jerk_feedback_lqr(0.0)
    with pytest.raises(ValueError, match="inertia"):
        design_single_loop_gains(np.eye(2), thrust_lag=1, position_bandwidth=1,
                                 altitude_bandwidth=1, attitude_bandwidth=1, yaw_bandwidth=1,
                                 estimation_rate=1, upsilon=[1, 1, 1])
    # by class, not by name: a renamed RoboBee is still a RoboBee
    assert np.allclose(default_gains(plant.robobee(name="mystery")).k_tau,
                       robobee_gains(plant.robobee()).k_tau)
    stranger = plant.Robot(name="robobee", mass=1e-4, inertia=np.eye(3) * 1e-9,
                           controller_rate=1e3, sensing=plant.Sensing())
    with pytest.raises(MicroflightError, match="robot: no default single-loop gains for a Robot"):
        default_gains(stranger)
    assert isinstance(g, SingleLoopGains)
