"""What explains the Bee++ results we do not reproduce?  Candidate causes, tested, not tuned.

Three results of Bena et al. 2022 differ from our simulation of the nominal Bee++ in the lab
arena: Fig. 7's yaw drift with yaw control off ("almost -900°"), Table II's ordering (the
infinity path tracked *worse* with yaw control on: 3.3/3.5/0.8 cm against 1.7/1.9/0.5 cm), and the
hover's roll/pitch asymmetry (7.0° against 4.2°).  The paper names the airflow and the power
tether (Sec. IV-C) and actuator saturation (Sec. V); trim offsets are the RoboBee paper's
unknowns (Chirarattananon et al. 2014, Sec. III-C).  Each candidate here is a variant of the
Bee++ flown by the paper's own scenarios (:mod:`experiments.papers.bena`) with the nominal
controller, its parameters from the physics or the ends of a stated range
(:mod:`plant.tether`, :data:`plant.parameters.BEE_TORQUE_OFFSET_RANGE`), none sized on a paper
row.  :func:`hypotheses` flies them all; :func:`hypotheses_table` prints what each explains.

The candidates (:data:`HYPOTHESES`)
-----------------------------------
* ``airflow``: the lab arena as ``reproduce`` flies it (random torque and vertical force, sized
  once on the hover, ``plant.parameters``), with the prioritized allocation's saturation: the
  baseline every other candidate adds to.
* ``tether-short`` / ``tether-long``: plus the power tether of five 52-gauge copper wires
  (Sec. IV-A) hanging from above, at rest at the hover point, free length at the stiff (0.1 m)
  and soft (0.5 m) ends of ``plant.tether.FREE_LENGTH_RANGE``.
* ``offsets-low`` / ``offsets-high``: plus trim offsets at the two ends of their ranges, put on
  the roll and yaw axes only (roll torque and a roll-tilting misalignment, the yaw offset negative
  as Fig. 7's drift): the placement most favourable to the roll/pitch asymmetry.
* ``clipped``: plus saturation *without* priorities (:func:`plant.bee.clipped_allocation`): a
  yaw demand that saturates a wing takes thrust, roll and pitch with it.
* ``tether+offsets``: the short tether and the high offsets; ``all``: and the clipped allocation.
"""

from __future__ import annotations

import dataclasses
import math
import time
import uuid
from collections.abc import Sequence
from functools import partial

import numpy as np

import plant
from experiments.conditions import FlightConditions
from experiments.papers import bena
from experiments.papers.paper_values import PAPER
from microflight import InvalidInput
from plant import parameters as P
from plant.tether import FREE_LENGTH_RANGE, Tether


@dataclasses.dataclass(frozen=True)
class Hypothesis:
    """One candidate cause: what it adds to the nominal Bee++ in the lab arena.

    Attributes
    ----------
    name : str
        Short name (a column of :func:`hypotheses_table`).
    description : str
        One line.
    tether : Tether or None
        The power tether, or none.
    torque_offset : tuple
        Body torque offset (N m).
    misalignment : tuple
        Thrust misalignment (rad).
    allocation : str
        ``"prioritized"`` or ``"clipped"`` (``plant.BeePlusPlus.allocation``).
    """

    name: str
    description: str
    tether: Tether | None = None
    torque_offset: tuple = (0.0, 0.0, 0.0)
    misalignment: tuple = (0.0, 0.0)
    allocation: str = "prioritized"

    def robot(self) -> plant.BeePlusPlus:
        """The Bee++ with this candidate (its arena carries the tether)."""
        from experiments.registry import make_robot

        base = make_robot(bena.ROBOT)
        arena = dataclasses.replace(base.arena_disturbances(), tether=self.tether)
        return dataclasses.replace(base, arena=arena, torque_offset=self.torque_offset,
                                   misalignment=self.misalignment, allocation=self.allocation)


def _bee_tether(free_length: float) -> Tether:
    return Tether.at_rest(bena.HOVER_POSITION, wires=5, gauge=52, free_length=free_length,
                          from_above=True)


def _offsets(end: int) -> dict:
    (roll, _pitch, yaw), eps = P.BEE_TORQUE_OFFSET_RANGE, P.BEE_MISALIGNMENT_RANGE
    return {"torque_offset": (roll[end], 0.0, -yaw[end]), "misalignment": (0.0, eps[1][end])}


SHORT, LONG = FREE_LENGTH_RANGE
#: The candidates, in table order (module docstring).
HYPOTHESES: tuple[Hypothesis, ...] = (
    Hypothesis("airflow", "lab arena as today (random torque, vertical force), prioritized "
               "saturation"),
    Hypothesis("tether-short", f"+ tether, 5 x 52 AWG, L = {SHORT:g} m", _bee_tether(SHORT)),
    Hypothesis("tether-long", f"+ tether, 5 x 52 AWG, L = {LONG:g} m", _bee_tether(LONG)),
    Hypothesis("offsets-low", "+ trim offsets, low end of their ranges (roll, yaw)",
               **_offsets(0)),
    Hypothesis("offsets-high", "+ trim offsets, high end of their ranges (roll, yaw)",
               **_offsets(1)),
    Hypothesis("clipped", "+ saturation without priorities (eq. 11 clipped per wing)",
               allocation="clipped"),
    Hypothesis("tether+offsets", "+ tether-short and offsets-high", _bee_tether(SHORT),
               **_offsets(1)),
    Hypothesis("all", "+ tether-short, offsets-high and clipped", _bee_tether(SHORT),
               allocation="clipped", **_offsets(1)),
)

#: Flights per candidate: full, and ``quick`` (a smoke test; numbers not comparable).
FULL = {"duration": 20.0, "hover_seeds": (0, 1, 2, 3, 4), "seeds": (0, 1, 2)}
QUICK = {"duration": 1.0, "hover_seeds": (0,), "seeds": (0,)}


def _ramp_r2(log) -> float:
    """R^2 of a straight line fitted to yaw(t): 1 for a steady ramp, low for a random wander."""
    t, y = log.t, log.euler[:, 2]
    if t.size < 3 or np.ptp(y) == 0:
        return math.nan
    resid = y - np.polyval(np.polyfit(t, y, 1), t)
    return float(1 - np.var(resid) / np.var(y))


def _fly(h: Hypothesis, conditions: FlightConditions, duration: float,
         hover_seeds: Sequence[int], seeds: Sequence[int]) -> dict[str, float]:
    """The paper's scenarios flown with candidate ``h``: the numbers of :data:`METRICS`."""
    robot = h.robot()
    kw = dict(conditions=conditions, robot=robot, duration=duration)
    hov = bena.hover(seeds=hover_seeds, **kw).metrics
    off = bena.yaw_off(seeds=seeds, **kw)
    sine = bena.yaw_sine(seeds=seeds[:1], **kw).metrics
    inf = {yaw: bena.infinity(yaw=yaw, seeds=seeds, **kw) for yaw in ("off", "track")}
    out = {
        "yaw_drift": off.metrics["yaw_drift"].ours,
        "drift_ramp_r2": float(np.nanmean([_ramp_r2(log) for log in off.logs])),
        "rms_roll": hov["rms_roll"].ours, "rms_pitch": hov["rms_pitch"].ours,
        "rms_yaw_hover": hov["rms_yaw"].ours, "rms_yaw_sine": sine["rms_yaw"].ours,
    }
    out["roll_over_pitch"] = out["rms_roll"] / out["rms_pitch"]
    for axis in "xyz":
        o, n = (inf[y].metrics[f"rms_{axis}"].ours for y in ("off", "track"))
        out[f"inf_off_{axis}"], out[f"inf_on_{axis}"] = o, n
        out[f"on_over_off_{axis}"] = n / o
    out["saturated_on"] = 100 * float(np.mean([np.mean(log.saturated)
                                               for log in inf["track"].logs]))
    out["crashed"] = float(sum(log.crashed for r in (off, *inf.values()) for log in r.logs))
    return out


def _paper() -> dict[str, float]:
    """The paper's numbers for :data:`METRICS` (``experiments.papers.paper_values``)."""
    hov, off, on = PAPER["bena_hover"], PAPER["bena_infinity_yaw_off"], \
        PAPER["bena_infinity_yaw_on"]
    out = {"yaw_drift": PAPER["bena_yaw_off"]["yaw_drift"].value,
           "rms_roll": hov["rms_roll"].value, "rms_pitch": hov["rms_pitch"].value,
           "rms_yaw_hover": hov["rms_yaw"].value,
           "rms_yaw_sine": PAPER["bena_yaw_sine"]["rms_yaw"].value}
    out["roll_over_pitch"] = out["rms_roll"] / out["rms_pitch"]
    for axis in "xyz":
        o, n = off[f"rms_{axis}"].value, on[f"rms_{axis}"].value
        out[f"inf_off_{axis}"], out[f"inf_on_{axis}"] = o, n
        out[f"on_over_off_{axis}"] = n / o
    return out


#: Rows of the table: key, label, unit, and the question the row answers.
METRICS: tuple[tuple[str, str, str], ...] = (
    ("yaw_drift", "Fig. 7 largest |yaw - yaw(0)|, yaw off", "deg"),
    ("drift_ramp_r2", "Fig. 7 shape: R^2 of a line through yaw(t)", ""),
    ("inf_off_x", "Table II n1, yaw off", "cm"),
    ("inf_off_y", "Table II n2, yaw off", "cm"),
    ("inf_off_z", "Table II n3, yaw off", "cm"),
    ("inf_on_x", "Table II n1, yaw on", "cm"),
    ("inf_on_y", "Table II n2, yaw on", "cm"),
    ("inf_on_z", "Table II n3, yaw on", "cm"),
    ("on_over_off_x", "Table II n1 on/off ratio", ""),
    ("on_over_off_y", "Table II n2 on/off ratio", ""),
    ("on_over_off_z", "Table II n3 on/off ratio", ""),
    ("saturated_on", "infinity, yaw on: steps saturated", "%"),
    ("rms_roll", "hover RMS roll", "deg"),
    ("rms_pitch", "hover RMS pitch", "deg"),
    ("roll_over_pitch", "hover roll/pitch ratio", ""),
    ("rms_yaw_hover", "hover RMS yaw error", "deg"),
    ("rms_yaw_sine", "yaw sine RMS error", "deg"),
    ("crashed", "flights crashed (yaw off, infinity)", ""),
)

#: The questions the verdict answers: name, the metric keys, and how a candidate passes.
TARGETS = (
    ("Fig. 7 drift magnitude", ("yaw_drift",), "within"),
    ("Table II ordering (yaw on worse on every axis)", ("on_over_off_x", "on_over_off_y",
                                                        "on_over_off_z"), "above_one"),
    ("Table II ratios", ("on_over_off_x", "on_over_off_y", "on_over_off_z"), "within"),
    ("hover roll/pitch asymmetry", ("roll_over_pitch",), "within"),
    ("hover and sine yaw rows", ("rms_yaw_hover", "rms_yaw_sine"), "within"),
)
TOLERANCE = 0.3


def _fly_named(name: str, conditions: FlightConditions, quick: bool) -> dict[str, float]:
    h = next(h for h in HYPOTHESES if h.name == name)
    return _fly(h, conditions, **(QUICK if quick else FULL))


def hypotheses(*, quick: bool = False, conditions: FlightConditions = FlightConditions(),
               names: Sequence[str] | None = None, workers: int | None = 1,
               scheduler: str | None = None) -> dict:
    """Fly every candidate of :data:`HYPOTHESES` through the paper's scenarios.

    Parameters
    ----------
    quick : bool
        Shortened flights, one seed (a smoke test: numbers not comparable to the paper's).
    conditions : FlightConditions
        Sensing and disturbances; with ``disturbances="none"`` the arena (and so the tether)
        is left out and every candidate but the offsets and the allocation flies still air.
    names : sequence of str, optional
        Only these candidates (default all).
    workers : int or None
        Local worker processes of the Dask engine sharing the candidates
        (:func:`experiments.engine.run_tasks`; ``None``: all local cores, ``1``: this process).
    scheduler : str, optional
        Address of an existing Dask scheduler to run on instead.

    Returns
    -------
    dict
        ``{"paper": {metric: value}, "results": {name: {metric: value}}, "hypotheses":
        [Hypothesis], "quick": bool, "wall_time": s}`` (paper units, as :data:`METRICS`).
    """
    from experiments.engine import run_tasks

    start = time.perf_counter()
    known = [h.name for h in HYPOTHESES]
    bad = [n for n in (names or ()) if n not in known]
    if bad:
        raise InvalidInput(f"hypotheses: unknown candidate {bad[0]!r}; choose from "
                           f"{', '.join(known)}")
    todo = [h for h in HYPOTHESES if not names or h.name in names]
    task = partial(_fly_named, conditions=conditions, quick=quick)
    done = {}
    for i, res, error in run_tasks(task, [h.name for h in todo], workers=workers,
                                   scheduler=scheduler, label="hypotheses",
                                   key_prefix=f"hypothesis-{uuid.uuid4().hex}"):
        if error is not None:
            raise error
        done[i] = res
    results = {h.name: done[i] for i, h in enumerate(todo)}
    return {"paper": _paper(), "results": results, "hypotheses": todo, "quick": quick,
            "wall_time": time.perf_counter() - start}


def _passes(kind: str, ours: float, paper: float) -> bool:
    if not math.isfinite(ours):
        return False
    if kind == "above_one":
        return ours > 1.0
    return abs(ours - paper) <= TOLERANCE * abs(paper)


def verdicts(result: dict) -> list[tuple[str, list[str]]]:
    """For each target of :data:`TARGETS`, the candidates that explain it.

    Parameters
    ----------
    result : dict
        From :func:`hypotheses`.

    Returns
    -------
    list of (str, list of str)
        Target and the names of the candidates that pass on all its metrics (within
        ± 30 % of the paper's value, or an on/off ratio above 1 for the ordering).
    """
    paper = result["paper"]
    out = []
    for target, keys, kind in TARGETS:
        ok = [name for name, r in result["results"].items()
              if all(_passes(kind, r[k], paper[k]) for k in keys)]
        out.append((target, ok))
    return out


def hypotheses_table(result: dict) -> str:
    """The candidates' numbers next to the paper's, then which candidates explain what.

    Parameters
    ----------
    result : dict
        From :func:`hypotheses`.

    Returns
    -------
    str
        Plain-text table (rows: :data:`METRICS`; columns: the paper, then each candidate) and
        one verdict line per target.
    """
    names = list(result["results"])
    head = ["metric", "unit", "paper", *names]
    cells = [head]
    for key, label, unit in METRICS:
        p = result["paper"].get(key)
        row = [label, unit, "-" if p is None else f"{p:.3g}"]
        for n in names:
            v = result["results"][n][key]
            row.append("-" if not math.isfinite(v) else f"{v:.3g}")
        cells.append(row)
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = ["  ".join(s.ljust(w) for s, w in zip(c, widths, strict=True)).rstrip()
             for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("")
    for h in result["hypotheses"]:
        lines.append(f"{h.name}: {h.description}")
    lines.append("")
    tag = " (quick flights: not comparable to the paper)" if result["quick"] else ""
    for target, ok in verdicts(result):
        lines.append(f"{target}{tag}: " + (", ".join(ok) if ok else "no candidate explains it"))
    return "\n".join(lines)


def hypotheses_rows(result: dict) -> list[dict]:
    """JSON rows ``{"hypothesis", "metric", "unit", "ours", "paper_value"}`` of the table.

    The paper's number is under ``paper_value`` (not ``paper``): these rows are tests of
    candidate causes, not predictions of the nominal model, and stay out of the prediction
    count of ``reproduce``.

    Parameters
    ----------
    result : dict
        From :func:`hypotheses`.
    """
    rows = []
    for name, r in result["results"].items():
        for key, _, unit in METRICS:
            v = r[key]
            rows.append({"hypothesis": name, "metric": key, "unit": unit,
                         "ours": float(v) if math.isfinite(v) else None,
                         "paper_value": result["paper"].get(key)})
    return rows
