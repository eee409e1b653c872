"""The minimum-derivative problem as a QP (qpsolvers), with bounds that hold everywhere.

A bound ``|d^r p/dt^r| <= B`` on segment ``i`` is ``|d^r p/ds^r| <= B h_i^r``.  We impose it on
the Bernstein coefficients of ``d^r p/ds^r`` (on ``subdivisions`` equal sub-intervals of each
segment): by the convex-hull property of the Bernstein basis the polynomial lies between its
smallest and largest Bernstein coefficient, so the bound then holds on the whole segment, not
only at samples.  The formulation is slightly conservative; more subdivisions tighten it (the
Bernstein coefficients converge to the polynomial as the interval shrinks).

Scaling: time in units of the mean duration, each axis centred and divided by its waypoint
range, cost divided by its largest diagonal entry, every constraint row by its largest entry.
The scaled problem is the same whatever the length and time units (cm, ms), so OSQP meets the
same tolerances and returns the same answer.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from trajgen._basis import bound_rows, cost_matrix
from trajgen._validate import ProblemSpec
from trajgen.constraints import constraints_from_spec
from trajgen.errors import InfeasibleError

#: Settings for OSQP: tight tolerances and solution polishing (exact on the active set).
OSQP_SETTINGS = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "max_iter": 200_000,
    "polish": True,
    "verbose": False,
}


def _bound_matrix(spec: ProblemSpec, r: int, subdivisions: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """Rows ``G`` (per segment Bernstein rows) and their scale ``alpha_i^r`` (row-wise)."""
    n = spec.num_segments
    rows = bound_rows(spec.degree, r, subdivisions)  # (k, nc)
    rows = rows / np.abs(rows).max(axis=1, keepdims=True)
    norm = np.abs(bound_rows(spec.degree, r, subdivisions)).max(axis=1)  # (k,)
    g = sp.kron(sp.eye(n), sp.csr_matrix(rows), format="csr")
    h = np.diff(spec.times)
    alpha = h / np.mean(h)
    rhs = (alpha[:, None] ** r / norm[None, :]).ravel()  # bound = B * T^r * alpha^r / L / norm
    return g, rhs


def solve_qp(
    spec: ProblemSpec,
    bounds: dict[int, np.ndarray] | None,
    solver: str,
    subdivisions: int = 1,
) -> np.ndarray:
    """Coefficients (N, d+1, D) of the (bounded) problem solved by ``qpsolvers`` ``solver``."""
    import qpsolvers

    n, d, dim = spec.num_segments, spec.degree, spec.dim
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    lo, hi = spec.waypoints.min(axis=0), spec.waypoints.max(axis=0)
    offset = 0.5 * (lo + hi)
    span = hi - lo
    unit = float(span.max()) if span.max() > 0 else 1.0
    length = np.where(span > 0, span, unit)  # a standing axis borrows the others' unit
    scaled = ProblemSpec(
        (spec.waypoints - offset) / length,
        spec.times,
        spec.order,
        d,
        spec.continuity,
        spec.end_derivatives,
    )
    A, b = constraints_from_spec(scaled)
    # variables y with c = sigma_i y on segment i, sigma_i = alpha_i^(order - 1/2): every cost
    # block becomes the same Q, so segments of very different durations are equally scaled
    alpha = h / ts
    sigma = alpha ** (spec.order - 0.5) if d >= spec.order else np.ones(n)
    svec = np.repeat(sigma, d + 1)
    q = cost_matrix(d, spec.order)
    qd = float(q.diagonal().max())
    H = sp.kron(sp.eye(n), sp.csr_matrix(q / qd if qd > 0 else q), format="csc")
    A = (A @ sp.diags(svec)).tocsr()
    rn = np.abs(A).max(axis=1).toarray().ravel()
    A = (sp.diags(1.0 / rn) @ A).tocsc()
    b = b / rn[:, None]
    blocks = [(r, *_bound_matrix(spec, r, subdivisions)) for r in sorted(bounds or {})]
    if blocks:
        g = sp.vstack([m for _, m, _ in blocks for m in (m, -m)]) @ sp.diags(svec)
        gn = np.abs(g).max(axis=1).toarray().ravel()
        g = (sp.diags(1.0 / gn) @ g).tocsc()
    out = np.empty((n, d + 1, dim))
    for j in range(dim):
        if blocks:
            parts = []
            for r, _, v in blocks:
                bj = bounds[r][j] * ts**r
                shift = offset[j] if r == 0 else 0.0  # position bounds see the centring
                parts += [v * (bj - shift) / length[j], v * (bj + shift) / length[j]]
            hvec = np.concatenate(parts) / gn
            gj = g
        else:
            gj, hvec = None, None
        problem = qpsolvers.Problem(P=H, q=np.zeros(A.shape[1]), G=gj, h=hvec, A=A, b=b[:, j])
        kwargs = dict(OSQP_SETTINGS) if solver == "osqp" else {}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = qpsolvers.solve_problem(problem, solver=solver, **kwargs)
        except Exception as exc:  # a backend's own failure report
            raise InfeasibleError(f"solver {solver!r} failed on axis {j}: {exc}") from exc
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            status = "not found"
            info = (sol.extras or {}).get("info") if hasattr(sol, "extras") else None
            if info is not None and hasattr(info, "status"):
                status = str(info.status)
            elif sol.extras:
                status = str(sol.extras.get("status", status))
            hint = "the bounds may be infeasible for these waypoints and times"
            if spec.num_coefficients == spec.num_constraints:
                hint = (
                    f"the equality constraints alone fix the trajectory (degree {d}, continuity "
                    f"{spec.continuity}); lower continuity or raise degree to leave room for bounds"
                )
            raise InfeasibleError(
                f"solver {solver!r} found no solution on axis {j} (status: {status}); {hint}"
            )
        out[:, :, j] = (svec * sol.x).reshape(n, d + 1) * length[j]
    out[:, 0, :] += offset
    return out
