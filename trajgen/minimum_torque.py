"""Minimum-torque trajectories: the feedforward torque of the robot itself, within its limits.

Chirarattananon et al. (2014), Sec. IV, generate the RoboBee trajectories by "minimizing
feedforward torque inputs while keeping the first four order derivatives of the position at the
starting and ending points zero", the derivatives at intermediate waypoints free.  Here the
feedforward torque is the exact one of differential flatness, ``tau = J domega + omega x J omega``
from :func:`plant.flatness.flat_function`, so the objective depends on snap, jerk and thrust
through the flat map, not on snap alone.  The NLP (see :mod:`trajgen._torque_nlp`) is solved by
IPOPT from the minimum-snap solution of the same constraints.

The paper gives neither the polynomial degree nor the continuity order; we use degree 9 (as the
issue asks) and continuity of derivatives 1..4 at interior waypoints (so snap, hence the
feedforward torque, is continuous and the reference can be flown by a controller that uses snap),
all higher derivatives free.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from microflight import InvalidInput
from plant.signals import GRAVITY
from trajgen._torque_nlp import TorqueTranscription
from trajgen._torque_solve import _binding, dense_signals, solve_transcription
from trajgen._validate import as_int, as_times, as_waypoints
from trajgen.minimum_derivative import unwrap_yaw
from trajgen.polynomial import PiecewisePolynomial

__all__ = ["MinimumTorqueOptions", "MinimumTorqueResult", "minimum_torque",
           "minimum_torque_solve"]

#: Default thrust floor as a fraction of the weight (see :func:`minimum_torque`, ``min_thrust``).
MIN_THRUST_FRACTION = 0.5


@dataclass(frozen=True)
class MinimumTorqueOptions:
    """Options of :func:`minimum_torque` / :func:`minimum_torque_solve` (checked when solved).

    Parameters
    ----------
    yaw : float or (N+1,) array, optional
        Constant yaw (the result gets a constant yaw column, 4-D) or yaw waypoints (optimized
        with the position, 4-D).  Default: yaw 0 and a 3-D result.
    degree : int
        Segment degree (default 9).
    end_derivatives : int
        Derivatives 1..end_derivatives are zero at both ends (default 4, as in the paper).
    limits : bool
        Impose the robot's actuator limits (:meth:`plant.Robot.actuator_limit_signals`: thrust,
        torque and the Bee++'s per-wing forces) at ``constraint_points + 1`` points per segment,
        then check them on a 200-per-segment grid and add the violated points (up to 3 times).
    weights : dict, optional
        ``{"torque": scalar or (3,), "thrust_rate": float}``; default torque 1, thrust rate 0.
    solver_options : dict, optional
        IPOPT options (override the defaults: ``print_level`` 0, ``tol`` 1e-9, ...).
    continuity : int, optional
        Continuous derivatives at interior waypoints, default ``min(4, degree - 1)``.
    quadrature : int
        Gauss-Legendre nodes per segment for the objective (default 16).
    constraint_points : int
        Intervals per segment of the uniform grid of limit constraints (default 16).
    min_thrust : float, optional
        Thrust floor (N), imposed with and without ``limits``; default half the weight.  The
        flat map is singular at zero thrust (free fall: the attitude is undetermined) and the
        exact torque objective rewards thrust dips (the optimum sits on the floor), so without
        a floor the optimizer drives the thrust towards zero, where the attitude turns over in
        intervals shorter than any quadrature resolves.  Physically, both robots need flapping,
        hence thrust, for attitude authority (Bena et al. 2022, Sec. II-B: ISP yaw torque is
        proportional to the wing forces).  The papers give no value; half the weight (at most
        g/2 of sink acceleration) keeps the objective resolved by the quadrature (checked to
        1e-4 against a 2000-point grid).
    """

    yaw: float | np.ndarray | None = None
    degree: int = 9
    end_derivatives: int = 4
    limits: bool = True
    weights: dict | None = None
    solver_options: dict | None = None
    continuity: int | None = None
    quadrature: int = 16
    constraint_points: int = 16
    min_thrust: float | None = None

    @classmethod
    def of(cls, options: MinimumTorqueOptions | None = None, **fields: object
           ) -> MinimumTorqueOptions:
        """``options`` with ``fields`` replaced (unknown names raise, naming them).

        Parameters
        ----------
        options : MinimumTorqueOptions, optional
            Starting point; default all defaults.
        **fields
            Fields of :class:`MinimumTorqueOptions` to set.

        Returns
        -------
        MinimumTorqueOptions
            The combined options.
        """
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise InvalidInput(f"options: must be a MinimumTorqueOptions, got "
                                   f"{type(options).__name__}")
        unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise InvalidInput(f"{unknown[0]}: not an option of minimum_torque (options: "
                                   f"{', '.join(f.name for f in dataclasses.fields(cls))})")
        return dataclasses.replace(base, **fields) if fields else base


@dataclass(frozen=True)
class MinimumTorqueResult:
    """Outcome of :func:`minimum_torque_solve`.

    Attributes
    ----------
    trajectory : PiecewisePolynomial
        The optimum (3-D, or 4-D with yaw).
    objective, initial_objective : float
        ``(1/T) int sum_i w_i (tau_i/tau_max_i)^2 dt`` (+ thrust-rate term) at the optimum and at
        the minimum-snap start (quadrature of the NLP).
    status : str
        IPOPT's return status of the last solve.
    iterations : int
        IPOPT iterations, all solves together.
    solve_time : float
        Wall-clock time of the whole call (s), building included.
    min_margin : float
        Smallest normalized actuator margin on the dense check grid (negative: violated).
    binding_limit : str
        Limit with the smallest margin.
    refinements : int
        Times constraint points were added after the dense check.
    """

    trajectory: PiecewisePolynomial
    objective: float
    initial_objective: float
    status: str
    iterations: int
    solve_time: float
    min_margin: float
    binding_limit: str
    refinements: int


def _weights(weights: object) -> tuple[np.ndarray, float]:
    if weights is None:
        return np.ones(3), 0.0
    if not isinstance(weights, dict) or not set(weights) <= {"torque", "thrust_rate"}:
        raise InvalidInput(
            f"weights: expected a dict with keys 'torque', 'thrust_rate', got {weights!r}"
        )
    w = np.broadcast_to(np.asarray(weights.get("torque", 1.0), dtype=float), (3,)).copy()
    wf = float(weights.get("thrust_rate", 0.0))
    if not (np.all(np.isfinite(w)) and np.all(w >= 0) and np.isfinite(wf) and wf >= 0):
        raise InvalidInput(f"weights: must be finite and >= 0, got {weights!r}")
    if not np.any(w > 0) and wf == 0:
        raise InvalidInput("weights: at least one weight must be positive")
    return w, wf


def build_problem(
    waypoints: object,
    times: object,
    robot: object,
    options: MinimumTorqueOptions,
) -> tuple[TorqueTranscription, bool]:
    """Checked :class:`TorqueTranscription` and whether the result gets a constant yaw column.

    Parameters
    ----------
    waypoints, times, robot
        As for :func:`minimum_torque`.
    options : MinimumTorqueOptions
        The problem's options (``quadrature``, ``constraint_points`` and ``solver_options`` are
        the solver's and unused here).

    Returns
    -------
    tuple
        ``(transcription, constant_yaw_column)``.
    """
    yaw, degree, end_derivatives = options.yaw, options.degree, options.end_derivatives
    continuity, weights, limits = options.continuity, options.weights, options.limits
    min_thrust = options.min_thrust
    w = as_waypoints(waypoints)
    t = as_times(times)
    if t.size != w.shape[0]:
        raise InvalidInput(f"times: has {t.size} entries but waypoints has {w.shape[0]} rows")
    if w.shape[1] not in (3, 4):
        raise InvalidInput(
            f"waypoints: need 3 (x, y, z) or 4 (with yaw) columns, got {w.shape[1]}"
        )
    deg = as_int(degree, "degree", 1, 20)
    e = as_int(end_derivatives, "end_derivatives", 0, deg)
    c = min(4, deg - 1) if continuity is None else as_int(continuity, "continuity", 0, deg - 1)
    yaw_const, const_col = 0.0, False
    if yaw is not None:
        if w.shape[1] == 4:
            raise InvalidInput(
                "yaw: waypoints already have a yaw column; pass one or the other"
            )
        y = np.asarray(yaw, dtype=float)
        if y.ndim == 0 and np.isfinite(y):
            yaw_const, const_col = float(y), True
        elif y.shape == (w.shape[0],) and np.all(np.isfinite(y)):
            w = np.column_stack([w, y])
        else:
            raise InvalidInput(
                f"yaw: expected a finite number or ({w.shape[0]},) array, got {yaw!r}"
            )
    if w.shape[1] == 4:
        w = w.copy()
        w[:, 3] = unwrap_yaw(w[:, 3])
    tw, wf = _weights(weights)
    n = t.size - 1
    need = 2 * n + c * (n - 1) + 2 * e
    if n * (deg + 1) < need:
        raise InvalidInput(
            f"degree: {n} segments of degree {deg} cannot meet the {need} "
            f"constraints of continuity={c}, end_derivatives={e}"
        )
    if not all(hasattr(robot, a) for a in ("mass", "inertia", "max_thrust", "max_torque")):
        raise InvalidInput(
            f"robot: expected a plant Robot (mass, inertia, max_thrust, max_torque), got {robot!r}"
        )
    if not isinstance(limits, bool):
        raise InvalidInput(f"limits: must be True or False, got {limits!r}")
    weight = float(robot.mass) * GRAVITY  # type: ignore[attr-defined]
    fmin = MIN_THRUST_FRACTION * weight if min_thrust is None else min_thrust
    try:
        fmin = float(fmin)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"min_thrust: must be a number (N), got {min_thrust!r}") from None
    if not (np.isfinite(fmin) and 0 <= fmin < float(robot.max_thrust)):  # type: ignore[attr-defined]
        raise InvalidInput(f"min_thrust: must be in [0, robot.max_thrust), got {min_thrust!r}")
    prob = TorqueTranscription(
        w,
        t,
        robot,
        degree=deg,
        continuity=c,
        end_derivatives=e,
        yaw_const=yaw_const,
        torque_weights=tw,
        thrust_rate_weight=wf,
        limits=limits,
        min_thrust=fmin,
    )
    return prob, const_col


def _with_yaw(traj: PiecewisePolynomial, yaw: float) -> PiecewisePolynomial:
    c = np.zeros((traj.num_segments, traj.degree + 1, 1))
    c[:, 0, 0] = yaw
    return PiecewisePolynomial(traj.times, np.concatenate([traj.coefficients, c], axis=2))


def minimum_torque_solve(
    waypoints: np.ndarray,
    times: np.ndarray,
    robot: object,
    options: MinimumTorqueOptions | None = None,
    **fields: object,
) -> MinimumTorqueResult:
    """:func:`minimum_torque` with the solver's figures (objective, status, time, margins).

    Parameters
    ----------
    waypoints, times, robot
        As for :func:`minimum_torque`.
    options : MinimumTorqueOptions, optional
        The options; default all defaults.
    **fields
        Fields of :class:`MinimumTorqueOptions` (``limits=False``, ``degree=11``, ...), applied
        over ``options``.

    Returns
    -------
    MinimumTorqueResult
        The trajectory and the solver's figures.
    """
    tic = time.perf_counter()
    opts = MinimumTorqueOptions.of(options, **fields)
    prob, const_col = build_problem(waypoints, times, robot, opts)
    solver_options = opts.solver_options
    if solver_options is not None and not isinstance(solver_options, dict):
        raise InvalidInput(
            f"solver_options: expected a dict of IPOPT options, got {solver_options!r}"
        )
    q = as_int(opts.quadrature, "quadrature", 2, 200)
    cp = as_int(opts.constraint_points, "constraint_points", 1, 1000)
    z, info = solve_transcription(
        prob, prob.duration, quadrature=q, constraint_points=cp, solver_options=solver_options
    )
    traj = prob.trajectory(z, prob.duration)
    t, g = dense_signals(prob, z, prob.duration, 200)
    bind, marg = _binding(prob, g)
    if const_col:
        traj = _with_yaw(traj, prob.yaw_const)
    return MinimumTorqueResult(
        traj,
        info["objective"],
        info["initial_objective"],
        info["status"],
        info["iterations"],
        time.perf_counter() - tic,
        marg,
        bind,
        info["refinements"],
    )


def minimum_torque(
    waypoints: np.ndarray,
    times: np.ndarray,
    robot: object,
    options: MinimumTorqueOptions | None = None,
    **fields: object,
) -> PiecewisePolynomial:
    """The trajectory through ``waypoints`` that minimizes the robot's feedforward torque.

    Minimizes ``(1/T) int sum_i w_i (tau_i(t) / tau_max_i)^2 dt`` (plus, optionally,
    ``w_f (1/T) int (T df/dt / f_max)^2 dt``) over piecewise polynomials with the constraints of
    :func:`trajgen.minimum_derivative` (waypoints, derivatives 1..``end_derivatives`` zero at the
    ends, derivatives 1..``continuity`` continuous at interior waypoints), where ``tau`` and the
    thrust ``f`` are the exact feedforward of the robot's flat map (Chirarattananon et al. 2014,
    Sec. IV).

    Parameters
    ----------
    waypoints : (N+1, 3) or (N+1, 4) array
        Positions (m), optionally with yaw (rad) as a 4th column.
    times : (N+1,) array
        Strictly increasing waypoint times (s).
    robot : plant Robot
        E.g. ``plant.robobee()`` or ``plant.bee_plus_plus()``.
    options : MinimumTorqueOptions, optional
        Yaw, degree, end and continuity conditions, limits, weights, quadrature, constraint
        grid, thrust floor and IPOPT options (see :class:`MinimumTorqueOptions`).
    **fields
        Any field of :class:`MinimumTorqueOptions` as a keyword (``limits=False``,
        ``yaw=0.3``, ``weights={"thrust_rate": 1e-4}``), applied over ``options``.

    Returns
    -------
    PiecewisePolynomial

    Raises
    ------
    ValueError
        Bad input, naming the argument.
    trajgen.InfeasibleError
        No trajectory within the limits (``.status``, ``.binding_limit``, ``.margin``).

    Notes
    -----
    The exact torque objective rewards vertical motion: a larger thrust tilts the robot less for
    the same lateral acceleration, and timing the thrust changes lets the attitude turn with less
    angular acceleration.  With the torque term alone the optimum therefore swings the altitude
    until the thrust sits on its floor and ceiling (for the RoboBee three-waypoint flight in 1 s:
    -21 % objective, thrust 0.70-1.40 m g, a higher peak torque and several centimetres of
    altitude excursion).  A small thrust-rate weight, ``weights={"thrust_rate": 1e-4}``, removes
    the swings and gives trajectories close to minimum snap, as Chirarattananon et al. report
    ("appear similar"), with lower peak torque (see ``benchmarks/minimum_torque.py``).
    """
    return minimum_torque_solve(waypoints, times, robot, options, **fields).trajectory
