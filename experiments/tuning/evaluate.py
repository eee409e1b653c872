"""Flying a candidate: the objective over the training flights, with or without its gradient.

A :class:`TuneSetup` says what is tuned (robot and controller by registry name, the
controller's options, the flight conditions and the objective's weights); it is small and
picklable, so a black-box trial is flown on a Dask worker from the same description the
gradient method flies in this process.  Every flight is a :func:`plant.flight_gradient` call
on the same cost (:class:`experiments.tuning.objective.FlightCost`): value only for a trial, value
and exact gradient for the gradient method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics as M
from experiments.conditions import FlightConditions
from experiments.paths import Path
from experiments.tuning.objective import FlightCost, TuneObjective

__all__ = ["Evaluation", "FlightScore", "TuneSetup", "fly_candidate", "fly_trial"]

_ROBOTS: dict[str, Any] = {}
_CONTROLLERS: dict = {}


@dataclass(frozen=True)
class TuneSetup:
    """What is tuned and how its flights fly.

    Attributes
    ----------
    robot, controller : str
        Registry names.
    options : tuple of (str, object)
        Options of the controller's factory other than ``gains`` (e.g.
        ``(("feedforward", "yaw"),)``).
    conditions : FlightConditions
        Sensing and disturbances of every flight.
    objective : TuneObjective
        The objective's weights.
    start : tuple of (str, object)
        Gain fields replacing the designed ones in every candidate (the start of the search
        and the fields it does not tune).
    """

    robot: str
    controller: str
    options: tuple[tuple[str, Any], ...] = ()
    conditions: FlightConditions = field(default_factory=FlightConditions)
    objective: TuneObjective = field(default_factory=TuneObjective)
    start: tuple[tuple[str, Any], ...] = ()

    def robot_object(self) -> Any:
        """The nominal robot (one per name and process)."""
        from experiments.registry import make_robot

        if self.robot not in _ROBOTS:
            _ROBOTS[self.robot] = make_robot(self.robot)
        return _ROBOTS[self.robot]

    def make(self, gains: Any = None) -> Any:
        """The controller with ``gains``.

        Parameters
        ----------
        gains : gains dataclass or None
            The controller's gains; ``None``: its designed gains.
        """
        from experiments.registry import make_controller

        key = (self.robot, self.controller, self.options, _gains_key(gains))
        if key not in _CONTROLLERS:
            if len(_CONTROLLERS) > 64:
                _CONTROLLERS.clear()
            opts = dict(self.options)
            if gains is not None:
                opts["gains"] = gains
            _CONTROLLERS[key] = make_controller(self.controller, self.robot_object(), **opts)
        return _CONTROLLERS[key]

    def with_gains(self, values: dict[str, list[float]]) -> Any:
        """The controller whose designed gains have the fields of :attr:`start`, then
        ``values``, replaced.

        Parameters
        ----------
        values : dict
            ``{field: values}``, a field's entries as a list.
        """
        g0 = self.make().gains
        merged = {**dict(self.start), **values}
        shaped = {k: (v[0] if np.ndim(getattr(g0, k)) == 0 and np.ndim(v) else v)
                  for k, v in merged.items()}
        shaped = {k: tuple(v) if isinstance(v, list) else v for k, v in shaped.items()}
        return self.make(g0.replace(**shaped))

    def tracks_yaw(self) -> bool:
        """The registry's word on whether the controller tracks yaw."""
        from experiments.registry import controller

        return bool(controller(self.controller).tracks_yaw)

    def cost(self, path: Path) -> FlightCost:
        """The cost of one flight along ``path`` (its measuring window).

        Parameters
        ----------
        path : experiments.paths.Path
            The path flown.
        """
        from plant._sim_options import make_options, resolve_arena

        robot = self.robot_object()
        obj = self.objective
        opts = make_options({})
        arena = resolve_arena(opts.arena)
        rate = float(opts.log_rate)
        return FlightCost(
            yaw=obj.yaw_weight(self.tracks_yaw()), effort=obj.effort, tilt=obj.tilt,
            arena=obj.arena, cos_tilt_start=math.cos(math.radians(obj.tilt_start)),
            margin=obj.arena_margin, low=tuple(map(float, arena.low)),
            high=tuple(map(float, arena.high)),
            max_torque=tuple(float(v) for v in np.asarray(robot.max_torque).ravel()),
            k0=int(math.ceil(path.t0 * rate - 1e-9)), k1=int(math.floor(path.t1 * rate)) + 1)


def _gains_key(gains: Any) -> Any:
    """A hashable key of a gains dataclass (its arrays as tuples)."""
    if gains is None:
        return None
    import dataclasses

    out = []
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        out.append((f.name, tuple(np.ravel(v).tolist()) if isinstance(v, np.ndarray) else v))
    return (type(gains), tuple(out))


@dataclass(frozen=True)
class FlightScore:
    """One flight of a candidate.

    Attributes
    ----------
    cost : float
        Its objective (crash charge included).
    rms_position : float
        RMS of the 3-D position error over the window (m); NaN for a crashed flight.
    crashed : bool
        Whether it crashed.
    gradient : numpy.ndarray or None
        ``d cost / d parameter_vector()`` (gradient evaluations only).
    """

    cost: float
    rms_position: float
    crashed: bool
    gradient: np.ndarray | None = None


def fly_trial(setup: TuneSetup, gains: dict[str, list[float]], path: Path, seed: int,
              gradient: bool = False) -> FlightScore:
    """Fly the candidate ``gains`` along ``path`` with ``seed``.

    Parameters
    ----------
    setup : TuneSetup
        What is tuned.
    gains : dict
        ``{field: values}`` replacing the designed gains.
    path : experiments.paths.Path
        Reference, duration and measuring window.
    seed : int
        Noise seed.
    gradient : bool
        Also the exact gradient (reverse mode).

    Returns
    -------
    FlightScore
    """
    import plant

    robot = setup.robot_object()
    ctrl = setup.with_gains(gains)
    cost = setup.cost(path)
    res = plant.flight_gradient(robot, ctrl, path.reference, path.duration, cost, seed=seed,
                                gradient=gradient,
                                **setup.conditions.simulate_options(robot))
    log = res.log
    window = max(cost.k1 - cost.k0, 1)
    flown = min(max(res.samples - cost.k0, 0), window)
    value = res.value + setup.objective.crash * (1.0 - flown / window)
    rms = math.nan
    if not log.crashed:
        rms = M.rms_position_norm(log, path.t0, path.t1)
    return FlightScore(cost=value, rms_position=rms, crashed=bool(log.crashed),
                       gradient=res.gradient if gradient else None)


def _trial_task(item: tuple) -> FlightScore:
    """A Dask task: :func:`fly_trial` of ``(setup, gains, path, seed)``."""
    return fly_trial(*item)


@dataclass(frozen=True)
class Evaluation:
    """A candidate flown on every training path and seed.

    Attributes
    ----------
    value : float
        Mean objective.
    rms_position : float
        Mean RMS position error of the flights that did not crash (m; NaN if all crashed).
    crashed : int
        Flights that crashed.
    flights : int
        Flights flown.
    gradient : numpy.ndarray or None
        Mean gradient with respect to the parameter vector.
    """

    value: float
    rms_position: float
    crashed: int
    flights: int
    gradient: np.ndarray | None = None


def combine(scores: Sequence[FlightScore]) -> Evaluation:
    """The mean over flights (:class:`Evaluation`).

    Parameters
    ----------
    scores : sequence of FlightScore
        One per flight.
    """
    rms = [s.rms_position for s in scores if not s.crashed]
    grads = [s.gradient for s in scores if s.gradient is not None]
    return Evaluation(value=float(np.mean([s.cost for s in scores])),
                      rms_position=float(np.mean(rms)) if rms else math.nan,
                      crashed=sum(s.crashed for s in scores), flights=len(scores),
                      gradient=np.mean(grads, axis=0) if grads else None)


def fly_candidate(setup: TuneSetup, gains: dict[str, list[float]], paths: Sequence[Path],
                  seeds: Sequence[int], gradient: bool = False) -> Evaluation:
    """Fly ``gains`` on every path and seed in this process.

    Parameters
    ----------
    setup : TuneSetup
        What is tuned.
    gains : dict
        ``{field: values}``.
    paths : sequence of experiments.paths.Path
        The paths.
    seeds : sequence of int
        The seeds (the same for every candidate: common random numbers).
    gradient : bool
        Also the mean gradient.

    Returns
    -------
    Evaluation
    """
    return combine([fly_trial(setup, gains, p, s, gradient) for p in paths for s in seeds])
