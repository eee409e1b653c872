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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics as M
from experiments.conditions import FlightConditions, with_wind
from experiments.flights import nominal_controller
from experiments.registry import make_controller, make_robot
from microflight import InvalidInput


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
    gains : tuple of (name, value)
        Gain fields of the controller's ``gains`` dataclass set to these values (numbers or
        tuples of numbers, in the field's own units; :func:`frozen_gains` makes them from a
        mapping); empty: the designed gains.
    wind : tuple of 3 float, optional
        Steady wind, m/s, inertial frame, acting through the flapping-wing body drag
        (:func:`experiments.conditions.with_wind`); ``None``: still air.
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
    gains: tuple[tuple[str, Any], ...] = ()
    wind: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class FlightSummary:
    """Numbers of one flight (SI; fractions in [0, 1]).

    The errors are measured over the path's scored window ``[t0, t1]`` (:func:`summarize`); a
    flight that crashed before the window has ``nan`` errors and effort.

    Attributes
    ----------
    spec : FlightSpec
        The flight summarized.
    rms_position : float
        RMS over time of the norm of the 3-D position error, m.
    max_position : float
        Largest norm of the 3-D position error, m.
    rms_yaw : float
        RMS of the yaw error ``psi_d - psi`` (wrapped), rad.
    max_yaw : float
        Largest ``|psi_d - psi|`` (wrapped), rad.
    saturation : float
        Fraction of controller steps whose command the actuators could not produce, in [0, 1].
    effort : float
        RMS torque command, each axis divided by the robot's torque limit at hover, then the
        norm over the axes divided by sqrt(3) (:func:`normalized_effort`; 1: every axis at its
        limit), dimensionless.
    crashed : bool
        Whether the flight ended in a crash.
    crash_reason : str or None
        Why it crashed (``None`` where it did not).
    wall_time : float
        Wall-clock time of flying and summarizing it, s.
    extra : dict
        Further named numbers of the flight (empty unless a caller adds some).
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
        d["gains"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.spec.gains}
        d["wind"] = None if self.spec.wind is None else list(self.spec.wind)
        d.update({k: v for k, v in dataclasses.asdict(self).items() if k not in ("spec",)})
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


def frozen_gains(gains: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """``FlightSpec.gains`` of a mapping: sorted ``(name, value)`` pairs, arrays as tuples.

    Parameters
    ----------
    gains : mapping of str to number or sequence, optional
        Gain field -> value (a number, or one per axis), in the field's own units.

    Returns
    -------
    tuple of (str, float or tuple of float)
        Small, hashable and picklable (it travels to the workers in every spec).

    Raises
    ------
    MicroflightError
        A value that is not a finite number or a sequence of them.
    """
    out = []
    for name, value in sorted((gains or {}).items()):
        arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
        if arr is None or arr.ndim > 1 or not np.all(np.isfinite(arr)):
            raise InvalidInput(f"gains: {name!r} must be a finite number or a list of them, "
                                   f"got {value!r}")
        out.append((str(name), float(arr) if arr.ndim == 0 else tuple(float(x) for x in arr)))
    return tuple(out)


_GAINED: dict = {}


def spec_controller(robot: str, controller: str, gains: tuple[tuple[str, Any], ...] = ()):
    """The controller designed for the nominal ``robot``, with gain fields set; one object per
    arguments and process (so that its built flight is reused).

    Parameters
    ----------
    robot, controller : str
        Registry names.
    gains : tuple of (name, value)
        ``FlightSpec.gains`` (empty: the designed gains,
        :func:`experiments.flights.nominal_controller`).

    Returns
    -------
    plant.Controller
        The shared controller object.

    Raises
    ------
    MicroflightError
        A controller without a gains dataclass, or a name that is not one of its fields.
    """
    nominal = nominal_controller(robot, controller)
    if not gains:
        return nominal
    key = (robot, controller, gains)
    if key not in _GAINED:
        g0 = getattr(nominal, "gains", None)
        if g0 is None or not dataclasses.is_dataclass(g0):
            raise InvalidInput(f"gains: controller {controller!r} has no gains dataclass")
        fields = {f.name for f in dataclasses.fields(g0)}
        unknown = sorted(k for k, _ in gains if k not in fields)
        if unknown:
            raise InvalidInput(f"gains: controller {controller!r} has no gain field(s) "
                                   f"{unknown}; it has {', '.join(sorted(fields))}")
        changes = {k: v for k, v in gains}
        new = g0.replace(**changes) if hasattr(g0, "replace") else dataclasses.replace(
            g0, **changes)
        if len(_GAINED) > 256:  # a long gain grid: keep memory bounded
            _GAINED.clear()
        _GAINED[key] = make_controller(controller, make_robot(robot), gains=new)
    return _GAINED[key]


def perturbed_robot(name: str, perturbation: Sequence[tuple[str, float]] = ()):
    """The robot ``name`` with the named fields multiplied by their factors.

    Parameters
    ----------
    name : str
        Robot name registered in :mod:`experiments.registry`.
    perturbation : sequence of (str, float)
        ``(field, factor)`` pairs: each robot dataclass field (a scalar or an array, in its own
        SI unit) is multiplied by its dimensionless factor; ``"latency"`` scales the sensing
        latency.  Empty: the nominal robot.

    Returns
    -------
    plant.Robot
        The perturbed robot (the nominal one where nothing is perturbed).

    Raises
    ------
    MicroflightError
        A field the robot does not have.
    """
    robot = make_robot(name)
    changes = {}
    for field_name, factor in perturbation:
        if field_name == "latency":
            changes["sensing"] = dataclasses.replace(
                robot.sensing, latency=robot.sensing.latency * factor
            )
            continue
        if field_name not in {f.name for f in dataclasses.fields(robot)}:
            raise InvalidInput(f"perturbation: robot {name!r} has no parameter {field_name!r}")
        changes[field_name] = np.asarray(getattr(robot, field_name)) * factor
        if np.ndim(changes[field_name]) == 0:
            changes[field_name] = float(changes[field_name])
    return dataclasses.replace(robot, **changes) if changes else robot


def normalized_effort(log, robot, t0=None, t1=None) -> float:
    """RMS torque command over ``[t0, t1]``, each axis divided by ``robot``'s torque limit at
    hover, then the norm over the axes divided by sqrt(3): 1 means every axis at its limit.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown (its ``max_torque``, (3,) N m, normalizes each axis).
    t0, t1 : float, optional
        Start and end of the window, s (default: the whole flight).

    Returns
    -------
    float
        The normalized effort, dimensionless (>= 0).
    """
    rms_tau = np.asarray(log.control_effort(t0, t1))[1:4]
    return float(np.linalg.norm(rms_tau / robot.max_torque) / math.sqrt(3.0))


def flight_extras(log, robot, controller=None) -> dict:
    """The numbers of a flight that every summary carries in ``extra``: ``limit_excess``, the
    largest relative excess of a command over the robot's actuator limits over the whole flight
    (:func:`experiments.metrics.limit_excess`; 0: every command within every limit), and, for a
    controller with a fallback counter in its state (``n_fallback``, the MPC's QP failures),
    ``qp_fallbacks``, the number of steps it fell back.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown.
    controller : optional
        The controller flown (its ``state_names``).

    Returns
    -------
    dict
    """
    out = {"limit_excess": M.limit_excess(log, robot)}
    names = list(getattr(controller, "state_names", ()) or ())
    if "n_fallback" in names and log.controller_state.shape[0]:
        out["qp_fallbacks"] = int(log.controller_state[-1, names.index("n_fallback")])
    return out


def summarize(
    log, spec: FlightSpec, robot, t0=None, t1=None, wall_time: float = 0.0, controller=None
) -> FlightSummary:
    """A :class:`FlightSummary` of ``log`` (flown by ``robot``) over ``[t0, t1]``.

    A flight that crashed before ``t0`` has no errors to measure: they are ``nan`` and the crash
    is what counts.  ``extra`` holds :func:`flight_extras` (whole flight).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    spec : FlightSpec
        What was flown (kept in the summary).
    robot : plant.Robot
        The robot flown (normalizes the effort, :func:`normalized_effort`).
    t0, t1 : float, optional
        Start and end of the scored window, s (default: the whole flight; ``t1`` is clipped to
        the end of a shorter flight).
    wall_time : float
        Wall-clock time the flight took, s (recorded as is).
    controller : optional
        The controller flown (its fallback counter, :func:`flight_extras`).

    Returns
    -------
    FlightSummary
        The flight's numbers over ``[t0, t1]``.
    """
    t_end = float(log.t[-1])
    if t0 is not None and t_end < t0:
        nan = math.nan
        return FlightSummary(spec, nan, nan, nan, nan, log.saturation_fraction(), nan,
                             bool(log.crashed), log.crash_reason, wall_time,
                             flight_extras(log, robot, controller))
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
        extra=flight_extras(log, robot, controller),
    )


def fly_spec(spec: FlightSpec) -> FlightSummary:
    """Fly one spec (in this process) and summarize it.

    The controller is the one designed for the nominal robot (with ``spec.gains`` set); the
    robot flown is perturbed by ``spec.perturbation`` (a model error, as in a real set-up), in
    ``spec.wind``.

    Parameters
    ----------
    spec : FlightSpec
        The flight.

    Returns
    -------
    FlightSummary
        Its numbers over the path's scored window.
    """
    import plant
    from experiments.campaigns.flight import flight_path_of

    start = time.perf_counter()
    robot = perturbed_robot(spec.robot, spec.perturbation)
    ctrl = spec_controller(spec.robot, spec.controller, spec.gains)
    path = (spec.path.build(spec.level) if spec.path is not None
            else flight_path_of(spec.family, spec.level))
    options = spec.conditions.simulate_options(robot)
    options["disturbances"] = with_wind(options["disturbances"], spec.wind)
    log = plant.simulate(robot, ctrl, path.reference, path.duration, seed=spec.seed, **options)
    return summarize(log, spec, robot, path.t0, path.t1, time.perf_counter() - start, ctrl)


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
