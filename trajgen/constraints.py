"""Equality constraints and cost of the minimum-derivative problem in coefficient form.

Unknowns: the normalized-time coefficients ``c`` of every segment, stacked segment after
segment: ``x[i*(degree+1) + k, :] = coefficients[i, k, :]`` (one column per axis). The problem

``minimize x^T H x  subject to  A x = b``

is the exact minimum-derivative problem of :func:`trajgen.minimum_derivative` with the time unit
``time_scale`` (default: the mean segment duration): ``H`` is block diagonal with blocks
``(h_i / T)^(1 - 2 order) Q`` and the continuity rows of derivative ``r`` are
``(h_i/T)^-r p_i^(r)(1) - (h_{i+1}/T)^-r p_{i+1}^(r)(0) = 0`` in ``s``-derivatives.  Every row of
``A`` is divided by its largest magnitude (and ``b`` with it).  These builders are reusable by
solvers built on top (e.g. a minimum-torque refinement) and are what the sparse KKT path solves.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from trajgen._basis import boundary_rows, cost_matrix
from trajgen._validate import ProblemSpec, problem_spec


def equality_constraints(
    waypoints: np.ndarray,
    times: np.ndarray,
    *,
    order: int = 4,
    degree: int | None = None,
    continuity: int | None = None,
    end_derivatives: int | None = None,
    time_scale: float | None = None,
) -> tuple[sp.csr_matrix, np.ndarray]:
    """Constraint matrices ``(A, b)`` with ``A`` (M, N*(degree+1)) sparse and ``b`` (M, D).

    Rows, in this order: positions at segment starts (N), at segment ends (N), continuity of
    derivatives 1..continuity at each interior knot (knot-major), zero derivatives
    1..end_derivatives at the first knot, then at the last knot.

    Parameters
    ----------
    waypoints : (N+1, D) or (N+1,) array
        Waypoints, one row per knot (a 1-D array is D = 1).
    times : (N+1,) array
        Strictly increasing waypoint times (s).
    order : int
        Derivative of the cost, 1..6 (4: snap); sets the defaults below.
    degree : int, optional
        Segment degree, default ``2*order - 1``.
    continuity : int, optional
        Derivatives 1..continuity continuous at interior knots; default
        ``min(2*order - 2, degree - 1)``.
    end_derivatives : int, optional
        Derivatives 1..end_derivatives zero at the first and last knot; default ``order - 1``.
    time_scale : float, optional
        Time unit ``T`` (s) of the continuity rows (``alpha_i = h_i / T``); default the mean
        segment duration.

    Returns
    -------
    A : (M, N*(degree+1)) scipy.sparse.csr_matrix
        Constraint rows on the stacked normalized-time coefficients ``x``, each divided by its
        largest magnitude.
    b : (M, D) array
        Right-hand sides, one column per axis (the waypoints in the position rows, zero
        elsewhere).
    """
    spec = problem_spec(waypoints, times, order, degree, continuity, end_derivatives)
    return constraints_from_spec(spec, time_scale)


def _time_scale(spec: ProblemSpec, time_scale: float | None) -> float:
    return float(np.mean(np.diff(spec.times))) if time_scale is None else float(time_scale)


def constraints_from_spec(
    spec: ProblemSpec, time_scale: float | None = None
) -> tuple[sp.csr_matrix, np.ndarray]:
    """:func:`equality_constraints` for an already checked :class:`ProblemSpec`.

    Parameters
    ----------
    spec : ProblemSpec
        The checked problem (``trajgen._validate.ProblemSpec``): waypoints (N+1, D), times
        (N+1,) in s, degree, continuity and end derivatives.
    time_scale : float, optional
        Time unit ``T`` (s) of the continuity rows (``alpha_i = h_i / T``); default the mean
        segment duration.

    Returns
    -------
    A : (M, N*(degree+1)) scipy.sparse.csr_matrix
        Constraint rows, in the order of :func:`equality_constraints`.
    b : (M, D) array
        Right-hand sides, one column per axis.
    """
    n, d, dim = spec.num_segments, spec.degree, spec.dim
    nc = d + 1
    alpha = np.diff(spec.times) / _time_scale(spec, time_scale)
    w = spec.waypoints
    c_max, e_max = spec.continuity, spec.end_derivatives
    row0 = boundary_rows(d, max(c_max, e_max) + 1, 0.0)
    row1 = boundary_rows(d, max(c_max, e_max) + 1, 1.0)
    seg = np.arange(n)
    rows, cols, vals, rhs = [], [], [], []
    m = 0
    # positions at segment starts and ends
    rows.append(m + seg)
    cols.append(seg * nc)
    vals.append(np.ones(n))
    rhs.append(w[:-1])
    m += n
    rows.append(np.repeat(m + seg, nc))
    cols.append((seg[:, None] * nc + np.arange(nc)).ravel())
    vals.append(np.ones(n * nc))
    rhs.append(w[1:])
    m += n
    # continuity at interior knots j = 1..n-1 between segments j-1 and j
    if n > 1 and c_max > 0:
        knots = np.arange(1, n)
        r = np.arange(1, c_max + 1)
        row_id = m + (knots[:, None] - 1) * c_max + (r[None, :] - 1)  # (n-1, C)
        left = alpha[knots - 1][:, None] ** (-r[None, :].astype(float))  # (n-1, C)
        right = alpha[knots][:, None] ** (-r[None, :].astype(float))
        lv = left[:, :, None] * row1[r][None, :, :]  # (n-1, C, nc)
        rv = -right[:, :, None] * row0[r][None, :, :]
        lc = ((knots - 1)[:, None, None] * nc + np.arange(nc)[None, None, :]).repeat(c_max, 1)
        rc = (knots[:, None, None] * nc + np.arange(nc)[None, None, :]).repeat(c_max, 1)
        scale = np.maximum(np.abs(lv).max(axis=2), np.abs(rv).max(axis=2))  # (n-1, C)
        for v, cc in ((lv, lc), (rv, rc)):
            mask = v != 0
            rows.append(np.broadcast_to(row_id[:, :, None], v.shape)[mask])
            cols.append(cc[mask])
            vals.append((v / scale[:, :, None])[mask])
        rhs.append(np.zeros((row_id.size, dim)))
        m += row_id.size
    # zero end derivatives
    for r in range(1, e_max + 1):
        a = row0[r]
        nz = np.flatnonzero(a)
        rows.append(np.full(nz.size, m))
        cols.append(nz)
        vals.append(a[nz] / np.abs(a).max())
        m += 1
    for r in range(1, e_max + 1):
        a = row1[r]
        nz = np.flatnonzero(a)
        rows.append(np.full(nz.size, m))
        cols.append((n - 1) * nc + nz)
        vals.append(a[nz] / np.abs(a).max())
        m += 1
    if e_max:
        rhs.append(np.zeros((2 * e_max, dim)))
    A = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m, n * nc)
    )
    return A, np.concatenate(rhs, axis=0)


def cost_hessian(
    times: np.ndarray, order: int, degree: int, time_scale: float | None = None
) -> sp.csr_matrix:
    """Block-diagonal ``H`` (N*(degree+1) square) with ``x^T H x = T^(2 order - 1) * cost``.

    ``T`` is ``time_scale`` (default the mean duration); the cost is the exact sum of
    ``int (d^order p/dt^order)^2 dt`` over the segments, for one axis column of ``x``.

    Parameters
    ----------
    times : (N+1,) array
        Strictly increasing waypoint times (s).
    order : int
        Derivative of the cost (4: snap).
    degree : int
        Segment degree; each diagonal block is (degree+1, degree+1).
    time_scale : float, optional
        Time unit ``T`` (s), ``alpha_i = h_i / T``; default the mean segment duration.

    Returns
    -------
    (N*(degree+1), N*(degree+1)) scipy.sparse.csr_matrix
        The symmetric positive-semidefinite cost Hessian on the stacked normalized-time
        coefficients.
    """
    t = np.asarray(times, dtype=float)
    h = np.diff(t)
    ts = float(np.mean(h)) if time_scale is None else float(time_scale)
    q = cost_matrix(degree, order)
    w = (h / ts) ** (1.0 - 2.0 * order)
    blocks = w[:, None, None] * q[None, :, :]
    n, nc = h.size, degree + 1
    base = (np.arange(n) * nc)[:, None, None]
    r = np.broadcast_to(base + np.arange(nc)[None, :, None], blocks.shape)
    c = np.broadcast_to(base + np.arange(nc)[None, None, :], blocks.shape)
    mask = blocks != 0
    return sp.csr_matrix((blocks[mask], (r[mask], c[mask])), shape=(n * nc, n * nc))
