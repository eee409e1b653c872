"""Solving the minimum-torque NLP: phase 1 (feasibility), phase 2 (optimum), dense-grid check.

Used by :func:`trajgen.minimum_torque` and :func:`trajgen.fastest_feasible`; the transcription
itself is :mod:`trajgen._torque_nlp`.
"""

from __future__ import annotations

import numpy as np

from trajgen._torque_nlp import NodeSet, TorqueTranscription, gauss_nodes, uniform_nodes
from trajgen.errors import InfeasibleError
from trajgen.feedforward import feedforward
from trajgen.minimum_derivative import minimum_derivative
from trajgen.polynomial import PiecewisePolynomial

_ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Margin (fraction of a limit's range) below which a dense-grid sample counts as a violation.
LIMIT_TOL = 1e-5


def _binding(prob: TorqueTranscription, g: np.ndarray) -> tuple[str, float]:
    """Name and margin of the worst limit of normalized signals ``g`` (m*K node-major)."""
    m = prob.margins(g).min(axis=0)
    j = int(np.argmin(m))
    return prob.limits.names[j], float(m[j])


def _infeasible(status: str, binding: str, margin: float, duration: float) -> InfeasibleError:
    err = InfeasibleError(
        f"minimum_torque: no trajectory of duration {duration:.6g} s satisfies the actuator "
        f"limits (IPOPT status {status}); binding limit {binding} (best margin {margin:.3g} of "
        "its range). Give more time or relax the limit."
    )
    err.status = status  # type: ignore[attr-defined]
    err.binding_limit = binding  # type: ignore[attr-defined]
    err.margin = margin  # type: ignore[attr-defined]
    return err


def _phase_one(prob, cons, z, marg, duration, options, info):
    """Maximize the smallest margin from ``z``; returns ``(z, t*, status)``."""
    ms = prob.margin_solver(cons, options)
    lbg, ubg = prob.phase_one_bounds(cons.size)
    sol = ms(x0=np.append(z.ravel(order="F"), marg), p=duration, lbg=lbg, ubg=ubg)
    st = ms.stats()
    info["iterations"] += int(st.get("iter_count", 0))
    x = np.array(sol["x"]).ravel()
    return x[:-1].reshape(prob.nfree, prob.dim, order="F"), float(x[-1]), st["return_status"]


def dense_signals(
    prob: TorqueTranscription, z: np.ndarray, duration: float, per_segment: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (K,) and normalized limit signals (K, m) on a uniform dense grid."""
    ff = feedforward(
        prob.trajectory(z, duration),
        prob.robot,
        samples_per_segment=per_segment,
        quadrature_nodes=2,
    )
    return ff.t, (ff.limit_values - prob.limits.lower) / prob.limits.width


def solve_transcription(
    prob: TorqueTranscription,
    duration: float,
    *,
    quadrature: int,
    constraint_points: int,
    solver_options: dict | None,
    z0: np.ndarray | None = None,
    max_refinements: int = 3,
    check_points: int = 200,
) -> tuple[np.ndarray, dict]:
    """Solve ``prob`` for total ``duration``; returns ``(z, info)`` or raises InfeasibleError.

    Phase 2 (IPOPT on the objective within the limits) starts from ``z0`` (default: minimum
    snap), feasible or not.  Only if it fails, phase 1 maximizes the smallest normalized margin
    from ``z0``: a negative maximum proves (locally) that no trajectory fits, and the limit that
    has it is the binding one; otherwise phase 2 restarts from the phase-1 point.  Afterwards the
    limits are checked on a dense grid (``check_points`` per segment); violated samples become
    constraint points and phase 2 is solved again (at most ``max_refinements`` times).  The
    answer is within the limits on the dense grid (to ``LIMIT_TOL``) or InfeasibleError is
    raised.
    """
    quad = gauss_nodes(prob.fractions, quadrature)
    cons = uniform_nodes(prob.num_segments, constraint_points)
    if z0 is None:
        z0 = prob.free_from(_min_snap(prob, duration))
    z = np.asarray(z0, dtype=float).reshape(prob.nfree, prob.dim)
    info = {"iterations": 0, "refinements": 0, "status": "no_free_variables"}
    ev = prob.evaluator(quad, cons)
    info["initial_objective"] = float(ev(z, duration)[0])
    fallback = None  # last iterate within the limits on the dense grid
    for rnd in range(max_refinements + 1):
        if prob.nfree == 0:
            bind, marg = _binding(prob, np.array(ev(z, duration)[1]).ravel())
            if marg < -LIMIT_TOL:
                raise _infeasible(info["status"], bind, marg, duration)
            break
        solver = prob.solver(quad, cons, solver_options)
        lbg, ubg = prob.bounds(cons.size)
        zn, ok = _phase_two(prob, solver, ev, z, duration, lbg, ubg, info)
        if not ok:  # phase 1: the largest smallest margin decides feasibility
            bind, marg = _binding(prob, np.array(ev(z, duration)[1]).ravel())
            z1, marg, stat = _phase_one(prob, cons, z, marg, duration, solver_options, info)
            if marg < -1e-7:
                if fallback is not None:
                    z = fallback
                    break
                bind, _ = _binding(prob, np.array(ev(z1, duration)[1]).ravel())
                raise _infeasible(f"{info['status']} / phase 1 {stat}", bind, marg, duration)
            zn, ok = _phase_two(prob, solver, ev, z1, duration, lbg, ubg, info)
            if not ok:
                zn = z1  # feasible, if not optimal
        z = zn
        t, g = dense_signals(prob, z, duration, check_points)
        mg = prob.margins(g)
        if mg.min() >= -LIMIT_TOL or rnd == max_refinements:
            break
        if fallback is None and z0_dense_ok(prob, z0, duration, check_points):
            fallback = np.asarray(z0, dtype=float).reshape(prob.nfree, prob.dim)
        cons = _refine(cons, t, mg, prob, duration)
        ev = prob.evaluator(quad, cons)
        info["refinements"] += 1
    t, g = dense_signals(prob, z, duration, check_points)
    bind, marg = _binding(prob, g)
    if marg < -LIMIT_TOL:
        if fallback is None:
            raise _infeasible(
                f"{info['status']} (limit violated between constraint points)", bind, marg, duration
            )
        z = fallback
    info["objective"] = float(ev(z, duration)[0])
    return z, info


def z0_dense_ok(prob: TorqueTranscription, z0: np.ndarray, duration: float, k: int) -> bool:
    """Whether the start ``z0`` is within the limits on the dense grid."""
    return _binding(prob, dense_signals(prob, z0, duration, k)[1])[1] >= -LIMIT_TOL


def _phase_two(prob, solver, ev, z, duration, lbg, ubg, info) -> tuple[np.ndarray, bool]:
    """Minimize the objective from ``z``; returns ``(z*, converged to a feasible optimum)``."""
    j0, g0 = ev(z, duration)
    if float(j0) <= 1e-24 and _binding(prob, np.array(g0).ravel())[1] >= 0:
        info["status"] = "Solve_Succeeded"  # zero torque (a hover): the objective's minimum
        return z, True
    scale = 1.0 / max(float(j0), 1e-12)
    sol = solver(x0=z.ravel(order="F"), p=[duration, scale], lbg=lbg, ubg=ubg)
    st = solver.stats()
    info["iterations"] += int(st.get("iter_count", 0))
    info["status"] = st["return_status"]
    zn = np.array(sol["x"]).reshape(prob.nfree, prob.dim, order="F")
    _, marg = _binding(prob, np.array(ev(zn, duration)[1]).ravel())
    return zn, info["status"] in _ACCEPTED and marg >= -LIMIT_TOL


def _refine(
    cons: NodeSet, t: np.ndarray, margins: np.ndarray, prob: TorqueTranscription, duration: float
) -> NodeSet:
    """Add the dense-grid samples where a limit is violated (worst per segment and limit)."""
    edges = np.concatenate([[0.0], np.cumsum(prob.fractions)])
    u = (t - prob.times[0]) / duration
    seg = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, prob.num_segments - 1)
    s = np.clip((u - edges[seg]) / prob.fractions[seg], 0.0, 1.0)
    add_seg, add_s = [], []
    for i in range(prob.num_segments):
        m = np.flatnonzero(seg == i)
        for j in range(margins.shape[1]):
            k = m[np.argmin(margins[m, j])]
            if margins[k, j] < -LIMIT_TOL:
                add_seg.append(i)
                add_s.append(s[k])
    return NodeSet(
        np.concatenate([cons.segment, add_seg]).astype(int),
        np.concatenate([cons.s, add_s]),
        np.zeros(cons.size + len(add_s)),
    )


def _min_snap(prob: TorqueTranscription, duration: float) -> PiecewisePolynomial:
    times = prob.times[0] + duration * np.concatenate([[0.0], np.cumsum(prob.fractions)])
    return minimum_derivative(
        prob.waypoints,
        times,
        order=4,
        degree=prob.degree,
        continuity=prob.continuity,
        end_derivatives=prob.end_derivatives,
        unwrap=False,
    )
