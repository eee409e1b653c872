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
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from trajgen._basis import hermite_matrices
from trajgen._validate import ProblemSpec
from trajgen.constraints import constraints_from_spec, cost_hessian


def _hermite_band(alpha: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Upper banded storage (2m, (N+1)m) of the knot-derivative Hessian and the exponents."""
    m = order
    _, g = hermite_matrices(m)
    r = np.concatenate([np.arange(m), np.arange(m)])
    p = 1 - 2 * m + r[:, None] + r[None, :]  # exponent of alpha in each entry
    n = alpha.size
    u = 2 * m - 1
    ab = np.zeros((u + 1, (n + 1) * m))
    for a in range(2 * m):
        for b in range(a, 2 * m):
            ab[u + a - b, b : b + m * n : m] += g[a, b] * alpha ** p[a, b]
    return ab, p


def _band_matvec(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``y = A x`` for a symmetric matrix in upper banded storage (x is (n, D))."""
    u = ab.shape[0] - 1
    y = ab[u][:, None] * x
    for o in range(1, u + 1):
        diag = ab[u - o, o:][:, None]
        y[:-o] += diag * x[o:]
        y[o:] += diag * x[:-o]
    return y


def _hermite_fixed(spec: ProblemSpec) -> np.ndarray:
    n, m = spec.num_segments, spec.order
    fixed = np.zeros((n + 1, m), dtype=bool)
    fixed[:, 0] = True
    fixed[0, 1 : spec.end_derivatives + 1] = True
    fixed[n, 1 : spec.end_derivatives + 1] = True
    return fixed.ravel()


def solve_hermite(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Banded solve of a Hermite-type problem.

    Returns ``(coefficients (N, 2m, D), z ((N+1), m, D))`` where ``z[k, r] = T^r d^r p/dt^r``
    at knot ``k`` with ``T`` the mean duration.
    """
    n, m, dim = spec.num_segments, spec.order, spec.dim
    h = np.diff(spec.times)
    ts = float(np.mean(h))
    alpha = h / ts
    offset = spec.waypoints.mean(axis=0)
    ab, _ = _hermite_band(alpha, m)
    fixed = _hermite_fixed(spec)
    z0 = np.zeros(((n + 1) * m, dim))
    z0[0::m] = spec.waypoints - offset
    rhs = -_band_matvec(ab, z0)
    u = ab.shape[0] - 1
    for o in range(0, u + 1):
        cols = np.arange(o, ab.shape[1])
        mask = fixed[cols] | fixed[cols - o]
        ab[u - o, o:][mask] = 0.0
    ab[u][fixed] = 1.0
    rhs[fixed] = z0[fixed]
    # symmetric Jacobi scaling
    dsc = 1.0 / np.sqrt(ab[u])
    for o in range(0, u + 1):
        ab[u - o, o:] *= dsc[: ab.shape[1] - o] * dsc[o:]
    y = sla.solveh_banded(ab, rhs * dsc[:, None], lower=False, check_finite=False)
    z = (y * dsc[:, None]).reshape(n + 1, m, dim)
    binv, _ = hermite_matrices(m)
    scale = alpha[:, None] ** np.arange(m)[None, :]  # (N, m)
    q = np.concatenate([z[:-1] * scale[:, :, None], z[1:] * scale[:, :, None]], axis=1)
    coeffs = np.einsum("ab,nbd->nad", binv, q)
    coeffs[:, 0, :] += offset
    z[:, 0, :] += offset
    return coeffs, z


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


class SingularProblemError(ValueError):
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
