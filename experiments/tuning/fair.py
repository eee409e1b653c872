"""A fair comparison: every controller of a robot tuned by the same rules, judged on held-out
paths.

Each controller the robot can fly is tuned (:func:`experiments.tuning.tune`) with the same
method, budget, seeds, stability gate and training levels of one path family; then the
comparison (:func:`experiments.compare`) flies every controller on the held-out levels of that
family -- levels none of them was tuned on, with seeds none of them was tuned with -- once with
the designed gains and once with the tuned ones.  The verdict is the ordering of the
controllers by their held-out error before and after tuning.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from experiments.compare_result import CompareResult
from experiments.conditions import FlightConditions
from experiments.tuning.result import TuneResult
from microflight import InvalidInput

__all__ = ["FairComparison", "fair_comparison"]


@dataclass(frozen=True)
class FairComparison:
    """Designed and tuned gains of every controller on the held-out levels.

    Attributes
    ----------
    robot, family : str
        The robot and the path family.
    train_levels, held_out_levels : tuple of float
        Levels tuned on, and levels judged on.
    tuned : dict
        Controller -> its :class:`TuneResult`.
    designed, after : CompareResult
        The held-out comparison with the designed gains, and with the tuned gains.
    skipped : tuple of (str, str)
        Controllers not tuned, with the reason.
    """

    robot: str
    family: str
    train_levels: tuple[float, ...]
    held_out_levels: tuple[float, ...]
    tuned: dict[str, TuneResult]
    designed: CompareResult
    after: CompareResult
    skipped: tuple[tuple[str, str], ...] = ()

    def held_out_error(self, controller: str, tuned: bool) -> float:
        """Mean over the held-out levels of the mean RMS error (m, or rad for a yaw family);
        NaN when a level crashed every flight.

        Parameters
        ----------
        controller : str
            A registered controller name of the comparison.
        tuned : bool
            With the tuned gains (else the designed ones).
        """
        res = self.after if tuned else self.designed
        pts = res.series(self.robot, controller, self.family)
        vals = [p.rms_error for p in pts]
        return float(np.mean(vals)) if vals and all(np.isfinite(vals)) else math.nan

    def ranking(self, tuned: bool) -> list[str]:
        """The controllers from the lowest held-out error to the highest (crashed last).

        Parameters
        ----------
        tuned : bool
            With the tuned gains (else the designed ones).
        """
        def key(c: str) -> float:
            e = self.held_out_error(c, tuned)
            return math.inf if math.isnan(e) else e

        return sorted(self.tuned, key=key)

    def table(self) -> str:
        """The comparison as text: per controller, held-out error and breakdown level with
        the designed and the tuned gains, the training improvement and the gate's verdict."""
        scale, unit = (180 / math.pi, "deg") if self._yaw() else (100.0, "cm")
        lines = [f"# fair comparison on {self.robot}: {self.family} family, tuned on levels "
                 f"{', '.join(f'{v:g}' for v in self.train_levels)}, judged on held-out levels "
                 f"{', '.join(f'{v:g}' for v in self.held_out_levels)}",
                 f"| controller | held-out RMS {unit}: designed | tuned | breakdown level: "
                 "designed | tuned | training improvement | tuned gains |",
                 "| --- | --- | --- | --- | --- | --- | --- |"]
        for c, res in self.tuned.items():
            d, t = (self.held_out_error(c, x) for x in (False, True))
            bd = self.designed.breakdowns.get((self.robot, c, self.family))
            bt = self.after.breakdowns.get((self.robot, c, self.family))
            lines.append(f"| {c} | {_num(d, scale)} | {_num(t, scale)} | {_lvl(bd)} | "
                         f"{_lvl(bt)} | {res.train.improvement:.2f}x | "
                         f"{res.verdict.describe()} |")
        for c, why in self.skipped:
            lines.append(f"| {c} | not tuned: {why} | | | | | |")
        before, after = self.ranking(False), self.ranking(True)
        lines.append("")
        lines.append(f"ranking on held-out paths, designed gains: {' < '.join(before)}")
        lines.append(f"ranking on held-out paths, tuned gains:    {' < '.join(after)}")
        lines.append("the ranking " + ("survives tuning" if before == after else
                                       "changes with tuning"))
        return "\n".join(lines)

    def _yaw(self) -> bool:
        from experiments.paths import FAMILIES

        return FAMILIES[self.family].error == "yaw"


def _num(x: float, scale: float) -> str:
    return "crashed" if math.isnan(x) else f"{scale * x:.3f}"


def _lvl(x) -> str:
    return "none" if x is None else f"{x:g}"


def fair_comparison(robot: str, family: str, train_levels: Sequence[float],
                    held_out_levels: Sequence[float], *,
                    controllers: Sequence[str] | None = None, method: str = "gradient",
                    budget: int = 40, seeds: Sequence[int] = (0, 1),
                    held_out_seeds: Sequence[int] = (10, 11, 12), gate: str = "robust",
                    conditions: FlightConditions | None = None,
                    workers: int | None = 1) -> FairComparison:
    """Tune every controller of ``robot`` alike, then compare them on held-out levels.

    Parameters
    ----------
    robot : str
        Registry name.
    family : str
        A path family of :data:`experiments.paths.FAMILIES`.
    train_levels, held_out_levels : sequence of float
        Levels tuned on, and levels judged on (must not overlap).
    controllers : sequence of str, optional
        Controllers (default every registered one that can fly ``robot`` and the family).
    method, budget, seeds, gate
        As for :func:`experiments.tuning.tune`, the same for every controller.
    held_out_seeds : sequence of int
        Seeds of the held-out flights (none of the training seeds).
    conditions : FlightConditions, optional
        Sensing and disturbances of every flight.
    workers : int or None
        Workers of the comparison (and of the bayes method).

    Returns
    -------
    FairComparison
    """
    from experiments.compare import compare
    from experiments.paths import FAMILIES
    from experiments.registry import controller as entry
    from experiments.registry import controller_names
    from experiments.tuning.api import tune

    if family not in FAMILIES:
        raise InvalidInput(f"family: unknown path family {family!r}; choose one of "
                           f"{', '.join(FAMILIES)}")
    train, test = tuple(map(float, train_levels)), tuple(map(float, held_out_levels))
    if not train or not test:
        raise InvalidInput("train_levels and held_out_levels: both need at least one level")
    if set(train) & set(test):
        raise InvalidInput(f"held_out_levels: {sorted(set(train) & set(test))} are also "
                           "training levels")
    if set(seeds) & set(held_out_seeds):
        raise InvalidInput("held_out_seeds: must differ from the training seeds")
    conditions = conditions or FlightConditions()
    names = list(controllers) if controllers is not None else list(controller_names())
    yaw = FAMILIES[family].error == "yaw"
    tuned: dict[str, TuneResult] = {}
    skipped = []
    for c in names:
        if yaw and not entry(c).tracks_yaw:
            skipped.append((c, "leaves yaw free by design"))
            continue
        try:
            tuned[c] = tune(robot, c, [(family, v) for v in train], method=method,
                            budget=budget, seeds=seeds, gate=gate, conditions=conditions,
                            workers=workers)
        except (InvalidInput, TypeError, NotImplementedError) as exc:
            skipped.append((c, str(exc).splitlines()[0]))
    if not tuned:
        raise InvalidInput(f"controllers: none of {', '.join(names)} could be tuned on "
                           f"{robot}: " + "; ".join(f"{c}: {w}" for c, w in skipped))
    common = dict(robots=[robot], controllers=list(tuned), families=[family],
                  levels={family: test}, seeds=tuple(held_out_seeds), conditions=conditions,
                  workers=workers)
    designed = compare(**common)
    after = compare(**common, gains={c: r.gains for c, r in tuned.items()})
    return FairComparison(robot=robot, family=family, train_levels=train,
                          held_out_levels=test, tuned=tuned, designed=designed, after=after,
                          skipped=tuple(skipped))
