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

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from microflight import MicroflightError
from trajgen._basis import hermite_matrices
from trajgen._validate import ProblemSpec
from trajgen.constraints import constraints_from_spec, cost_hessian

#: Highest order solved on the banded Hermite path; above it the Hermite parametrization loses
#: digits (measured: 1e-6 relative at order 6 against a dense KKT) and the sparse KKT is used.
HERMITE_MAX_ORDER = 4


def _alpha_powers(alpha: np.ndarray, order: int) -> dict[int, np.ndarray]:
    """``alpha**p`` for the exponents ``p = 1-2m .. -1`` of the Hermite cost, by products."""
    inv = 1.0 / alpha
    out = {-1: inv}
    for p in range(-2, -2 * order, -1):
        out[p] = out[p + 1] * inv
    return out


def _local_exponents(order: int) -> np.ndarray:
    r = np.concatenate([np.arange(order), np.arange(order)])
    return 1 - 2 * order + r[:, None] + r[None, :]


def solve_hermite(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Banded solve of a Hermite-type problem.

    The unknowns are the scaled knot derivatives ``z[k, r] = T^r d^r p/dt^r`` (r = 1..m-1,
    ``T`` the mean duration), ordered knot after knot; segment ``i`` couples knots ``i`` and
    ``i+1`` only, so the symmetric positive-definite Hessian has half bandwidth ``2m - 3``.
    Waypoints move to the right-hand side; zero end derivatives become identity rows.

    Returns ``(coefficients (N, 2m, D), z (N+1, m, D))``.
    """
    n, m, dim = spec.num_segments, spec.order, spec.dim
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    alpha = h / ts
    offset = spec.waypoints.mean(axis=0)
    w = spec.waypoints - offset
    z = np.zeros((n + 1, m, dim))
    z[:, 0, :] = w
    if m > 1:
        _, g = hermite_matrices(m)
        pw = _alpha_powers(alpha, m)
        expo = _local_exponents(m)
        free = [a for a in range(2 * m) if a % m != 0]  # local slots of r = 1..m-1
        k = m - 1  # unknowns per knot
        u = 2 * k - 1  # half bandwidth
        nv = (n + 1) * k
        ab = np.zeros((u + 1, nv))
        for ia, a in enumerate(free):
            for ib in range(ia, len(free)):
                b = free[ib]
                ab[u + ia - ib, ib : ib + k * n : k] += g[a, b] * pw[expo[a, b]]
        # right-hand side: -K_FP [w_i, w_{i+1}] per segment, scattered to the knots
        rhs = np.zeros((n + 1, k, dim))
        for ia, a in enumerate(free):
            loc = (g[a, 0] * pw[expo[a, 0]])[:, None] * w[:-1] + (g[a, m] * pw[expo[a, m]])[
                :, None
            ] * w[1:]
            if ia < k:
                rhs[:-1, ia] -= loc
            else:
                rhs[1:, ia - k] -= loc
        rhs = rhs.reshape(nv, dim)
        fixed = [r - 1 for r in range(1, spec.end_derivatives + 1)]
        fixed += [n * k + r - 1 for r in range(1, spec.end_derivatives + 1)]
        for f in fixed:
            for o in range(u + 1):
                if f - o >= 0:
                    ab[u - o, f] = 0.0
                if f + o < nv:
                    ab[u - o, f + o] = 0.0
            ab[u, f] = 1.0
            rhs[f] = 0.0
        dsc = 1.0 / np.sqrt(ab[u])
        for o in range(u + 1):
            ab[u - o, o:] *= dsc[: nv - o] * dsc[o:]
        chol, info = lapack.dpbtrf(ab, lower=0, overwrite_ab=1)
        if info != 0:
            raise MicroflightError(
                "order: the banded minimum-derivative system is not positive definite "
                f"(LAPACK dpbtrf info={info}); the problem is not determined"
            )
        y, info = lapack.dpbtrs(chol, rhs * dsc[:, None], lower=0, overwrite_b=1)
        if info != 0 or not np.isfinite(y).all():
            raise MicroflightError(
                "waypoints/times: the banded solve produced non-finite values (durations too "
                "disparate for double precision?)"
            )
        z[:, 1:, :] = (y * dsc[:, None]).reshape(n + 1, k, dim)
    coeffs = hermite_coefficients(z, alpha, m)
    coeffs[:, 0, :] += offset
    z[:, 0, :] += offset
    return coeffs, z


def hermite_coefficients(z: np.ndarray, alpha: np.ndarray, order: int) -> np.ndarray:
    """Normalized-time coefficients (N, 2m, D) from scaled knot derivatives z (N+1, m, D).

    ``c_i = Binv [S_i z_i; S_i z_{i+1}]`` with ``S_i = diag(alpha_i^r)``, computed as one
    matrix product of shape (N*D, 2m) x (2m, 2m); the result is returned as a transposed view
    (no copy of the largest array).
    """
    m = order
    binv, _ = hermite_matrices(m)
    n, dim = alpha.size, z.shape[2]
    ap = np.empty((n, m))
    ap[:, 0] = 1.0
    for r in range(1, m):
        ap[:, r] = ap[:, r - 1] * alpha
    zt = z.transpose(0, 2, 1)  # (N+1, D, m) view
    qt = np.empty((n, dim, 2 * m))
    np.multiply(zt[:-1], ap[:, None, :], out=qt[:, :, :m])
    np.multiply(zt[1:], ap[:, None, :], out=qt[:, :, m:])
    ct = qt.reshape(n * dim, 2 * m) @ binv.T
    return ct.reshape(n, dim, 2 * m).transpose(0, 2, 1)


def hermite_cost_gradient(spec: ProblemSpec, z: np.ndarray) -> tuple[float, np.ndarray]:
    """Optimal cost and its exact gradient with respect to the durations ``h_i``.

    By the envelope theorem the derivative of the optimal cost is the partial derivative of the
    cost at the optimal knot derivatives ``z`` (whose fixed entries do not depend on ``h``):
    ``J = T^(1-2m) sum_i sum_ab G_ab alpha_i^p_ab z_a z_b`` with ``alpha_i = h_i / T``.
    """
    m = spec.order
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    alpha = h / ts
    _, g = hermite_matrices(m)
    r = np.concatenate([np.arange(m), np.arange(m)])
    p = 1 - 2 * m + r[:, None] + r[None, :]
    zc = z - np.concatenate([z[:1, :1], np.zeros_like(z[:1, 1:])], axis=1)  # shift-invariant
    zl = np.concatenate([zc[:-1], zc[1:]], axis=1)  # (N, 2m, D)
    zz = np.einsum("nad,nbd->nab", zl, zl)
    ap = alpha[:, None, None] ** p[None]
    cost = ts ** (1 - 2 * m) * float(np.einsum("ab,nab,nab->", g, ap, zz))
    grad = ts ** (-2 * m) * np.einsum("ab,nab,nab->n", g * p, ap / alpha[:, None, None], zz)
    return cost, grad


class SingularProblemError(MicroflightError):
    """The KKT matrix is singular: the problem is not determined."""


def solve_kkt(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Sparse-LU solve of the KKT system. Returns ``(coefficients (N, d+1, D), multipliers)``."""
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
