"""trajgen: minimum-derivative piecewise polynomials, time allocation and flight references.

Public API::

    minimum_derivative, min_snap, min_jerk       # trajectories through waypoints
    PiecewisePolynomial                          # the result (normalized-time coefficients)
    allocate_times, scale_to_limits, cost_gradient, heuristic_durations
    max_abs_derivative, max_norm_derivative       # exact extrema by root finding
    equality_constraints, cost_hessian            # reusable problem matrices
    unwrap_yaw, InfeasibleError, references
"""

from trajgen import references
from trajgen.constraints import cost_hessian, equality_constraints
from trajgen.errors import InfeasibleError
from trajgen.extrema import max_abs_derivative, max_norm_derivative
from trajgen.fastest_feasible import FastestFeasibleResult, fastest_feasible
from trajgen.feedforward import Feedforward, actuator_limits, feedforward
from trajgen.minimum_derivative import min_jerk, min_snap, minimum_derivative, unwrap_yaw
from trajgen.minimum_torque import (
    MinimumTorqueOptions,
    MinimumTorqueResult,
    minimum_torque,
    minimum_torque_solve,
)
from trajgen.polynomial import PiecewisePolynomial
from trajgen.timing import allocate_times, cost_gradient, heuristic_durations, scale_to_limits

__all__ = [
    "FastestFeasibleResult",
    "Feedforward",
    "MinimumTorqueResult",
    "actuator_limits",
    "fastest_feasible",
    "feedforward",
    "minimum_torque",
    "minimum_torque_solve",
    "MinimumTorqueOptions",
    "InfeasibleError",
    "PiecewisePolynomial",
    "allocate_times",
    "cost_gradient",
    "cost_hessian",
    "equality_constraints",
    "heuristic_durations",
    "max_abs_derivative",
    "max_norm_derivative",
    "min_jerk",
    "min_snap",
    "minimum_derivative",
    "references",
    "scale_to_limits",
    "unwrap_yaw",
]
