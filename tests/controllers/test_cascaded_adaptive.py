"""The cascaded adaptive baseline (ref. [10] of Chirarattananon et al. 2014, Sec. II-C, Fig. 3).

Symbolic checks as ``tests/controllers/test_single_loop_symbolic.py`` does, along the plant's
RoboBee model,
with the attitude set-point held constant (the cascade's own assumption, Sec. II-C):

* inner loop: J S' = -K S - S x J w - B tau~_o (no eps~ term: Y_tau = 0),
* eq. (28) for the cascade: V' = -K_G S_G^2 - S^T K S - a~^T Delta a~ with an exact predictor,
* on S = 0 the estimated thrust direction turns toward the set-point at Lambda_R (first-order
  lowpass).

Then the gain factorization (same lateral polynomial as the single-loop design; both pass the
same delayed-loop check) and flights: hover converges and the estimates reach the true offsets,
and on the paper's 1.0-s trajectory the single-loop controller tracks better (the paper's claim).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from _adaptive_loop import closed_loop, evaluate, random_inputs

import plant
from controllers import CascadedAdaptive, SingleLoopAdaptive
from controllers.cascaded_adaptive.gains import cascade_factors, latency_margins, lateral_axis_loop
from controllers.single_loop.laws import lyapunov_function
from plant.quaternion import rotation_matrix
from trajgen import references

SX = ca.SX
ZD = SX.sym("z_d", 3)


class _HeldSetPoint(CascadedAdaptive):
    """The implemented controller with its attitude set-point replaced by a free symbol."""

    def _set_point(self, k, p, v, r):
        return ZD


def _closed_loop():
    """The laws along the plant with the attitude set-point ZD held constant (and Gamma' = 0
    for the attitude loop, Sec. III-B)."""
    robot = plant.robobee()
    return closed_loop(robot, _HeldSetPoint(robot), zd=ZD)


def _inputs(rng, sym, exact_predictor=False):
    return random_inputs(rng, sym, exact_predictor=exact_predictor, set_point=True)


@pytest.fixture(scope="module")
def loop():
    return _closed_loop()


def test_inner_loop_identity_has_no_misalignment_term(loop):
    robot, ctrl, d, Z, _, Zd_lat, sym, a_hat = loop
    J = ca.DM(robot.inertia)
    s, w = d["S_tau"], sym["w"]
    eps = a_hat[1:3]
    B = ca.vertcat(ca.horzcat(1, 0, -robot.inertia[0, 0] * eps[0] / robot.inertia[2, 2]),
                   ca.horzcat(0, 1, robot.inertia[1, 1] * eps[1] / robot.inertia[2, 2]),
                   ca.horzcat(0, 0, 1))
    lhs = J @ ca.jtimes(s, Z, Zd_lat)
    rhs = -ca.DM(ctrl.gains.k_tau) * s - ca.cross(s, J @ w) - B @ (d["tau_hat"] - sym["tau"])
    rng = np.random.default_rng(11)
    for _ in range(20):
        vals = _inputs(rng, sym)
        L, R = evaluate([lhs, rhs], sym, vals)
        assert np.allclose(L, R, rtol=1e-8, atol=1e-9 * (1 + np.abs(vals["w"]).max() ** 2))


def test_lyapunov_rate_eq28_with_held_set_point(loop):
    robot, ctrl, d, Z, Zd, Zd_lat, sym, a_hat = loop
    g = ctrl.gains
    J = ca.DM(robot.inertia)
    a_til, tau_til = a_hat - sym["a"], d["tau_hat"] - sym["tau"]
    x = SX.sym("x", 10)
    V = lyapunov_function(x[0], x[1:4], x[4:7], x[7:10], J, ca.DM(g.upsilon), ca.DM(g.psi))
    grad = ca.Function("grad", [x], [ca.gradient(V, x)])
    vdot = ca.dot(grad(ca.vertcat(d["S_gamma"], d["S_tau"], a_til, tau_til)),
                  ca.vertcat(ca.jtimes(d["S_gamma"], Z, Zd), ca.jtimes(d["S_tau"], Z, Zd_lat),
                             d["a_dot"], d["tau_dot"]))
    claim = (-g.k_gamma * d["S_gamma"] ** 2 - ca.dot(d["S_tau"], ca.DM(g.k_tau) * d["S_tau"])
             - ca.dot(a_til, ca.DM(g.delta) * a_til))
    rng = np.random.default_rng(12)
    for _ in range(20):
        L, R = evaluate([vdot, claim], sym, _inputs(rng, sym, exact_predictor=True))
        assert R <= 0
        assert np.allclose(L, R, rtol=1e-6), (L, R)


def test_on_the_surface_thrust_turns_toward_set_point_first_order(loop):
    """S = 0 (rates from the surface) gives d/dt d^ = Lambda_R (z_d - d^) tangentially."""
    robot, ctrl, d, Z, _, _, sym, a_hat = loop
    R = rotation_matrix(sym["q"] / ca.norm_2(sym["q"]))
    eps = a_hat[1:3]
    dhat = R[:, 2] + eps[0] * R[:, 0] - eps[1] * R[:, 1]
    w_surface = sym["w"] - d["S_tau"]  # S is affine in w with unit slope: w on S = 0
    f = ca.Function("f", [sym[k] for k in sym], [w_surface, dhat, R])
    rng = np.random.default_rng(13)
    lam_r = cascade_factors(ctrl.gains).tilt_rate
    for _ in range(10):
        vals = _inputs(rng, sym)
        vals["w"] = np.zeros(3)
        ws, dh, Rn = (np.asarray(o) for o in f(*[vals[k] for k in sym]))
        ws = ws.ravel()
        # body-axis rates for w = ws with eps^ fixed: d^' = R hat(w) [eps_x, -eps_y, 1]
        ex, ey = vals["xc"][1], vals["xc"][2]
        rate = Rn @ np.cross(ws, [ex, -ey, 1.0])
        want = lam_r * (vals["zd"] - dh.ravel())
        x, y = Rn[:, 0], Rn[:, 1]
        assert np.allclose([rate @ x, rate @ y], [want @ x, want @ y], rtol=1e-9, atol=1e-12)


@pytest.mark.integration
def test_gains_same_lateral_polynomial_and_both_pass_delayed_loop_check():
    robot = plant.robobee()
    c = CascadedAdaptive(robot)
    s = SingleLoopAdaptive(robot)
    assert np.array_equal(c.gains.lam, s.gains.lam)
    assert np.array_equal(c.gains.k_tau, s.gains.k_tau)
    f = cascade_factors(c.gains)
    # Lambda_R (s^2 + k_d s + k_p) = the single-loop Butterworth lambda
    assert np.allclose([f.tilt_rate, f.tilt_rate * f.k_d, f.tilt_rate * f.k_p], s.gains.lam)
    w = c.gains.k_tau[0] / robot.inertia[0, 0]
    A, B, K = lateral_axis_loop(s.gains, w, "single-loop")
    poles = np.sort_complex(np.linalg.eigvals(A - B @ K))
    l1, l2, l3 = s.gains.lam
    want = np.sort_complex(np.roots(np.polymul([1, w], [1, l1, l2, l3])))
    assert np.allclose(poles, want, rtol=1e-6)
    checks = latency_margins(robot)
    assert checks["cascaded"].stable and checks["single-loop"].stable
    assert checks["cascaded"].delay_margin > 0.005 and checks["single-loop"].delay_margin > 0.005


WAYPOINTS = np.array([[0.0, 0.0, 0.10], [0.05, 0.05, 0.12], [0.10, 0.0, 0.10]])


@pytest.mark.integration
def test_hover_converges_and_estimates_reach_true_offsets():
    robot = plant.robobee()
    ctrl = CascadedAdaptive(robot)
    log = plant.simulate(robot, ctrl, references.hover(WAYPOINTS[0]), 6.0, seed=1)
    assert not log.crashed, log.crash_reason
    rms = 100 * log.rms_position_error()
    assert np.all(rms <= np.minimum([0.72, 0.70, 0.15], [1.25, 0.57, 0.12])), rms
    est = ctrl.estimates(log.controller_state[log.t >= 4.0].mean(axis=0))
    assert est["thrust_offset"] == pytest.approx(robot.thrust_offset, rel=0.05)
    assert est["misalignment"] == pytest.approx(np.array(robot.misalignment), rel=0.05)
    assert est["torque_offset"] == pytest.approx(np.array(robot.torque_offset), rel=0.05)


@pytest.mark.integration
def test_single_loop_tracks_the_fast_trajectory_better_the_papers_claim():
    """Chirarattananon et al. 2014, Sec. II-C: on the 1.0-s three-waypoint flight the single-loop
    controller's lateral RMS error is below the cascade's (both start from true estimates)."""
    import trajgen

    robot = plant.robobee()
    traj = trajgen.min_snap(WAYPOINTS, 1.0 + np.array([0.0, 0.5, 1.0]), end_derivatives=4,
                            degree=9)
    est = {"thrust_offset": robot.thrust_offset, "misalignment": robot.misalignment,
           "torque_offset": robot.torque_offset}
    rms = {}
    for cls in (SingleLoopAdaptive, CascadedAdaptive):
        ctrl = cls(robot).with_estimates(est)
        assert type(ctrl) is cls
        log = plant.simulate(robot, ctrl, traj, 3.0, seed=0)
        assert not log.crashed, log.crash_reason
        rms[cls] = float(np.linalg.norm(log.rms_position_error(0.5, 2.5)[:2]))
    assert rms[SingleLoopAdaptive] < 0.8 * rms[CascadedAdaptive], rms
