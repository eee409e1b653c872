"""Polynomial bases on the normalized segment time s in [0, 1].

Every segment of a :class:`~trajgen.polynomial.PiecewisePolynomial` is stored as monomial
coefficients ``c_k`` of ``p(s) = sum_k c_k s^k`` with ``s = (t - t_i) / h_i``; a physical
derivative is ``d^r p / dt^r = h_i^{-r} d^r p / ds^r``.  This module holds the constant matrices
the solvers need: derivative factors, the exact cost Gram matrix, boundary (Hermite) matrices
and the monomial-to-Bernstein map used for bounds that hold everywhere on a segment.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb, factorial

import numpy as np


def derivative_factors(degree: int, r: int) -> np.ndarray:
    """Factors ``k! / (k - r)!`` (zero for ``k < r``) of ``d^r s^k / ds^r``, shape (degree+1,)."""
    k = np.arange(degree + 1)
    out = np.zeros(degree + 1)
    for j in range(r, degree + 1):
        out[j] = factorial(j) / factorial(j - r)
    out[k < r] = 0.0
    return out


@lru_cache(maxsize=64)
def _cost_matrix(degree: int, order: int) -> np.ndarray:
    q = np.zeros((degree + 1, degree + 1))
    f = derivative_factors(degree, order)
    for j in range(order, degree + 1):
        for k in range(order, degree + 1):
            q[j, k] = f[j] * f[k] / (j + k - 2 * order + 1)
    q.setflags(write=False)
    return q


def cost_matrix(degree: int, order: int) -> np.ndarray:
    """Gram matrix ``Q`` with ``int_0^1 (d^order p/ds^order)^2 ds = c^T Q c`` (exact)."""
    return _cost_matrix(int(degree), int(order))


def boundary_rows(degree: int, count: int, s: float) -> np.ndarray:
    """Rows ``r = 0..count-1`` of the map from coefficients to ``d^r p/ds^r`` at ``s`` (0 or 1)."""
    rows = np.zeros((count, degree + 1))
    for r in range(count):
        f = derivative_factors(degree, r)
        if s == 0.0:
            rows[r, r] = f[r] if r <= degree else 0.0
        else:
            rows[r] = f * (float(s) ** np.maximum(np.arange(degree + 1) - r, 0))
    return rows


@lru_cache(maxsize=16)
def _hermite(order: int) -> tuple[np.ndarray, np.ndarray]:
    degree = 2 * order - 1
    b = np.vstack([boundary_rows(degree, order, 0.0), boundary_rows(degree, order, 1.0)])
    binv = np.linalg.inv(b)
    g = binv.T @ cost_matrix(degree, order) @ binv
    g = 0.5 * (g + g.T)
    binv.setflags(write=False)
    g.setflags(write=False)
    return binv, g


def hermite_matrices(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Hermite data of the degree ``2*order - 1`` segment.

    Returns ``(Binv, G)``: ``c = Binv @ [p(0), p'(0), .., p^(m-1)(0), p(1), .., p^(m-1)(1)]``
    (s-derivatives) and ``G = Binv^T Q Binv``, the cost in those end derivatives.
    """
    return _hermite(int(order))


@lru_cache(maxsize=64)
def _bernstein(degree: int) -> np.ndarray:
    m = np.zeros((degree + 1, degree + 1))
    for j in range(degree + 1):
        for k in range(j + 1):
            m[j, k] = comb(j, k) / comb(degree, k)
    m.setflags(write=False)
    return m


def bernstein_matrix(degree: int) -> np.ndarray:
    """Map ``b = M c`` from monomial to Bernstein coefficients on [0, 1].

    A polynomial lies between the smallest and largest of its Bernstein coefficients on [0, 1]
    (convex-hull property), so ``|b_j| <= B`` for all ``j`` proves ``|p(s)| <= B`` on [0, 1].
    """
    return _bernstein(int(degree))


def subinterval_matrix(degree: int, a: float, b: float) -> np.ndarray:
    """Map ``c -> c'`` with ``p'(u) = p(a + (b - a) u)`` (monomial coefficients)."""
    t = np.zeros((degree + 1, degree + 1))
    w = b - a
    for j in range(degree + 1):
        for k in range(j, degree + 1):
            t[j, k] = comb(k, j) * a ** (k - j) * w**j
    return t


def derivative_matrix(degree: int, r: int) -> np.ndarray:
    """Map from coefficients (degree+1) to those of ``d^r p/ds^r`` (degree-r+1)."""
    if r > degree:
        return np.zeros((1, degree + 1))
    d = np.zeros((degree - r + 1, degree + 1))
    f = derivative_factors(degree, r)
    for j in range(degree - r + 1):
        d[j, j + r] = f[j + r]
    return d


def bound_rows(degree: int, r: int, subdivisions: int = 1) -> np.ndarray:
    """Rows whose values bound ``d^r p/ds^r`` on [0, 1]: Bernstein coefficients per subinterval."""
    dr = derivative_matrix(degree, r)
    n = dr.shape[0] - 1
    bern = bernstein_matrix(n)
    blocks = []
    for j in range(subdivisions):
        sub = subinterval_matrix(n, j / subdivisions, (j + 1) / subdivisions)
        blocks.append(bern @ sub @ dr)
    return np.vstack(blocks)
