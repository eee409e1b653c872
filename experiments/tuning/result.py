"""What a tuning run returns: the gains, their scores, the history and the stability verdict."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path as FilePath

from experiments.tuning.gate import StabilityVerdict
from experiments.tuning.methods import HistoryPoint

__all__ = ["Scores", "TuneResult"]


@dataclass(frozen=True)
class Scores:
    """The start and the tuned gains on one set of paths (same seeds).

    Attributes
    ----------
    start_value, value : float
        Mean objective.
    start_rms, rms : float
        Mean RMS position error (m) of the flights that did not crash.
    start_crashed, crashed : int
        Flights that crashed.
    flights : int
        Flights per candidate.
    """

    start_value: float
    value: float
    start_rms: float
    rms: float
    start_crashed: int
    crashed: int
    flights: int

    @property
    def improvement(self) -> float:
        """``start_rms / rms``: how many times lower the RMS error is (NaN if undefined)."""
        if not (self.rms > 0) or math.isnan(self.start_rms):
            return math.nan
        return self.start_rms / self.rms


@dataclass(frozen=True)
class TuneResult:
    """A finished tuning run.

    Attributes
    ----------
    robot, controller, method : str
        What was tuned, and how.
    gains : dict
        ``{field: values}`` of the tuned fields: the best candidate the gate accepted.
    start : dict
        The same fields at the start.
    history : tuple of HistoryPoint
        Every candidate tried, in order.
    train : Scores
        Start and tuned gains on the training paths.
    held_out : Scores or None
        The same on the held-out paths (None when none were given).
    verdict : StabilityVerdict
        The tuned gains' stability verdict.
    gate : str
        The gate in force (``"robust"`` or ``"stable"``).
    reference : StabilityVerdict or None
        The fragile design whose margins the robust gate relaxed to (None: the gate's own
        bounds held).
    flights : int
        Training flights the tuner flew (the budget spent).
    seconds : float
        Wall time of the tuner (s).
    """

    robot: str
    controller: str
    method: str
    gains: dict
    start: dict
    history: tuple[HistoryPoint, ...]
    train: Scores
    held_out: Scores | None
    verdict: StabilityVerdict
    gate: str
    flights: int
    seconds: float
    reference: StabilityVerdict | None = None

    @property
    def rejected(self) -> int:
        """Candidates the stability gate rejected (not flown)."""
        return sum(not p.accepted for p in self.history)

    def save(self, path) -> FilePath:
        """Write :attr:`gains` as a JSON gains file (what every ``--gains`` option reads).

        Parameters
        ----------
        path : str or pathlib.Path
            The file.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        path = FilePath(path)
        path.write_text(json.dumps(self.gains, indent=1) + "\n")
        return path

    def curve(self) -> list[tuple[int, float]]:
        """``(flights flown, best training objective so far)`` after every flown candidate."""
        return [(p.flights, p.best) for p in self.history if p.accepted]

    def table(self) -> str:
        """The run as text: scores (cm), the gains, the verdict and the history's summary."""
        def cm(x: float) -> str:
            return "crashed" if math.isnan(x) else f"{100 * x:.3f}"

        lines = [f"# tune {self.robot} / {self.controller}: method {self.method}, "
                 f"{self.flights} training flights, {self.seconds:.1f} s, "
                 f"{self.rejected} candidate(s) rejected by the stability gate ({self.gate}"
                 + (", no more fragile than the design: "
                    f"phase margin {self.reference.phase_margin:.1f} deg, delay margin "
                    f"{1e3 * self.reference.delay_margin:.1f} ms)"
                    if self.reference is not None else ")"),
                 "| paths | objective (start -> tuned) | RMS position error cm "
                 "(start -> tuned) | crashed | improvement |",
                 "| --- | --- | --- | --- | --- |"]
        for name, s in (("training", self.train), ("held-out", self.held_out)):
            if s is None:
                continue
            lines.append(f"| {name} | {s.start_value:.4g} -> {s.value:.4g} | "
                         f"{cm(s.start_rms)} -> {cm(s.rms)} | {s.start_crashed} -> "
                         f"{s.crashed} of {s.flights} | {s.improvement:.2f}x |")
        lines.append("")
        lines.append("gains (start -> tuned):")
        for k, v in self.gains.items():
            lines.append(f"  {k}: {_fmt(self.start[k])} -> {_fmt(v)}")
        lines.append(f"stability of the tuned gains: {self.verdict.describe()}")
        return "\n".join(lines)


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"
