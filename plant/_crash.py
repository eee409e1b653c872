"""Crash detection on the logged states: floor, arena walls, attitude past 90 deg, non-finite.

The flight is one CasADi call; the crash is found afterwards on the logged samples (the first
sample where any condition holds) and the log is cut there.  Conditions, checked in this order at
each sample:

- ``"non-finite state"``: any state entry is NaN or infinite;
- ``"ground contact"``: the centre of mass is below the arena floor (``low[2]``);
- ``"left the arena"``: outside the box in x, y or above its ceiling;
- ``"attitude past 90 deg"``: b3 points below the horizontal (tilt > 90 deg, ``R_33 < 0``).

A flight that starts on the floor (z = floor) is not a crash; it must go below it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from microflight import MicroflightError
from plant import parameters as P


@dataclasses.dataclass(frozen=True)
class Arena:
    """Axis-aligned flight box (m): ``low`` and ``high`` corners; the floor is ``low[2]``."""

    low: tuple = P.ARENA_LOW
    high: tuple = P.ARENA_HIGH

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.low, float), np.asarray(self.high, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise MicroflightError(f"arena needs low < high, 3 numbers each; got {self.low}, "
                                   f"{self.high}")

    @classmethod
    def cube(cls, size: float) -> Arena:
        """A cube of edge ``size`` standing on the floor z = 0, centred on the n3 axis."""
        if not size > 0:
            raise MicroflightError(f"arena size must be positive, got {size}")
        return cls((-size / 2, -size / 2, 0.0), (size / 2, size / 2, size))


def detect_crash(t: np.ndarray, x: np.ndarray, arena: Arena) -> tuple[int, str | None]:
    """``(K_keep, reason)``: samples to keep and the crash reason with its time (or None).

    ``x`` is (K, 13) rigid-body states; the log keeps samples ``[0, K_keep)``: the crash sample
    is included so the log ends where the crash was seen, except a non-finite one (a log never
    holds NaNs).
    """
    K = x.shape[0]
    lo, hi = np.asarray(arena.low, float), np.asarray(arena.high, float)
    with np.errstate(invalid="ignore"):
        p, q = x[:, 0:3], x[:, 6:10]
        r33 = 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        checks = [
            ("non-finite state", ~np.all(np.isfinite(x), axis=1)),
            ("ground contact", p[:, 2] < lo[2]),
            ("left the arena", np.any(p[:, 0:2] < lo[0:2], axis=1) | np.any(p > hi, axis=1)),
            ("attitude past 90 deg", r33 < 0),
        ]
    first, reason = K, None
    for name, flags in checks:
        idx = np.flatnonzero(flags)
        if idx.size and idx[0] < first:
            first, reason = int(idx[0]), name
    if reason is None:
        return K, None
    keep = first if reason == "non-finite state" else first + 1
    return keep, f"{reason} at t = {t[first]:.4f} s"
