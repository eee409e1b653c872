"""Shared by the symbolic tests of the adaptive controllers (single loop and cascade): the
controller's laws along the closed-loop vector field of the plant's RoboBee model, random
states to evaluate them at, and the evaluation."""

from __future__ import annotations

import casadi as ca
import numpy as np

from plant.quaternion import quat_kinematics
from plant.rigid_body import angular_acceleration, translational_acceleration

SX = ca.SX


def closed_loop(robot, ctrl, **extra_sym):
    """``(robot, ctrl, laws, Z, Zd_full, Zd_lat, sym, a_hat)``: the controller's laws
    (``ctrl._laws``) with its thrust model equal to the plant's (``Gamma^ = Gamma``), the state
    ``Z`` and its derivatives along the plant (``Zd_lat``: with ``Gamma' = 0``, Sec. III-B);
    ``sym`` names the free symbols (``extra_sym`` adds the caller's own, e.g. a set-point)."""
    adaptive = ctrl.adaptive
    g = ctrl.gains
    m, J = robot.mass, ca.DM(robot.inertia)
    p, v, w, q = SX.sym("p", 3), SX.sym("v", 3), SX.sym("w", 3), SX.sym("q", 4)
    Gam = SX.sym("Gamma")
    a_true, tau_true = SX.sym("a", 3), SX.sym("tau_o", 3)
    r, crackle = SX.sym("r", 22), SX.sym("crackle", 3)
    xc_free = SX.sym("xc", ctrl.n_state - 1)
    a_hat = xc_free[0:3] if adaptive else ca.DM(g.a0)
    xc = ca.vertcat(Gam + a_hat[0], xc_free)  # Gamma^ = T_f - T^_o = Gamma
    # Plant: RoboBee actuator (limits far away) and rigid body.
    theta = ca.vertcat(g.thrust_lag, a_true, tau_true, 1e6, 1.0, 1.0, 1.0)
    act = robot.actuator_function(parametric=True)
    force0 = act(ca.vertcat(m * 9.81, 0, 0, 0), Gam, theta, m)[0]
    acc = translational_acceleration(q, force0, SX.zeros(3), m)
    y = ca.vertcat(p, v, acc, q, w)
    d = ctrl._laws(xc, y, r)
    u = ca.vertcat(m * d["T_c"], d["tau_c"])
    _, torque, dGam, _ = act(u, Gam, theta, m)
    wdot = angular_acceleration(J, ca.inv(J), w, torque)
    # The reference moves consistently: its derivatives are its next entries.
    rdot = ca.vertcat(r[3:15], crackle, SX.zeros(7))
    est, est_dot = (xc_free[0:3], d["a_dot"]) if adaptive else (SX.zeros(0), SX.zeros(0))
    Z = ca.vertcat(p, v, q, w, Gam, est, r)
    Zd_full = ca.vertcat(v, acc, quat_kinematics(q, w), wdot, dGam, est_dot, rdot)
    Zd_lat = ca.vertcat(v, acc, quat_kinematics(q, w), wdot, 0, est_dot, rdot)
    sym = dict(p=p, v=v, w=w, q=q, Gam=Gam, a=a_true, tau=tau_true, r=r, crackle=crackle,
               xc=xc_free, **extra_sym)
    return robot, ctrl, d, Z, Zd_full, Zd_lat, sym, a_hat


def random_inputs(rng, sym, exact_predictor=False, a_val=None, set_point=False):
    """Values of ``sym`` near hover: unit quaternions within ~35 deg of upright (no guard of
    the step active), estimates near the true offsets, ``r[18] = 0``; ``exact_predictor``
    makes the second filter stage ``f^2(q) = W a`` with ``W`` random and invertible (eq. 23);
    ``set_point`` draws a unit thrust-direction set-point ``zd`` too."""
    qq = np.array([1.0, *np.clip(0.2 * rng.standard_normal(3), -0.3, 0.3)])
    qq /= np.linalg.norm(qq)
    zd = np.array([*(0.3 * rng.standard_normal(2)), 1.0]) if set_point else None
    vals = {"p": 0.05 * rng.standard_normal(3), "v": 0.3 * rng.standard_normal(3),
            "w": 3.0 * rng.standard_normal(3), "q": qq, "Gam": 9.81 * (1 + 0.2 * rng.random()),
            "a": np.array([0.5, 0.03, -0.02]) * (1 + rng.standard_normal(3)),
            "tau": 1e-7 * rng.standard_normal(3), "r": 0.1 * rng.standard_normal(22),
            "crackle": rng.standard_normal(3)}
    if set_point:
        vals["zd"] = zd / np.linalg.norm(zd)
    vals["r"][18] = 0.0
    if a_val is not None:
        vals["a"] = a_val
    xc = np.zeros(sym["xc"].numel())
    if xc.size:
        xc[0:3] = vals["a"] + np.array([0.2, 0.01, 0.01]) * rng.standard_normal(3)
        xc[3:6] = vals["tau"] + 5e-8 * rng.standard_normal(3)
        xc[6:] = rng.standard_normal(xc.size - 6)
        if exact_predictor:
            W = np.eye(3) * np.array([-1.0, 9.8, -9.8]) + 0.3 * rng.standard_normal((3, 3))
            xc[6 + 12 + 3:6 + 24] = W.ravel(order="F")
            xc[6 + 12:6 + 15] = W @ vals["a"]
    vals["xc"] = xc
    return vals


def evaluate(exprs, sym, vals):
    """The expressions ``exprs`` of the symbols ``sym`` at the values ``vals`` (NumPy)."""
    keys = list(sym)
    f = ca.Function("f", [sym[k] for k in keys], exprs)
    return [np.asarray(o, dtype=float) for o in f(*[vals[k] for k in keys])]
