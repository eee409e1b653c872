"""The bounded QP in knot-derivative (Hermite) variables, for degree ``2*order - 1``.

Unknowns are the scaled knot derivatives ``z[k, r] = T^r d^r p/dt^r / L`` (r = 1..m-1) of
:func:`trajgen.closed_form.solve_hermite`: waypoints are not unknowns, continuity up to
``m - 1`` holds by construction, and the cost matrix is the same banded positive-definite
matrix as the closed form (Jacobi scaled), so there are equality rows only for continuity
``m .. continuity`` and OSQP meets tight tolerances in a few hundred iterations.  Bounds are the
Bernstein rows of :mod:`trajgen._bounds`, added by :mod:`trajgen.qp` round after round.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from trajgen._basis import boundary_rows, hermite_matrices
from trajgen._validate import ProblemSpec


def _segment_rows(
    base: np.ndarray, alpha: np.ndarray, m: int, w: np.ndarray, row_offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sparse triplets of ``base @ S_i`` on the free slots, and the fixed-position part.

    ``base`` is (nr, 2m) acting on the local s-derivative vector; returns rows, cols, vals and
    the shift (N, nr) contributed by the waypoints.
    """
    n = alpha.size
    k = m - 1
    free = [a for a in range(2 * m) if a % m != 0]
    ap = alpha[:, None] ** (np.array(free) % m)[None, :]  # (N, 2k)
    vals = base[None, :, free] * ap[:, None, :]  # (N, nr, 2k)
    cols = (np.arange(n)[:, None] * k + np.arange(2 * k)[None, :])[:, None, :]
    rows = row_offset[:, :, None]  # (N, nr, 1)
    shift = base[None, :, 0] * w[:-1, None] + base[None, :, m] * w[1:, None]  # (N, nr)
    return (
        np.broadcast_to(rows, vals.shape).ravel(),
        np.broadcast_to(cols, vals.shape).ravel(),
        vals.ravel(),
        shift,
    )


def hermite_qp_matrices(spec: ProblemSpec, w: np.ndarray, ts: float):
    """``(P, q, A, b, keep)`` for one axis with centred, scaled waypoints ``w`` (N+1,).

    The unknowns ``x`` ((N+1)*(m-1),) are the scaled knot derivatives
    ``z[k, r] = T^r d^r p/dt^r / L``, r = 1..m-1, knot after knot (``x[k*(m-1) + r - 1]``);
    the cost of the axis is proportional to ``0.5 x^T P x + q^T x`` plus a constant.  Bound
    rows are not built here: :mod:`trajgen._bounds` adds them to the QP round after round.

    Parameters
    ----------
    spec : ProblemSpec
        The checked Hermite-type problem (``trajgen._validate.ProblemSpec``): times (N+1,) in
        s, order ``m``, continuity and end derivatives.
    w : (N+1,) array
        The axis's waypoints, centred and scaled: ``(waypoints[:, j] - offset) / L``.
    ts : float
        Time unit ``T`` (s), usually the mean segment duration; ``alpha_i = h_i / T``.

    Returns
    -------
    P : scipy.sparse.csr_matrix
        ((N+1)*(m-1), (N+1)*(m-1)) banded, symmetric positive-semidefinite cost matrix.
    q : ((N+1)*(m-1),) array
        Linear cost term from the fixed waypoints.
    A : scipy.sparse.csr_matrix or None
        Equality rows ``A x = b`` for continuity of derivatives ``m .. continuity`` at the
        interior knots, each scaled by its largest entry; None when there are none.
    b : array or None
        Their right-hand sides.
    keep : ((N+1)*(m-1),) bool array
        False for the unknowns fixed to zero by the end derivatives (first and last knot).
    """
    n, m = spec.num_segments, spec.order
    k = m - 1
    nv = (n + 1) * k
    h = np.diff(spec.times)
    alpha = h / ts
    binv, g = hermite_matrices(m)
    r_of = np.arange(2 * m) % m
    expo = 1 - 2 * m + r_of[:, None] + r_of[None, :]
    free = [a for a in range(2 * m) if a % m != 0]
    # cost
    pr, pc, pv = [], [], []
    q = np.zeros(nv)
    for ia, a in enumerate(free):
        for ib, b in enumerate(free):
            pr.append(np.arange(n) * k + ia)
            pc.append(np.arange(n) * k + ib)
            pv.append(g[a, b] * alpha ** expo[a, b])
        qa = g[a, 0] * alpha ** expo[a, 0] * w[:-1] + g[a, m] * alpha ** expo[a, m] * w[1:]
        np.add.at(q, np.arange(n) * k + ia, qa)
    P = sp.csr_matrix((np.concatenate(pv), (np.concatenate(pr), np.concatenate(pc))), (nv, nv))
    # equality rows: continuity of derivatives m..continuity at interior knots
    ar, ac, av, bb = [], [], [], []
    mrow = 0
    if n > 1:
        for r in range(m, spec.continuity + 1):
            left = boundary_rows(2 * m - 1, r + 1, 1.0)[r] @ binv
            right = boundary_rows(2 * m - 1, r + 1, 0.0)[r] @ binv
            ro = mrow + np.arange(n - 1)[:, None]
            a1 = alpha[:-1] ** -r
            a2 = alpha[1:] ** -r
            sc = 1.0 / np.maximum(np.abs(left).max() * a1, np.abs(right).max() * a2)
            for base, seg, sign in ((left, slice(0, n - 1), 1.0), (right, slice(1, n), -1.0)):
                fac = (a1 if sign > 0 else a2) * sc * sign
                rr, cc, vv, shift = _segment_rows(
                    base[None, :], alpha[seg], m, w[seg.start : seg.stop + 1], ro
                )
                cc = cc + seg.start * k
                ar.append(rr)
                ac.append(cc)
                av.append(vv * np.repeat(fac, 2 * k))
                bb.append(-shift[:, 0] * fac)
            mrow += n - 1
    if mrow:
        A = sp.csr_matrix(
            (np.concatenate(av), (np.concatenate(ar), np.concatenate(ac))), (mrow, nv)
        )
        b = np.concatenate([bb[2 * i] + bb[2 * i + 1] for i in range(len(bb) // 2)])
    else:
        A, b = None, None
    keep = np.ones(nv, dtype=bool)
    keep[: spec.end_derivatives] = False
    keep[n * k : n * k + spec.end_derivatives] = False
    return P, q, A, b, keep


def coefficients_from_knots(z: np.ndarray, alpha: np.ndarray, order: int) -> np.ndarray:
    """Normalized coefficients (N, 2m, D) from scaled knot derivatives ``z`` (N+1, m, D).

    Parameters
    ----------
    z : (N+1, m, D) array
        Scaled knot derivatives ``z[k, r] = T^r d^r p/dt^r`` at knot ``k``, r = 0..m-1
        (``z[:, 0]`` the positions), ``T`` the time unit of ``alpha``.
    alpha : (N,) array
        Segment durations in units of ``T``, ``alpha_i = h_i / T``.
    order : int
        ``m``: the number of derivatives per knot; the segments have degree ``2m - 1``.

    Returns
    -------
    (N, 2m, D) array
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1]
        (C-contiguous; see :func:`trajgen.closed_form.hermite_coefficients`).
    """
    from trajgen.closed_form import hermite_coefficients

    return np.ascontiguousarray(hermite_coefficients(z, alpha, order))
