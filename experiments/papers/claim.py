"""The RoboBee paper's claim, tested: single-loop vs cascaded adaptive control, faster and faster.

Chirarattananon et al. 2014 (Sec. II-C) argue that the cascaded adaptive controller of their ref.
[10] "may lead to unavoidable delay ..., rendering the controller unsuitable for more aggressive
flight trajectories", and that a single loop that also sets the angular velocity "would bring about
better performance in trajectory following, particularly when more aggressive movements are
involved".  They fly only the single-loop controller (Table I); the comparison is never made.

:func:`claim` makes it: both controllers (``"adaptive"``: :class:`controllers.SingleLoopAdaptive`;
``"cascaded-adaptive"``: :class:`controllers.CascadedAdaptive`, same gains) fly the paper's
three-waypoint trajectory (:func:`experiments.papers.chirarattananon.paper_trajectory`) in each of
:data:`DURATIONS` -- the paper's 2.0, 1.5, 1.0 s and faster until both break down -- with realistic
sensing, the arena disturbances and several seeds, each warm-started from its own trimming hover.

Definitions (ours; the paper gives none)
----------------------------------------
* Error: RMS of the horizontal position error ``sqrt(rms_x^2 + rms_y^2)`` over the maneuver
  +- 0.5 s (Table I's window), mean over the seeds that did not crash.
* A controller *breaks down* at a duration where at least half of its flights crash.
* *Winner* at a duration: the controller with the smaller error when both fly; the one that flies
  when the other breaks down; none when both break down.  *By how much*: ``cascaded /
  single-loop`` error ratio (> 1: the single loop is better).
* The claim *holds* at a duration where the single loop wins.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from experiments.conditions import FlightConditions
from experiments.flights import fly_seeds
from experiments.papers import chirarattananon as C
from experiments.results import ScenarioResult, scenario_result

#: Maneuver durations (s), slow to fast: Table I's three, then faster until both break down.
DURATIONS = (2.0, 1.5, 1.0, 0.8, 0.6, 0.5, 0.45, 0.4, 0.3, 0.25)
SEEDS = (0, 1, 2)
#: Registry names of the two controllers and their labels in the metric names.
CONTROLLERS = {"single": "adaptive", "cascaded": "cascaded-adaptive"}


def _lateral_rms(log, duration: float) -> float:
    e = log.rms_position_error(C.PAD - C.MARGIN, C.PAD + duration + C.MARGIN)
    return float(np.hypot(e[0], e[1]))


def claim(
    *, durations: Sequence[float] = DURATIONS, seeds: Sequence[int] = SEEDS,
    conditions: FlightConditions = FlightConditions(),
) -> ScenarioResult:
    """Fly both controllers over the three-waypoint path at each duration (module docstring).

    Parameters
    ----------
    durations : sequence of float
        Maneuver durations (s).
    seeds : sequence of int
        Seeds flown per controller and duration.
    conditions : FlightConditions
        Sensing and disturbances.

    Returns
    -------
    ScenarioResult
        ``robobee_claim``; per duration ``T`` the metrics ``rms_single_T``, ``rms_cascaded_T``
        (cm), ``crashed_single_T``, ``crashed_cascaded_T`` (fraction of flights), and
        ``ratio_T`` (cascaded / single-loop error); ``claim_holds_down_to`` (s: the fastest
        duration down to which the single loop wins at every duration) and
        ``claim_first_fails`` (s: the slowest duration where it does not; NaN if none).
        ``extra["table"]`` holds the per-duration verdicts (:func:`claim_table`).
    """
    start = time.perf_counter()
    ctrls = {k: C.trimmed_controller(conditions=conditions, controller=name)
             for k, name in CONTROLLERS.items()}
    values: dict = {}
    table = []
    logs_all = {}
    total = max(C.FLIGHT_TIME, C.PAD + max(durations) + C.PAD)
    for T in durations:
        traj = C.paper_trajectory(T)
        stats = {}
        for k, ctrl in ctrls.items():
            logs = fly_seeds(C.ROBOT, ctrl, traj, total, seeds, conditions=conditions)
            logs_all[(k, T)] = logs
            ok = [_lateral_rms(log, T) for log in logs if not log.crashed]
            crashed = sum(log.crashed for log in logs) / len(logs)
            stats[k] = (float(np.mean(ok)) if ok else math.nan, crashed)
            values[f"rms_{k}_{T:g}s"] = ([stats[k][0]], "cm",
                                        f"{k} lateral RMS error, {T:g}-s maneuver ± 0.5 s")
            values[f"crashed_{k}_{T:g}s"] = ([crashed], "", f"{k}: fraction of flights crashed")
        (es, cs), (ec, cc) = stats["single"], stats["cascaded"]
        broken_s, broken_c = cs >= 0.5, cc >= 0.5
        ratio = ec / es if not (broken_s or broken_c) else math.nan
        winner = ("none" if broken_s and broken_c else "cascaded" if broken_s else
                  "single" if broken_c else "single" if es < ec else "cascaded")
        values[f"ratio_{T:g}s"] = ([ratio], "", "cascaded / single-loop lateral RMS error")
        table.append({"duration": T, "single": es, "cascaded": ec, "crashed_single": cs,
                      "crashed_cascaded": cc, "ratio": ratio, "winner": winner})
    holds = [row["winner"] == "single" for row in table]
    down_to = math.nan
    for row, h in zip(table, holds, strict=True):
        if not h:
            break
        down_to = row["duration"]
    fails = next((row["duration"] for row, h in zip(table, holds, strict=True) if not h),
                 math.nan)
    values["claim_holds_down_to"] = ([down_to], "s",
                                     "fastest duration down to which the single loop always wins")
    values["claim_first_fails"] = ([fails], "s", "slowest duration where the single loop loses")
    return scenario_result(
        "robobee_claim", "RoboBee: single-loop vs cascaded adaptive, three waypoints, faster and "
        "faster", robot=C.ROBOT, controller="adaptive vs cascaded-adaptive", logs=[],
        values=values, seeds=seeds, conditions=conditions, start=start,
        extra={"table": table, "logs": logs_all},
    )


def claim_table(result: ScenarioResult) -> str:
    """The per-duration verdict of :func:`claim` as a plain-text table, and the conclusion.

    Parameters
    ----------
    result : ScenarioResult
        From :func:`claim`.

    Returns
    -------
    str
        The table, then one line saying where the paper's claim holds and where it stops.
    """
    rows = result.extra["table"]

    def fmt(x: float, crashed: float) -> str:
        s = "-" if math.isnan(x) else f"{100 * x:.2f}"
        return s + (f" ({crashed:.0%} crashed)" if crashed else "")

    head = ("maneuver (s)", "single-loop (cm)", "cascaded (cm)", "winner", "cascaded/single")
    cells = [head] + [(f"{r['duration']:g}", fmt(r["single"], r["crashed_single"]),
                       fmt(r["cascaded"], r["crashed_cascaded"]), r["winner"],
                       "-" if math.isnan(r["ratio"]) else f"{r['ratio']:.2f}x") for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = ["  ".join(s.ljust(w) for s, w in zip(c, widths, strict=True)).rstrip()
             for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    down_to = result.metrics["claim_holds_down_to"].value
    fails = result.metrics["claim_first_fails"].value
    if math.isnan(down_to):
        verdict = "the claim does not hold in simulation even at the slowest maneuver"
    elif math.isnan(fails):
        verdict = f"the claim holds at every duration flown (down to {down_to:g} s)"
    else:
        verdict = (f"the claim holds from {rows[0]['duration']:g} s down to {down_to:g} s and "
                   f"stops holding at {fails:g} s")
    return "\n".join(lines) + f"\nChirarattananon et al. 2014, Sec. II-C: {verdict}."


def plot_claim(result: ScenarioResult):
    """Lateral RMS error against maneuver duration for both controllers; crashes marked ``x``.

    Parameters
    ----------
    result : ScenarioResult
        From :func:`claim`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    rows = result.extra["table"]
    T = np.array([r["duration"] for r in rows])
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for key, label, color in (("single", "single-loop adaptive", "C0"),
                              ("cascaded", "cascaded adaptive (ref. [10])", "C1")):
        err = np.array([100 * r[key] for r in rows])
        ax.plot(T, err, "o-", color=color, label=label)
        broken = np.array([r[f"crashed_{key}"] >= 0.5 for r in rows])
        top = np.nanmax(err) if np.any(np.isfinite(err)) else 1.0
        ax.plot(T[broken], np.full(broken.sum(), 1.05 * top), "x", color=color, ms=9)
    ax.invert_xaxis()
    ax.set_xlabel("maneuver duration (s)  (faster to the right)")
    ax.set_ylabel("lateral RMS error (cm)")
    ax.set_title("Chirarattananon et al. 2014, Sec. II-C claim (x: broken down)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig

