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

from trajgen._basis import bound_rows
from trajgen._validate import ProblemSpec
from trajgen.constraints import constraints_from_spec, cost_hessian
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
    H = cost_hessian(spec.times, spec.order, d).tocsc()
    hd = H.diagonal().max() if H.nnz else 0.0
    if hd > 0:
        H = H / hd
    # OSQP needs a positive-definite-enough P only for uniqueness; the equality rows fix the rest
    blocks = [(r, *_bound_matrix(spec, r, subdivisions)) for r in sorted(bounds or {})]
    out = np.empty((n, d + 1, dim))
    for j in range(dim):
        if blocks:
            g = sp.vstack([m for _, m, _ in blocks for m in (m, -m)], format="csc")
            hvec = np.concatenate(
                [v * (bounds[r][j] * ts**r / length[j]) for r, _, v in blocks for v in (v, v)]
            )
        else:
            g, hvec = None, None
        problem = qpsolvers.Problem(
            P=sp.csc_matrix(H), q=np.zeros(A.shape[1]), G=g, h=hvec, A=A.tocsc(), b=b[:, j]
        )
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
        out[:, :, j] = sol.x.reshape(n, d + 1) * length[j]
    out[:, 0, :] += offset
    return out
