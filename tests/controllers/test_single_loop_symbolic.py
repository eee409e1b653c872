"""Symbolic checks of the single-loop adaptive controller (Chirarattananon et al. 2014, Sec. III).

The sliding variables of the *implemented* controller step (``SingleLoopAdaptive._laws``) are
differentiated by CasADi along the closed-loop vector field of the *plant's* RoboBee model
(``plant.robobee`` actuator model + ``plant.rigid_body``: thrust lag, misalignment, offsets), and
compared with the closed-loop identities the paper claims, written out here from the paper:

* eq. (15):  S_G' = -K_G S_G + Y_G a~ + gamma T~_o (-R31 eps~_x + R32 eps~_y),
* eq. (20):  J S^_tau' = -K_tau S^_tau - S^ x J w - B tau~_o + Y_tau a~   (Gamma' = 0, Sec. III-B),
  with Y_tau as printed after eq. (20) and B = I + O(eps^) (our torque-offset sign convention),
* eq. (28):  V' = -K_G S_G^2 - S^T K_tau S - a~^T Delta a~  when the predictor is exact (eq. 23),
* Sec. III-A/B (non-adaptive): S_G' = -K_G S_G, V_tau' = -S^T K_tau S.

Each identity is evaluated at random states (unit quaternions within 60 deg of upright, so that no
guard of the numeric step is active) and must hold to rounding.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from _adaptive_loop import closed_loop, evaluate, random_inputs

import plant
from controllers.single_loop import SingleLoopAdaptive
from controllers.single_loop.laws import composite_cross_term_matrix, lyapunov_function
from plant.quaternion import rotation_matrix
from plant.rigid_body import translational_acceleration

SX = ca.SX


def _closed_loop(adaptive: bool):
    """Symbols, the controller quantities and the closed-loop derivatives (full and Gamma' = 0)."""
    robot = plant.robobee()
    return closed_loop(robot, SingleLoopAdaptive(robot, adaptive=adaptive))


def _random_inputs(rng, sym, ctrl, W_exact=False, a_val=None):
    return random_inputs(rng, sym, exact_predictor=W_exact, a_val=a_val)


@pytest.fixture(scope="module")
def adaptive_loop():
    return _closed_loop(True)


def test_altitude_sliding_identity_eq15(adaptive_loop):
    robot, ctrl, d, Z, Zd, _, sym, a_hat = adaptive_loop
    g = ctrl.gains
    R = rotation_matrix(sym["q"] / ca.norm_2(sym["q"]))
    G, w = sym["Gam"], sym["w"]
    s_g = d["S_gamma"]
    a_til = a_hat - sym["a"]
    lhs = ca.jtimes(s_g, Z, Zd)
    # Y_Gamma: first entry as printed in eq. (15); entries 2-3 for the exact law (14) with 1/c^
    # (the print has -R31 mu / R33 and -R32 mu / R33, see controllers.single_loop.laws).
    c_hat = R[2, 2] + a_hat[1] * R[2, 0] - a_hat[2] * R[2, 1]
    m = (_mu(d, sym, a_hat, ctrl) + g.k_gamma * s_g) / c_hat
    y_g = ca.horzcat(g.thrust_lag * c_hat,
                     R[2, 0] * m + G * (R[2, 2] * w[1] - R[2, 1] * w[2]),
                     -R[2, 1] * m + G * (R[2, 2] * w[0] - R[2, 0] * w[2]))
    rhs = (-g.k_gamma * s_g + y_g @ a_til
           + g.thrust_lag * a_til[0] * (-R[2, 0] * a_til[1] + R[2, 1] * a_til[2]))
    rng = np.random.default_rng(0)
    for _ in range(20):
        vals = _random_inputs(rng, sym, ctrl)
        L, Rv = evaluate([lhs, rhs], sym, vals)
        assert np.allclose(L, Rv, rtol=1e-9, atol=1e-9 * (1 + abs(L).max()))


def _mu(d, sym, a_hat, ctrl):
    """``mu`` of the paper (before eq. 14), written out independently of the laws module."""
    R = rotation_matrix(sym["q"] / ca.norm_2(sym["q"]))
    G, w, r = sym["Gam"], sym["w"], sym["r"]
    L1, L2 = ctrl.gains.Lam
    acc_z = d["S_gamma"] + r[8] - L1 * (sym["v"][2] - r[5]) - L2 * (sym["p"][2] - r[2])
    dzdd_r = r[11] - L1 * (acc_z - r[8]) - L2 * (sym["v"][2] - r[5])
    ex, ey = a_hat[1], a_hat[2]
    return (G * ex * (-R[2, 2] * w[1] + R[2, 1] * w[2])
            + G * ey * (-R[2, 2] * w[0] + R[2, 0] * w[2])
            + G * R[2, 0] * w[1] - G * R[2, 1] * w[0] - dzdd_r)


def test_lateral_sliding_identity_eq20(adaptive_loop):
    robot, ctrl, d, Z, _, Zd_lat, sym, a_hat = adaptive_loop
    g = ctrl.gains
    J = robot.inertia
    s_t = d["S_tau"]
    w = sym["w"]
    a_til = a_hat - sym["a"]
    tau_til = d["tau_hat"] - sym["tau"]
    lhs = ca.DM(J) @ ca.jtimes(s_t, Z, Zd_lat)
    Jx, Jy, Jz = np.diag(J)
    l1 = g.lam[0]
    Y_tau = ca.vertcat(ca.horzcat(0, l1 * Jx * w[2], 0), ca.horzcat(0, 0, -l1 * Jy * w[2]),
                       ca.horzcat(0, 0, 0))
    B = ca.vertcat(ca.horzcat(1, 0, -Jx * a_hat[1] / Jz), ca.horzcat(0, 1, Jy * a_hat[2] / Jz),
                   ca.horzcat(0, 0, 1))
    rhs = (-ca.DM(g.k_tau) * s_t - ca.cross(s_t, ca.DM(J) @ w) - B @ tau_til + Y_tau @ a_til)
    rng = np.random.default_rng(1)
    for _ in range(20):
        vals = _random_inputs(rng, sym, ctrl)
        L, Rv = evaluate([lhs, rhs], sym, vals)
        scale = 1e-9 * (1 + np.abs(vals["w"]).max() ** 2)
        assert np.allclose(L, Rv, rtol=1e-8, atol=scale), (L, Rv)


def test_lyapunov_derivative_eq28(adaptive_loop):
    """V' along the closed loop (exact predictor, epsilon = W a~): -K S_G^2 - S^T K S - a~ D a~."""
    robot, ctrl, d, Z, Zd, Zd_lat, sym, a_hat = adaptive_loop
    g = ctrl.gains
    J = ca.DM(robot.inertia)
    s_g, s_t = d["S_gamma"], d["S_tau"]
    a_til = a_hat - sym["a"]
    tau_til = d["tau_hat"] - sym["tau"]
    sg_dot = ca.jtimes(s_g, Z, Zd)
    st_dot = ca.jtimes(s_t, Z, Zd_lat)
    # V' by the chain rule on V's arguments (a~' = a^', tau~' = tau^').
    x = SX.sym("x", 10)
    V = lyapunov_function(x[0], x[1:4], x[4:7], x[7:10], J, ca.DM(g.upsilon), ca.DM(g.psi))
    grad = ca.Function("grad", [x], [ca.gradient(V, x)])
    vdot = ca.dot(grad(ca.vertcat(s_g, s_t, a_til, tau_til)),
                  ca.vertcat(sg_dot, st_dot, d["a_dot"], d["tau_dot"]))
    claim = (-g.k_gamma * s_g**2 - ca.dot(s_t, ca.DM(g.k_tau) * s_t)
             - ca.dot(a_til, ca.DM(g.delta) * a_til))
    rng = np.random.default_rng(2)
    for _ in range(20):
        vals = _random_inputs(rng, sym, ctrl, W_exact=True)
        L, Rv = evaluate([vdot, claim], sym, vals)
        assert Rv <= 0
        assert np.allclose(L, Rv, rtol=1e-6), (L, Rv)


def test_composite_cross_term_cancels_eq27():
    """a~^T Sigma a~ equals the cross term S_G gamma T~_o (-R31 eps~_x + R32 eps~_y) of eq. (25)."""
    a, R = SX.sym("a", 3), SX.sym("R", 3, 3)
    s, lag = SX.sym("s"), SX.sym("lag")
    sig = composite_cross_term_matrix(lag, s, R)
    diff = ca.dot(a, sig @ a) - s * lag * a[0] * (-R[2, 0] * a[1] + R[2, 1] * a[2])
    f = ca.Function("f", [a, R, s, lag], [diff])
    rng = np.random.default_rng(3)
    for _ in range(10):
        assert abs(float(f(rng.standard_normal(3), rng.standard_normal((3, 3)),
                           rng.standard_normal(), 100.0))) < 1e-10


def test_non_adaptive_laws_sec3ab():
    """adaptive=False with a perfectly known robot: S_G' = -K_G S_G and V_tau' = -S^T K S."""
    robot, ctrl, d, Z, Zd, Zd_lat, sym, _ = _closed_loop(False)
    g = ctrl.gains
    J = ca.DM(robot.inertia)
    sg_dot = ca.jtimes(d["S_gamma"], Z, Zd)
    st = d["S_tau"]
    vt_dot = ca.dot(st, J @ ca.jtimes(st, Z, Zd_lat))
    rng = np.random.default_rng(4)
    for _ in range(20):
        vals = _random_inputs(rng, sym, ctrl, a_val=np.zeros(3))
        vals["tau"] = np.zeros(3)
        L1, sg, L2, s = evaluate([sg_dot, d["S_gamma"], vt_dot, st], sym, vals)
        assert np.allclose(L1, -g.k_gamma * sg, rtol=1e-9, atol=1e-9)
        assert np.allclose(L2, -np.dot(s.ravel(), g.k_tau * s.ravel()), rtol=1e-8, atol=1e-16)


def test_predictor_exact_for_plant_model():
    """Eqs. (21)-(22), Gamma^ = Gamma: r'' + g n3 - T_f z = M a exactly for the plant's force."""
    from controllers.single_loop.laws import predictor_signals

    robot = plant.robobee()
    q, Gam, To = SX.sym("q", 4), SX.sym("G"), SX.sym("To")
    eps = SX.sym("eps", 2)
    theta = ca.vertcat(100.0, To, eps, 0, 0, 0, 1e6, 1.0, 1.0, 1.0)
    act = robot.actuator_function(parametric=True)
    force = act(ca.vertcat(robot.mass * 9.81, 0, 0, 0), Gam, theta, robot.mass)[0]
    acc = translational_acceleration(q, force, SX.zeros(3), robot.mass)
    R = rotation_matrix(q)
    t_f = Gam + To
    qv, M = predictor_signals(acc, t_f, R, t_f - To)
    f = ca.Function("f", [q, Gam, To, eps], [qv - M @ ca.vertcat(To, eps)])
    rng = np.random.default_rng(5)
    for _ in range(10):
        qq = rng.standard_normal(4)
        res = f(qq / np.linalg.norm(qq), 9 + rng.random(), rng.standard_normal(),
                0.05 * rng.standard_normal(2))
        assert float(ca.norm_inf(res)) < 1e-12
