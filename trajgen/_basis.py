"""Polynomial bases on the normalized segment time s in [0, 1].

Every segment of a :class:`~trajgen.polynomial.PiecewisePolynomial` is stored as monomial
coefficients ``c_k`` of ``p(s) = sum_k c_k s^k`` with ``s = (t - t_i) / h_i``; a physical
derivative is ``d^r p / dt^r = h_i^{-r} d^r p / ds^r``.  This module holds the constant matrices
the solvers need: derivative factors, the exact cost Gram matrix, boundary (Hermite) matrices
and the monomial-to-Bernstein map used for bounds that hold everywhere on a segment.
"""

from __future__ import annotations

from fractions import Fraction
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


def _exact_inverse(a: list[list[Fraction]]) -> list[list[Fraction]]:
    """Gauss-Jordan inverse in exact rational arithmetic (small matrices only)."""
    n = len(a)
    m = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        piv = next(r for r in range(col, n) if m[r][col] != 0)
        m[col], m[piv] = m[piv], m[col]
        pv = m[col][col]
        m[col] = [v / pv for v in m[col]]
        for r in range(n):
            if r != col and m[r][col] != 0:
                f = m[r][col]
                m[r] = [v - f * w for v, w in zip(m[r], m[col], strict=True)]
    return [row[n:] for row in m]


@lru_cache(maxsize=16)
def _hermite(order: int) -> tuple[np.ndarray, np.ndarray]:
    degree = 2 * order - 1
    nc = degree + 1
    # boundary matrix: s-derivatives 0..m-1 at s = 0, then at s = 1 (integers)
    b = [[Fraction(0)] * nc for _ in range(2 * order)]
    for r in range(order):
        b[r][r] = Fraction(factorial(r))
        for k in range(r, nc):
            b[order + r][k] = Fraction(factorial(k), factorial(k - r))
    binv = _exact_inverse(b)
    f = [
        Fraction(factorial(k), factorial(k - order)) if k >= order else Fraction(0)
        for k in range(nc)
    ]
    q = [
        [
            f[j] * f[k] / (j + k - 2 * order + 1) if j >= order and k >= order else Fraction(0)
            for k in range(nc)
        ]
        for j in range(nc)
    ]
    qb = [[sum(q[i][k] * binv[k][j] for k in range(nc)) for j in range(nc)] for i in range(nc)]
    g = [[sum(binv[k][i] * qb[k][j] for k in range(nc)) for j in range(nc)] for i in range(nc)]
    binv_f = np.array([[float(v) for v in row] for row in binv])
    g_f = np.array([[float(v) for v in row] for row in g])
    binv_f.setflags(write=False)
    g_f.setflags(write=False)
    return binv_f, g_f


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
