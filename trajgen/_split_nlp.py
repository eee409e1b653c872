"""Minimum total time with the segment split free: one NLP in coefficients, split and time.

With the split ``r_i = h_i / T`` free, the continuity rows of the minimum-derivative constraints
are no longer linear (``p_i^(k)(1) r_{i+1}^k = p_{i+1}^(k)(0) r_i^k`` in normalized time), so the
null-space parametrization of :mod:`trajgen._torque_nlp` does not apply: the variables are the
normalized coefficients of every segment, the fractions ``r`` (sum 1, each at least ``r_min``)
and ``tau = T / T0``; the objective is ``tau``; the constraints are the equalities above and the
actuator limits at the constraint points, as in :mod:`trajgen._torque_nlp` (same flat map, same
normalization).  It is started from the fixed-split optimum, and its answer is certified
afterwards by the fixed-split bisection (:func:`trajgen.fastest_feasible`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from microflight import InvalidInput
from trajgen._basis import boundary_rows
from trajgen._torque_nlp import NodeSet, TorqueTranscription, _ipopt_options, _node_matrix


def optimize_split(
    prob: TorqueTranscription,
    z: np.ndarray,
    duration: float,
    cons: NodeSet,
    options: dict | None,
    r_min: float = 0.05,
) -> tuple[np.ndarray, float, str]:
    """Fractions (N,), total time and IPOPT status of the minimum-time split, from ``z``."""
    n, nc, dim, deg = prob.num_segments, prob.degree + 1, prob.dim, prob.degree
    C = ca.MX.sym("C", n * nc, dim)
    r = ca.MX.sym("r", n)
    tau = ca.MX.sym("tau")
    T = duration * tau
    seg = [C[i * nc : (i + 1) * nc, :] for i in range(n)]

    derivs = []
    for d in range(5):
        rows = []
        for i in range(n):
            m = cons.segment == i
            V = ca.DM(_node_matrix(deg, d, cons.s[m]))
            rows.append(ca.mtimes(V, seg[i]) / (T * r[i]) ** d)
        P = ca.vertcat(*rows) @ ca.diag(ca.DM(prob.scale))
        if d == 0:
            P = P + ca.repmat(ca.DM(prob.offset).T, cons.size, 1)
        derivs.append(P)
    order = np.argsort(cons.segment, kind="stable")
    if not np.array_equal(order, np.arange(cons.size)):
        raise InvalidInput("cons: constraint points must be sorted by segment")
    flat, yaw = prob._flat_inputs(derivs, cons.size)
    out = prob.wrench.map(cons.size)(flat, yaw)
    vals = prob.limits.function.map(cons.size)(out[0], out[1])
    lo = ca.repmat(ca.DM(prob.limits.lower), 1, cons.size)
    wd = ca.repmat(ca.DM(prob.limits.width), 1, cons.size)
    g_lim = ca.vec((vals - lo) / wd)

    wn = (prob.waypoints - prob.offset) / prob.scale
    k_max = max(prob.continuity, prob.end_derivatives) + 1
    b0, b1 = boundary_rows(deg, k_max, 0.0), boundary_rows(deg, k_max, 1.0)
    eq, rhs = [], []
    for i in range(n):
        eq += [ca.mtimes(ca.DM(b0[0:1]), seg[i]).T, ca.mtimes(ca.DM(b1[0:1]), seg[i]).T]
        rhs += [wn[i], wn[i + 1]]
    for k in range(1, prob.end_derivatives + 1):
        eq += [
            ca.mtimes(ca.DM(b0[k : k + 1]), seg[0]).T / b0[k].max(),
            ca.mtimes(ca.DM(b1[k : k + 1]), seg[-1]).T / np.abs(b1[k]).max(),
        ]
        rhs += [np.zeros(dim), np.zeros(dim)]
    for j in range(1, n):
        for k in range(1, prob.continuity + 1):
            left = ca.mtimes(ca.DM(b1[k : k + 1]), seg[j - 1]) * r[j] ** k
            right = ca.mtimes(ca.DM(b0[k : k + 1]), seg[j]) * r[j - 1] ** k
            eq.append((left - right).T / np.abs(b1[k]).max())
            rhs.append(np.zeros(dim))
    eq.append(ca.sum1(r))
    rhs.append(np.ones(1))
    g_eq = ca.vertcat(*eq)
    b_eq = np.concatenate([np.ravel(v) for v in rhs])

    x = ca.vertcat(ca.vec(C), r, tau)
    solver = ca.nlpsol(
        "min_time_split",
        "ipopt",
        {"x": x, "f": tau, "g": ca.vertcat(g_eq, g_lim)},
        _ipopt_options(options),
    )
    lb, ub = prob.bounds(cons.size)
    c0 = prob.Cp + prob.Z @ np.asarray(z).reshape(prob.nfree, dim)
    x0 = np.concatenate([c0.ravel(order="F"), prob.fractions, [1.0]])
    lbx = np.concatenate([np.full(c0.size, -np.inf), np.full(n, r_min), [0.05]])
    ubx = np.concatenate([np.full(c0.size, np.inf), np.ones(n), [1.5]])
    sol = solver(
        x0=x0, lbx=lbx, ubx=ubx, lbg=np.concatenate([b_eq, lb]), ubg=np.concatenate([b_eq, ub])
    )
    xs = np.array(sol["x"]).ravel()
    fr = xs[c0.size : c0.size + n]
    return fr / fr.sum(), float(duration * xs[-1]), solver.stats()["return_status"]
