"""Compare controllers on paths made more aggressive step by step (issue #6, part 2).

:func:`compare` flies every (robot, controller) pair over every level of every path family
(:mod:`experiments.paths`) with several seeds, and returns a :class:`CompareResult`: per level the
mean RMS and the largest error, the saturation fraction, the control effort and the crash rate,
against the reference's peak acceleration; and where each controller breaks down.

A pair *breaks down* at the first level (from gentle to aggressive) where at least half of its
flights crash, or where the mean RMS error exceeds the threshold: ``position_threshold``
(default 3 cm, about one body length of either robot, the bound Chirarattananon et al. 2014,
Sec. V-B, use for a good hover) for position families, ``yaw_threshold`` (default 30 deg, a third
of the field of view Bena et al. 2022, Sec. IV-E, use for pointing) for the yaw family.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from experiments.batch import FlightSpec, FlightSummary, run_specs
from experiments.flights import CONTROLLERS, ROBOTS, check_sensing, make_robot, nominal_controller
from experiments.lab import disturbances as lab_disturbances
from experiments.paths import FAMILIES, family

DEFAULT_SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class ComparePoint:
    """Aggregate of the seeds of one (robot, controller, family, level).

    Errors are SI (m or rad, per the family's ``error``), means over flights that did not crash
    (``nan`` if all crashed); ``max_error`` is the largest over those flights.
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
    """Result of :func:`compare`."""

    points: list[ComparePoint]
    summaries: list[FlightSummary]
    pairs: list[tuple[str, str]]
    skipped: list[tuple[str, str, str]]
    families: tuple[str, ...]
    seeds: tuple[int, ...]
    sensing: str
    position_threshold: float
    yaw_threshold: float
    wall_time: float = 0.0
    breakdowns: dict[tuple[str, str, str], float | None] = field(default_factory=dict)

    def series(self, robot: str, controller: str, family_name: str) -> list[ComparePoint]:
        """The points of one pair on one family, from gentle to aggressive."""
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
            "families": {n: {"level": FAMILIES[n].level_name, "error": FAMILIES[n].error}
                         for n in self.families},
            "seeds": list(self.seeds),
            "sensing": self.sensing,
            "thresholds": {"position": self.position_threshold, "yaw": self.yaw_threshold},
            "pairs": [list(p) for p in self.pairs],
            "skipped": [list(s) for s in self.skipped],
            "points": [{k: clean(v) for k, v in p.__dict__.items()} for p in self.points],
            "breakdowns": [
                {"robot": r, "controller": c, "family": f, "level": lv,
                 "aggressiveness": None if lv is None else self._agg(f, lv)}
                for (r, c, f), lv in self.breakdowns.items()
            ],
            "flights": [s.as_dict() for s in self.summaries],
            "wall_time_s": self.wall_time,
        }

    def _agg(self, fam: str, level: float) -> float:
        return next(p.aggressiveness for p in self.points if p.family == fam and p.level == level)

    def to_json(self, path) -> None:
        """Write :meth:`to_dict` to ``path``."""
        with open(path, "w") as f:
            json.dump(self.to_dict(), f, indent=1)

    def table(self) -> str:
        """The comparison as a plain-text table (cm, deg, %)."""
        head = ("robot", "controller", "family", "level", "peak acc", "RMS err", "max err",
                "sat %", "effort", "crash %")
        rows = [head]
        for p in sorted(self.points, key=lambda p: (p.family, p.robot, p.controller,
                                                    p.aggressiveness)):
            scale, unit = (180 / math.pi, "°") if FAMILIES[p.family].error == "yaw" else (100,
                                                                                         " cm")
            rows.append((p.robot, p.controller, p.family, f"{p.level:g}",
                         f"{p.aggressiveness:.3g}", _num(p.rms_error * scale, unit),
                         _num(p.max_error * scale, unit), _num(100 * p.saturation, ""),
                         _num(p.effort, ""), f"{100 * p.crash_rate:.0f}"))
        w = [max(len(r[i]) for r in rows) for i in range(len(head))]
        lines = ["  ".join(c.rjust(w[i]) if i >= 3 else c.ljust(w[i])
                           for i, c in enumerate(r)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * x for x in w))
        lines.append("")
        lines.append("breakdown (first level with >= 50 % crashes or mean RMS error above "
                     f"{100 * self.position_threshold:g} cm / "
                     f"{math.degrees(self.yaw_threshold):g}°):")
        for (r, c, f), lv in self.breakdowns.items():
            fam = FAMILIES[f]
            where = ("none up to the hardest level" if lv is None else
                     f"{fam.level_name} = {lv:g} (peak acc {self._agg(f, lv):.3g})")
            lines.append(f"  {r:8s} {c:9s} {f:10s} {where}")
        for r, c, why in self.skipped:
            lines.append(f"  {r:8s} {c:9s} not flown: {why}")
        return "\n".join(lines)


def _num(x: float, unit: str) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f}{unit}"


#: Controllers that regulate the yaw angle. The single-loop controller drives the yaw *rate* to
#: zero and leaves the yaw angle free (Chirarattananon et al. 2014, Sec. III), so it is not flown
#: on the yaw family.
TRACKS_YAW = {"cascaded": True, "adaptive": False}
#: Length (s) of the hover that decides whether a controller can fly a robot at all.
HOVER_CHECK = 1.0


def flyable_pairs(robots: Sequence[str], controllers: Sequence[str], sensing: str = "realistic"):
    """Pairs whose controller holds a 1-s hover of the robot, and the others with the reason."""
    import plant
    from trajgen import references

    ok, skipped = [], []
    for r in robots:
        robot = make_robot(r)
        for c in controllers:
            try:
                ctrl = nominal_controller(r, c)
            except (ValueError, TypeError, NotImplementedError) as exc:
                skipped.append((r, c, str(exc).splitlines()[0]))
                continue
            log = plant.simulate(robot, ctrl, references.hover([0.0, 0.0, 0.15]), HOVER_CHECK,
                                 sensing=sensing, disturbances=lab_disturbances(r))
            if log.crashed:
                skipped.append((r, c, f"crashes in a {HOVER_CHECK:g}-s hover at "
                                      f"t = {log.t[-1]:.2f} s ({log.crash_reason})"))
            else:
                ok.append((r, c))
    return ok, skipped


def compare(
    *,
    robots: Sequence[str] = tuple(ROBOTS),
    controllers: Sequence[str] = tuple(CONTROLLERS),
    families: Sequence[str] = tuple(FAMILIES),
    levels: dict[str, Sequence[float]] | None = None,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    sensing: str = "realistic",
    disturbances: str = "lab",
    workers: int | None = 1,
    position_threshold: float = 0.03,
    yaw_threshold: float = math.radians(30.0),
    progress: Callable[[int, int], None] | None = None,
) -> CompareResult:
    """Fly both controllers on each robot over families of increasingly aggressive paths.

    Parameters
    ----------
    robots, controllers : sequence of str
        Short names (``"bee++"``, ``"robobee"``; ``"cascaded"``, ``"adaptive"``).
    families : sequence of str
        Path families of :data:`experiments.paths.FAMILIES`.
    levels : dict, optional
        ``family -> levels`` overriding the families' ``default_levels``.
    seeds : sequence of int
        Seeds flown at every level.
    sensing : {"realistic", "ideal"}
    disturbances : {"lab", "none"}
        The arena's random torque (:mod:`experiments.lab`) or none.
    workers : int or None
        Worker processes (``None``: all local cores).
    position_threshold, yaw_threshold : float
        Breakdown thresholds on the mean RMS error (m, rad).
    progress : callable, optional
        ``progress(done, total)`` after each flight.
    """
    start = time.perf_counter()
    check_sensing(sensing)
    fams = [family(f) for f in families]
    levels = dict(levels or {})
    for k in levels:
        family(k)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds: at least one seed is needed")
    if not (position_threshold > 0 and yaw_threshold > 0):
        raise ValueError("position_threshold, yaw_threshold: must be positive")
    lab_disturbances(robots[0] if robots else "bee++", disturbances)  # validates the mode
    pairs, skipped = flyable_pairs(robots, controllers, sensing)
    for r, c in pairs:
        if not TRACKS_YAW.get(c, True) and any(f.error == "yaw" for f in fams):
            skipped.append((r, c, "yaw family not flown: the controller leaves the yaw angle "
                                  "free (Chirarattananon et al. 2014, Sec. III)"))
    specs = [
        FlightSpec(r, c, f.name, float(lv), s, sensing, disturbances)
        for r, c in pairs
        for f in fams
        if TRACKS_YAW.get(c, True) or f.error != "yaw"
        for lv in levels.get(f.name, f.default_levels)
        for s in seeds
    ]
    summaries = run_specs(specs, workers=workers, progress=progress)
    agg = {(f.name, float(lv)): f.aggressiveness(lv)
           for f in fams for lv in levels.get(f.name, f.default_levels)}
    points = _aggregate(summaries, agg)
    result = CompareResult(points, summaries, pairs, skipped, tuple(f.name for f in fams), seeds,
                           sensing, position_threshold, yaw_threshold)
    for r, c in pairs:
        for f in fams:
            if not result.series(r, c, f.name):
                continue
            result.breakdowns[(r, c, f.name)] = _breakdown(result.series(r, c, f.name), f,
                                                           position_threshold, yaw_threshold)
    result.wall_time = time.perf_counter() - start
    return result


def _aggregate(summaries: list[FlightSummary], agg: dict) -> list[ComparePoint]:
    groups: dict[tuple, list[FlightSummary]] = {}
    for s in summaries:
        sp = s.spec
        groups.setdefault((sp.robot, sp.controller, sp.family, sp.level), []).append(s)
    points = []
    for (r, c, f, lv), ss in groups.items():
        ok = [s for s in ss if not s.crashed]
        yaw = FAMILIES[f].error == "yaw"
        err = [s.rms_yaw if yaw else s.rms_position for s in ok]
        mx = [s.max_yaw if yaw else s.max_position for s in ok]
        points.append(ComparePoint(
            r, c, f, lv, agg[(f, lv)],
            float(np.mean(err)) if err else math.nan,
            float(np.max(mx)) if mx else math.nan,
            float(np.nanmean([s.saturation for s in ss])) if ss else math.nan,
            float(np.nanmean([s.effort for s in ss])) if ss else math.nan,
            sum(s.crashed for s in ss) / len(ss), len(ss),
            tuple(sorted({str(s.crash_reason) for s in ss if s.crashed})),
        ))
    return points


def _breakdown(series: list[ComparePoint], fam, pos_thr: float, yaw_thr: float) -> float | None:
    thr = yaw_thr if fam.error == "yaw" else pos_thr
    for p in series:
        if p.crash_rate >= 0.5 or not (p.rms_error <= thr):
            return p.level
    return None
