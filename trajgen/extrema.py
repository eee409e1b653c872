"""Exact extrema of trajectory derivatives, by root finding on each segment."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P

from trajgen._basis import derivative_matrix
from trajgen.polynomial import PiecewisePolynomial


def _critical_points(c: np.ndarray) -> np.ndarray:
    """Points of [0, 1] where the polynomial ``c`` (ascending) can reach its extremes."""
    dc = P.polyder(c)
    pts = [0.0, 1.0]
    if dc.size and np.any(dc != 0):
        dc = np.trim_zeros(dc, "b")
        if dc.size > 1:
            roots = np.roots(dc[::-1])
            real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
            pts.extend(real[(real > 0) & (real < 1)].tolist())
    return np.array(pts)


def max_abs_derivative(traj: PiecewisePolynomial, derivative: int) -> np.ndarray:
    """Exact ``max_t |d^r p_j/dt^r|`` for every axis ``j`` (D,), over ``[times[0], times[-1]]``.

    Parameters
    ----------
    traj : PiecewisePolynomial
        The trajectory.
    derivative : int
        Derivative order r (0: position).
    """
    d = traj.degree
    if derivative > d:
        return np.zeros(traj.dim)
    dm = derivative_matrix(d, derivative)
    h = traj.durations
    out = np.zeros(traj.dim)
    cs = np.einsum("jk,nkd->njd", dm, traj.coefficients)  # (N, d-r+1, D)
    for i in range(traj.num_segments):
        for j in range(traj.dim):
            c = cs[i, :, j]
            s = _critical_points(c)
            out[j] = max(out[j], float(np.max(np.abs(P.polyval(s, c)))) / h[i] ** derivative)
    return out


def max_norm_derivative(
    traj: PiecewisePolynomial, derivative: int, axes: tuple[int, ...] | None = None
) -> float:
    """Exact ``max_t ||d^r p/dt^r||`` over ``axes`` (default x, y, z: the first min(D, 3)).

    Parameters
    ----------
    traj : PiecewisePolynomial
        The trajectory.
    derivative : int
        Derivative order r.
    axes : tuple of int, optional
        Axes of the norm; default the first min(D, 3).
    """
    axes = tuple(range(min(traj.dim, 3))) if axes is None else tuple(axes)
    d = traj.degree
    if derivative > d:
        return 0.0
    dm = derivative_matrix(d, derivative)
    cs = np.einsum("jk,nkd->njd", dm, traj.coefficients[:, :, list(axes)])
    h = traj.durations
    best = 0.0
    for i in range(traj.num_segments):
        sq = np.zeros(1)
        for j in range(len(axes)):
            sq = P.polyadd(sq, P.polymul(cs[i, :, j], cs[i, :, j]))
        s = _critical_points(sq)
        best = max(best, float(np.sqrt(max(np.max(P.polyval(s, sq)), 0.0))) / h[i] ** derivative)
    return best
