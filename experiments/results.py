"""Result types of the scenarios: flight logs, metrics, and the paper's number next to ours.

Metrics are stored in SI units (``value``); the paper unit is used only when a metric is shown
(``Metric.ours`` and the printed tables).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from experiments.conditions import FlightConditions
from experiments.papers.paper_values import PaperValue, is_calibrated, paper_value

#: Paper unit -> factor that converts the SI value into it.
UNIT_SCALE: dict[str, float] = {
    "cm": 100.0,
    "deg": 180.0 / math.pi,
    "ms": 1000.0,
    "deg/s": 180.0 / math.pi,
    "rad/s^2": 1.0,
    "%": 100.0,
    "": 1.0,
    "N m": 1.0,
    "1e-7 N m": 1e7,
    "s": 1.0,
}


@dataclass(frozen=True)
class Metric:
    """One measured number of a scenario.

    Attributes
    ----------
    name : str
        Key, e.g. ``"rms_x"``; the same key as in :data:`experiments.papers.paper_values.PAPER`.
    value : float
        Our value in SI units (m, rad, s, rad/s, rad/s^2; fractions for ``%``).
    unit : str
        Paper unit used for display (a key of :data:`UNIT_SCALE`).
    description : str
        What was measured and over which interval.
    paper : PaperValue or None
        The paper's number, if it reports one.
    """

    name: str
    value: float
    unit: str
    description: str = ""
    paper: PaperValue | None = None

    @property
    def ours(self) -> float:
        """Our value in the paper unit."""
        return self.value * UNIT_SCALE[self.unit]


@dataclass
class ScenarioResult:
    """What a scenario returns: its flights, its metrics and the papers' numbers.

    Attributes
    ----------
    scenario : str
        Registry name, e.g. ``"bena_hover"``.
    description : str
        One line: what was flown.
    robot, controller : str
        Names of the robot and the controller.
    conditions : FlightConditions
        Sensing and arena disturbances flown (also readable as ``.sensing`` and
        ``.disturbances``).
    logs : list
        One ``plant.FlightLog`` per seed.
    metrics : dict[str, Metric]
        Mean over the seeds of each metric.
    seeds : tuple[int, ...]
        Seeds flown.
    wall_time : float
        Seconds the scenario took to run.
    extra : dict
        Scenario-specific data used by figures (e.g. the trajectory flown).
    """

    scenario: str
    description: str
    robot: str
    controller: str
    conditions: FlightConditions
    logs: list[Any]
    metrics: dict[str, Metric]
    seeds: tuple[int, ...]
    wall_time: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def sensing(self) -> str:
        """``conditions.sensing``: ``"realistic"`` or ``"ideal"``."""
        return self.conditions.sensing

    @property
    def disturbances(self) -> str:
        """``conditions.disturbances``: ``"lab"`` or ``"none"``."""
        return self.conditions.disturbances

    @property
    def crashed(self) -> bool:
        """Whether any of the flights crashed."""
        return any(log.crashed for log in self.logs)

    def rows(self) -> list[dict[str, Any]]:
        """Rows ``{"scenario", "robot", "controller", "metric", "unit", "ours", "paper",
        "calibrated"}``.

        ``ours`` and ``paper`` are in the paper unit; ``paper`` is ``None`` where the paper
        reports no number; ``calibrated`` is True where the row was used to size a model
        parameter (:data:`experiments.papers.paper_values.CALIBRATED`): a fit, not a prediction.
        """
        out = []
        for m in self.metrics.values():
            out.append(
                {
                    "scenario": self.scenario,
                    "robot": self.robot,
                    "controller": self.controller,
                    "metric": m.name,
                    "unit": m.unit,
                    "ours": _finite_or_none(m.ours),
                    "paper": None if m.paper is None else m.paper.value,
                    "calibrated": is_calibrated(self.scenario, m.name),
                }
            )
        if self.crashed:
            reasons = sorted({str(log.crash_reason) for log in self.logs if log.crashed})
            out.append(
                {
                    "scenario": self.scenario,
                    "robot": self.robot,
                    "controller": self.controller,
                    "metric": "crashed: " + "; ".join(reasons),
                    "unit": "",
                    "ours": float(sum(log.crashed for log in self.logs)),
                    "paper": 0.0,
                    "calibrated": False,
                }
            )
        return out


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def make_metrics(
    scenario: str, values: dict[str, tuple[list[float], str, str]]
) -> dict[str, Metric]:
    """Metrics averaged over seeds, each with the paper's number attached.

    Parameters
    ----------
    scenario : str
        Scenario key in :data:`experiments.papers.paper_values.PAPER`.
    values : dict
        ``name -> (per-seed SI values, paper unit, description)``.
    """
    out = {}
    for name, (per_seed, unit, desc) in values.items():
        finite = [v for v in per_seed if math.isfinite(v)]
        mean = sum(finite) / len(finite) if finite else math.nan
        out[name] = Metric(name, mean, unit, desc, paper_value(scenario, name))
    return out


def scenario_result(
    name: str,
    description: str,
    *,
    robot: str,
    controller: str,
    logs: list,
    values: dict[str, tuple[list[float], str, str]],
    seeds: Sequence[int],
    conditions: FlightConditions,
    start: float,
    extra: dict | None = None,
) -> ScenarioResult:
    """A :class:`ScenarioResult` from a scenario's flights and per-seed values.

    Parameters
    ----------
    name, description : str
        Scenario key and one line of what was flown.
    robot, controller : str
        Names of the robot and the controller.
    logs : list of plant.FlightLog
        One per seed.
    values : dict
        As for :func:`make_metrics`.
    seeds : sequence of int
        Seeds flown.
    conditions : FlightConditions
        Sensing and disturbances flown.
    start : float
        The ``time.perf_counter()`` reading taken when the scenario started (its wall time is
        measured up to now).
    extra : dict, optional
        Scenario-specific data for figures.

    Returns
    -------
    ScenarioResult
        The result.
    """
    return ScenarioResult(
        scenario=name,
        description=description,
        robot=robot,
        controller=controller,
        conditions=conditions,
        logs=logs,
        metrics=make_metrics(name, values),
        seeds=tuple(int(s) for s in seeds),
        wall_time=time.perf_counter() - start,
        extra=extra or {},
    )


def prediction_summary(rows: list[dict[str, Any]], tolerance: float = 0.3) -> tuple[int, int]:
    """How many predictions lie within ``tolerance`` of the paper's value.

    Parameters
    ----------
    rows : list of dict
        Reproduce rows (:meth:`ScenarioResult.rows`).
    tolerance : float
        Relative tolerance (0.3: ± 30 %).

    Returns
    -------
    (int, int)
        ``(within, predictions)``: the predictions are the rows with a paper value that are not
        ``calibrated`` (crash rows excluded); a missing "ours" counts as outside.
    """
    preds = [r for r in rows if r.get("paper") is not None and not r.get("calibrated")
             and not str(r["metric"]).startswith("crashed")]
    within = sum(r["ours"] is not None
                 and abs(r["ours"] - r["paper"]) <= tolerance * abs(r["paper"]) for r in preds)
    return within, len(preds)


def format_rows(rows: list[dict[str, Any]]) -> str:
    """A plain-text table of reproduce rows, ours next to the paper's.

    Parameters
    ----------
    rows : list of dict
        Rows of :meth:`ScenarioResult.rows`.
    """
    head = ("scenario", "robot", "controller", "metric", "unit", "ours", "paper", "calibrated")
    cells = [head]
    for r in rows:
        cells.append(
            (
                r["scenario"],
                r["robot"],
                r["controller"],
                r["metric"],
                r["unit"],
                _fmt(r["ours"]),
                _fmt(r["paper"]),
                "yes" if r.get("calibrated") else "",
            )
        )
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = []
    for k, c in enumerate(cells):
        lines.append(
            "  ".join(
                s.rjust(w) if 5 <= i < 7 else s.ljust(w)
                for i, (s, w) in enumerate(zip(c, widths, strict=True))
            ).rstrip()
        )
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.2f}"
