"""Minimum-derivative trajectories through waypoints (minimum snap, jerk, acceleration, ...)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from microflight import InvalidInput
from trajgen._validate import as_int, problem_spec
from trajgen.closed_form import HERMITE_MAX_ORDER, solve_hermite, solve_kkt
from trajgen.errors import InfeasibleError
from trajgen.polynomial import PiecewisePolynomial

#: Index of yaw in 4-D waypoints (x, y, z, yaw).
YAW_AXIS = 3


def unwrap_yaw(yaw: np.ndarray) -> np.ndarray:
    """Yaw angles with every step between consecutive entries mapped into [-pi, pi].

    The unwrapped sequence turns the short way round from one waypoint to the next.

    Parameters
    ----------
    yaw : (N+1,) array
        Yaw waypoints (rad).
    """
    y = np.asarray(yaw, dtype=float)
    return np.unwrap(y)


def _check_bounds(bounds: Mapping, dim: int, degree: int) -> dict[int, np.ndarray]:
    if not isinstance(bounds, Mapping):
        raise InvalidInput(f"bounds: expected a dict {{derivative: max_abs}}, got {bounds!r}")
    out: dict[int, np.ndarray] = {}
    for key, value in bounds.items():
        r = as_int(key, "bounds (derivative key)", 0, degree)
        try:
            v = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(
                f"bounds[{key}]: must be a number or (D,) array, got {value!r}"
            ) from None
        v = np.broadcast_to(v, (dim,)).copy() if v.ndim == 0 else v
        if v.shape != (dim,):
            raise InvalidInput(
                f"bounds[{key}]: expected a scalar or shape ({dim},), got {v.shape}"
            )
        if not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise InvalidInput(f"bounds[{key}]: must be positive and finite, got {value!r}")
        out[r] = v
    return out


def minimum_derivative(
    waypoints: np.ndarray,
    times: np.ndarray,
    *,
    order: int = 4,
    degree: int | None = None,
    continuity: int | None = None,
    end_derivatives: int | None = None,
    bounds: Mapping[int, float | np.ndarray] | None = None,
    solver: str = "auto",
    unwrap: bool = True,
    bound_subdivisions: int = 4,
) -> PiecewisePolynomial:
    """The piecewise polynomial through ``waypoints`` at ``times`` minimizing the squared
    integral of its ``order``-th derivative, summed over the axes.

    Parameters
    ----------
    waypoints : (N+1, D) or (N+1,) array
        Waypoints; with D = 4 the last column is yaw (rad), unwrapped so that it never turns
        the long way round (``unwrap=False`` keeps it as given).
    times : (N+1,) array
        Strictly increasing waypoint times (s).
    order : int
        1..6; 2 acceleration, 3 jerk, 4 snap.
    degree : int, optional
        Segment degree, default ``2*order - 1``.  With ``bounds``, the default is the smallest
        degree from ``2*order - 1`` up that leaves at least two coefficients per axis free of
        the equality constraints (room for the bounds): ``2*order - 1`` for minimum snap
        through three or more waypoints and minimum jerk through four or more, ``2*order``
        for minimum jerk through three and minimum acceleration through three or more,
        ``2*order + 1`` for a single segment.
    continuity : int, optional
        Derivatives 1..continuity continuous at interior waypoints; default
        ``min(2*order - 2, degree - 1)`` without bounds and ``min(order, degree - 1)`` with
        them (snap continuous for minimum snap: the unbounded optimum is ``C^(2*order-2)``
        anyway, and the lower continuity leaves the bounds room).
    end_derivatives : int, optional
        Derivatives 1..end_derivatives zero at the first and last waypoint; default ``order-1``.
    bounds : dict, optional
        ``{derivative: max_abs}`` (scalar or per axis) enforced on the whole of every segment
        (adaptively refined Bernstein convex hulls, see :mod:`trajgen._bounds`): never
        exceeded, and an active bound is reached to within 0.1 %; needs a QP solver.  When
        the equality constraints leave no freedom (explicit ``degree``/``continuity``), their
        unique answer is returned if it satisfies the bounds.
    solver : str
        ``"auto"`` (closed form without bounds, OSQP with), ``"closed_form"``, or a name from
        ``qpsolvers.available_solvers``.
    bound_subdivisions : int
        Sub-intervals per segment the adaptive bound refinement starts from.
    unwrap : bool
        Unwrap a yaw column (4-D waypoints) so it turns the short way; ``False`` keeps it as given.

    Returns
    -------
    PiecewisePolynomial

    Raises
    ------
    ValueError
        Bad input (named argument) or a problem that is not determined.
    trajgen.InfeasibleError
        The QP solver found no solution, or a problem without freedom breaks a bound (the
        message names the derivative and the axis).
    """
    spec = problem_spec(
        waypoints, times, order, degree, continuity, end_derivatives, bounded=bounds is not None
    )
    if unwrap and spec.dim == 4:
        w = spec.waypoints.copy()
        w[:, YAW_AXIS] = unwrap_yaw(w[:, YAW_AXIS])
        spec = type(spec)(
            w, spec.times, spec.order, spec.degree, spec.continuity, spec.end_derivatives
        )
    checked = _check_bounds(bounds, spec.dim, spec.degree) if bounds is not None else None
    if not isinstance(solver, str):
        raise InvalidInput(f"solver: must be a string, got {solver!r}")
    if solver == "auto":
        solver = "osqp" if checked else "closed_form"
    if solver == "closed_form":
        if checked:
            raise InvalidInput(
                "solver: 'closed_form' takes no bounds; use a QP solver ('osqp')"
            )
        return _direct(spec)
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        raise InvalidInput(
            f"solver: {solver!r} is neither 'auto', 'closed_form' nor an installed QP solver "
            f"({', '.join(qpsolvers.available_solvers) or 'none installed'})"
        )
    subdiv = as_int(bound_subdivisions, "bound_subdivisions", 1, 64)
    if spec.num_coefficients == spec.num_constraints:
        # no freedom left: the equality constraints have one answer (a QP would get zero
        # unknowns); the bounds can only be checked on it
        traj = _direct(spec)
        _check_unique_answer(traj, checked or {}, spec)
        return traj
    from trajgen.qp import solve_qp

    return PiecewisePolynomial(spec.times, solve_qp(spec, checked, solver, subdiv))


def _direct(spec) -> PiecewisePolynomial:
    """The equality-constrained optimum by a direct (banded or sparse) solve."""
    if spec.is_hermite and spec.order <= HERMITE_MAX_ORDER:
        coeffs, _ = solve_hermite(spec)
    else:
        coeffs, _ = solve_kkt(spec)
    return PiecewisePolynomial._from_solver(spec.times, coeffs)


#: Relative slack allowed when a bound is checked on a trajectory the solver did not shape.
CHECK_TOLERANCE = 1e-9


def _check_unique_answer(traj: PiecewisePolynomial, bounds: dict, spec) -> None:
    """InfeasibleError naming the derivative and axis where the unique answer breaks a bound."""
    from trajgen.extrema import max_abs_derivative

    for r in sorted(bounds):
        peak = max_abs_derivative(traj, r)
        over = peak > bounds[r] * (1.0 + CHECK_TOLERANCE)
        if over.any():
            j = int(np.argmax(peak / bounds[r]))
            raise InfeasibleError(
                f"bounds[{r}]: the equality constraints leave no freedom (degree {spec.degree}, "
                f"continuity {spec.continuity}, end_derivatives {spec.end_derivatives}, "
                f"{spec.num_segments} segment(s)) and their unique answer reaches "
                f"|{_DERIVATIVE_NAMES.get(r, f'derivative {r}')}| = {peak[j]:.6g} on axis {j}, "
                f"above the bound {bounds[r][j]:.6g}; raise degree, lower continuity or "
                "end_derivatives, or allow more time"
            )


_DERIVATIVE_NAMES = {0: "position", 1: "velocity", 2: "acceleration", 3: "jerk", 4: "snap"}


def _fixed_order(name: str, order: int, kw: dict) -> None:
    if "order" in kw:
        raise InvalidInput(f"order: {name} fixes order={order}; call minimum_derivative(..., "
                               f"order={kw['order']!r}) for another order")


def min_snap(waypoints: np.ndarray, times: np.ndarray, **kw) -> PiecewisePolynomial:
    """:func:`minimum_derivative` with ``order=4`` (minimum snap).

    Parameters
    ----------
    waypoints, times
        As for :func:`minimum_derivative`.
    **kw
        Any other keyword of :func:`minimum_derivative` except ``order``.

    Returns
    -------
    PiecewisePolynomial
    """
    _fixed_order("min_snap", 4, kw)
    return minimum_derivative(waypoints, times, order=4, **kw)


def min_jerk(waypoints: np.ndarray, times: np.ndarray, **kw) -> PiecewisePolynomial:
    """:func:`minimum_derivative` with ``order=3`` (minimum jerk).

    Parameters
    ----------
    waypoints, times
        As for :func:`minimum_derivative`.
    **kw
        Any other keyword of :func:`minimum_derivative` except ``order``.

    Returns
    -------
    PiecewisePolynomial
    """
    _fixed_order("min_jerk", 3, kw)
    return minimum_derivative(waypoints, times, order=3, **kw)
