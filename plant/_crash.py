"""Crash detection on the logged samples: controller output, floor, arena walls, attitude.

The flight is one CasADi call; the crash is found afterwards on the logged samples (the first
sample where any condition holds) and the log is cut there.  Conditions, checked in this order at
each sample (at one sample the first listed wins):

- ``"controller output not finite"``: the command or the controller state is NaN or infinite
  (the actuator model clips a NaN command, so the plant alone would show a misleading reason);
- ``"non-finite state"``: any rigid-body state entry is NaN or infinite;
- ``"ground contact"``: the centre of mass is below the arena floor (``low[2]``).  The floor is a
  unilateral constraint of the dynamics (``plant._closed_loop.floor_contact``): a robot may rest
  on it and take off; it goes through -- a crash -- only when it touches down faster than
  :data:`TOUCHDOWN_SPEED`, and the reason gives that speed;
- ``"tipped over on the floor"``: resting on the floor (within :data:`CONTACT_TOLERANCE`) tilted
  more than :data:`TIP_ANGLE`;
- ``"left the arena"``: outside the box in x, y or above its ceiling;
- ``"attitude past 90 deg"``: b3 points below the horizontal (tilt > 90 deg, ``R_33 < 0``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from microflight import InvalidInput
from plant import parameters as P

#: Fastest touchdown (m/s, downward) the floor absorbs; faster is a crash.  Neither paper gives
#: a landing figure: 0.3 m/s (the speed of a free fall from 4.6 mm) is our choice.
TOUCHDOWN_SPEED = 0.3
#: Height above the floor (m) within which the robot counts as resting on it.
CONTACT_TOLERANCE = 1e-6
#: Tilt (rad) past which a robot resting on the floor has tipped over (45 deg: chosen, no paper
#: value; a level robot on its legs tilts a few degrees at most).
TIP_ANGLE = np.pi / 4


@dataclasses.dataclass(frozen=True)
class Arena:
    """Axis-aligned flight box (m): ``low`` and ``high`` corners; the floor is ``low[2]``."""

    low: tuple = P.ARENA_LOW
    high: tuple = P.ARENA_HIGH

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.low, float), np.asarray(self.high, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise InvalidInput(f"arena needs low < high, 3 numbers each; got {self.low}, "
                                   f"{self.high}")

    @classmethod
    def cube(cls, size: float) -> Arena:
        """A cube of edge ``size`` standing on the floor z = 0, centred on the n3 axis."""
        if not size > 0:
            raise InvalidInput(f"arena size must be positive, got {size}")
        return cls((-size / 2, -size / 2, 0.0), (size / 2, size / 2, size))


def detect_crash(t: np.ndarray, x: np.ndarray, arena: Arena, command: np.ndarray | None = None,
                 controller_state: np.ndarray | None = None) -> tuple[int, str | None]:
    """``(K_keep, reason)``: samples to keep and the crash reason with its time (or None).

    ``x`` is (K, 13) rigid-body states, ``command`` (K, 4) and ``controller_state`` (K, n_c) the
    logged controller outputs (optional); the log keeps samples ``[0, K_keep)``: the crash sample
    is included so the log ends where the crash was seen, except a non-finite one (a log never
    holds NaNs).
    """
    K = x.shape[0]
    lo, hi = np.asarray(arena.low, float), np.asarray(arena.high, float)
    ctrl = [np.asarray(a, float).reshape(K, -1) for a in (command, controller_state)
            if a is not None]
    with np.errstate(invalid="ignore"):
        p, v, q = x[:, 0:3], x[:, 3:6], x[:, 6:10]
        r33 = 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        on_floor = p[:, 2] <= lo[2] + CONTACT_TOLERANCE
        bad_ctrl = np.zeros(K, bool)
        for a in ctrl:
            bad_ctrl |= ~np.all(np.isfinite(a), axis=1)
        checks = [
            ("controller output not finite", bad_ctrl),
            ("non-finite state", ~np.all(np.isfinite(x), axis=1)),
            ("ground contact", p[:, 2] < lo[2]),
            ("tipped over on the floor", on_floor & (r33 < np.cos(TIP_ANGLE))),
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
    non_finite = reason in ("non-finite state", "controller output not finite")
    keep = first if non_finite else first + 1
    text = f"{reason} at t = {t[first]:.4f} s"
    if reason == "ground contact":
        text += f" (touched down at {-v[first, 2]:.2f} m/s, above {TOUCHDOWN_SPEED:g} m/s)"
    return keep, text
