"""Monte Carlo sweeps: one path flown many times over seeds and perturbed robot parameters.

The controller is always the one designed for the nominal robot (a model error, as in a real
set-up). Sample ``i`` flies with seed ``seed + i`` (sensing noise, disturbances) and with every
varied robot parameter multiplied by ``1 + spread * u``, ``u`` uniform on [-1, 1] drawn from
``numpy.random.default_rng(seed + i)``; the same arguments give the same sweep bit for bit.
Flights run on the local cores (:func:`experiments.batch.run_specs`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from experiments.batch import FlightSpec, FlightSummary, perturbed_robot, run_specs
from experiments.conditions import FlightConditions, accepts_conditions
from experiments.paths import FAMILIES, family
from experiments.registry import DEFAULT_CONTROLLER, DEFAULT_ROBOT, make_controller
from microflight import MicroflightError


@dataclass
class SweepResult:
    """Result of :func:`sweep`: every flight's summary and the statistics over them (SI)."""

    summaries: list[FlightSummary]
    robot: str
    controller: str
    family: str
    level: float
    vary: dict[str, float]
    wall_time: float = 0.0

    @property
    def crash_rate(self) -> float:
        """Fraction of flights that crashed."""
        return sum(s.crashed for s in self.summaries) / len(self.summaries)

    def errors(self) -> np.ndarray:
        """The family's RMS error (m or rad) of each flight that did not crash."""
        yaw = FAMILIES[self.family].error == "yaw"
        return np.array([s.rms_yaw if yaw else s.rms_position
                         for s in self.summaries if not s.crashed])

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
        yaw = FAMILIES[self.family].error == "yaw"
        scale, unit = (180 / math.pi, "deg") if yaw else (100.0, "cm")
        s = self.statistics()
        vary = ", ".join(f"{k} ±{100 * v:g} %" for k, v in self.vary.items()) or "nothing"
        lines = [
            f"{self.robot} / {self.controller} on {self.family} at level {self.level:g} "
            f"({len(self.summaries)} flights, varied: {vary}, {self.wall_time:.1f} s)",
            f"  crash rate           {100 * s['crash_rate']:.1f} %",
        ]
        for k in ("mean", "std", "median", "p95", "worst"):
            if k in s:
                lines.append(f"  RMS error {k:10s} {s[k] * scale:.3f} {unit}")
        reasons = sorted({str(x.crash_reason) for x in self.summaries if x.crashed})
        if reasons:
            lines.append("  crash reasons: " + "; ".join(reasons))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-friendly result (SI units)."""
        return {"robot": self.robot, "controller": self.controller, "family": self.family,
                "level": self.level, "vary": self.vary, "statistics": self.statistics(),
                "flights": [s.as_dict() for s in self.summaries], "wall_time_s": self.wall_time}


def perturbations(vary: Mapping[str, float], samples: int, seed: int):
    """Sample ``i``'s factors ``((name, 1 + spread * u), ...)``, ``u ~ U[-1, 1]``."""
    out = []
    for i in range(samples):
        rng = np.random.default_rng(seed + i)
        out.append(tuple((k, float(1.0 + v * rng.uniform(-1.0, 1.0))) for k, v in vary.items()))
    return out


@accepts_conditions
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
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Fly one path ``samples`` times with fresh seeds and perturbed robot parameters.

    Parameters
    ----------
    robot, controller : str
        Registered names (:mod:`experiments.registry`).
    family_name : str
        Path family (:data:`experiments.paths.FAMILIES`).
    level : float, optional
        Family level; default the family's first (gentlest) default level.
    samples : int
        Number of flights.
    vary : mapping, optional
        Robot parameter -> relative spread (e.g. ``{"mass": 0.1, "inertia": 0.2,
        "latency": 0.5}``); ``latency`` scales the sensing latency.
    seed : int
        Base seed.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances (``sensing=``/``disturbances=`` strings are
        accepted too).
    workers : int or None
        Worker processes (``None``: all local cores).
    progress : callable, optional
        ``progress(done, total)`` after each flight.

    Returns
    -------
    SweepResult
        Every flight's summary and the statistics.
    """
    start = time.perf_counter()
    fam = family(family_name)
    level = fam.default_levels[0] if level is None else float(level)
    fam.build(level)
    if int(samples) < 1:
        raise MicroflightError(f"samples: must be at least 1, got {samples}")
    vary = dict(vary or {})
    for k, v in vary.items():
        if not (math.isfinite(v) and 0 <= v < 1):
            raise MicroflightError(f"vary: spread of {k!r} must lie in [0, 1), got {v}")
    perturbed_robot(robot, tuple((k, 1.0) for k in vary))  # validates names
    make_controller(controller, perturbed_robot(robot))
    conditions.disturbances_for(perturbed_robot(robot))  # a robot without an arena raises here
    specs = [FlightSpec(robot, controller, fam.name, level, seed + i, conditions, pert, i)
             for i, pert in enumerate(perturbations(vary, int(samples), seed))]
    summaries = run_specs(specs, workers=workers, progress=progress)
    return SweepResult(summaries, robot, controller, fam.name, level, vary,
                       time.perf_counter() - start)
