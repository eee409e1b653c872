"""The result of :func:`experiments.compare`: points, table, JSON and breakdown levels.

A :class:`ComparePoint` aggregates the seeds of one (robot, controller, family, level); an
:class:`experiments.CompareResult` holds the points with every flight, the pairs flown and
skipped, the hover baselines and the levels where each pair degrades and breaks down (as the
docstring of the module ``experiments.compare`` defines them), and shows them as a plain-text
table or JSON.  ``_aggregate`` groups the flights into points, ``_first_level`` finds the level
where a series degrades or breaks down.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from experiments.conditions import FlightConditions
from experiments.paths import PathFamily, family
from experiments.pipeline import FlightSummary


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
        Mean fraction of saturated samples (of a crashed flight: up to its crash).
    effort : float
        Mean normalized control effort (of a crashed flight: up to its crash).
    crash_rate : float
        Fraction of the flights that crashed.
    n_flights : int
        Number of flights (seeds).
    crash_reasons : tuple of str
        Distinct crash reasons.
    limit_excess : float
        Largest relative excess of a command over the robot's actuator limits in any of the
        flights (``FlightSummary.limit_excess``; 0: the limits held on every logged command).
    qp_fallbacks : int
        Steps of all the flights where the controller's QP failed and it fell back (MPC only;
        0 for the others).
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
    limit_excess: float = math.nan
    qp_fallbacks: int = 0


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
        lines.append("actuator limits (largest command excess over the robot's limits, "
                     "relative; QP fallback steps):")
        for r, c in self.pairs:
            pts = [p for p in self.points if (p.robot, p.controller) == (r, c)]
            ex = [p.limit_excess for p in pts if math.isfinite(p.limit_excess)]
            held = "-" if not ex else ("held" if max(ex) == 0 else f"exceeded by {max(ex):.3g}")
            fb = sum(p.qp_fallbacks for p in pts)
            lines.append(f"  {r:8s} {c:{cw}s} {held}" + (f", {fb} fallback steps" if fb else ""))
        return "\n".join(lines)


def _num(x: float, unit: str) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f}{unit}"


#: Floors of the breakdown thresholds (m, rad).
MIN_POSITION_THRESHOLD = 0.005
MIN_YAW_THRESHOLD = math.radians(5.0)


def _aggregate(summaries: list[FlightSummary], agg: dict,
               fams: dict[str, PathFamily]) -> list[ComparePoint]:
    groups: dict[tuple, list[FlightSummary]] = {}
    for s in summaries:
        sp = s.spec
        groups.setdefault((sp.robot, sp.controller, sp.path, sp.level), []).append(s)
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
            _nanmean([s.flown("saturation") for s in ss]),
            _nanmean([s.flown("effort") for s in ss]),
            sum(s.crashed for s in ss) / len(ss), len(ss),
            tuple(sorted({str(s.crash_reason) for s in ss if s.crashed})),
            _nanmax([s.limit_excess for s in ss]),
            int(sum(s.qp_fallbacks for s in ss if math.isfinite(s.qp_fallbacks))),
        ))
    return points


def _nanmax(x: list[float]) -> float:
    x = [v for v in x if not math.isnan(v)]
    return float(max(x)) if x else math.nan


def _nanmean(x: list[float]) -> float:
    x = [v for v in x if math.isfinite(v)]
    return float(np.mean(x)) if x else math.nan


def _first_level(series: list[ComparePoint], threshold: float) -> float | None:
    """Level of the first point with >= 50 % crashes or an RMS error above ``threshold``."""
    for p in series:
        if p.crash_rate >= 0.5 or not (p.rms_error <= threshold):
            return p.level
    return None
