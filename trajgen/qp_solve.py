"""Solving one axis's QP of :mod:`trajgen.qp` with a ``qpsolvers`` backend, made exact.

OSQP gets two-sided rows ``l <= G x <= u`` (:func:`_osqp_two_sided`); its answer is then made
exact on its active set by a sparse KKT solve (:func:`_refine`, checked for feasibility and dual
signs), trying looser-to-tighter tolerances (:data:`OSQP_LADDER`) until that check passes.
Bound rows are added lazily (cutting planes, :func:`_run`): of the thousands of Bernstein rows
only the few that the answer violates or nearly reaches enter the QP, and the loop ends when
every row holds, which makes the answer the optimum of the full problem.  Other qpsolvers
backends receive the same problem with the rows stacked as ``[G; -G] x <= h``.  A backend that
fails, or finds no solution that :func:`_refine` can recover, raises
:class:`trajgen.InfeasibleError` naming the solver and its status.
"""

from __future__ import annotations

import inspect

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from trajgen._quiet import silenced
from trajgen._validate import ProblemSpec
from trajgen.errors import InfeasibleError

#: OSQP tolerances tried in turn, each pass warm started from the previous one, until the
#: active set of the answer passes the exactness check of :func:`_refine`.
OSQP_LADDER = (1e-4, 1e-6, 1e-9)

#: Rounds of lazily added bound rows before falling back to all rows at once.
CUT_ROUNDS = 30

#: Rows whose slack is below this (relative) are added with the violated ones.
CUT_MARGIN = 0.02


def _osqp_major() -> int:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return int(version("osqp").split(".")[0])
    except (PackageNotFoundError, ValueError):
        return 1


#: Settings for OSQP: moderate tolerances, then our exact active-set refinement (OSQP 1.x
#: calls its polish option "polishing" and warns about the old name).
OSQP_SETTINGS = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "max_iter": 50_000,
    "polishing" if _osqp_major() >= 1 else "polish": True,
    "verbose": False,
}


def _run(
    problem, solver: str, axis: int, spec: ProblemSpec, two_sided=None, x0=None
) -> np.ndarray:
    """Solve one axis; an unsolved problem raises InfeasibleError with solver and status.

    With bound rows ``two_sided = (G1, hu, hl)`` (``-hl <= G1 x <= hu``) the rows are added
    lazily (cutting planes): solve with the rows found so far, add every row the answer violates
    or nearly reaches, repeat.  Each sub-problem is a relaxation of the full QP, so an answer
    that satisfies all rows is the optimum of the full QP, and an infeasible sub-problem proves
    the full one infeasible.  Only a few of the many Bernstein rows are ever active.  With a
    previous answer ``x0`` the rows it nearly reaches or violates are taken from the start.
    """
    if two_sided is None:
        return _ladder(problem, solver, axis, spec, None)
    import qpsolvers

    g1, hu, hl = two_sided
    g1 = sp.csr_matrix(g1)
    scale = 1.0 + np.abs(hu) + np.abs(hl)
    sel = np.zeros(g1.shape[0], dtype=bool)
    if x0 is not None:
        v = g1 @ x0
        sel = (hu - v < CUT_MARGIN * scale) | (hl + v < CUT_MARGIN * scale)
    for _ in range(CUT_ROUNDS):
        if sel.any():
            gs = g1[sel]
            sub = qpsolvers.Problem(
                P=problem.P,
                q=problem.q,
                G=sp.vstack([gs, -gs], format="csc"),
                h=np.concatenate([hu[sel], hl[sel]]),
                A=problem.A,
                b=problem.b,
            )
            x = _ladder(sub, solver, axis, spec, (gs.tocsc(), hu[sel], hl[sel]))
        else:
            sub = qpsolvers.Problem(P=problem.P, q=problem.q, A=problem.A, b=problem.b)
            x = _ladder(sub, solver, axis, spec, None)
        v = g1 @ x
        up, lo = hu - v, hl + v  # slacks, >= 0 when feasible
        violated = ~sel & ((up < -1e-9 * scale) | (lo < -1e-9 * scale))
        if not violated.any():
            return x
        sel |= violated | (up < CUT_MARGIN * scale) | (lo < CUT_MARGIN * scale)
    return _ladder(problem, solver, axis, spec, two_sided)  # did not settle: all rows at once


def _ladder(problem, solver: str, axis: int, spec: ProblemSpec, two_sided) -> np.ndarray:
    """OSQP at loose, then tighter tolerances until the answer refines exactly."""
    x, refined = None, False
    ladder = OSQP_LADDER if solver == "osqp" else (None,)
    for k, eps in enumerate(ladder):
        settings = dict(OSQP_SETTINGS, eps_abs=eps, eps_rel=eps) if eps else OSQP_SETTINGS
        last = k == len(ladder) - 1
        xk, _, refined = _solve_once(problem, solver, axis, spec, settings, x, two_sided, last)
        x = xk if xk is not None else x
        if refined:
            break
    return x


def _osqp_two_sided(problem, two_sided, settings, initvals):
    """OSQP on ``l <= [G1; A] x <= u`` (half the rows of the stacked ``[G1; -G1]`` form).

    Returns ``(found, status, x, duals)`` with duals in the stacked form of ``problem.G``.
    """
    import osqp

    g1, hu, hl = two_sided
    mats, lo, up = [g1], [-hl], [hu]
    if problem.A is not None:
        mats.append(problem.A)
        lo.append(problem.b)
        up.append(problem.b)
    solver = osqp.OSQP()
    with silenced("OSQP"):  # output and warnings
        solver.setup(
            P=sp.triu(problem.P, format="csc"),
            q=problem.q,
            A=sp.vstack(mats, format="csc"),
            l=np.concatenate(lo),
            u=np.concatenate(up),
            **settings,
        )
        if initvals is not None:
            solver.warm_start(x=initvals)
        # osqp >= 1.0 warns unless told whether to raise on failure: we read the status.
        quiet = "raise_error" in inspect.signature(solver.solve).parameters
        res = solver.solve(raise_error=False) if quiet else solver.solve()
    found = res.info.status_val == osqp.SolverStatus.OSQP_SOLVED
    y = np.asarray(res.y[: g1.shape[0]]) if res.y is not None else np.zeros(g1.shape[0])
    duals = np.concatenate([np.maximum(y, 0.0), np.maximum(-y, 0.0)])
    return found, str(res.info.status), None if res.x is None else np.asarray(res.x), duals


#: Statuses whose (inexact) iterate may still be made exact by :func:`_refine`.
_RECOVERABLE = ("solved inaccurate", "maximum iterations reached", "run time limit reached")


def _solve_once(problem, solver, axis, spec, settings, initvals, two_sided=None, last=True):
    import qpsolvers

    status, duals = "not found", None
    try:
        if solver == "osqp" and two_sided is not None:
            found, status, x, duals = _osqp_two_sided(problem, two_sided, settings, initvals)
        else:
            kwargs = dict(settings) if solver == "osqp" else {"verbose": False}
            with silenced(solver):  # output and warnings
                sol = qpsolvers.solve_problem(problem, solver=solver, initvals=initvals, **kwargs)
            found, x = bool(sol.found), sol.x
            duals = sol.z if problem.G is not None else None
            info = (sol.extras or {}).get("info")
            if info is not None and hasattr(info, "status"):
                status = str(info.status)
            elif sol.extras:
                status = str(sol.extras.get("status", status))
    except Exception as exc:  # a backend's own failure report
        raise InfeasibleError(f"solver {solver!r} failed on axis {axis}: {exc}") from exc
    usable = x is not None and np.all(np.isfinite(x))
    if not found and usable and status in _RECOVERABLE:
        x = np.asarray(x)
        xr = _refine(problem, x, duals)
        if xr is not x:
            return xr, duals, True
        if not last:
            return x, duals, False
    if not found or not usable:
        hint = (
            "the bounds may be infeasible for these waypoints and times (raise the degree, "
            "lower the continuity or allow more time)"
        )
        raise InfeasibleError(
            f"solver {solver!r} found no solution on axis {axis} (status: {status}); {hint}"
        )
    x = np.asarray(x)
    xr = _refine(problem, x, duals)
    return xr, duals, xr is not x


def _refine(problem, x: np.ndarray, duals: np.ndarray | None) -> np.ndarray:
    """Exact solve on the solver's active set (our own "polish").

    The inequality rows with a positive dual are taken as equalities and the KKT system of the
    resulting equality-constrained QP is solved by sparse LU.  The refined point is kept only
    if it satisfies every inequality (to 1e-9 relative) with non-negative multipliers;
    otherwise the solver's answer stands.
    """
    P = sp.csc_matrix(problem.P)
    rows, rhs = [], []
    if problem.A is not None:
        rows.append(sp.csr_matrix(problem.A))
        rhs.append(np.asarray(problem.b))
    n_eq = sum(r.shape[0] for r in rows)
    active = np.zeros(0, dtype=int)
    if duals is not None and duals.size:
        zmax = float(np.max(np.abs(duals))) if duals.size else 0.0
        active = _distinct_rows(problem, np.flatnonzero(duals > 1e-7 * max(zmax, 1e-12)))
        if active.size:
            rows.append(sp.csr_matrix(problem.G)[active])
            rhs.append(np.asarray(problem.h)[active])
    if not rows:
        return x
    C = sp.vstack(rows, format="csc")
    d = np.concatenate(rhs)
    kkt = sp.bmat([[P, C.T], [C, None]], format="csc")
    try:
        sol = spla.splu(kkt).solve(np.concatenate([-np.asarray(problem.q), d]))
    except RuntimeError:
        return x
    xr, lam = sol[: x.size], sol[x.size :]
    if not np.all(np.isfinite(sol)):
        return x
    if problem.G is not None:
        h = np.asarray(problem.h)
        if np.any(problem.G @ xr - h > 1e-9 * (1.0 + np.abs(h))):
            return x
        # P x + q + C^T lam = 0: the multipliers of the active inequality rows must be >= 0
        mult = lam[n_eq:]
        if mult.size and np.any(mult < -1e-9 * max(1.0, float(np.abs(mult).max()))):
            return x
    return xr


def _distinct_rows(problem, active: np.ndarray) -> np.ndarray:
    """``active`` without repeated rows of ``G``: the Bernstein rows of two neighbouring
    sub-intervals share their end coefficient (the value at the common point), and both copies
    active would make the KKT matrix singular."""
    if active.size < 2:
        return active
    g = sp.csr_matrix(problem.G)[active]
    h = np.asarray(problem.h)[active]
    seen, keep = set(), []
    for i in range(g.shape[0]):
        lo, hi = g.indptr[i], g.indptr[i + 1]
        key = (tuple(g.indices[lo:hi]), tuple(np.round(g.data[lo:hi], 10)), round(float(h[i]), 10))
        if key not in seen:
            seen.add(key)
            keep.append(i)
    return active[keep]
