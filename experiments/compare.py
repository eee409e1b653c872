"""Compare controllers on paths made more aggressive step by step (issue #6, part 2).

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
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from experiments import registry
from experiments.batch import FlightSpec, FlightSummary, frozen_gains, run_specs, spec_controller
from experiments.conditions import FlightConditions, accepts_conditions, with_wind
from experiments.flights import nominal_controller
from experiments.paths import DEFAULT_SPEEDS, FAMILIES, PathFamily, family, trajectory_family
from experiments.registry import controller_names, make_robot, robot_names
from microflight import MicroflightError

DEFAULT_SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class ComparePoint:
    """Aggregate of the seeds of one (robot, controller, family, level).

    Errors are SI (m or rad, per the family's ``error``), means over flights that did not crash
    (``nan`` if all crashed); ``max_error`` is the largest over those flights.

    Attributes
    ----------
    robot, controller, family : str
        Names of the pair and the path family.
    level : float
        The family's level.
    aggressiveness : float
        Peak reference acceleration of that level.
    rms_error, max_error : float
        Mean RMS error and largest error over the flights that did not crash.
    saturation : float
        Mean fraction of saturated samples.
    effort : float
        Mean normalized control effort.
    crash_rate : float
        Fraction of the flights that crashed.
    n_flights : int
        Number of flights (seeds).
    crash_reasons : tuple of str
        Distinct crash reasons.
    """

    robot: str
    controller: str
    family: str
    level: float
    aggressiveness: float
    rms_error: float
    max_error: float
    saturation: float
    effort: float
    crash_rate: float
    n_flights: int
    crash_reasons: tuple[str, ...] = ()


@dataclass
class CompareResult:
    """Result of :func:`compare`.

    ``conditions`` (a :class:`experiments.FlightConditions`) is also readable as ``.sensing``
    and ``.disturbances``.

    Attributes
    ----------
    points : list of ComparePoint
        One per (pair, family, level).
    summaries : list of FlightSummary
        Every flight.
    pairs : list of (str, str)
        Flyable (robot, controller) pairs.
    skipped : list of (str, str, str)
        Pairs not flown, with the reason.
    families : tuple of str
        Path families flown.
    seeds : tuple of int
        Seeds per level.
    conditions : FlightConditions
        Sensing and disturbances.
    factor : float
        Degradation factor over the hover error.
    baselines : dict
        ``(robot, controller) -> (rms_position, rms_yaw)`` of the hover.
    wall_time : float
        Seconds the comparison took.
    breakdowns, degradations : dict
        ``(robot, controller, family) -> level`` (``None``: never).
    extra_families : dict
        ``name -> PathFamily`` of the families flown that are not built in (one's own
        trajectory, :func:`experiments.paths.trajectory_family`).
    """

    points: list[ComparePoint]
    summaries: list[FlightSummary]
    pairs: list[tuple[str, str]]
    skipped: list[tuple[str, str, str]]
    families: tuple[str, ...]
    seeds: tuple[int, ...]
    conditions: FlightConditions
    factor: float
    baselines: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    wall_time: float = 0.0
    breakdowns: dict[tuple[str, str, str], float | None] = field(default_factory=dict)
    degradations: dict[tuple[str, str, str], float | None] = field(default_factory=dict)
    extra_families: dict[str, PathFamily] = field(default_factory=dict)

    def family(self, name: str) -> PathFamily:
        """The family called ``name``: built in, or one's own trajectory flown here.

        Parameters
        ----------
        name : str
            The family's name.

        Returns
        -------
        PathFamily
            The family.
        """
        return self.extra_families.get(name) or family(name)

    @property
    def sensing(self) -> str:
        """``conditions.sensing``."""
        return self.conditions.sensing

    @property
    def disturbances(self) -> str:
        """``conditions.disturbances``."""
        return self.conditions.disturbances

    def threshold(self, robot: str, controller: str, family_name: str) -> float:
        """Breakdown threshold (m or rad) of a pair on a family: ``factor`` x its hover error.

        Parameters
        ----------
        robot, controller : str
            The pair's names.
        family_name : str
            Path family.

        Returns
        -------
        float
            The threshold (m for position families, rad for yaw).
        """
        pos, yaw = self.baselines[(robot, controller)]
        if self.family(family_name).error == "yaw":
            return max(self.factor * yaw, MIN_YAW_THRESHOLD)
        return max(self.factor * pos, MIN_POSITION_THRESHOLD)

    def series(self, robot: str, controller: str, family_name: str) -> list[ComparePoint]:
        """The points of one pair on one family, from gentle to aggressive.

        Parameters
        ----------
        robot, controller : str
            The pair's names.
        family_name : str
            Path family.

        Returns
        -------
        list of ComparePoint
            Sorted by aggressiveness.
        """
        pts = [p for p in self.points
               if (p.robot, p.controller, p.family) == (robot, controller, family_name)]
        return sorted(pts, key=lambda p: p.aggressiveness)

    def to_dict(self) -> dict:
        """JSON-friendly summary (SI units; errors in m for position families, rad for yaw)."""
        def clean(x):
            return None if isinstance(x, float) and not math.isfinite(x) else x

        return {
            "units": {"position_error": "m", "yaw_error": "rad", "aggressiveness":
                      "m/s^2 (position families), rad/s^2 (yaw family)"},
            "families": {n: {"level": self.family(n).level_name,
                             "error": self.family(n).error} for n in self.families},
            "seeds": list(self.seeds),
            "sensing": self.sensing,
            "disturbances": self.disturbances,
            "breakdown_factor": self.factor,
            "hover_baselines": [{"robot": r, "controller": c, "rms_position": p, "rms_yaw": y}
                                for (r, c), (p, y) in self.baselines.items()],
            "pairs": [list(p) for p in self.pairs],
            "skipped": [list(s) for s in self.skipped],
            "points": [{k: clean(v) for k, v in p.__dict__.items()} for p in self.points],
            "breakdowns": [
                {"robot": r, "controller": c, "family": f,
                 "breaks_down_at": lv,
                 "breaks_down_at_aggressiveness": None if lv is None else self._agg(f, lv),
                 "degrades_at": self.degradations[(r, c, f)],
                 "degrades_at_aggressiveness": None if self.degradations[(r, c, f)] is None
                 else self._agg(f, self.degradations[(r, c, f)]),
                 "degradation_threshold": self.threshold(r, c, f)}
                for (r, c, f), lv in self.breakdowns.items()
            ],
            "flights": [s.as_dict() for s in self.summaries],
            "wall_time_s": self.wall_time,
        }

    def _at(self, fam: str, level: float | None) -> str:
        return "-" if level is None else f"{level:g} ({self._agg(fam, level):.3g})"

    def _agg(self, fam: str, level: float) -> float:
        return next(p.aggressiveness for p in self.points if p.family == fam and p.level == level)

    def to_json(self, path) -> None:
        """Write :meth:`to_dict` to ``path``.

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file written.
        """
        with open(path, "w") as f:
            json.dump(self.to_dict(), f, indent=1)

    def table(self) -> str:
        """The comparison as a plain-text table (cm, deg, %)."""
        head = ("robot", "controller", "family", "level", "peak acc", "RMS err", "max err",
                "sat %", "effort", "crash %")
        rows = [head]
        for p in sorted(self.points, key=lambda p: (p.family, p.robot, p.controller,
                                                    p.aggressiveness)):
            scale, unit = (180 / math.pi, "°") if self.family(p.family).error == "yaw" else (
                100, " cm")
            rows.append((p.robot, p.controller, p.family, f"{p.level:g}",
                         f"{p.aggressiveness:.3g}", _num(p.rms_error * scale, unit),
                         _num(p.max_error * scale, unit), _num(100 * p.saturation, ""),
                         _num(p.effort, ""), f"{100 * p.crash_rate:.0f}"))
        w = [max(len(r[i]) for r in rows) for i in range(len(head))]
        lines = ["  ".join(c.rjust(w[i]) if i >= 3 else c.ljust(w[i])
                           for i, c in enumerate(r)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * x for x in w))
        lines.append("")
        lines.append(f"degrades: first level whose mean RMS error exceeds {self.factor:g} x the "
                     "pair's hover error [threshold]; breaks down: first level with >= 50 % "
                     f"crashes ({self.sensing} sensing, disturbances: {self.disturbances}); "
                     "levels with the peak reference acceleration:")
        cw = max([9] + [len(c) for _, c in self.pairs])  # controller column width
        for (r, c, f), lv in self.breakdowns.items():
            fam = self.family(f)
            thr = self.threshold(r, c, f)
            thr_s = f"{math.degrees(thr):.1f}°" if fam.error == "yaw" else f"{100 * thr:.2f} cm"

            lines.append(f"  {r:8s} {c:{cw}s} {f:10s} [{thr_s:>8s}] degrades at "
                         f"{self._at(f, self.degradations[(r, c, f)]):13s} breaks down at "
                         f"{self._at(f, lv)}")
        for r, c, why in self.skipped:
            lines.append(f"  {r:8s} {c:{cw}s} {why}")
        return "\n".join(lines)


def _num(x: float, unit: str) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f}{unit}"


#: Floors of the breakdown thresholds (m, rad).
MIN_POSITION_THRESHOLD = 0.005
MIN_YAW_THRESHOLD = math.radians(5.0)


def _latency_perturbation(robot_name: str, latency: float | None) -> tuple:
    """``FlightSpec.perturbation`` that sets the sensing latency to ``latency`` (s)."""
    if latency is None:
        return ()
    if not (math.isfinite(latency) and latency >= 0):
        raise MicroflightError(f"latency: must be finite and >= 0 s, got {latency}")
    nominal = make_robot(robot_name).sensing.latency
    if nominal <= 0:
        raise MicroflightError(f"latency: robot {robot_name!r} has no nominal latency to scale")
    return (("latency", latency / nominal),)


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
        Controller name -> its ``FlightSpec.gains`` (:func:`experiments.batch.frozen_gains`);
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
    from experiments.batch import perturbed_robot
    from experiments.paths import FLIGHT_TIME, SETTLE
    from trajgen import references

    ok, skipped, baselines = [], [], {}
    for r in robots:
        robot = perturbed_robot(r, _latency_perturbation(r, latency))
        for c in controllers:
            try:
                ctrl = spec_controller(r, c, (gains or {}).get(c, ()))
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
            baselines[(r, c)] = (float(np.linalg.norm(log.rms_position_error(SETTLE))),
                                 float(log.rms_yaw_error(SETTLE)))
    return ok, skipped, baselines


@accepts_conditions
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
        Sensing and the robots' arena disturbances (the old ``sensing="realistic"|"ideal"`` and
        ``disturbances="lab"|"none"`` keyword arguments are accepted too).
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
        raise MicroflightError("speeds: give a trajectory to fly at these speeds")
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
        raise MicroflightError("families: nothing to fly; give a family or a trajectory")
    levels = dict(levels or {})
    for k in levels:
        if k not in extra:
            family(k)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise MicroflightError("seeds: at least one seed is needed")
    if not (math.isfinite(factor) and factor > 1):
        raise MicroflightError(f"factor: must be a number above 1, got {factor}")
    frozen = {}
    for c, g in (gains or {}).items():
        name = registry.controller(c).name
        if name not in controllers:
            raise MicroflightError(f"gains: controller {c!r} is not compared "
                                   f"({', '.join(controllers)})")
        frozen[name] = frozen_gains(g)
        for r in robots:  # a field the controller lacks is an error, not a skipped pair
            try:
                nominal_controller(r, name)
            except (ValueError, TypeError, NotImplementedError):
                continue  # not buildable for this robot: flyable_pairs skips the pair
            spec_controller(r, name, frozen[name])
    if wind is not None:
        wind = tuple(float(w) for w in np.asarray(wind, dtype=float).reshape(-1))
        if len(wind) != 3 or not all(math.isfinite(w) for w in wind):
            raise MicroflightError(f"wind: expected three finite numbers (m/s), got {wind}")
    pairs, skipped, baselines = flyable_pairs(robots, controllers, conditions, latency=latency,
                                              gains=frozen, wind=wind)
    for r, c in pairs:
        if not registry.controller(c).tracks_yaw and any(f.error == "yaw" for f in fams):
            skipped.append((r, c, "yaw family not flown: the controller leaves the yaw angle "
                                  "free (Chirarattananon et al. 2014, Sec. III)"))
    specs = [
        FlightSpec(r, c, f.name, float(lv), s, conditions,
                   perturbation=_latency_perturbation(r, latency), path=extra.get(f.name),
                   gains=frozen.get(c, ()), wind=wind)
        for r, c in pairs
        for f in fams
        if registry.controller(c).tracks_yaw or f.error != "yaw"
        for lv in levels.get(f.name, f.default_levels)
        for s in seeds
    ]
    if not specs:  # every pair skipped: say why instead of an empty table
        why = "; ".join(f"{r} / {c}: {w}" for r, c, w in skipped) or "no pair given"
        raise MicroflightError(f"compare: nothing to fly ({why})")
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
    raise MicroflightError(f"trajectory: expected a PiecewisePolynomial or a file, got "
                           f"{type(trajectory).__name__}")


def _aggregate(summaries: list[FlightSummary], agg: dict,
               fams: dict[str, PathFamily]) -> list[ComparePoint]:
    groups: dict[tuple, list[FlightSummary]] = {}
    for s in summaries:
        sp = s.spec
        groups.setdefault((sp.robot, sp.controller, sp.family, sp.level), []).append(s)
    points = []
    for (r, c, f, lv), ss in groups.items():
        ok = [s for s in ss if not s.crashed]
        yaw = fams[f].error == "yaw"
        err = [s.rms_yaw if yaw else s.rms_position for s in ok]
        mx = [s.max_yaw if yaw else s.max_position for s in ok]
        points.append(ComparePoint(
            r, c, f, lv, agg[(f, lv)],
            float(np.mean(err)) if err else math.nan,
            float(np.max(mx)) if mx else math.nan,
            _nanmean([s.saturation for s in ss]),
            _nanmean([s.effort for s in ss]),
            sum(s.crashed for s in ss) / len(ss), len(ss),
            tuple(sorted({str(s.crash_reason) for s in ss if s.crashed})),
        ))
    return points


def _nanmean(x: list[float]) -> float:
    x = [v for v in x if math.isfinite(v)]
    return float(np.mean(x)) if x else math.nan


def _first_level(series: list[ComparePoint], threshold: float) -> float | None:
    """Level of the first point with >= 50 % crashes or an RMS error above ``threshold``."""
    for p in series:
        if p.crash_rate >= 0.5 or not (p.rms_error <= threshold):
            return p.level
    return None
