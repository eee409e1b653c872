"""Derivative bounds that hold everywhere and are tight: adaptively refined Bernstein hulls.

A bound ``|d^r p/dt^r| <= B`` on segment ``i`` is ``|d^r p/ds^r| <= B h_i^r`` in the normalized
time ``s``.  It is imposed on the Bernstein coefficients of ``d^r p/ds^r`` on sub-intervals
``[a, b]`` of ``[0, 1]``: a polynomial lies in the convex hull of its Bernstein coefficients,
so the bound then holds on the whole sub-interval, not only at samples.  The hull exceeds the
polynomial by ``O((b - a)^2)``, so a bound imposed this way is conservative.
:func:`split_mask` picks every sub-interval whose hull reaches the bound (to :data:`NEAR`)
while the polynomial itself stays more than :data:`SPLIT_GAP` (relative) below its hull there;
:func:`trajgen.qp._solve_axis` halves them and solves again, until none is left.  The answer
then satisfies the bound everywhere, and an active bound (some hull at the bound) is reached by
the polynomial to within :data:`SPLIT_GAP` (the contract promises 0.1 %).

Every QP formulation describes its unknowns ``x`` through a :class:`SegmentMap`: the
normalized coefficients of segment ``i`` are ``C[i] @ x[cols[i]] + c0[i]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
import scipy.sparse as sp

from trajgen._basis import bernstein_matrix, derivative_matrix

#: A sub-interval whose hull is within this (relative) of the bound counts as reaching it.
NEAR = 5e-4
#: ... and is split when its hull exceeds the polynomial's sampled maximum by more than this.
SPLIT_GAP = 2.5e-4
#: Sample points per sub-interval for the polynomial's maximum (a lower bound of the exact one,
#: so the split test errs on the side of splitting).
SAMPLES = 17
#: Most refinement rounds (each halves the sub-intervals concerned: 2^-20 of a segment).
MAX_ROUNDS = 20


@dataclass(frozen=True)
class SegmentMap:
    """Normalized coefficients of every segment as an affine map of the QP unknowns ``x``."""

    C: np.ndarray  # (N, d+1, nl)
    cols: np.ndarray  # (N, nl) column of x of each local unknown
    c0: np.ndarray  # (N, d+1)
    nvar: int

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """(N, d+1) coefficients for the unknowns ``x``."""
        return np.einsum("ncl,nl->nc", self.C, x[self.cols]) + self.c0


@dataclass(frozen=True)
class Intervals:
    """Sub-intervals ``[a, b]`` of segment ``seg`` on which derivative ``r`` is bounded."""

    seg: np.ndarray
    r: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @classmethod
    def uniform(cls, num_segments: int, orders: list[int], subdivisions: int) -> Intervals:
        j = np.arange(subdivisions)
        seg = np.repeat(np.arange(num_segments), subdivisions)
        seg_all = np.tile(seg, len(orders))
        r = np.repeat(np.array(orders, dtype=int), num_segments * subdivisions)
        a = np.tile(np.tile(j / subdivisions, num_segments), len(orders))
        b = np.tile(np.tile((j + 1) / subdivisions, num_segments), len(orders))
        return cls(seg_all, r, a, b)

    def split(self, mask: np.ndarray) -> Intervals:
        """Halve the sub-intervals where ``mask`` is true."""
        mid = 0.5 * (self.a + self.b)
        keep = ~mask
        return Intervals(
            np.concatenate([self.seg[keep], self.seg[mask], self.seg[mask]]),
            np.concatenate([self.r[keep], self.r[mask], self.r[mask]]),
            np.concatenate([self.a[keep], self.a[mask], mid[mask]]),
            np.concatenate([self.b[keep], mid[mask], self.b[mask]]),
        )


def _subinterval_maps(degree: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(K, n+1, n+1): ``c -> c'`` with ``p'(u) = p(a + (b - a) u)``, for every interval."""
    n = degree
    j = np.arange(n + 1)[:, None]
    k = np.arange(n + 1)[None, :]
    binom = np.array([[comb(kk, jj) for kk in range(n + 1)] for jj in range(n + 1)], float)
    expo_a = np.maximum(k - j, 0)
    upper = (k >= j).astype(float)
    w = b - a
    return (binom * upper)[None] * a[:, None, None] ** expo_a[None] * w[:, None, None] ** j[None]


def interval_rows(degree: int, r: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per interval: Bernstein rows (K, n+1, d+1) and sample rows (K, SAMPLES, d+1) of the
    ``r``-th s-derivative on ``[a, b]`` (``n = degree - r``), acting on segment coefficients."""
    dr = derivative_matrix(degree, r)
    n = dr.shape[0] - 1
    sub = _subinterval_maps(n, a, b) @ dr  # (K, n+1, d+1)
    bern = np.einsum("pq,kqc->kpc", bernstein_matrix(n), sub)
    u = np.linspace(0.0, 1.0, SAMPLES)
    vander = u[:, None] ** np.arange(n + 1)[None, :]
    samp = np.einsum("sq,kqc->ksc", vander, sub)
    return bern, samp


@dataclass(frozen=True)
class AxisBounds:
    """What the bounds of one axis need: limits in the scaled s-units of every segment."""

    limit: dict[int, np.ndarray]  # r -> (N,) bound on |d^r p/ds^r| (scaled units)
    shift: dict[int, float]  # r -> constant added to the scaled value (position offset)


def axis_bounds(
    bounds: dict[int, float], alpha: np.ndarray, ts: float, offset: float, length: float
) -> AxisBounds:
    """Scaled limits: ``B ts^r alpha_i^r / length``; a position bound sees the centring."""
    limit = {r: b * ts**r * alpha**r / length for r, b in bounds.items()}
    shift = {r: (offset / length if r == 0 else 0.0) for r in bounds}
    return AxisBounds(limit, shift)


def _by_order(degree: int, ab: AxisBounds, iv: Intervals):
    """``(r, idx, seg, bern, samp)`` per bounded derivative order ``r`` that has intervals:
    their indices in ``iv``, their segments and :func:`interval_rows` (the shared loop of
    :func:`build_rows` and :func:`split_mask`)."""
    for r in sorted(ab.limit):
        idx = np.flatnonzero(iv.r == r)
        if idx.size:
            bern, samp = interval_rows(degree, r, iv.a[idx], iv.b[idx])
            yield r, idx, iv.seg[idx], bern, samp


def build_rows(
    smap: SegmentMap, degree: int, ab: AxisBounds, iv: Intervals
) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray]:
    """Rows ``-hl <= G x <= hu`` of the Bernstein bounds on ``iv`` and the interval of each row."""
    mats, hus, hls, owners = [], [], [], []
    for r, idx, seg, bern, _ in _by_order(degree, ab, iv):
        vals = np.einsum("kpc,kcl->kpl", bern, smap.C[seg])  # (K, nr, nl)
        const = np.einsum("kpc,kc->kp", bern, smap.c0[seg]) + ab.shift[r]
        k, nr = vals.shape[:2]
        rows = np.arange(k * nr).reshape(k, nr, 1)
        cols = smap.cols[seg][:, None, :]
        mats.append(
            sp.csr_matrix(
                (
                    vals.ravel(),
                    (np.broadcast_to(rows, vals.shape).ravel(),
                     np.broadcast_to(cols, vals.shape).ravel()),
                ),
                shape=(k * nr, smap.nvar),
            )
        )
        lim = np.repeat(ab.limit[r][seg], nr)
        hus.append(lim - const.ravel())
        hls.append(lim + const.ravel())
        owners.append(np.repeat(idx, nr))
    return sp.vstack(mats, format="csr"), np.concatenate(hus), np.concatenate(hls), np.concatenate(
        owners
    )


def split_mask(smap: SegmentMap, degree: int, ab: AxisBounds, iv: Intervals, x: np.ndarray):
    """Intervals to halve: hull within :data:`NEAR` of the bound and more than
    :data:`SPLIT_GAP` above the polynomial's sampled maximum there (both relative to the
    bound)."""
    c = smap.coefficients(x)
    mask = np.zeros(iv.seg.size, dtype=bool)
    for r, idx, seg, bern, samp in _by_order(degree, ab, iv):
        cs = c[seg]
        lim = ab.limit[r][seg]
        hull = np.abs(np.einsum("kpc,kc->kp", bern, cs) + ab.shift[r]).max(axis=1) / lim
        peak = np.abs(np.einsum("ksc,kc->ks", samp, cs) + ab.shift[r]).max(axis=1) / lim
        mask[idx] = (hull >= 1.0 - NEAR) & (hull - peak > SPLIT_GAP) & (iv.b[idx] - iv.a[idx]
                                                                        > 2.0**-MAX_ROUNDS)
    return mask
