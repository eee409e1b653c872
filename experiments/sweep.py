"""Monte Carlo sweeps: one path flown many times over seeds and perturbed robot parameters.

A sweep is a campaign without a grid (:func:`experiments.campaign`): the controller is the one
designed for the nominal robot (a model error, as in a real set-up); sample ``j`` draws its
flight seed and every varied parameter's factor ``1 + spread * u`` (``u`` uniform on [-1, 1])
from ``numpy.random.SeedSequence([seed, j])``; the same arguments give the same sweep bit for
bit, on any number of workers or machines.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from experiments.conditions import FlightConditions
from experiments.paths import CAMPAIGN_FAMILIES, family
from experiments.pipeline import FlightSummary
from experiments.registry import DEFAULT_CONTROLLER, DEFAULT_ROBOT

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class SweepResult:
    """Result of :func:`sweep` or of any campaign: every flight's summary and the
    statistics over them (SI), and the text ``microflight sweep`` prints.

    :meth:`of_campaign` builds it from a campaign's table; :meth:`table` (the statistics) and
    :meth:`point_table` (one line per grid point) are the terminal's text.

    Attributes
    ----------
    summaries : list of FlightSummary
        One per flight, in sample order.
    robot, controller : str
        Registry names of the robot and the controller flown.
    family : str
        Path family (a key of :data:`experiments.paths.CAMPAIGN_FAMILIES`).
    level : float
        The family's level flown (its aggressiveness parameter, with the unit its
        ``level_name`` gives: a maneuver duration in s, a frequency in rad/s, or a speed
        factor).
    vary : dict of str to float
        Parameter -> relative spread of its random factor ``1 + spread * u``, ``u`` uniform on
        [-1, 1] (dimensionless; e.g. ``{"mass": 0.1}``: +-10 %).
    wall_time : float
        Wall-clock time of the whole sweep, s.
    frame : pandas.DataFrame or None
        The campaign table (:func:`experiments.campaign`), one row a flight.
    path_label : str or None
        Name of a path that is not a family level (a trajectory file), shown by ``table()``.
    grid : tuple of str
        The campaign's grid axes (empty for a plain sweep), the columns of
        :meth:`point_table`.
    """

    summaries: list[FlightSummary]
    robot: str
    controller: str
    family: str
    level: float
    vary: dict[str, float]
    wall_time: float = 0.0
    frame: pd.DataFrame | None = None
    path_label: str | None = None
    grid: tuple[str, ...] = ()

    @classmethod
    def of_campaign(cls, frame: pd.DataFrame, wall_time: float = 0.0,
                    path_label: str | None = None) -> SweepResult:
        """The result of a campaign's table (:func:`experiments.campaign`): one summary per
        row, its spec the campaign's flight of that number.

        Parameters
        ----------
        frame : pandas.DataFrame
            The campaign's rows, with the campaign's arguments in ``frame.attrs["campaign"]``
            (as :func:`experiments.campaign` returns it).
        wall_time : float
            Wall-clock time of the campaign, s.
        path_label : str, optional
            How to name a trajectory file in :meth:`table` (default its path).

        Returns
        -------
        SweepResult
            Summaries in row order.
        """
        from experiments.campaigns.spec import CampaignSpec

        spec = CampaignSpec.from_json(frame.attrs["campaign"])
        flights = spec.flights()
        summaries = [FlightSummary.from_row(row, flights[int(row["flight"])])
                     for row in frame.to_dict("records")]
        own = spec.level is None  # a trajectory file: measured as the waypoints family is
        return cls(summaries, spec.robot, spec.controller, "waypoints" if own else spec.path,
                   math.nan if own else spec.level, dict(spec.vary), wall_time, frame,
                   (path_label or spec.path) if own else None, tuple(k for k, _ in spec.grid))

    @property
    def crash_rate(self) -> float:
        """Fraction of flights that crashed (or raised)."""
        return sum(s.failed for s in self.summaries) / len(self.summaries)

    def _error_kind(self) -> tuple[str, float, str]:
        """``(metric, display factor, unit)`` of the family's error (cm or deg)."""
        if CAMPAIGN_FAMILIES[self.family].error == "yaw":
            return "rms_yaw", 180 / math.pi, "deg"
        return "rms_position", 100.0, "cm"

    def errors(self) -> np.ndarray:
        """The family's RMS error (m or rad) of each flight that did not crash."""
        metric = self._error_kind()[0]
        return np.array([getattr(s, metric) for s in self.summaries if not s.failed])

    def statistics(self) -> dict[str, float]:
        """Mean, standard deviation, median, 95th percentile and worst RMS error, crash rate."""
        e = self.errors()
        stats = {"n": float(len(self.summaries)), "crash_rate": self.crash_rate}
        if e.size:
            stats.update(mean=float(e.mean()), std=float(e.std(ddof=1)) if e.size > 1 else 0.0,
                         median=float(np.median(e)), p95=float(np.percentile(e, 95)),
                         worst=float(e.max()))
        return stats

    def table(self) -> str:
        """Statistics as text (cm or deg)."""
        _, scale, unit = self._error_kind()
        s = self.statistics()
        vary = ", ".join(f"{k} ±{100 * v:g} %" for k, v in self.vary.items()) or "nothing"
        lines = [
            f"{self.robot} / {self.controller} on "
            f"{self.path_label or f'{self.family} at level {self.level:g}'} "
            f"({len(self.summaries)} flights, varied: {vary}, {self.wall_time:.1f} s)",
            f"  crash rate           {100 * s['crash_rate']:.1f} %",
        ]
        for k in ("mean", "std", "median", "p95", "worst"):
            if k in s:
                lines.append(f"  RMS error {k:10s} {s[k] * scale:.3f} {unit}")
        reasons = counted_reasons(str(x.why) for x in self.summaries if x.failed)
        if reasons:
            lines.append("  crash reasons: " + ", ".join(f"{r} × {n}" for r, n in reasons))
        return "\n".join(lines)

    def point_table(self) -> str:
        """Per grid point: the grid values (display units,
        :func:`experiments.campaigns.spec.display_unit`), flights, crash rate, the median and
        90th percentile of the family's RMS error over the flights that flew, and the counted
        crash reasons; ``""`` without a grid.
        """
        from experiments.campaigns.spec import display_unit

        if not self.grid:
            return ""
        metric, scale, unit = self._error_kind()
        units = [display_unit(g) for g in self.grid]
        heads = [f"{g} ({u})" if u else g for g, (u, _) in zip(self.grid, units, strict=True)]
        width = [max(10, len(h)) for h in heads]
        lines = ["  " + "  ".join(f"{h:>{w}s}" for h, w in zip(heads, width, strict=True))
                 + f"  {'flights':>7s}  {'crash %':>7s}  {'p50 ' + unit:>9s}  "
                 + f"{'p90 ' + unit:>9s}  crash reasons"]
        points: dict[int, list[FlightSummary]] = {}
        for s in self.summaries:
            points.setdefault(s.spec.point, []).append(s)
        for _, part in sorted(points.items()):
            values = dict(part[0].spec.parameters)
            e = np.array([getattr(s, metric) for s in part if not s.failed], dtype=float)
            e = e[np.isfinite(e)] * scale
            p50, p90 = (np.percentile(e, q) if e.size else math.nan for q in (50, 90))
            failed = sum(s.failed for s in part)
            reasons = ", ".join(f"{r} × {n}" for r, n in
                                counted_reasons(str(s.why) for s in part if s.failed))
            lines.append("  " + "  ".join(f"{values[g] * f:{w}.6g}" for g, (_, f), w
                                          in zip(self.grid, units, width, strict=True))
                         + f"  {len(part):7d}  {100 * failed / len(part):7.1f}  {p50:9.3f}  "
                         + f"{p90:9.3f}" + (f"  {reasons}" if reasons else ""))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-friendly result (SI units)."""
        return {"robot": self.robot, "controller": self.controller, "family": self.family,
                "level": self.level, "vary": self.vary, "statistics": self.statistics(),
                "flights": [s.as_dict() for s in self.summaries], "wall_time_s": self.wall_time}


def sweep(
    *,
    robot: str = DEFAULT_ROBOT,
    controller: str = DEFAULT_CONTROLLER,
    family_name: str = "infinity",
    level: float | None = None,
    samples: int = 16,
    vary: Mapping[str, float] | None = None,
    seed: int = 0,
    conditions: FlightConditions = FlightConditions(),
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | None = None,
    resume: bool = False,
) -> SweepResult:
    """Fly one path ``samples`` times with fresh seeds and perturbed robot parameters.

    Parameters
    ----------
    robot, controller : str
        Registry names (``"bee++"``/``"robobee"``, ``"cascaded"``/``"adaptive"``).
    family_name : str
        Path family (:data:`experiments.paths.CAMPAIGN_FAMILIES`).
    level : float, optional
        Family level; default the family's first (gentlest) default level.
    samples : int
        Number of flights.
    vary : mapping, optional
        Parameter -> relative spread (e.g. ``{"mass": 0.1, "inertia": 0.2, "latency": 0.5}``;
        the names of :mod:`experiments.campaigns.spec`).
    seed : int
        Base seed.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    workers : int or None
        Local worker processes (``None``: all local cores; ``1``: this process).
    scheduler : str, optional
        Address of an existing Dask scheduler.
    out : str, optional
        Directory of the campaign table (:func:`experiments.campaign`).
    resume : bool
        Fly only the flights not yet in ``out``.
    """
    from experiments.campaigns import campaign

    start = time.perf_counter()
    fam = family(family_name, CAMPAIGN_FAMILIES)
    level = fam.default_levels[0] if level is None else float(level)
    frame = campaign(fam.name, robot=robot, controller=controller, level=level, vary=vary,
                     samples=samples, seed=seed, conditions=conditions,
                     workers=workers, scheduler=scheduler, out=out, resume=resume)
    return SweepResult.of_campaign(frame, time.perf_counter() - start)


def crash_kind(reason: str) -> str:
    """What a crash reason or a flight's error says, without its time or details:
    ``"attitude past 90 deg at t = 1.2345 s"`` -> ``"attitude past 90°"``, ``"InvalidInput:
    mass: ..."`` -> ``"raised InvalidInput"``.

    Parameters
    ----------
    reason : str
        A ``crash_reason`` (:mod:`plant`) or an ``error`` of a campaign row.

    Returns
    -------
    str
        The kind.
    """
    kind, at, _ = reason.partition(" at t = ")
    if at:
        return kind.replace(" 90 deg", " 90°")
    head, sep, _ = reason.partition(":")
    return f"raised {head}" if sep and head.isidentifier() else reason


def counted_reasons(reasons) -> list[tuple[str, int]]:
    """``[(kind, count), ...]`` of crash reasons (:func:`crash_kind`), the commonest first.

    Parameters
    ----------
    reasons : iterable of str
        Crash reasons or errors.

    Returns
    -------
    list of (str, int)
        Each kind and how many flights it ended.
    """
    from collections import Counter

    counts = Counter(crash_kind(r) for r in reasons)
    return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
