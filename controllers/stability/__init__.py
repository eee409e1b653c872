"""Stability tools: the papers' stability claims re-checked numerically from the one definition.

* :func:`attitude_error_dynamics` -- Bena et al. 2022, eq. 12, derived from plant and law;
* :func:`attitude_equilibria` -- its equilibria (solved for) with CasADi Jacobians (eqs. 13-14);
* :func:`lyapunov_check` -- eqs. 15-17 on sampled states and trajectories, with counterexamples;
* :func:`region_of_attraction` -- convergence fraction by simulation, unwinding near q_e = -1;
* :func:`linearize_hover` -- plant + sensing + controller linearized about hover as a discrete
  ``control.StateSpace`` with poles and loop margins; :func:`latency_sweep` for margins vs latency;
* :func:`adaptive_lyapunov_check` -- the single-loop controller's Lyapunov claim (eqs. 24-28);
* :func:`stability_report` -- every check above for one robot, as a :class:`StabilityReport`.
"""

from controllers.stability._inputs import MAX_STEPS, TooSlowToAnalyse
from controllers.stability.adaptive import AdaptiveLyapunovCheck, adaptive_lyapunov_check
from controllers.stability.attitude import (
    ReferenceDependence,
    attitude_error_dynamics,
    attitude_error_dynamics_general,
    attitude_jacobian,
    attitude_vector_field,
    reference_dependence,
)
from controllers.stability.attitude_flight import AttitudeFlight, attitude_flight
from controllers.stability.equilibria import AttitudeEquilibrium, attitude_equilibria
from controllers.stability.latency import (
    LatencyLimit,
    latency_limit,
    latency_sweep,
    plot_latency_sweep,
)
from controllers.stability.linear import ClosedLoopLinearization, linearize_hover
from controllers.stability.lyapunov import (
    LyapunovCheck,
    bena_lyapunov_assumptions,
    bena_lyapunov_function,
    bena_lyapunov_rate_claim,
    lyapunov_check,
    lyapunov_rate_function,
)
from controllers.stability.margins import (
    Fragility,
    LoopMargins,
    TorqueToAttitude,
    fragility,
    loop_gain,
    loop_margins,
    sensitivity_response,
    torque_to_attitude,
)
from controllers.stability.region import (
    AttitudeSimulation,
    RegionOfAttraction,
    region_of_attraction,
    simulate_attitude_error,
)
from controllers.stability.report import StabilityReport, stability_report

__all__ = [
    "AdaptiveLyapunovCheck",
    "Fragility",
    "StabilityReport",
    "TorqueToAttitude",
    "fragility",
    "torque_to_attitude",
    "adaptive_lyapunov_check",
    "stability_report",
    "MAX_STEPS",
    "TooSlowToAnalyse",
    "AttitudeEquilibrium",
    "AttitudeFlight",
    "ClosedLoopLinearization",
    "LatencyLimit",
    "LoopMargins",
    "latency_limit",
    "latency_sweep",
    "linearize_hover",
    "loop_gain",
    "loop_margins",
    "plot_latency_sweep",
    "sensitivity_response",
    "AttitudeSimulation",
    "LyapunovCheck",
    "ReferenceDependence",
    "RegionOfAttraction",
    "attitude_equilibria",
    "attitude_flight",
    "attitude_error_dynamics",
    "attitude_error_dynamics_general",
    "attitude_jacobian",
    "attitude_vector_field",
    "bena_lyapunov_assumptions",
    "bena_lyapunov_function",
    "bena_lyapunov_rate_claim",
    "lyapunov_check",
    "lyapunov_rate_function",
    "reference_dependence",
    "region_of_attraction",
    "simulate_attitude_error",
]
