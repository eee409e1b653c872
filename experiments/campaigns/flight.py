"""One campaign flight on a worker: plan -> robot, controller, conditions -> flight -> row.

A worker process builds each robot, controller, path and compiled flight once and reuses them
(process-global caches here and in :mod:`plant`): a flight of a robot class and controller
structure it has flown before starts at once.  With a controller that offers a parametric step
(:mod:`plant.protocol`), its gains are runtime inputs of the compiled flight, so every point of
a gain grid reuses one compiled block.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import socket
import sys
import time
import traceback
from collections import OrderedDict
from functools import lru_cache

import numpy as np

from experiments.campaigns.spec import GAIN, SENSING_FIELDS, FlightPlan, parameter_kind
from microflight import InvalidInput

#: Metric columns of a row (SI; see :class:`experiments.batch.FlightSummary`): NaN for a
#: flight that crashed (or raised), so that a mean over the table is a mean over flights that
#: flew the whole window (a crashed flight's error before its crash is no error of the path).
METRICS = ("rms_position", "max_position", "rms_yaw", "max_yaw", "saturation", "effort")
#: The same metrics measured from the window's start to the crash: set for a crashed flight that
#: reached the window, NaN for every other.
CRASH_METRICS = tuple(f"{k}_until_crash" for k in METRICS)


def arena_disturbances(robot, sensing: str, disturbances: str):
    """The :class:`plant.Disturbances` of a flight of ``robot`` under the conditions
    ``sensing``/``disturbances``: the one place campaigns resolve them.

    Parameters
    ----------
    robot : plant.Robot
        The robot flown (its arena model).
    sensing, disturbances : str
        The fields of :class:`experiments.FlightConditions`.

    Returns
    -------
    plant.Disturbances
        The robot's arena or still air.
    """
    from experiments.conditions import FlightConditions

    return FlightConditions(sensing, disturbances).disturbances_for(robot)


class SampledReference:
    """A reference that keeps its samples of the last ``keep`` time grids.

    Every flight of a campaign samples the same path on the same time grids (the simulator asks
    piece by piece, :func:`plant.simulate`); sampling a 20-s path at 2 kHz cost 7 % of a Bee++
    flight.  The key is the grid's exact bytes, so a hit is the samples the wrapped reference
    would return; the arrays returned are read-only.  Everything else is the wrapped
    reference's.

    Parameters
    ----------
    reference : object
        A reference accepted by :func:`plant.simulate`.
    keep : int
        Time grids kept (least recently used dropped first).
    """

    def __init__(self, reference, keep: int = 16) -> None:
        self.reference = reference
        self.keep = keep
        self._samples: OrderedDict = OrderedDict()

    def reference_samples(self, t) -> np.ndarray:
        """The wrapped reference's samples at ``t`` (read-only), computed once per grid.

        Parameters
        ----------
        t : (K,) array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
            (K, 22) samples (:mod:`plant.signals` layout).
        """
        t = np.ascontiguousarray(t, dtype=float)
        key = (t.shape, hashlib.blake2b(t.tobytes(), digest_size=16).digest())
        hit = self._samples.get(key)
        if hit is not None:
            self._samples.move_to_end(key)
            return hit
        hit = np.asarray(self.reference.reference_samples(t), dtype=float)
        hit = hit.copy() if hit.base is not None or not hit.flags.owndata else hit
        hit.setflags(write=False)
        self._samples[key] = hit
        while len(self._samples) > self.keep:
            self._samples.popitem(last=False)
        return hit

    def __getattr__(self, name: str):
        """The wrapped reference's attribute ``name`` (``initial_position``, ``yaw``, ...)."""
        if name.startswith("__") or name in ("reference", "keep", "_samples"):
            raise AttributeError(name)
        return getattr(self.reference, name)


@lru_cache(maxsize=64)
def flight_path_of(path: str, level: float | None):
    """The :class:`experiments.paths.Path` of a family at ``level`` or of a trajectory file,
    built once per process (its reference a :class:`SampledReference`).

    Parameters
    ----------
    path : str
        A family name or a trajectory file (``microflight trajectory --out``).
    level : float or None
        The family level; None for a file (measured from its first waypoint to 0.5 s after its
        last).

    Returns
    -------
    experiments.paths.Path
        Reference, duration and measuring window.
    """
    from experiments.paths import CAMPAIGN_FAMILIES, Path

    if level is not None:
        p = CAMPAIGN_FAMILIES[path].build(level)
        return Path(SampledReference(p.reference), p.duration, p.t0, p.t1)
    import trajgen

    traj = trajgen.PiecewisePolynomial.load(path)
    if traj.dim not in (3, 4):
        raise InvalidInput(f"path: {path} has dimension {traj.dim}; a flight needs 3 "
                               "(x, y, z) or 4 (x, y, z, yaw)")
    end = float(traj.times[-1])
    return Path(SampledReference(traj), end + 0.5, float(traj.times[0]), end + 0.5)


def flight_path(plan: FlightPlan):
    """``(reference, duration, t0, t1)`` of the plan: the path's, with ``plan.duration`` (when
    given) as the flight time; a periodic path (measured to its end) is then measured to the
    new end too.

    Parameters
    ----------
    plan : FlightPlan
        The flight.

    Returns
    -------
    tuple
        Reference, flight time (s), measuring window start and end (s).
    """
    p = flight_path_of(plan.path, plan.level)
    if plan.duration is None:
        return p.reference, p.duration, p.t0, p.t1
    t1 = plan.duration if p.t1 >= p.duration else min(p.t1, plan.duration)
    return p.reference, plan.duration, p.t0, t1


def flight_controller(robot: str, controller: str, gains: tuple[tuple[str, float], ...]):
    """The controller designed for the nominal ``robot``, its gain fields scaled; one object
    per arguments and process (:func:`experiments.batch.spec_controller`, which sets values).

    Parameters
    ----------
    robot, controller : str
        Registry names.
    gains : tuple of (field, factor)
        Factors on fields of the controller's ``gains`` dataclass (empty: the nominal one).

    Returns
    -------
    controller
        The controller (with a parametric step its gains are runtime inputs of the flight).
    """
    from experiments.batch import spec_controller
    from experiments.flights import nominal_controller

    if not gains:
        return spec_controller(robot, controller)
    g0 = getattr(nominal_controller(robot, controller), "gains", None)
    if g0 is None or not dataclasses.is_dataclass(g0):
        raise InvalidInput(f"grid/vary: controller {controller!r} has no gains to scale")
    fields = {f.name for f in dataclasses.fields(g0)}
    values = []
    for name, factor in gains:
        if name not in fields:
            raise InvalidInput(f"gain.{name}: controller {controller!r} has no gain "
                                   f"{name!r}; it has {', '.join(sorted(fields))}")
        new = np.asarray(getattr(g0, name), dtype=float) * factor
        values.append((name, float(new) if new.ndim == 0 else tuple(float(x) for x in new)))
    return spec_controller(robot, controller, tuple(sorted(values)))


def flight_setup(plan: FlightPlan):
    """``(robot, controller, sensing, disturbances)`` of a plan: the grid values set, then the
    sample's factors applied (module docstring of :mod:`experiments.campaigns.spec`).

    Parameters
    ----------
    plan : FlightPlan
        The flight.

    Returns
    -------
    tuple
        The robot, the controller, the ``sensing`` option and the ``plant.Disturbances``.
    """
    from experiments.registry import make_robot

    robot = make_robot(plan.robot)
    robot_fields = {f.name for f in dataclasses.fields(robot)}
    sensing = robot.sensing
    dist_scale = 1.0
    gains: dict[str, float] = {}
    changes: dict = {}
    for name, value, is_factor in ([(k, v, False) for k, v in plan.values]
                                   + [(k, f, True) for k, f in plan.factors]):
        kind = parameter_kind(name)
        if kind == "sensing":
            base = getattr(sensing, name)
            sensing = dataclasses.replace(sensing, **{name: base * value if is_factor
                                                      else value})
        elif kind == "disturbance":
            dist_scale *= value
        elif kind == "gain":
            field = name[len(GAIN):]
            gains[field] = gains.get(field, 1.0) * value
        else:
            if name not in robot_fields or name == "sensing":
                raise InvalidInput(
                    f"{name}: robot {plan.robot!r} has no parameter {name!r} (robot fields, "
                    f"{', '.join(SENSING_FIELDS)}, disturbance, gain.<field>)")
            base = np.asarray(changes.get(name, getattr(robot, name)), dtype=float)
            if not is_factor and base.ndim:
                raise InvalidInput(f"grid: {name!r} is an array; vary it (a factor) instead")
            new = base * value if is_factor else np.asarray(value, dtype=float)
            changes[name] = float(new) if new.ndim == 0 else new
    if changes:
        robot = dataclasses.replace(robot, **changes)
    if plan.sensing == "realistic":
        robot = dataclasses.replace(robot, sensing=sensing)
    dist = arena_disturbances(robot, plan.sensing, plan.disturbances)
    if dist_scale != 1.0:
        dist = dataclasses.replace(dist, random_torque_std=tuple(
            dist_scale * s for s in dist.random_torque_std))
    ctrl = flight_controller(plan.robot, plan.controller, tuple(sorted(gains.items())))
    return robot, ctrl, plan.sensing, dist


def check_plan(plan: FlightPlan) -> None:
    """Raise the :class:`MicroflightError` a worker would hit setting this plan up.

    Parameters
    ----------
    plan : FlightPlan
        The flight to check (nothing is flown).
    """
    from experiments.paths import CAMPAIGN_FAMILIES as FAMILIES

    if plan.level is not None and plan.path in FAMILIES:
        FAMILIES[plan.path].build(plan.level)
    flight_setup(plan)
    flight_path(plan)


def worker_name() -> str:
    """The Dask worker's address, else ``host:pid`` of this process."""
    if "distributed" in sys.modules:  # a Dask worker has it imported; never import it here
        try:
            return str(sys.modules["distributed"].get_worker().address)
        except ValueError:
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def plan_columns(plan: FlightPlan) -> dict:
    """The spec part of a row.

    Parameters
    ----------
    plan : FlightPlan
        The flight.

    Returns
    -------
    dict
        Column -> value.
    """
    row = {"flight": plan.index, "point": plan.point, "sample": plan.sample,
           "robot": plan.robot, "controller": plan.controller, "path": plan.path,
           "level": math.nan if plan.level is None else plan.level,
           "sensing": plan.sensing, "disturbances": plan.disturbances, "seed": plan.seed}
    row.update({k: v for k, v in plan.values})
    row.update({f"{k}_factor": f for k, f in plan.factors})
    return row


def fly_plan(plan: FlightPlan) -> dict:
    """Fly one plan and return its row; a flight that raises is a row with its ``error``.

    Parameters
    ----------
    plan : FlightPlan
        The flight.

    Returns
    -------
    dict
        The row (:func:`experiments.campaigns.table.schema`).
    """
    import plant
    from experiments.batch import normalized_effort

    start = time.perf_counter()
    row = plan_columns(plan)
    row.update({k: math.nan for k in METRICS + CRASH_METRICS})
    row.update(crashed=False, crash_reason=None, error=None, flight_time=math.nan)
    try:
        robot, ctrl, sensing, dist = flight_setup(plan)
        reference, duration, t0, t1 = flight_path(plan)
        log = plant.simulate(robot, ctrl, reference, duration, seed=plan.seed, sensing=sensing,
                             disturbances=dist)
        row.update(_metrics(log, robot, t0, t1, normalized_effort))
    except Exception as exc:  # a flight that raises is a row, not the end of the campaign
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" ({last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno})" if last else ""
        row["error"] = f"{type(exc).__name__}: {exc}{where}"
    row["wall_time"] = time.perf_counter() - start
    row["worker"] = worker_name()
    return row


def _metrics(log, robot, t0, t1, effort) -> dict:
    """The row's metrics of a flown log: in :data:`METRICS` for a flight that did not crash, in
    :data:`CRASH_METRICS` (up to the crash) for one that did."""
    from experiments import metrics as M

    t_end = float(log.t[-1])
    out = {"crashed": bool(log.crashed), "crash_reason": log.crash_reason,
           "flight_time": t_end}
    if t_end < t0:  # crashed before the measuring window: the crash is what counts
        return out
    t1 = min(t1, t_end)
    values = dict(rms_position=M.rms_position_norm(log, t0, t1),
                  max_position=M.max_position_error(log, t0, t1),
                  rms_yaw=float(log.rms_yaw_error(t0, t1)), max_yaw=M.max_yaw_error(log, t0, t1),
                  saturation=float(log.saturation_fraction(t0, t1)),
                  effort=float(effort(log, robot, t0, t1)))
    if log.crashed:
        return out | {f"{k}_until_crash": v for k, v in values.items()}
    return out | values
