"""Time allocation: how long each segment should take.

* :func:`allocate_times` -- an initial guess from a velocity/acceleration (trapezoidal) profile
  per segment, then minimization of ``cost + time_weight * total time`` (Richter et al. 2016),
  or of the cost at a fixed total time (Mellinger & Kumar 2011), with the exact gradient of
  the optimal cost with respect to the durations (:func:`cost_gradient`).
* :func:`scale_to_limits` -- uniform retiming until speed/acceleration limits hold exactly.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from microflight import InvalidInput
from trajgen._validate import MAX_TIME, as_positive, as_waypoints, problem_spec
from trajgen.closed_form import hermite_cost_gradient, solve_hermite
from trajgen.extrema import max_norm_derivative
from trajgen.polynomial import PiecewisePolynomial


def cost_gradient(
    waypoints: np.ndarray, times: np.ndarray, *, order: int = 4
) -> tuple[float, np.ndarray]:
    """Optimal minimum-``order`` cost through ``waypoints`` at ``times`` and its exact gradient
    (N,) with respect to the segment durations (envelope theorem on the banded problem).

    Parameters
    ----------
    waypoints : (N+1, D) or (N+1,) array
        Waypoints, one row per knot (a 1-D array is D = 1).
    times : (N+1,) array
        Strictly increasing waypoint times (s).
    order : int
        Derivative of the cost, 1..6 (4: snap); the problem is the default one of
        :func:`trajgen.minimum_derivative` (degree ``2*order - 1``, rest-to-rest ends).

    Returns
    -------
    cost : float
        The optimal cost, ``int (d^order p/dt^order)^2 dt`` summed over segments and axes
        (length unit squared per s^(2*order - 1)).
    gradient : (N,) array
        Its derivative with respect to each segment duration ``h_i = times[i+1] - times[i]``
        (cost unit per s).
    """
    spec = problem_spec(waypoints, times, order)
    _, z = solve_hermite(spec)
    return hermite_cost_gradient(spec, z)


#: A repeated waypoint (zero-length segment) means "hover there": its segment lasts at least this
#: fraction of the mean heuristic duration of the moving segments (1 s if nothing moves).
MIN_DWELL_FRACTION = 0.1


def _dwell_floor(waypoints: np.ndarray, h0: np.ndarray) -> np.ndarray:
    """(N,) lower bound of each duration: :data:`MIN_DWELL_FRACTION` of the mean moving
    duration on zero-length segments, 0 elsewhere."""
    w = waypoints[:, : min(waypoints.shape[1], 3)]
    still = np.linalg.norm(np.diff(w, axis=0), axis=1) == 0
    moving = h0[~still]
    dwell = MIN_DWELL_FRACTION * float(moving.mean()) if moving.size else 1.0
    return np.where(still, dwell, 0.0)


def heuristic_durations(
    waypoints: np.ndarray, v_max: float, a_max: float | None = None
) -> np.ndarray:
    """Durations (N,) of rest-to-rest trapezoidal (or triangular) profiles over each segment.

    Distances use x, y, z (the first min(D, 3) columns).  A zero-length segment (a repeated
    waypoint: hover in place) gets 10 % of the mean non-zero duration (1 s if all are zero).

    Parameters
    ----------
    waypoints : (N+1, D) or (N+1,) array
        Waypoints, one row per knot (a 1-D array is D = 1).
    v_max : float
        Cruise speed (length unit / s), positive.
    a_max : float, optional
        Acceleration and deceleration (length unit / s^2), positive; without it each segment
        is flown at constant speed ``v_max`` (duration ``distance / v_max``).

    Returns
    -------
    (N,) array
        Segment durations (s), all positive.
    """
    w = as_waypoints(waypoints)
    v = as_positive(v_max, "v_max")
    dist = np.linalg.norm(np.diff(w[:, : min(w.shape[1], 3)], axis=0), axis=1)
    if a_max is None:
        h = dist / v
    else:
        a = as_positive(a_max, "a_max")
        long = dist >= v * v / a
        h = np.where(long, dist / v + v / a, 2.0 * np.sqrt(dist / a))
    pos = h[h > 0]
    floor = 0.1 * float(pos.mean()) if pos.size else 1.0
    return np.maximum(h, floor)


def allocate_times(
    waypoints: np.ndarray,
    *,
    v_max: float = 1.0,
    a_max: float | None = None,
    order: int = 4,
    time_weight: float | None = None,
    total_time: float | None = None,
    start_time: float = 0.0,
    optimize: bool = True,
) -> np.ndarray:
    """Waypoint times (N+1,) for :func:`trajgen.minimum_derivative`.

    Parameters
    ----------
    waypoints : (N+1, D) array
    v_max, a_max : float
        Speed and acceleration of the heuristic initial guess (:func:`heuristic_durations`).
    order : int
        Derivative of the cost (4: snap).
    time_weight : float, optional
        Minimize ``cost + time_weight * total_time`` over all durations (free total time).
    total_time : float, optional
        Keep this total time and minimize the cost over its split (Mellinger-style).  With
        neither, the total time of the heuristic guess is kept.
    start_time : float
        Time of the first waypoint.
    optimize : bool
        False returns the heuristic guess.

    A repeated waypoint (a zero-length segment in x, y, z) is a hover there: its segment lasts
    at least :data:`MIN_DWELL_FRACTION` (10 %) of the mean heuristic duration of the moving
    segments (1 s if nothing moves), also after the optimization, which would otherwise
    shrink it towards zero length (and the acceleration around it without bound).
    """
    w = as_waypoints(waypoints)
    if time_weight is not None and total_time is not None:
        raise InvalidInput(
            "time_weight: give either time_weight (free total time) or total_time"
        )
    if not np.isfinite(start_time):
        raise InvalidInput(f"start_time: must be finite, got {start_time!r}")
    h0 = heuristic_durations(w, v_max, a_max)
    if total_time is not None:
        h0 = h0 * as_positive(total_time, "total_time") / h0.sum()
    _check_end(start_time + float(h0.sum()), "total_time" if total_time is not None else
               "v_max" if a_max is None else "v_max, a_max")
    if time_weight is not None:
        tw = float(time_weight)
        if not np.isfinite(tw) or tw <= 0:
            raise InvalidInput(f"time_weight: must be positive and finite, got {time_weight!r}")
    problem_spec(w, np.concatenate([[0.0], np.cumsum(h0)]), order)  # checks order & size
    floor = _dwell_floor(w, h0)
    h0 = np.maximum(h0, floor)
    t_total = float(h0.sum())
    spare = t_total - float(floor.sum())  # the time the optimizer may redistribute
    if not optimize or h0.size == 1 and time_weight is None or spare <= 0:
        return start_time + np.concatenate([[0.0], np.cumsum(h0)])
    ref = cost_gradient(w, np.concatenate([[0.0], np.cumsum(h0)]), order=order)[0]
    ref = ref if ref > 0 else 1.0

    # durations h = floor + (a free part): exp(u), or the spare time split by softmax(u)
    def durations(u: np.ndarray) -> np.ndarray:
        if time_weight is not None:
            return floor + np.exp(u)
        e = np.exp(u - u.max())
        return floor + spare * e / e.sum()

    def objective(u: np.ndarray) -> tuple[float, np.ndarray]:
        h = durations(u)
        part = h - floor
        j, g = cost_gradient(w, np.concatenate([[0.0], np.cumsum(h)]), order=order)
        if time_weight is not None:
            return (j + tw * h.sum()) / ref, (g + tw) * part / ref
        return j / ref, part * (g - np.dot(g, part) / spare) / ref

    extra = h0 - floor
    u0 = np.log(np.maximum(extra, 1e-3 * max(float(extra.max()), 1e-12)))
    res = minimize(
        objective,
        u0,
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": 1000, "ftol": 1e-15, "gtol": 1e-10},
    )
    times = start_time + np.concatenate([[0.0], np.cumsum(durations(res.x))])
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        # an optimizer gone astray (durations underflowing to 0 beside a few that took the
        # whole spare time) is the allocation's failure, not the user's: keep the guess
        times = start_time + np.concatenate([[0.0], np.cumsum(h0)])
    return times


def scale_to_limits(
    traj: PiecewisePolynomial,
    v_max: float | None = None,
    a_max: float | None = None,
    *,
    j_max: float | None = None,
    shrink: bool = False,
) -> PiecewisePolynomial:
    """Uniformly retime ``traj`` so that speed, acceleration (and jerk) norms over x, y, z stay
    within the limits; the peaks are found exactly by root finding and the r-th derivative
    scales as ``factor**-r``, so the tightest limit is met with equality.

    ``shrink=True`` also speeds up a trajectory that is slower than needed.

    Parameters
    ----------
    traj : PiecewisePolynomial
        The trajectory to retime (:class:`trajgen.PiecewisePolynomial`).
    v_max : float, optional
        Speed limit (length unit / s), positive.
    a_max : float, optional
        Acceleration limit (length unit / s^2), positive.
    j_max : float, optional
        Jerk limit (length unit / s^3), positive.  At least one of the three limits is needed.
    shrink : bool
        Also shorten a trajectory that is within the limits, until the tightest one is met
        with equality; False (default) only ever slows it down.

    Returns
    -------
    PiecewisePolynomial
        The retimed trajectory, same start time and coefficients, durations times the factor
        (``traj`` itself when every derivative is zero).
    """
    if not isinstance(traj, PiecewisePolynomial):
        raise InvalidInput(f"traj: expected a PiecewisePolynomial, got {type(traj).__name__}")
    limits = {1: v_max, 2: a_max, 3: j_max}
    limits = {
        r: as_positive(v, name)
        for (r, v), name in zip(limits.items(), ("v_max", "a_max", "j_max"), strict=True)
        if v is not None
    }
    if not limits:
        raise InvalidInput("v_max: give at least one of v_max, a_max, j_max")
    factor = 0.0
    for r, lim in limits.items():
        peak = max_norm_derivative(traj, r)
        factor = max(factor, (peak / lim) ** (1.0 / r))
    if factor == 0.0:
        return traj
    if not shrink:
        factor = max(factor, 1.0)
    _check_end(float(traj.times[0]) + factor * traj.duration, ", ".join(
        name for name, v in zip(("v_max", "a_max", "j_max"), (v_max, a_max, j_max), strict=True)
        if v is not None))
    return traj.scaled(factor)


def _check_end(end: float, names: str) -> None:
    """Refuse limits that put the last waypoint beyond :data:`trajgen._validate.MAX_TIME`."""
    if not end <= MAX_TIME:
        raise InvalidInput(f"{names}: the path would last until t = {end:.3g} s, beyond the "
                           f"longest time accepted ({MAX_TIME:g} s); raise the limits")
