"""Input checks shared by the trajgen solvers: every failure is a ValueError naming the argument."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microflight import InvalidInput

#: Largest waypoint time accepted (s), about 116 days: far beyond any flight, and small enough
#: that a double still resolves 2 ns at it (a segment's own clock keeps its digits).
MAX_TIME = 1e7


def as_times(times: object, name: str = "times", min_size: int = 2) -> np.ndarray:
    """(N+1,) float array, finite, within +-:data:`MAX_TIME`, strictly increasing, at least
    ``min_size`` entries."""
    try:
        t = np.array(times, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name}: not a numeric array ({exc})") from None
    if t.ndim != 1:
        raise InvalidInput(f"{name}: expected a 1-D array, got shape {t.shape}")
    if t.size < min_size:
        raise InvalidInput(f"{name}: need at least {min_size} entries, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InvalidInput(f"{name}: contains non-finite values")
    if np.any(np.abs(t) > MAX_TIME):
        i = int(np.argmax(np.abs(t) > MAX_TIME))
        raise InvalidInput(f"{name}: {name}[{i}] = {float(t[i]):g} s lies beyond the longest "
                           f"time accepted, {MAX_TIME:g} s")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise InvalidInput(
            f"{name}: must be strictly increasing, but {name}[{i + 1}] = {float(t[i + 1]):g} "
            f"<= {name}[{i}] = {float(t[i]):g}"
        )
    return t


def as_waypoints(waypoints: object, name: str = "waypoints") -> np.ndarray:
    """(N+1, D) float array (a 1-D input is D = 1), finite, at least two rows."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name}: not a numeric array ({exc})") from None
    if w.ndim == 1:
        w = w[:, None]
    if w.ndim != 2:
        raise InvalidInput(f"{name}: expected shape (N+1, D), got shape {w.shape}")
    if w.shape[0] < 2:
        raise InvalidInput(f"{name}: need at least 2 waypoints, got {w.shape[0]}")
    if w.shape[1] < 1:
        raise InvalidInput(f"{name}: needs at least one dimension, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise InvalidInput(f"{name}: contains non-finite values")
    return w


def as_int(value: object, name: str, low: int, high: int | None = None) -> int:
    """An integer in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInput(f"{name}: must be an integer, got {value!r}")
    v = int(value)
    if v < low or (high is not None and v > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InvalidInput(f"{name}: must be {rng}, got {v}")
    return v


def as_finite(value: object, name: str) -> float:
    """A finite float; ``ValueError`` naming ``name`` otherwise."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise InvalidInput(f"{name}: must be finite, got {value!r}")
    return v


def as_positive(value: object, name: str) -> float:
    """A positive finite float."""
    v = as_finite(value, name)
    if v <= 0:
        raise InvalidInput(f"{name}: must be positive, got {value!r}")
    return v


def as_sample_times(t: object) -> np.ndarray:
    """Times to sample a reference at: a flat float array (a scalar is one time), finite."""
    tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    if not np.all(np.isfinite(tt)):
        raise InvalidInput("t: contains non-finite values")
    return tt


def as_vector3(value: object, name: str) -> np.ndarray:
    """A finite (3,) float array (a point or a position); ``ValueError`` naming ``name``."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name}: must be a 3-vector of numbers, got {value!r}") from None
    if v.shape != (3,):
        raise InvalidInput(f"{name}: expected shape (3,), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InvalidInput(f"{name}: contains non-finite values")
    return v


@dataclass(frozen=True)
class ProblemSpec:
    """A checked minimum-derivative problem (see :func:`trajgen.minimum_derivative`)."""

    waypoints: np.ndarray  # (N+1, D)
    times: np.ndarray  # (N+1,)
    order: int
    degree: int
    continuity: int
    end_derivatives: int

    @property
    def num_segments(self) -> int:
        return int(self.times.size - 1)

    @property
    def dim(self) -> int:
        return int(self.waypoints.shape[1])

    @property
    def num_coefficients(self) -> int:
        return self.num_segments * (self.degree + 1)

    @property
    def num_constraints(self) -> int:
        n = self.num_segments
        return 2 * n + self.continuity * (n - 1) + 2 * self.end_derivatives

    @property
    def is_hermite(self) -> bool:
        """Degree 2m-1, continuity >= m-1 and end derivatives <= m-1: the banded fast path."""
        m = self.order
        return (
            self.degree == 2 * m - 1
            and m - 1 <= self.continuity <= 2 * m - 2
            and self.end_derivatives <= m - 1
        )


#: Free coefficients per axis a bounded problem's default degree leaves: one is not enough room
#: (the only free term of a rest-to-rest segment, s^m (1-s)^m, is symmetric and cannot lower
#: both speed or both acceleration peaks), two are.
MIN_BOUND_FREEDOM = 2

#: Highest segment degree accepted (and tried when a bounded problem picks its degree).
MAX_DEGREE = 20


def _complete(w, t, m, d, continuity, end_derivatives, bounded) -> ProblemSpec:
    if continuity is None:
        c = min(m, d - 1) if bounded else min(2 * m - 2, d - 1)
    else:
        c = continuity
    e = m - 1 if end_derivatives is None else end_derivatives
    return ProblemSpec(w, t, m, d, max(c, 0), e)


def problem_spec(
    waypoints: object,
    times: object,
    order: object = 4,
    degree: object = None,
    continuity: object = None,
    end_derivatives: object = None,
    bounded: bool = False,
) -> ProblemSpec:
    """Check and complete the arguments of a minimum-derivative problem.

    Defaults: ``degree = 2*order - 1``, ``continuity = min(2*order - 2, degree - 1)`` and
    ``end_derivatives = order - 1``.  With ``bounded`` (bounds are given) the continuity
    defaults to ``min(order, degree - 1)`` and, when ``degree`` is not given either, the degree
    is the smallest one from ``2*order - 1`` up that leaves at least :data:`MIN_BOUND_FREEDOM`
    (two) coefficients per axis free of the equality constraints: room for the bounds.
    """
    w = as_waypoints(waypoints)
    t = as_times(times)
    if t.size != w.shape[0]:
        raise InvalidInput(
            f"times: has {t.size} entries but waypoints has {w.shape[0]} rows (they must agree)"
        )
    m = as_int(order, "order", 1, 6)
    d = 2 * m - 1 if degree is None else as_int(degree, "degree", 0, 20)
    if continuity is not None:
        continuity = as_int(continuity, "continuity", 0, d if degree is not None else 20)
    if end_derivatives is not None:
        end_derivatives = as_int(end_derivatives, "end_derivatives", 0, 20)
    spec = _complete(w, t, m, d, continuity, end_derivatives, bounded)
    if bounded and degree is None:
        while (
            spec.num_coefficients < spec.num_constraints + MIN_BOUND_FREEDOM
            and spec.degree < MAX_DEGREE
        ):
            spec = _complete(w, t, m, spec.degree + 1, continuity, end_derivatives, bounded)
    d, c, e = spec.degree, spec.continuity, spec.end_derivatives
    if c > d:
        raise InvalidInput(f"continuity: must be in [0, {d}] (the degree), got {c}")
    if e > d:
        raise InvalidInput(f"end_derivatives: must be in [0, {d}] (the degree), got {e}")
    if spec.num_coefficients < spec.num_constraints:
        raise InvalidInput(
            f"degree: {spec.num_segments} segments of degree {d} have {spec.num_coefficients} "
            f"free coefficients per axis but continuity={c} and end_derivatives={e} impose "
            f"{spec.num_constraints} constraints; raise degree or lower continuity/end_derivatives"
        )
    if spec.is_hermite and spec.num_segments + 1 + 2 * e < m:
        raise InvalidInput(
            f"end_derivatives: the problem is not determined (a polynomial of degree < order "
            f"{m} through {spec.num_segments + 1} waypoints costs nothing); "
            f"need N+1 + 2*end_derivatives >= order"
        )
    return spec
