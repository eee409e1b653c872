"""Many flights on the Dask engine (:mod:`experiments.engine`): a flight is described by a
picklable :class:`FlightSpec` and summarized by a :class:`FlightSummary` (numbers only, no
logs), so that specs can be sent to worker processes and summaries collected back. Used by the
comparison.
"""

from __future__ import annotations

import dataclasses
import math
import time
import uuid
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics as M
from experiments.conditions import FlightConditions
from experiments.flights import nominal_controller
from experiments.registry import make_robot
from microflight import MicroflightError


@dataclass(frozen=True)
class FlightSpec:
    """Everything needed to fly one flight in another process.

    Attributes
    ----------
    robot, controller : str
        Short names registered in :mod:`experiments.registry`.
    family : str
        Path family (a key of :data:`experiments.paths.FAMILIES`).
    level : float
        The family's aggressiveness parameter (duration or frequency).
    seed : int
        Random seed of the flight.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    perturbation : tuple of (name, factor)
        Robot dataclass fields multiplied by a factor (``"latency"`` scales the sensing latency).
    tag : int
        Free index, e.g. the Monte Carlo sample number.
    path : PathFamily, optional
        A family not in :data:`experiments.paths.FAMILIES` (one's own trajectory,
        :func:`experiments.paths.trajectory_family`), flown instead of ``FAMILIES[family]``.
    """

    robot: str
    controller: str
    family: str
    level: float
    seed: int = 0
    conditions: FlightConditions = FlightConditions()
    perturbation: tuple[tuple[str, float], ...] = ()
    tag: int = 0
    path: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class FlightSummary:
    """Numbers of one flight (SI; fractions in [0, 1]).

    ``rms_position`` / ``max_position`` are norms of the 3-D error (m), ``rms_yaw`` /
    ``max_yaw`` in rad, ``saturation`` the fraction of samples the actuators saturated,
    ``effort`` the RMS torque command normalized by the robot's torque limit,
    ``crashed``/``crash_reason`` from the log.
    """

    spec: FlightSpec
    rms_position: float
    max_position: float
    rms_yaw: float
    max_yaw: float
    saturation: float
    effort: float
    crashed: bool
    crash_reason: str | None
    wall_time: float
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Flat JSON-friendly dictionary."""
        d = {f.name: getattr(self.spec, f.name) for f in dataclasses.fields(self.spec)
             if f.name != "path"}
        d.update(dataclasses.asdict(d.pop("conditions")))  # flat: "sensing", "disturbances"
        d["perturbation"] = dict(self.spec.perturbation)
        d.update({k: v for k, v in dataclasses.asdict(self).items() if k not in ("spec",)})
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


def perturbed_robot(name: str, perturbation: Sequence[tuple[str, float]] = ()):
    """The robot ``name`` with the named fields multiplied by their factors."""
    robot = make_robot(name)
    changes = {}
    for field_name, factor in perturbation:
        if field_name == "latency":
            changes["sensing"] = dataclasses.replace(
                robot.sensing, latency=robot.sensing.latency * factor
            )
            continue
        if field_name not in {f.name for f in dataclasses.fields(robot)}:
            raise MicroflightError(f"perturbation: robot {name!r} has no parameter {field_name!r}")
        changes[field_name] = np.asarray(getattr(robot, field_name)) * factor
        if np.ndim(changes[field_name]) == 0:
            changes[field_name] = float(changes[field_name])
    return dataclasses.replace(robot, **changes) if changes else robot


def normalized_effort(log, robot, t0=None, t1=None) -> float:
    """RMS torque command over ``[t0, t1]``, each axis divided by ``robot``'s torque limit at
    hover, then the norm over the axes divided by sqrt(3): 1 means every axis at its limit."""
    rms_tau = np.asarray(log.control_effort(t0, t1))[1:4]
    return float(np.linalg.norm(rms_tau / robot.max_torque) / math.sqrt(3.0))


def summarize(
    log, spec: FlightSpec, robot, t0=None, t1=None, wall_time: float = 0.0
) -> FlightSummary:
    """A :class:`FlightSummary` of ``log`` (flown by ``robot``) over ``[t0, t1]``.

    A flight that crashed before ``t0`` has no errors to measure: they are ``nan`` and the crash
    is what counts.
    """
    t_end = float(log.t[-1])
    if t0 is not None and t_end < t0:
        nan = math.nan
        return FlightSummary(spec, nan, nan, nan, nan, log.saturation_fraction(), nan,
                             bool(log.crashed), log.crash_reason, wall_time)
    t1 = None if t1 is None else min(t1, t_end)
    return FlightSummary(
        spec=spec,
        rms_position=M.rms_position_norm(log, t0, t1),
        max_position=M.max_position_error(log, t0, t1),
        rms_yaw=float(log.rms_yaw_error(t0, t1)),
        max_yaw=M.max_yaw_error(log, t0, t1),
        saturation=log.saturation_fraction(t0, t1),
        effort=normalized_effort(log, robot, t0, t1),
        crashed=bool(log.crashed),
        crash_reason=log.crash_reason,
        wall_time=wall_time,
    )


def fly_spec(spec: FlightSpec) -> FlightSummary:
    """Fly one spec (in this process) and summarize it."""
    import plant
    from experiments.campaigns.flight import flight_path_of

    start = time.perf_counter()
    robot = perturbed_robot(spec.robot, spec.perturbation)
    ctrl = nominal_controller(spec.robot, spec.controller)
    path = (spec.path.build(spec.level) if spec.path is not None
            else flight_path_of(spec.family, spec.level))
    log = plant.simulate(
        robot, ctrl, path.reference, path.duration, seed=spec.seed,
        **spec.conditions.simulate_options(robot),
    )
    return summarize(log, spec, robot, path.t0, path.t1, time.perf_counter() - start)


def run_specs(
    specs: Iterable[FlightSpec],
    *,
    workers: int | None = 1,
    scheduler: str | None = None,
    label: str = "flights",
) -> list[FlightSummary]:
    """Fly every spec on the Dask engine and return the summaries in the order of ``specs``.

    Parameters
    ----------
    specs : iterable of FlightSpec
        The flights.
    workers : int or None
        Local worker processes (:func:`experiments.engine.run_tasks`: ``None`` all local cores,
        ``1`` this process).
    scheduler : str, optional
        Address of an existing Dask scheduler instead.
    label : str
        Progress-bar label (shown on a terminal only).

    Returns
    -------
    list of FlightSummary
        One per spec.  A flight that raises stops the job with its error (the other flights
        are cancelled).
    """
    from experiments.engine import run_tasks

    specs = list(specs)
    out: list[FlightSummary | None] = [None] * len(specs)
    for i, summary, error in run_tasks(fly_spec, specs, workers=workers, scheduler=scheduler,
                                       label=label, key_prefix=f"spec-{uuid.uuid4().hex}"):
        if error is not None:
            raise error
        out[i] = summary
    return out  # type: ignore[return-value]
