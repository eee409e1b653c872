"""Compare controllers on paths made more aggressive step by step.

:func:`compare` flies every (robot, controller) pair over every level of every path family
(:mod:`experiments.paths`) with several seeds, and returns a :class:`CompareResult`: per level the
mean RMS and the largest error, the saturation fraction, the control effort and the crash rate,
against the reference's peak acceleration; and where each controller breaks down.

Two levels are reported per pair and family, from gentle to aggressive:

* it *degrades* at the first level where its mean RMS error exceeds ``factor`` (default 2) times
  its own error in a plain hover of the same length, sensing and disturbances (the hover check
  that also decides whether the pair can fly at all; never less than 0.5 cm / 5 deg), or where
  half of its flights crash. The threshold is relative because the arena's disturbances alone
  give each pair a different hover error (the Bee++ cascaded ~3 cm, the adaptive ~0.3 cm): past
  it the path, not the arena, dominates the error;
* it *breaks down* at the first level where at least half of its flights crash.

The result types, their table and JSON, and the aggregation of the flights into points and
levels are in :mod:`experiments.compare_result`; here the hover check and the flying.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from experiments import metrics as M
from experiments import registry
from experiments.batch import run_specs
from experiments.compare_result import CompareResult, _aggregate, _first_level
from experiments.conditions import FlightConditions, with_wind
from experiments.flights import nominal_controller
from experiments.paths import DEFAULT_SPEEDS, FAMILIES, family, trajectory_family
from experiments.pipeline import FlightSpec, apply_parameters, frozen_gains
from experiments.pipeline.setup import flight_controller
from experiments.registry import controller_names, make_robot, robot_names
from microflight import InvalidInput, MicroflightError

DEFAULT_SEEDS = (0, 1, 2)


def _latency_parameters(latency: float | None) -> tuple:
    """``FlightSpec.parameters`` that set the sensing latency to ``latency`` (s)."""
    if latency is None:
        return ()
    if not (math.isfinite(latency) and latency >= 0):
        raise InvalidInput(f"latency: must be finite and >= 0 s, got {latency}")
    return (("latency", float(latency)),)


def flyable_pairs(robots: Sequence[str], controllers: Sequence[str],
                  conditions: FlightConditions = FlightConditions(), seed: int = 0,
                  latency: float | None = None,
                  gains: Mapping[str, tuple] | None = None,
                  wind: tuple[float, float, float] | None = None):
    """Hover check of every pair: ``(flyable, skipped, baselines)``.

    Each pair hovers at [0, 0, 15] cm for ``experiments.paths.FLIGHT_TIME`` s; pairs that crash
    are skipped with the reason, the others get their hover RMS position-error norm (m) and yaw
    error (rad) from t = 0.5 s as the baseline of the breakdown threshold.

    Parameters
    ----------
    robots, controllers : sequence of str
        Registered names.
    conditions : FlightConditions
        Sensing and disturbances of the hover.
    seed : int
        Seed of the hover flights.
    latency : float, optional
        Replaces the robots' sensing latency (s); the controllers stay designed for the
        nominal robot.
    gains : mapping of str to tuple, optional
        Controller name -> its ``FlightSpec.gains`` (:func:`experiments.pipeline.frozen_gains`);
        the others keep their designed gains.
    wind : tuple of 3 float, optional
        Steady wind, m/s (:func:`experiments.conditions.with_wind`).

    Returns
    -------
    tuple
        ``(pairs, skipped, baselines)``: the flyable ``(robot, controller)`` pairs, the others
        as ``(robot, controller, reason)``, and ``pair -> (rms_position, rms_yaw)``.
    """
    import plant
    from experiments.paths import FLIGHT_TIME, SETTLE
    from trajgen import references

    ok, skipped, baselines = [], [], {}
    for r in robots:
        robot = apply_parameters(make_robot(r), _latency_parameters(latency))
        for c in controllers:
            try:
                ctrl = flight_controller(r, c, (gains or {}).get(c, ()))
            except (ValueError, TypeError, NotImplementedError) as exc:
                skipped.append((r, c, "cannot be built: " + str(exc).splitlines()[0]))
                continue
            try:
                options = conditions.simulate_options(robot)
                options["disturbances"] = with_wind(options["disturbances"], wind)
            except MicroflightError as exc:
                skipped.append((r, c, "not flown: " + str(exc).splitlines()[0]))
                continue
            log = plant.simulate(robot, ctrl, references.hover([0.0, 0.0, 0.15]), FLIGHT_TIME,
                                 seed=seed, **options)
            if log.crashed:
                skipped.append((r, c, f"not flown: crashes in a {FLIGHT_TIME:g}-s hover at "
                                      f"t = {log.t[-1]:.2f} s ({log.crash_reason})"))
                continue
            ok.append((r, c))
            baselines[(r, c)] = (M.rms_position_norm(log, SETTLE),
                                 float(log.rms_yaw_error(SETTLE)))
    return ok, skipped, baselines


def flight_plan(pairs: Sequence[tuple[str, str]], families: Sequence,
                levels: Mapping[str, Sequence[float]] | None = None,
                seeds: Sequence[int] = DEFAULT_SEEDS) -> list[tuple[str, str, str, float, int]]:
    """The flights :func:`compare` flies for these pairs, in its order, without flying any.

    Every pair flies every level of every family with every seed, except the yaw families for a
    controller that leaves the yaw angle free (its registry entry's ``tracks_yaw``).

    Parameters
    ----------
    pairs : sequence of (str, str)
        ``(robot, controller)`` registered names that passed the hover check.
    families : sequence of PathFamily or str
        Path families (names of :data:`experiments.paths.FAMILIES`, or the families).
    levels : mapping, optional
        ``family name -> levels`` overriding the families' ``default_levels``.
    seeds : sequence of int
        Seeds flown at every level.

    Returns
    -------
    list of tuple
        ``(robot, controller, family name, level, seed)`` per flight.
    """
    fams = [family(f) if isinstance(f, str) else f for f in families]
    levels = levels or {}
    return [(r, c, f.name, float(lv), int(s))
            for r, c in pairs
            for f in fams
            if registry.controller(c).tracks_yaw or f.error != "yaw"
            for lv in levels.get(f.name, f.default_levels)
            for s in seeds]


def compare(
    *,
    robots: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    families: Sequence[str] | None = None,
    levels: dict[str, Sequence[float]] | None = None,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    conditions: FlightConditions = FlightConditions(),
    workers: int | None = 1,
    factor: float = 2.0,
    trajectory=None,
    speeds: Sequence[float] | None = None,
    latency: float | None = None,
    scheduler: str | None = None,
    gains: Mapping[str, Mapping[str, object]] | None = None,
    wind: Sequence[float] | None = None,
) -> CompareResult:
    """Fly the controllers on each robot over families of increasingly aggressive paths.

    Parameters
    ----------
    robots, controllers : sequence of str, optional
        Registered names (:mod:`experiments.registry`); default every robot and controller
        registered when ``compare`` is called (plugins and ``register_robot`` included).
    families : sequence of str, optional
        Path families of :data:`experiments.paths.FAMILIES`; default all of them, or none when
        a ``trajectory`` is given.
    levels : dict, optional
        ``family -> levels`` overriding the families' ``default_levels``.
    seeds : sequence of int
        Seeds flown at every level.
    conditions : FlightConditions
        Sensing and the robots' arena disturbances.
    workers : int or None
        Worker processes (``None``: all local cores).
    factor : float
        A pair breaks down where its mean RMS error exceeds ``factor`` times its hover error.
    trajectory : trajgen.PiecewisePolynomial or path, optional
        One's own path (or a file written by ``microflight trajectory --out``), flown faster and
        faster by time scaling (:func:`experiments.paths.trajectory_family`), as the family
        ``"trajectory"``.
    speeds : sequence of float, optional
        Speed factors of ``trajectory`` (default :data:`experiments.paths.DEFAULT_SPEEDS`).
    latency : float, optional
        Motion-capture latency (s) flown instead of each robot's own (the controllers stay
        designed for the nominal robot).
    scheduler : str, optional
        Address of an existing Dask scheduler to fly on (``tcp://host:8786``); default a
        local cluster of ``workers`` processes (``1``: this process).
    gains : mapping, optional
        Controller name -> ``{gain field: value}`` set on that controller's designed gains (its
        ``gains`` dataclass fields, in their own units, on every robot; the hover baseline
        too); controllers not named keep their designed gains.
    wind : (3,) sequence of float, optional
        Steady wind (m/s, inertial) acting through the flapping-wing body drag on every flight
        and hover baseline (:func:`experiments.conditions.with_wind`).

    Returns
    -------
    CompareResult
        Points, breakdowns and degradations of every flyable pair.
    """
    start = time.perf_counter()
    robots = list(robot_names()) if robots is None else [registry.robot(r).name for r in robots]
    controllers = (list(controller_names()) if controllers is None
                   else [registry.controller(c).name for c in controllers])
    if speeds is not None and trajectory is None:
        raise InvalidInput("speeds: give a trajectory to fly at these speeds")
    if families is None:
        families = () if trajectory is not None else tuple(FAMILIES)
    fams = [family(f) for f in families]
    extra = {}
    if trajectory is not None:
        own = trajectory_family(_as_trajectory(trajectory),
                                speeds=DEFAULT_SPEEDS if speeds is None else tuple(speeds))
        fams.append(own)
        extra[own.name] = own
    if not fams:
        raise InvalidInput("families: nothing to fly; give a family or a trajectory")
    levels = dict(levels or {})
    for k in levels:
        if k not in extra:
            family(k)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise InvalidInput("seeds: at least one seed is needed")
    if not (math.isfinite(factor) and factor > 1):
        raise InvalidInput(f"factor: must be a number above 1, got {factor}")
    frozen = {}
    for c, g in (gains or {}).items():
        name = registry.controller(c).name
        if name not in controllers:
            raise InvalidInput(f"gains: controller {c!r} is not compared "
                                   f"({', '.join(controllers)})")
        frozen[name] = frozen_gains(g)
        for r in robots:  # a field the controller lacks is an error, not a skipped pair
            try:
                nominal_controller(r, name)
            except (ValueError, TypeError, NotImplementedError):
                continue  # not buildable for this robot: flyable_pairs skips the pair
            flight_controller(r, name, frozen[name])
    if wind is not None:
        wind = tuple(float(w) for w in np.asarray(wind, dtype=float).reshape(-1))
        if len(wind) != 3 or not all(math.isfinite(w) for w in wind):
            raise InvalidInput(f"wind: expected three finite numbers (m/s), got {wind}")
    pairs, skipped, baselines = flyable_pairs(robots, controllers, conditions, latency=latency,
                                              gains=frozen, wind=wind)
    for r, c in pairs:
        if not registry.controller(c).tracks_yaw and any(f.error == "yaw" for f in fams):
            skipped.append((r, c, "yaw family not flown: the controller leaves the yaw angle "
                                  "free (Chirarattananon et al. 2014, Sec. III)"))
    specs = [
        FlightSpec(r, c, f, lv, s, conditions, parameters=_latency_parameters(latency),
                   family=extra.get(f), gains=frozen.get(c, ()), wind=wind)
        for r, c, f, lv, s in flight_plan(pairs, fams, levels, seeds)
    ]
    if not specs:  # every pair skipped: say why instead of an empty table
        why = "; ".join(f"{r} / {c}: {w}" for r, c, w in skipped) or "no pair given"
        raise InvalidInput(f"compare: nothing to fly ({why})")
    summaries = run_specs(specs, workers=workers, scheduler=scheduler, label="compare")
    agg = {(f.name, float(lv)): f.aggressiveness(lv)
           for f in fams for lv in levels.get(f.name, f.default_levels)}
    points = _aggregate(summaries, agg, {f.name: f for f in fams})
    result = CompareResult(points, summaries, pairs, skipped, tuple(f.name for f in fams), seeds,
                           conditions, factor, baselines, extra_families=extra)
    for r, c in pairs:
        for f in fams:
            if not result.series(r, c, f.name):
                continue
            series = result.series(r, c, f.name)
            result.degradations[(r, c, f.name)] = _first_level(series,
                                                               result.threshold(r, c, f.name))
            result.breakdowns[(r, c, f.name)] = _first_level(series, math.inf)
    result.wall_time = time.perf_counter() - start
    return result


def _as_trajectory(trajectory):
    """A PiecewisePolynomial, or one read from the file ``trajectory``."""
    from pathlib import Path

    from trajgen import PiecewisePolynomial

    if isinstance(trajectory, PiecewisePolynomial):
        return trajectory
    if isinstance(trajectory, str | Path):
        return PiecewisePolynomial.load(trajectory)
    raise InvalidInput(f"trajectory: expected a PiecewisePolynomial or a file, got "
                           f"{type(trajectory).__name__}")
