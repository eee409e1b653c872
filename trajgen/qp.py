"""The minimum-derivative problem as a QP (qpsolvers / OSQP), with bounds that hold everywhere.

A bound ``|d^r p/dt^r| <= B`` on segment ``i`` is ``|d^r p/ds^r| <= B h_i^r``.  We impose it on
the Bernstein coefficients of ``d^r p/ds^r`` on sub-intervals of each segment (convex hull: the
bound then holds on the whole segment, not only at samples), starting from ``subdivisions``
equal ones and halving, round after round, those where the hull reaches the bound but is loose
(:mod:`trajgen._bounds`, :func:`_solve_axis`): an active bound is reached to 0.1 %.  A problem
whose equality constraints leave no unknowns never gets here (see
:func:`trajgen.minimum_derivative`).  Every backend call is silenced (:mod:`trajgen._quiet`).

Two formulations:

* degree ``2m-1`` with continuity ``m-1..2m-2`` (order <= 4): unknowns are the knot derivatives
  (:mod:`trajgen.qp_hermite`), with a banded, Jacobi-scaled cost and equality rows only for
  continuity above ``m-1``;
* otherwise: the normalized coefficients of :mod:`trajgen.constraints`, each segment's block
  scaled by ``alpha_i^(order - 1/2)`` so that every cost block is the same matrix.

Scaling: time in units of the mean duration, each axis centred and divided by its waypoint
range, every constraint row divided by its largest entry, so units (cm, ms) do not change the
scaled problem.  This module builds each axis's QP and refines its bound rows; solving it
(OSQP's tolerance ladder, bound rows added lazily as cutting planes, the exact active-set
refinement, the other qpsolvers backends) is :mod:`trajgen.qp_solve`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from trajgen._basis import cost_matrix, hermite_matrices
from trajgen._bounds import (
    MAX_ROUNDS,
    AxisBounds,
    Intervals,
    SegmentMap,
    axis_bounds,
    build_rows,
    split_mask,
)
from trajgen._quiet import silenced
from trajgen._validate import ProblemSpec
from trajgen.closed_form import HERMITE_MAX_ORDER
from trajgen.constraints import constraints_from_spec
from trajgen.errors import InfeasibleError
from trajgen.qp_hermite import coefficients_from_knots, hermite_qp_matrices
from trajgen.qp_solve import _run

#: An infeasible bounded QP is retried with every sub-interval halved until they are this fine
#: (1/FINEST_RETRY of a segment).
FINEST_RETRY = 64


def _general_map(n: int, d: int, sigma: np.ndarray) -> SegmentMap:
    """Coefficient unknowns: segment ``i`` is ``sigma_i * y[i*(d+1) : (i+1)*(d+1)]``."""
    eye = np.eye(d + 1)
    return SegmentMap(
        sigma[:, None, None] * eye[None],
        np.arange(n)[:, None] * (d + 1) + np.arange(d + 1)[None, :],
        np.zeros((n, d + 1)),
        n * (d + 1),
    )


def solve_qp(
    spec: ProblemSpec,
    bounds: dict[int, np.ndarray] | None,
    solver: str,
    subdivisions: int = 4,
) -> np.ndarray:
    """Coefficients (N, d+1, D) of the (bounded) problem solved by ``qpsolvers`` ``solver``.

    ``subdivisions`` equal sub-intervals per segment start the adaptive refinement of the
    bounds (:func:`trajgen._bounds.split_mask`).

    Parameters
    ----------
    spec : ProblemSpec
        The checked problem (``trajgen._validate.ProblemSpec``): waypoints (N+1, D), times
        (N+1,) in s, cost order, degree ``d``, continuity and end derivatives.  Degree
        ``2m-1`` problems of Hermite type with order 2..4 take the knot-derivative
        formulation (:mod:`trajgen.qp_hermite`), all others the coefficient one.
    bounds : dict or None
        ``{derivative r: (D,) array}``: the largest allowed ``abs(d^r p/dt^r)`` of each axis
        (length unit / s^r; r = 0 bounds the position itself), positive and finite, as
        checked by :func:`trajgen.minimum_derivative`; enforced on the whole of every
        segment.  None or empty: only the equality constraints.
    solver : str
        Name of the ``qpsolvers`` backend (one of ``qpsolvers.available_solvers``); with
        ``"osqp"`` the rows are passed two-sided and the tolerance ladder
        :data:`trajgen.qp_solve.OSQP_LADDER` is used.
    subdivisions : int
        Equal sub-intervals per segment that the adaptive refinement of the bounds starts
        from (ignored without bounds).

    Returns
    -------
    (N, d+1, D) array
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1], in the
        waypoints' length unit.

    Raises
    ------
    trajgen.InfeasibleError
        The solver found no solution on an axis (bounds infeasible for these waypoints and
        times, or a backend failure).
    """
    import qpsolvers

    n, d, dim = spec.num_segments, spec.degree, spec.dim
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    lo, hi = spec.waypoints.min(axis=0), spec.waypoints.max(axis=0)
    offset = 0.5 * (lo + hi)
    span = hi - lo
    unit = float(span.max()) if span.max() > 0 else 1.0
    length = np.where(span > 0, span, unit)  # a standing axis borrows the others' unit
    if spec.is_hermite and 2 <= spec.order <= HERMITE_MAX_ORDER:
        return _solve_hermite_qp(spec, bounds, solver, subdivisions, ts, offset, length)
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
    smap = _general_map(n, d, sigma)
    out = np.empty((n, d + 1, dim))
    for j in range(dim):
        ab = None
        if bounds:
            bj = {r: float(v[j]) for r, v in bounds.items()}
            ab = axis_bounds(bj, alpha, ts, float(offset[j]), float(length[j]))
        problem = qpsolvers.Problem(P=H, q=np.zeros(A.shape[1]), A=A, b=b[:, j])
        with silenced(solver):  # also what LAPACK/SuperLU may print in our own refinement
            x = _solve_axis(problem, solver, j, spec, smap, ab, subdivisions)
        out[:, :, j] = (svec * x).reshape(n, d + 1) * length[j]
    out[:, 0, :] += offset
    return out


def _solve_axis(problem, solver, axis, spec, smap, ab, subdivisions) -> np.ndarray:
    """One axis: equality-constrained QP, with the bounds of ``ab`` refined adaptively.

    Each round solves with the Bernstein rows of the current sub-intervals (lazily, see
    :func:`trajgen.qp_solve._run`, warm started from the previous round's answer) and halves the
    sub-intervals whose hull is at the bound but loose (:func:`trajgen._bounds.split_mask`); it
    stops when none is left, so the bound holds everywhere and an active bound is reached to
    0.1 %.

    The hulls are conservative, so a nearly infeasible problem can be infeasible with coarse
    sub-intervals and feasible with finer ones: an infeasible round halves every sub-interval
    and tries again, down to :data:`FINEST_RETRY` of a segment, before the error stands.
    """
    import qpsolvers

    if ab is None:
        return _run(problem, solver, axis, spec, None)
    iv = Intervals.uniform(spec.num_segments, sorted(ab.limit), subdivisions)
    x = None
    for _ in range(MAX_ROUNDS):
        g, hu, hl, _ = build_rows(smap, spec.degree, ab, iv)
        g1, gn = _row_normalize(g)
        hu, hl = hu / gn, hl / gn
        full = qpsolvers.Problem(
            P=problem.P,
            q=problem.q,
            G=sp.vstack([g1, -g1], format="csc"),
            h=np.concatenate([hu, hl]),
            A=problem.A,
            b=problem.b,
        )
        try:
            x = _run(full, solver, axis, spec, (g1.tocsc(), hu, hl), x0=x)
        except InfeasibleError:
            if float(np.min(iv.b - iv.a)) <= 1.0 / FINEST_RETRY:
                raise
            iv, x = iv.split(np.ones(iv.seg.size, dtype=bool)), None
            continue
        mask = split_mask(smap, spec.degree, ab, iv, x)
        if not mask.any():
            break
        iv = iv.split(mask)
    return x



def _row_normalize(m: sp.spmatrix) -> tuple[sp.csr_matrix, np.ndarray]:
    m = sp.csr_matrix(m)
    rn = np.abs(m).max(axis=1).toarray().ravel()
    rn[rn == 0] = 1.0
    return sp.csr_matrix(sp.diags(1.0 / rn) @ m), rn


def _hermite_map(spec: ProblemSpec, w: np.ndarray, alpha: np.ndarray, keep, dsc) -> SegmentMap:
    """Knot-derivative unknowns: ``c_i = Binv S_i [z_i; z_{i+1}]`` with the waypoints fixed;
    ``x`` are the kept (not fixed to zero), Jacobi-scaled entries of ``z``."""
    n, m = spec.num_segments, spec.order
    k = m - 1
    binv, _ = hermite_matrices(m)
    free = [a for a in range(2 * m) if a % m != 0]
    ap = alpha[:, None] ** (np.array(free) % m)[None, :]  # (N, 2k)
    full_cols = np.arange(n)[:, None] * k + np.arange(2 * k)[None, :]
    red = np.cumsum(keep) - 1
    scale = np.zeros(keep.size)
    scale[keep] = dsc
    C = binv[None, :, free] * (ap * scale[full_cols])[:, None, :]
    cols = np.where(keep[full_cols], red[full_cols], 0)
    c0 = binv[None, :, 0] * w[:-1, None] + binv[None, :, m] * w[1:, None]
    return SegmentMap(C, cols, c0, int(keep.sum()))


def _solve_hermite_qp(spec, bounds, solver, subdivisions, ts, offset, length) -> np.ndarray:
    """Knot-derivative QP (see :mod:`trajgen.qp_hermite`), one axis at a time."""
    import qpsolvers

    n, m, dim = spec.num_segments, spec.order, spec.dim
    k = m - 1
    alpha = np.diff(spec.times) / ts
    z = np.zeros((n + 1, m, dim))
    for j in range(dim):
        w = (spec.waypoints[:, j] - offset[j]) / length[j]
        P, q, A, b, keep = hermite_qp_matrices(spec, w, ts)
        P = P.tocsc()[keep][:, keep]
        dsc = 1.0 / np.sqrt(P.diagonal())
        D = sp.diags(dsc)
        P = sp.csc_matrix(D @ P @ D)
        q = dsc * q[keep]
        amat, bvec = None, None
        if A is not None:
            amat, an = _row_normalize(A.tocsc()[:, keep] @ D)
            amat, bvec = amat.tocsc(), b / an
        ab: AxisBounds | None = None
        if bounds:
            bj = {r: float(v[j]) for r, v in bounds.items()}
            ab = axis_bounds(bj, alpha, ts, float(offset[j]), float(length[j]))
        smap = _hermite_map(spec, w, alpha, keep, dsc)
        problem = qpsolvers.Problem(P=P, q=q, A=amat, b=bvec)
        x = np.zeros((n + 1) * k)
        with silenced(solver):  # also what LAPACK/SuperLU may print in our own refinement
            x[keep] = dsc * _solve_axis(problem, solver, j, spec, smap, ab, subdivisions)
        z[:, 1:, j] = x.reshape(n + 1, k) * length[j]
        z[:, 0, j] = spec.waypoints[:, j] - offset[j]
    coeffs = coefficients_from_knots(z, alpha, m)
    coeffs[:, 0, :] += offset
    return coeffs
