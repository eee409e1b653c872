"""Hover stability against motion-capture latency: sweeps and the latency limit.

Each point is one :func:`controllers.stability.linear.linearize_hover` of the robot with its
sensing latency replaced (whole capture periods, as ``plant.Sensing`` rounds them).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controllers.stability.linear import ClosedLoopLinearization, linearize_hover
from microflight import InvalidInput


def latency_sweep(robot, make_controller, latencies, *, substeps: int = 1
                  ) -> list[ClosedLoopLinearization]:
    """:func:`linearize_hover` for each latency (s) of the robot's sensing.

    Parameters
    ----------
    robot : plant.Robot
        The robot; its ``sensing`` is copied with each latency.
    make_controller : callable
        ``make_controller(robot)`` builds the controller (once: the same object is reused).
    latencies : iterable of float
        Motion-capture latencies (s), rounded to whole capture periods by ``plant.Sensing``.
    substeps : int
        RK4 steps per controller period.

    Returns
    -------
    list of ClosedLoopLinearization
        One per latency, with margins.
    """
    ctrl = make_controller(robot)
    out = []
    for lat in latencies:
        if not (lat >= 0 and math.isfinite(lat)):
            raise InvalidInput(f"latencies must be finite and >= 0, got {lat}")
        sens = dataclasses.replace(robot.sensing, latency=float(lat))
        out.append(linearize_hover(robot, ctrl, sensing=sens, substeps=substeps))
    return out


@dataclass(frozen=True)
class LatencyLimit:
    """Smallest latency (s, whole capture periods) at which the hover loop is no longer
    asymptotically stable (``math.inf`` when still stable at ``searched_up_to``).

    Attributes
    ----------
    latency : float
        First unstable latency (s).
    last_stable : float
        Largest stable latency found (s).
    searched_up_to : float
        Upper end of the search (s).
    nominal : float
        The robot's own latency (s).
    n_linearizations : int
        Linearizations the bisection took.
    """

    latency: float
    last_stable: float
    searched_up_to: float
    nominal: float
    n_linearizations: int


def latency_limit(robot, make_controller, *, max_latency: float = 0.06, substeps: int = 1
                  ) -> LatencyLimit:
    """Bisection over whole capture periods on the spectral radius of :func:`linearize_hover`.

    Assumes one stability boundary between zero latency and ``max_latency`` (s).

    Parameters
    ----------
    robot : plant.Robot
        The robot; its sensing latency is the starting bracket point.
    make_controller : callable
        ``make_controller(robot)`` builds the controller (once).
    max_latency : float
        Largest latency searched (s).
    substeps : int
        RK4 steps per controller period.

    Returns
    -------
    LatencyLimit
    """
    ctrl = make_controller(robot)
    T = 1.0 / robot.sensing.rate
    count = 0

    def stable(k: int) -> bool:
        nonlocal count
        count += 1
        sens = dataclasses.replace(robot.sensing, latency=k * T)
        return linearize_hover(robot, ctrl, sensing=sens, substeps=substeps,
                               margins=False).stable

    top = int(math.floor(max_latency / T + 1e-9))
    nominal = min(int(round(robot.sensing.latency / T)), top)
    # Bracket from the nominal latency: [nominal, top] if it is stable, else [0, nominal].
    if stable(nominal):
        lo, hi = nominal, top
        if stable(hi):
            return LatencyLimit(math.inf, hi * T, hi * T, robot.sensing.latency, count)
    else:
        lo, hi = 0, nominal
        if not stable(lo):
            return LatencyLimit(0.0, math.nan, top * T, robot.sensing.latency, count)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return LatencyLimit(hi * T, lo * T, max_latency, robot.sensing.latency, count)


def plot_latency_sweep(sweep: list[ClosedLoopLinearization], path,
                       axes=("x", "y", "z", "yaw", "roll|xy open")) -> None:
    """Phase and delay margins against latency (one line per loop), written to ``path``.

    Latencies at which the loop is unstable have no margins: marked "unstable", not plotted.

    Parameters
    ----------
    sweep : list of ClosedLoopLinearization
        What :func:`latency_sweep` returned.
    path : str or pathlib.Path
        Output image.
    axes : sequence of str
        Loops drawn.
    """
    import matplotlib.pyplot as plt

    lat = np.array([s.latency for s in sweep]) * 1e3

    def values(ax, field, scale=1.0):  # no margins for an unstable loop: a gap, not a number
        return [getattr(s.margins[ax], field) * scale if s.margins else np.nan for s in sweep]

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax in axes:
        a1.plot(lat, values(ax, "phase_margin"), "o-", label=ax)
        a2.plot(lat, values(ax, "delay_margin", 1e3), "o-", label=ax)
    for s in sweep:
        if not s.margins:
            for a in (a1, a2):
                a.axvline(1e3 * s.latency, color="r", lw=0.8, ls=":")
                a.text(1e3 * s.latency, 0, " unstable", color="r", fontsize=7, rotation=90)
    a1.set(xlabel="latency (ms)", ylabel="phase margin (deg)")
    a2.set(xlabel="latency (ms)", ylabel="delay margin (ms)")
    a1.axhline(0, color="k", lw=0.5)
    a2.axhline(0, color="k", lw=0.5)
    a1.legend()
    fig.suptitle(f"{sweep[0].robot} / {sweep[0].controller}: margins vs latency "
                 "(loops broken at the measurement)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


__all__ = ["LatencyLimit", "latency_limit", "latency_sweep", "plot_latency_sweep"]
