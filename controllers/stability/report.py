"""All stability checks for one robot in one call (what ``microflight stability`` prints).

:func:`stability_report` runs, for a robot and the Bee++ attitude gains: the equilibria of eq. 12
(printed law and the shortest-way law ``BeeCascaded`` flies), the Lyapunov checks of eqs. 15-17
with and without the ``ω × Jω`` cancellation, the reference dependence of eq. 12, the region of
attraction, the hover linearization of both controllers with margins, a latency sweep, and the
single-loop Lyapunov check of eqs. 24-28 (thrust-lag robots).  Every part is timed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.stability.adaptive import AdaptiveLyapunovCheck, adaptive_lyapunov_check
from controllers.stability.attitude import ReferenceDependence, reference_dependence
from controllers.stability.attitude_flight import attitude_flight
from controllers.stability.equilibria import AttitudeEquilibrium, attitude_equilibria
from controllers.stability.latency import LatencyLimit, latency_limit, latency_sweep
from controllers.stability.linear import ClosedLoopLinearization, linearize_hover
from controllers.stability.lyapunov import LyapunovCheck, lyapunov_check
from controllers.stability.region import RegionOfAttraction, region_of_attraction

#: The two variants of eq. 8 every check is run for.
LAW_VARIANTS = {"eq. 8 as printed": {"gyroscopic": True},
                "w x Jw off (Sec. IV-A)": {"gyroscopic": False}}


@dataclass
class StabilityReport:
    """Everything :func:`stability_report` computed for one robot (``to_dict`` for JSON).

    Attributes
    ----------
    robot : str
        Robot name.
    J, Kq, Kw : (3, 3) array
        Inertia and attitude gains analysed.
    equilibria, equilibria_shortest : list of AttitudeEquilibrium
        Of the printed and the shortest-way law.
    lyapunov : dict
        Name -> :class:`LyapunovCheck`.
    reference : dict
        Name -> :class:`ReferenceDependence`.
    region, region_shortest : RegionOfAttraction or None
        Regions of attraction of both laws.
    linear : dict
        Controller -> :class:`ClosedLoopLinearization` (or why not).
    latency : dict
        Controller -> latency sweep.
    adaptive : AdaptiveLyapunovCheck, str or None
        The single-loop check (or why not).
    timings : dict
        Seconds per part.
    latency_limits : dict
        Controller -> :class:`LatencyLimit`.
    flights : dict
        Flights flown for the checks.
    """

    robot: str
    J: np.ndarray
    Kq: np.ndarray
    Kw: np.ndarray
    equilibria: list[AttitudeEquilibrium]
    equilibria_shortest: list[AttitudeEquilibrium]
    lyapunov: dict[str, LyapunovCheck]
    reference: dict[str, ReferenceDependence]
    region: RegionOfAttraction | None
    region_shortest: RegionOfAttraction | None
    linear: dict[str, ClosedLoopLinearization | str]
    latency: dict[str, list[ClosedLoopLinearization]]
    adaptive: AdaptiveLyapunovCheck | str | None
    timings: dict[str, float] = field(default_factory=dict)
    latency_limits: dict[str, LatencyLimit] = field(default_factory=dict)
    flights: dict[str, dict] = field(default_factory=dict)

    def summary(self, source: str = "default gains") -> str:
        """The answer first, as text: each loop's verdict and the margins that matter, the
        latency limits, the attitude, Lyapunov, region-of-attraction and single-loop verdicts.

        Parameters
        ----------
        source : str
            Where the gains came from (shown in the heading).

        Returns
        -------
        str
            What ``microflight stability`` prints for this robot.
        """
        from controllers.stability.report_text import summary_text

        return summary_text(self, source)

    def table(self) -> str:
        """Every table after the summary, as text: equilibria, Lyapunov checks, region of
        attraction, the margins of every loop, the latency sweep, the single-loop check and the
        timings (``microflight stability --verbose``).

        Returns
        -------
        str
            The tables.
        """
        from controllers.stability.report_text import details_table

        return details_table(self)

    def to_dict(self) -> dict:
        """JSON-ready nested dictionaries (complex numbers as ``[re, im]``; infinities and
        NaN as ``None``; an unstable loop's ``margins`` is ``None``)."""
        return _jsonable({
            "robot": self.robot, "J": self.J, "Kq": self.Kq, "Kw": self.Kw,
            "equilibria": [_eq_dict(e) for e in self.equilibria],
            "equilibria_shortest_way_law": [_eq_dict(e) for e in self.equilibria_shortest],
            "lyapunov_eq15_17": {k: dataclasses.asdict(v) for k, v in self.lyapunov.items()},
            "reference_dependence": {k: dataclasses.asdict(v) for k, v in self.reference.items()},
            "lyapunov_eq15_17_yaw_sine_flight": self.flights,
            "region_of_attraction": _maybe_asdict(self.region),
            "region_of_attraction_shortest_way_law": _maybe_asdict(self.region_shortest),
            "linearization": {k: _lin_dict(v) for k, v in self.linear.items()},
            "latency_sweep": {k: [_lin_dict(s, margins_only=True) for s in v]
                              for k, v in self.latency.items()},
            "latency_limit": {k: dataclasses.asdict(v) for k, v in self.latency_limits.items()},
            "single_loop_lyapunov_eq24_28": _maybe_asdict(self.adaptive),
            "timings_s": self.timings,
        })


def _maybe_asdict(x):
    if x is None or isinstance(x, str):
        return x
    return dataclasses.asdict(x)


def _eq_dict(e: AttitudeEquilibrium) -> dict:
    return {"q_e": e.q_e, "omega_e": e.omega_e, "stable": e.stable, "verdict": e.verdict,
            "eigenvalues": e.eigenvalues, "tangent_eigenvalues": e.tangent_eigenvalues,
            "constraint_eigenvalue": e.constraint_eigenvalue, "residual": e.residual,
            "physical_error_angle_rad": e.physical_error_angle,
            "constraint_note": e.constraint_note, "double_cover_note": e.double_cover_note}


def _lin_dict(v, margins_only: bool = False):
    if isinstance(v, str):
        return v
    d = {"latency_s": v.latency, "verdict": v.verdict,
         "margins": {k: dataclasses.asdict(m) for k, m in v.margins.items()} or None}
    if not margins_only:
        d.update(controller=v.controller, dt_s=v.dt, n_states=v.system.nstates,
                 spectral_radius=v.spectral_radius,
                 dominant_poles=v.dominant, fixed_point_residual=v.fixed_point_residual)
    return d


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, complex | np.complexfloating):
        return [float(x.real), float(x.imag)]
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        f = float(x)
        return f if math.isfinite(f) else None  # JSON has no inf: null, never the string "inf"
    return x


def _stage(progress, name: str) -> None:
    if progress is not None:
        progress(name.replace("_", " "))


def stability_report(robot, *, Kq=None, Kw=None, bee_gains=None, single_loop_gains=None,
                     seed: int = 0, n_samples: int = 2000, roa_per_angle: int = 12,
                     linear: bool = True, latencies=None, adaptive_logs=(),
                     shortest: bool = True, latency_search: bool = True,
                     progress=None) -> StabilityReport:
    """Run every stability check for ``robot``.

    Parameters
    ----------
    robot
        ``plant.bee_plus_plus()`` or ``plant.robobee()`` (or a variant).
    Kq, Kw
        Attitude gains for the eq. 12 analyses ((3,) or (3, 3)); default those of ``bee_gains``.
    bee_gains, single_loop_gains
        ``controllers.BeeCascadedGains`` / ``controllers.SingleLoopGains``; default each
        controller's designed defaults for the robot.
    seed
        Seed of the one ``numpy.random.Generator`` used by every sampled check.
    linear
        Linearize both controllers about hover (a few seconds per controller).
    latencies
        Latencies (s) of the sweep for the cascaded controller; default ``(0, L, 2 L)`` with L
        the robot's latency; ``()`` skips it.
    latency_search
        Bisect the latency at which the cascaded loop loses stability (:func:`latency_limit`).
    adaptive_logs
        FlightLogs of ``SingleLoopAdaptive`` on this robot for the eq. 24-28 check along flights.
    n_samples : int
        States sampled by the Lyapunov checks.
    roa_per_angle : int
        Initial states per angle of the region of attraction.
    shortest : bool
        Also analyse the shortest-rotation law the controller flies.
    progress
        Optional ``progress(stage)`` called with the name of each part as it starts (the whole
        report takes 15-60 s).
    """
    from controllers import BeeCascaded, SingleLoopAdaptive, default_gains

    rng = np.random.default_rng(seed)
    t: dict[str, float] = {}
    g = bee_gains if bee_gains is not None else default_gains(robot)
    Kq = np.diag(g.kq) if Kq is None else np.asarray(Kq, float)
    Kw = np.diag(g.kw) if Kw is None else np.asarray(Kw, float)
    J = np.asarray(robot.inertia, float)

    _stage(progress, "equilibria")
    t0 = time.perf_counter()
    eqs = attitude_equilibria(J, Kq, Kw)
    eqs_short = attitude_equilibria(J, Kq, Kw, shortest=True) if shortest else []
    t["equilibria"] = time.perf_counter() - t0

    _stage(progress, "lyapunov")
    t0 = time.perf_counter()
    lyap = {k: lyapunov_check(J, Kq, Kw, rng=rng, n_samples=n_samples, n_trajectories=16, **kw)
            for k, kw in LAW_VARIANTS.items()}
    t["lyapunov"] = time.perf_counter() - t0
    _stage(progress, "reference_dependence")
    t0 = time.perf_counter()
    ref = {k: reference_dependence(J, Kq, Kw, rng=rng, **kw) for k, kw in LAW_VARIANTS.items()}
    t["reference_dependence"] = time.perf_counter() - t0
    _stage(progress, "attitude_flights")
    t0 = time.perf_counter()
    flights = {}
    for k, kw in LAW_VARIANTS.items():
        fl = attitude_flight(J, Kq, Kw, **kw)
        flights[k] = {"holds": fl.holds, "identity_holds": fl.identity_holds,
                      "max_vdot": fl.max_vdot, "max_identity_error": fl.max_identity_error,
                      "V0": float(fl.V[0]), "V_end": float(fl.V[-1]),
                      "worst_t": float(fl.t[fl.worst]), "n_samples": int(fl.t.size)}
    t["attitude_flights"] = time.perf_counter() - t0

    _stage(progress, "region_of_attraction")
    t0 = time.perf_counter()
    region = region_short = None
    if roa_per_angle > 0:
        region = region_of_attraction(J, Kq, Kw, rng=rng, n_per_angle=roa_per_angle)
        if shortest:
            region_short = region_of_attraction(J, Kq, Kw, rng=rng, n_per_angle=roa_per_angle,
                                                shortest=True)
    t["region_of_attraction"] = time.perf_counter() - t0

    lin: dict[str, ClosedLoopLinearization | str] = {}
    limits: dict[str, LatencyLimit] = {}
    sweep: dict[str, list[ClosedLoopLinearization]] = {}
    diagonal = np.allclose(Kq, np.diag(np.diag(Kq))) and np.allclose(Kw, np.diag(np.diag(Kw)))
    if linear:
        _stage(progress, "linearization")
        t0 = time.perf_counter()
        if diagonal:
            gl = g.replace(kq=tuple(np.diag(Kq)), kw=tuple(np.diag(Kw)))
            lin["BeeCascaded"] = linearize_hover(robot, BeeCascaded(robot, gains=gl))
        else:
            lin["BeeCascaded"] = "skipped: BeeCascaded takes diagonal gains only"
        lin["SingleLoopAdaptive"] = linearize_hover(
            robot, SingleLoopAdaptive(robot, gains=single_loop_gains))
        t["linearization"] = time.perf_counter() - t0
        lats = (0.0, robot.sensing.latency, 2 * robot.sensing.latency) if latencies is None \
            else tuple(latencies)
        if lats and diagonal:
            _stage(progress, "latency_sweep")
            t0 = time.perf_counter()
            gl = g.replace(kq=tuple(np.diag(Kq)), kw=tuple(np.diag(Kw)))
            sweep["BeeCascaded"] = latency_sweep(robot, lambda r: BeeCascaded(r, gains=gl),
                                                 lats)
            t["latency_sweep"] = time.perf_counter() - t0
        if latency_search and diagonal:
            _stage(progress, "latency_limit")
            t0 = time.perf_counter()
            gl = g.replace(kq=tuple(np.diag(Kq)), kw=tuple(np.diag(Kw)))
            limits["BeeCascaded"] = latency_limit(robot, lambda r: BeeCascaded(r, gains=gl))
            t["latency_limit"] = time.perf_counter() - t0

    _stage(progress, "single_loop_lyapunov")
    t0 = time.perf_counter()
    if robot.n_actuator_state == 0:
        adaptive = ("not applicable: eqs. 24-28 assume the thrust-lag actuator (RoboBee); this "
                    "robot's thrust is direct")
    else:
        adaptive = adaptive_lyapunov_check(robot, SingleLoopAdaptive(robot,
                                                                     gains=single_loop_gains),
                                           rng=rng, logs=adaptive_logs, n_samples=n_samples)
    t["single_loop_lyapunov"] = time.perf_counter() - t0
    return StabilityReport(robot.name, J, Kq, Kw, eqs, eqs_short, lyap, ref, region,
                           region_short, lin, sweep, adaptive, t, limits, flights)
