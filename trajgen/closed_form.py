"""Exact direct solvers of the equality-constrained minimum-derivative problem.

Two paths, both linear in the number of segments N:

* **Hermite / banded** (degree ``2m-1``, continuity ``m-1..2m-2``, end derivatives ``<= m-1``,
  the default problem): every segment is fixed by the time derivatives ``0..m-1`` at its two
  knots, so the unknowns are those knot derivatives and the cost is a block-tridiagonal
  quadratic in them.  Fixed values (waypoints, zero end derivatives) move to the right-hand side
  and the symmetric positive-definite banded system (half bandwidth ``2m-1``) is solved by a
  banded Cholesky factorization (LAPACK ``pbtrf``).  The optimum of this problem is
  automatically ``C^{2m-2}`` at the knots (the natural conditions of the spline problem), so
  continuity up to ``2m-2`` holds without being imposed.
* **Sparse KKT** (any other degree, continuity or end derivatives): the KKT system of
  :mod:`trajgen.constraints` is factorized by a sparse LU (SuperLU with COLAMD ordering); the
  matrix is banded in segment order, so the fill and the work stay linear in N.

Time is measured in units of the mean duration and values are centred, so changing the time or
the length unit does not change the normalized coefficients.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from microflight import InvalidInput
from trajgen._basis import hermite_matrices
from trajgen._threads import blas_single_thread
from trajgen._validate import ProblemSpec
from trajgen.constraints import constraints_from_spec, cost_hessian

#: Highest order solved on the banded Hermite path; above it the Hermite parametrization loses
#: digits (measured: 1e-6 relative at order 6 against a dense KKT) and the sparse KKT is used.
HERMITE_MAX_ORDER = 4


def _local_exponents(order: int) -> np.ndarray:
    r = np.concatenate([np.arange(order), np.arange(order)])
    return 1 - 2 * order + r[:, None] + r[None, :]


def solve_hermite(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Banded solve of a Hermite-type problem.

    The unknowns are the scaled knot derivatives ``z[k, r] = T^r d^r p/dt^r`` (r = 1..m-1,
    ``T`` the mean duration), ordered knot after knot; segment ``i`` couples knots ``i`` and
    ``i+1`` only, so the symmetric positive-definite Hessian has half bandwidth ``2m - 3``.
    Waypoints move to the right-hand side; zero end derivatives become identity rows.  One
    factorization serves every axis (one right-hand side per axis); the band and the
    right-hand sides are built in LAPACK's (column-major) layout so that nothing is copied on
    the way in.

    Parameters
    ----------
    spec : ProblemSpec
        The checked problem (``trajgen._validate.ProblemSpec``): waypoints (N+1, D), times
        (N+1,) in s and cost order ``m``, of Hermite type (degree ``2m-1``, continuity
        ``m-1..2m-2``, end derivatives ``<= m-1``; see ``ProblemSpec.is_hermite``).

    Returns
    -------
    coefficients : (N, 2m, D) array
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1] (as
        :class:`trajgen.PiecewisePolynomial` takes them), in the waypoints' length unit.
    z : (N+1, m, D) array
        The optimal scaled knot derivatives ``z[k, r] = T^r d^r p/dt^r`` at knot ``k``
        (``z[:, 0]`` are the waypoints), ``T`` the mean duration.

    Raises
    ------
    microflight.MicroflightError
        The banded system is not positive definite or the solve is not finite.
    """
    n, m, dim = spec.num_segments, spec.order, spec.dim
    h = np.diff(spec.times)
    ts = float(h.sum()) / n  # the mean, as np.mean computes it
    alpha = h / ts
    offset = spec.waypoints.mean(axis=0)
    w = spec.waypoints - offset
    zt = np.empty((n + 1, dim, m))  # (knot, axis, r): the layout the coefficients want
    zt[:, :, 0] = w
    with blas_single_thread(n):
        if m > 1:
            y, dsc = _banded_knot_solve(spec, alpha, w)
            k = m - 1
            for j in range(dim):
                np.multiply(y[:, j].reshape(n + 1, k), dsc, out=zt[:, j, 1:])
        coeffs = _coefficients_from_zt(zt, alpha, m, offset)
    zt[:, :, 0] += offset
    return coeffs, zt.transpose(0, 2, 1)


@lru_cache(maxsize=8)
def _band_pattern(m: int) -> tuple[np.ndarray, ...]:
    """Constant data of the band assembly for order ``m`` (see :func:`_banded_knot_solve`).

    Returns ``(band_left, band_right, rhs_left, rhs_right)``: with ``pw`` (N, 2m-1) the powers
    ``alpha^-1 .. alpha^(1-2m)`` of the segments, ``pw @ band_left`` (N, k*(2k)) are the band
    entries (slot, band column) the segments put in the rows of their left knot (LAPACK lower
    storage: row ``j`` holds ``A[j, j + o]``, o = 0..2k-1), ``pw @ band_right`` those of their
    right knot, and ``pw @ rhs_left`` (N, 2k) the right-hand side couplings (the sign of
    ``-K_FP`` included) of the free slots to the segment's first waypoint (``rhs_right``: its
    last).
    """
    _, g = hermite_matrices(m)
    expo = _local_exponents(m)
    free = [a for a in range(2 * m) if a % m != 0]
    k = m - 1
    u = 2 * k - 1
    pairs = [(ia, ib) for ia in range(2 * k) for ib in range(ia, 2 * k)]
    npow = 2 * m - 1  # alpha^p, p = -1 .. 1-2m, is column -p-1 of pw
    band_left = np.zeros((npow, k * (u + 1)))
    band_right = np.zeros((npow, k * (u + 1)))
    for ia, ib in pairs:
        a, b = free[ia], free[ib]
        target = band_left if ia < k else band_right
        target[-expo[a, b] - 1, (ia % k) * (u + 1) + ib - ia] += g[a, b]
    rhs_left = np.zeros((2, npow, k))  # [0]: the slots of the left knot, [1]: the right
    rhs_right = np.zeros((2, npow, k))
    for ia, a in enumerate(free):
        rhs_left[ia // k, -expo[a, 0] - 1, ia % k] = -g[a, 0]
        rhs_right[ia // k, -expo[a, m] - 1, ia % k] = -g[a, m]
    return band_left, band_right, rhs_left, rhs_right


def _banded_knot_solve(
    spec: ProblemSpec, alpha: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobi-scaled banded Cholesky solve; returns ``(y (nv, D) column-major, dsc (N+1, k))``
    with the knot derivatives ``z[:, 1:, j] = y[:, j].reshape(N+1, k) * dsc``.

    The band and the right-hand side are assembled by :func:`_assemble`.  LAPACK's lower band
    storage is used: its unblocked factorization works on contiguous columns (measured: twice
    as fast as the upper one).
    """
    n, m = spec.num_segments, spec.order
    k = m - 1  # unknowns per knot
    u = 2 * k - 1  # half bandwidth
    nv = (n + 1) * k
    band, rhs = _assemble(alpha, w, m)
    ab = band.reshape(nv, u + 1)  # row j: the band column j (entry o holds A[j + o, j])
    e = spec.end_derivatives
    if e:
        fixed = [*range(e), *range(n * k, n * k + e)]
        above = [(f - o, o) for f in fixed for o in range(1, u + 1) if f >= o]
        ab[[r for r, _ in above], [o for _, o in above]] = 0.0  # row f of A (left of diagonal)
        ab[fixed, :] = 0.0  # column f of A
        ab[fixed, 0] = 1.0
        rhs[:, fixed] = 0.0
    dsc = 1.0 / np.sqrt(ab[:, 0])
    for o in range(u + 1):  # A[j + o, j] * dsc[j + o] * dsc[j], one band column at a time
        col = ab[: nv - o, o]
        col *= dsc[o:]
        col *= dsc[: nv - o]
    rhs *= dsc
    chol, info = lapack.dpbtrf(ab.T, lower=1, overwrite_ab=1)
    if info != 0:
        raise InvalidInput(
            "order: the banded minimum-derivative system is not positive definite "
            f"(LAPACK dpbtrf info={info}); the problem is not determined"
        )
    _lower_to_upper(chol.T, u)
    y, info = lapack.dpbtrs(chol, rhs.T, lower=0, overwrite_b=1)
    if info != 0 or not np.isfinite(y).all():
        raise InvalidInput(
            "waypoints/times: the banded solve produced non-finite values (durations too "
            "disparate for double precision?)"
        )
    return y, dsc.reshape(n + 1, k)


def _assemble(alpha: np.ndarray, w: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Band (N+1, k*(2k)) in LAPACK lower storage, C layout (knot, slot, band column), and
    right-hand side (D, nv) (= column-major (nv, D)) of the knot-derivative system.

    No loops over band entries: the cost entries of every segment are mapped to the band
    entries of its two knots by two constant matrices (:func:`_band_pattern`), and
    ``-K_FP [w_i, w_{i+1}]`` is formed over whole rows of the waypoints repeated once per
    slot, with the sums in the order of the segment-wise formula.  Segments are taken in
    blocks of :data:`CHUNK`, so that the temporaries stay in cache.
    """
    n, dim, k = alpha.size, w.shape[1], m - 1
    band_left, band_right, rhs_left, rhs_right = _band_pattern(m)
    # alpha^p for p = -1 .. 1-2m, one contiguous row each (products, no pow)
    pwt = np.empty((2 * m - 1, n))
    np.divide(1.0, alpha, out=pwt[0])
    for p in range(1, 2 * m - 1):
        np.multiply(pwt[p - 1], pwt[0], out=pwt[p])
    band = np.zeros((n + 1, band_left.shape[1]))
    rhs = np.zeros((dim, (n + 1) * k))
    wt = w.T
    size = min(CHUNK, n)
    part = np.empty((size, band_left.shape[1]))
    cl, cr = np.empty((2, size, k)), np.empty((2, size, k))
    t1, t2 = np.empty((dim, size * k)), np.empty((dim, size * k))
    for s in range(0, n, CHUNK):
        e = min(s + CHUNK, n)
        c = e - s
        pw = pwt[:, s:e].T
        band[s:e] += np.matmul(pw, band_left, out=part[:c])
        band[s + 1 : e + 1] += np.matmul(pw, band_right, out=part[:c])
        wq = np.repeat(wt[:, s : e + 1], k, axis=1)  # w[q, j] in every slot of knot q
        first, last = wq[:, :-k], wq[:, k:]  # w_i, w_{i+1} at the slots of knot i
        np.matmul(pw, rhs_left, out=cl[:, :c])
        np.matmul(pw, rhs_right, out=cr[:, :c])
        for side in (0, 1):  # the slots of the segment's left knot, then of its right one
            np.multiply(first, cl[side, :c].reshape(c * k), out=t1[:, : c * k])
            t1[:, : c * k] += np.multiply(last, cr[side, :c].reshape(c * k), out=t2[:, : c * k])
            rhs[:, (s + side) * k : (e + side) * k] += t1[:, : c * k]
    return band, rhs


def _lower_to_upper(ab: np.ndarray, u: int) -> None:
    """Lower band storage of ``L`` (C layout (nv, u+1), ``ab[j, o] = L[j + o, j]``) turned in
    place into the upper storage of ``L^T`` (``ab[j, u - o] = L[j, j - o]``).

    LAPACK's triangular band solves are faster in the upper storage (and its factorization in
    the lower one); both factorizations give the same factor bit for bit.  Row ``j`` of the
    result reads rows ``j-u .. j`` only, so blocks of rows are done from the last one up, each
    from a copy of itself (and the ``u`` rows above) that stays in cache.
    """
    nv = ab.shape[0]
    for end in range(nv, 0, -ROW_BLOCK):
        start = max(end - ROW_BLOCK, 0)
        base = max(start - u, 0)
        src = ab[base:end].copy()
        for o in range(min(u, end - 1) + 1):  # rows j >= o only
            lo = max(start, o)
            ab[lo:end, u - o] = src[lo - o - base : end - o - base, o]


#: Rows per block of the in-place band conversion (a few hundred kB: in cache).
ROW_BLOCK = 8192


#: Segments per block of the coefficient assembly: the temporaries stay in cache instead of
#: costing a pass (and fresh pages) over the whole trajectory each.
CHUNK = 8192


def _coefficients_from_zt(
    zt: np.ndarray, alpha: np.ndarray, order: int, offset: np.ndarray | None = None
) -> np.ndarray:
    """(N, 2m, D) coefficients (a transposed view of an (N, D, 2m) array) from ``zt``
    (N+1, D, m), block by block; ``offset`` (D,) is added to the constant coefficients."""
    m = order
    binv, _ = hermite_matrices(m)
    bt = np.ascontiguousarray(binv.T)
    n, dim = alpha.size, zt.shape[1]
    out = np.empty((n, dim, 2 * m))
    size = min(CHUNK, n)
    q = np.empty((size, dim, 2 * m))
    apt = np.empty((m, size))  # alpha_i^r, one contiguous row per r
    apt[0] = 1.0
    for s in range(0, n, CHUNK):
        e = min(s + CHUNK, n)
        c = e - s
        for r in range(1, m):
            np.multiply(apt[r - 1, :c], alpha[s:e], out=apt[r, :c])
        # alpha_i^r repeated for every axis: the products below have no broadcast axis
        ap = np.repeat(apt[:, :c].T, dim, axis=0).reshape(c, dim, m)
        np.multiply(zt[s:e], ap, out=q[:c, :, :m])
        np.multiply(zt[s + 1 : e + 1], ap, out=q[:c, :, m:])
        block = out[s:e].reshape(c * dim, 2 * m)
        np.matmul(q[:c].reshape(c * dim, 2 * m), bt, out=block)
        if offset is not None:
            out[s:e, :, 0] += offset
    return out.transpose(0, 2, 1)


def hermite_coefficients(z: np.ndarray, alpha: np.ndarray, order: int) -> np.ndarray:
    """Normalized-time coefficients (N, 2m, D) from scaled knot derivatives z (N+1, m, D).

    ``c_i = Binv [S_i z_i; S_i z_{i+1}]`` with ``S_i = diag(alpha_i^r)``, computed block by
    block as products of shape (B*D, 2m) x (2m, 2m); the result is returned as a transposed
    view (no copy of the largest array).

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
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1], a
        transposed (non-contiguous) view.
    """
    with blas_single_thread(alpha.size):
        return _coefficients_from_zt(z.transpose(0, 2, 1), alpha, order)


def hermite_cost_gradient(spec: ProblemSpec, z: np.ndarray) -> tuple[float, np.ndarray]:
    """Optimal cost and its exact gradient with respect to the durations ``h_i``.

    By the envelope theorem the derivative of the optimal cost is the partial derivative of the
    cost at the optimal knot derivatives ``z`` (whose fixed entries do not depend on ``h``):
    ``J = T^(1-2m) sum_i sum_ab G_ab alpha_i^p_ab z_a z_b`` with ``alpha_i = h_i / T``.

    Parameters
    ----------
    spec : ProblemSpec
        The checked Hermite-type problem (``trajgen._validate.ProblemSpec``) that ``z`` solves:
        times (N+1,) in s and cost order ``m``.
    z : (N+1, m, D) array
        The optimal scaled knot derivatives of ``spec``, ``z[k, r] = T^r d^r p/dt^r`` with
        ``T`` the mean duration, as returned by :func:`solve_hermite`.

    Returns
    -------
    cost : float
        The optimal cost ``sum over axes and segments of int (d^m p/dt^m)^2 dt`` (length
        unit squared per s^(2m-1)).
    gradient : (N,) array
        Its derivative with respect to each segment duration ``h_i`` (cost unit per s).
    """
    m = spec.order
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    alpha = h / ts
    _, g = hermite_matrices(m)
    r = np.concatenate([np.arange(m), np.arange(m)])
    p = 1 - 2 * m + r[:, None] + r[None, :]
    # Each segment's cost is invariant to a shift of its two positions, so every segment is
    # taken relative to its own first position: its position entries are then 0 and the step
    # w_{i+1} - w_i.  Absolute positions (relative to one point of the whole path) would make
    # the products below as large as (distance from that point)^2 and lose the cost to
    # cancellation on long paths (10^6 waypoints 1 cm apart: a negative "cost").
    zl = np.concatenate([z[:-1], z[1:]], axis=1)  # (N, 2m, D)
    zl[:, m] -= zl[:, 0]
    zl[:, 0] = 0.0
    zz = np.einsum("nad,nbd->nab", zl, zl)
    ap = alpha[:, None, None] ** p[None]
    cost = ts ** (1 - 2 * m) * float(np.einsum("ab,nab,nab->", g, ap, zz))
    grad = ts ** (-2 * m) * np.einsum("ab,nab,nab->n", g * p, ap / alpha[:, None, None], zz)
    return cost, grad


class SingularProblemError(InvalidInput):
    """The KKT matrix is singular: the problem is not determined."""


def solve_kkt(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Sparse-LU solve of the KKT system. Returns ``(coefficients (N, d+1, D), multipliers)``.

    Parameters
    ----------
    spec : ProblemSpec
        The checked problem (``trajgen._validate.ProblemSpec``): waypoints (N+1, D), times
        (N+1,) in s, cost order, degree ``d``, continuity and end derivatives (any, not only
        the Hermite type).

    Returns
    -------
    coefficients : (N, d+1, D) array
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1], in the
        waypoints' length unit.
    multipliers : (M, D) array
        Lagrange multipliers of the M rows of :func:`trajgen.constraints.constraints_from_spec`
        (for the centred waypoints, with the cost Hessian divided by its largest diagonal
        entry), one column per axis.

    Raises
    ------
    SingularProblemError
        The KKT matrix is singular: the problem is not determined.
    """
    n, d, dim = spec.num_segments, spec.degree, spec.dim
    offset = spec.waypoints.mean(axis=0)
    centred = ProblemSpec(
        spec.waypoints - offset, spec.times, spec.order, d, spec.continuity, spec.end_derivatives
    )
    A, b = constraints_from_spec(centred)
    H = cost_hessian(spec.times, spec.order, d)
    hs = H.diagonal().max() if H.nnz else 1.0
    H = H / (hs if hs > 0 else 1.0)
    nx, nm = A.shape[1], A.shape[0]
    kkt = sp.bmat([[H, A.T], [A, None]], format="csc")
    rhs = np.concatenate([np.zeros((nx, dim)), b])
    try:
        lu = spla.splu(kkt)
        sol = lu.solve(rhs)
    except RuntimeError as exc:
        raise SingularProblemError(
            f"degree/continuity/end_derivatives: the problem is not determined ({exc}); the "
            "constraints are redundant or the cost does not fix every coefficient"
        ) from None
    res = kkt @ sol - rhs
    scale = max(1.0, float(np.abs(rhs).max()))
    if not np.all(np.isfinite(sol)) or float(np.abs(res).max()) > 1e-6 * scale:
        raise SingularProblemError(
            "degree/continuity/end_derivatives: the problem is not determined (singular KKT "
            "system); the constraints are redundant or the cost does not fix every coefficient"
        )
    coeffs = sol[:nx].reshape(n, d + 1, dim)
    coeffs[:, 0, :] += offset
    return coeffs, sol[nx : nx + nm]
