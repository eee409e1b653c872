"""The shortest flight time through waypoints that a robot's actuators allow.

For a fixed split of the total time ``T`` over the segments, let ``m*(T)`` be the largest
achievable smallest normalized actuator margin (phase 1 of :mod:`trajgen.minimum_torque`: thrust,
thrust floor, torques and, for the Bee++, per-wing forces; 0 means "on a limit").  A trajectory
within the limits exists iff ``m*(T) >= 0``.  ``m*`` grows with ``T`` (slower flights need smaller
derivatives), so the shortest feasible time is the root of ``m*(T) = 0``, found by bracketing and
bisection on ``log T``; one IPOPT solver, with ``T`` as a parameter, serves every evaluation, and
each is warm-started from the solution at the feasible end of the bracket (in normalized time the
constraints do not depend on ``T``).  ``m*`` is evaluated as the dense-grid margin of the phase-1
solution, so the feasible end is certified between constraint points too.
The trajectory returned is the minimum-torque one at the feasible end of the final
bracket, where the binding limit is active.

The segment split is taken from ``times`` when given, else from :func:`trajgen.allocate_times`
(the minimum-snap-optimal split); ``optimize_split=True`` then optimizes it too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from microflight import InvalidInput, MicroflightError
from trajgen._torque_nlp import uniform_nodes
from trajgen._torque_solve import _binding, _min_snap, dense_signals, solve_transcription
from trajgen._validate import as_positive, as_waypoints
from trajgen.errors import InfeasibleError
from trajgen.minimum_torque import MinimumTorqueOptions, _with_yaw, build_problem
from trajgen.polynomial import PiecewisePolynomial
from trajgen.timing import allocate_times

__all__ = ["FastestFeasibleResult", "TimeLimitError", "fastest_feasible"]

#: IPOPT return statuses of a solve stopped by Ctrl-C (CasADi catches SIGINT during a solve).
_INTERRUPTED = ("User_Requested_Stop", "NonIpopt_Exception_Thrown")


class TimeLimitError(MicroflightError):
    """:func:`fastest_feasible` found no answer within its ``time_limit``.

    Parameters
    ----------
    message : str
        What happened, with the bracket found so far.
    bracket : tuple
        ``(infeasible, feasible)``: the longest duration known infeasible and the shortest known
        feasible (s; ``None`` where none is known yet).
    """

    def __init__(self, message: str, bracket: tuple[float | None, float | None]):
        super().__init__(message)
        self.bracket = bracket


@dataclass(frozen=True)
class FastestFeasibleResult:
    """Outcome of :func:`fastest_feasible`.

    Attributes
    ----------
    duration : float
        Shortest feasible total time found (s), the feasible end of the final bracket.
    infeasible_duration : float
        The infeasible end of the final bracket (s): ``duration`` is within ``rtol`` of it.
    times : (N+1,) waypoint times of the result.
    trajectory : PiecewisePolynomial
        Minimum-torque trajectory at ``duration`` (within every limit).
    binding_limit : str
        The limit that prevents a faster flight (smallest margin at the optimum of phase 1).
    margin : float
        Smallest normalized margin of ``trajectory`` on the dense check grid (~0: active).
    evaluations : int
        Phase-1 solves.
    solve_time : float
        Wall-clock time of the call (s).
    """

    duration: float
    infeasible_duration: float
    times: np.ndarray
    trajectory: PiecewisePolynomial
    binding_limit: str
    margin: float
    evaluations: int
    solve_time: float


def fastest_feasible(
    waypoints: np.ndarray,
    robot: object,
    *,
    times: np.ndarray | None = None,
    yaw: float | np.ndarray | None = None,
    degree: int = 9,
    end_derivatives: int = 4,
    continuity: int | None = None,
    min_thrust: float | None = None,
    rtol: float = 1e-3,
    initial_duration: float | None = None,
    solver_options: dict | None = None,
    quadrature: int = 16,
    constraint_points: int = 16,
    optimize_split: bool = False,
    time_limit: float | None = 120.0,
) -> FastestFeasibleResult:
    """Shortest total time (and its trajectory) for which ``robot`` can fly ``waypoints``.

    Parameters
    ----------
    waypoints : (N+1, 3) or (N+1, 4) array
        As in :func:`trajgen.minimum_torque`.
    robot : plant Robot
    times : (N+1,) array, optional
        Fixes the split of the total time over the segments (only the proportions are used);
        default :func:`trajgen.allocate_times`.
    rtol : float
        Relative width of the final bracket ``[infeasible_duration, duration]``.
    optimize_split : bool
        Also optimize the split (:mod:`trajgen._split_nlp`, one NLP in coefficients, fractions
        and time started from the fixed-split answer); the split it finds is then certified by
        the fixed-split bisection, and kept only if that is faster.
    initial_duration : float, optional
        First guess of the total time (default: that of ``times``, else 1 s).
    yaw, degree, end_derivatives, continuity, min_thrust
        As for :class:`trajgen.MinimumTorqueOptions` (limits are always on).
    solver_options, quadrature, constraint_points
        As for :class:`trajgen.MinimumTorqueOptions`.
    time_limit : float or None
        Wall-clock budget (s, default 120; ``None``: none): past it, :class:`TimeLimitError`
        says so with the bracket found so far; each IPOPT solve is capped by it too.  Ctrl-C
        stops the search (``KeyboardInterrupt``) rather than one solve only.

    Raises
    ------
    ValueError
        Bad input, naming the argument; or no feasible time within a factor 2**12 of the guess.
    """
    tic = time.perf_counter()
    limit = None if time_limit is None else as_positive(time_limit, "time_limit")
    if limit is not None:
        solver_options = {"max_wall_time": limit, **(solver_options or {})}
    w = as_waypoints(waypoints)
    tol = as_positive(rtol, "rtol")
    if tol >= 0.5:
        raise InvalidInput(f"rtol: must be below 0.5, got {rtol!r}")
    if times is None:
        split = allocate_times(w[:, :3], total_time=1.0)
        t_guess = 1.0
    else:
        split = np.asarray(times, dtype=float)
        if split.shape != (w.shape[0],):
            raise InvalidInput(f"times: expected shape ({w.shape[0]},), got {split.shape}")
        t_guess = float(split[-1] - split[0]) if np.all(np.isfinite(split)) else 1.0
    if initial_duration is not None:
        t_guess = as_positive(initial_duration, "initial_duration")
    prob, const_col = build_problem(
        w, split, robot,
        MinimumTorqueOptions(yaw=yaw, degree=degree, end_derivatives=end_derivatives,
                             continuity=continuity, limits=True, min_thrust=min_thrust),
    )
    cons = uniform_nodes(prob.num_segments, constraint_points)
    solver = prob.margin_solver(cons, solver_options) if prob.nfree else None
    ev = prob.evaluator(uniform_nodes(prob.num_segments, 1), cons)
    lbg, ubg = prob.phase_one_bounds(cons.size)
    count = [0]
    memo: dict[float, tuple[float, np.ndarray]] = {}

    def check_time() -> None:
        if limit is None or time.perf_counter() - tic <= limit:
            return
        feas = [T for T, (m, _) in memo.items() if m >= 0]
        infeas = [T for T, (m, _) in memo.items() if m < 0]
        bracket = (max(infeas) if infeas else None, min(feas) if feas else None)
        known = ", ".join(f"{k} {v:.4g} s" for k, v in zip(("infeasible at", "feasible at"),
                                                           bracket, strict=True) if v)
        raise TimeLimitError(
            f"time_limit: no answer within {limit:g} s ({count[0]} phase-1 solves"
            + (f"; so far {known}" if known else "") + "); raise time_limit or rtol", bracket)

    def phase_one(T: float, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Phase 1 at duration T from z: (dense-grid smallest margin, z*)."""
        check_time()
        count[0] += 1
        m_start = _binding(prob, dense_signals(prob, z, T, 200)[1])[1]
        if solver is None:
            return m_start, z
        m0 = _binding(prob, np.array(ev(z, T)[1]).ravel())[1]
        sol = solver(x0=np.append(z.ravel(order="F"), m0), p=T, lbg=lbg, ubg=ubg)
        if solver.stats().get("return_status") in _INTERRUPTED:
            raise KeyboardInterrupt  # Ctrl-C during the solve: stop the search, not one solve
        z1 = np.array(sol["x"])[:-1, 0].reshape(prob.nfree, prob.dim, order="F")
        m1 = _binding(prob, dense_signals(prob, z1, T, 200)[1])[1]
        return (m1, z1) if m1 > m_start else (m_start, z)

    def best(T: float, warm: np.ndarray | None = None) -> tuple[float, np.ndarray]:
        """Best margin at T from the warm start (the solution at a longer time), else from the
        minimum-snap trajectory of duration T."""
        if T not in memo:
            res = phase_one(T, warm) if warm is not None else (-np.inf, None)
            if res[0] < 0:
                other = phase_one(T, prob.free_from(_min_snap(prob, T)))
                res = other if other[0] > res[0] else res
            memo[T] = res
        return memo[T]

    def best_margin(T: float) -> float:
        return best(T)[0]

    lo, hi = _bracket(best_margin, t_guess)
    # bisection on log T, warm-started from the feasible end (the constraints do not depend on T)
    while hi > lo * (1 + tol):
        mid = float(np.sqrt(lo * hi))
        if best(mid, warm=best(hi)[1])[0] >= 0:
            hi = mid
        else:
            lo = mid
    try:
        z, _ = solve_transcription(
            prob,
            hi,
            quadrature=quadrature,
            constraint_points=constraint_points,
            solver_options=solver_options,
            z0=best(hi)[1],
        )
    except InfeasibleError:
        z = best(hi)[1]  # phase 1 at hi is within the limits on the dense grid
    _, g = dense_signals(prob, z, hi, 200)
    _, margin = _binding(prob, g)
    if margin < best(hi)[0]:
        z = best(hi)[1]
        margin = _binding(prob, dense_signals(prob, z, hi, 200)[1])[1]
    traj = prob.trajectory(z, hi)
    # the binding limit: the worst one of the best trajectory when the flight is a bit too fast
    binding, _ = _binding(prob, dense_signals(prob, best(lo)[1], lo, 100)[1])
    if const_col:
        traj = _with_yaw(traj, prob.yaw_const)
    result = FastestFeasibleResult(
        float(hi),
        float(lo),
        traj.times.copy(),
        traj,
        binding,
        float(margin),
        count[0],
        time.perf_counter() - tic,
    )
    if not isinstance(optimize_split, bool):
        raise InvalidInput(f"optimize_split: must be True or False, got {optimize_split!r}")
    if optimize_split and prob.num_segments > 1:
        from trajgen._split_nlp import optimize_split as split_nlp

        fr, t_new, _ = split_nlp(prob, best(hi)[1], hi, cons, solver_options)
        if np.all(np.isfinite(fr)) and t_new < hi * (1 - tol):
            split_times = np.concatenate([[0.0], np.cumsum(fr)])
            other = fastest_feasible(
                w,
                robot,
                times=split_times,
                yaw=yaw,
                degree=degree,
                end_derivatives=end_derivatives,
                continuity=continuity,
                min_thrust=min_thrust,
                rtol=rtol,
                initial_duration=t_new * (1 + 2 * tol),
                solver_options=solver_options,
                quadrature=quadrature,
                constraint_points=constraint_points,
                time_limit=None if limit is None else max(limit - (time.perf_counter() - tic),
                                                          1e-3),
            )
            if other.duration < result.duration:
                result = other
        result = FastestFeasibleResult(
            *[
                getattr(result, f)
                for f in (
                    "duration",
                    "infeasible_duration",
                    "times",
                    "trajectory",
                    "binding_limit",
                    "margin",
                )
            ],
            evaluations=count[0] + (result.evaluations if result.duration < hi else 0),
            solve_time=time.perf_counter() - tic,
        )
    return result


def _bracket(fun, t0: float) -> tuple[float, float]:
    """``(lo, hi)`` with ``fun(lo) < 0 <= fun(hi)``, by halving or doubling from ``t0``."""
    t = float(t0)
    if fun(t) >= 0:
        for _ in range(12):
            if fun(t / 2) < 0:
                return t / 2, t
            t /= 2
        raise InvalidInput(
            f"initial_duration: still feasible at {t:.3g} s (2**-12 of the guess); "
            "the limits do not bind for these waypoints"
        )
    for _ in range(12):
        if fun(2 * t) >= 0:
            return t, 2 * t
        t *= 2
    raise InvalidInput(
        f"waypoints: no feasible duration up to {t:.3g} s (2**12 times the guess); "
        "a hover at the waypoints already violates a limit?"
    )
