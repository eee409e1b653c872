"""Figures in the papers' style, drawn from simulated flights.

* :func:`plot_path_3d` -- 3-D path, reference in red, flight in blue, grey/dashed projections on
  the walls (Chirarattananon et al. 2014, Figs. 6-7; Bena et al. 2022, Fig. 6(b)), with the
  position-vs-time panels below.
* :func:`plot_attitude` -- roll, pitch, yaw against time (Bena et al. 2022, Fig. 6(c)).
* :func:`plot_yaw` -- yaw reference and response, and the error (Bena et al. 2022, Figs. 8-9).
* :func:`plot_compare` -- the controller comparison against aggressiveness.

Every function returns a ``matplotlib.figure.Figure``; positions are drawn in cm and angles in
deg (paper units at the edge).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

from microflight import InvalidInput

REF_COLOR = "tab:red"
FLIGHT_COLOR = "tab:blue"
CM = 100.0
DEG = 180.0 / math.pi


def _title(log, title: str, default: str) -> str:
    """Every flight figure names its robot and controller (and the caller's label: seed, ...)."""
    who = " / ".join(n for n in (getattr(log, "robot_name", ""),
                                 getattr(log, "controller_name", "")) if n)
    text = title or default
    if who and getattr(log, "robot_name", "") not in text:
        text = f"{who}: {text}"
    return textwrap.fill(text, 90)


def plot_path_3d(log, *, title: str = "", t0: float | None = None, t1: float | None = None):
    """3-D path with reference and wall projections, and position against time below.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    title : str
        Figure title.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = np.ones(log.t.shape, dtype=bool)
    if t0 is not None:
        m &= log.t >= t0
    if t1 is not None:
        m &= log.t <= t1
    p, r, t = log.position[m] * CM, log.reference_position[m] * CM, log.t[m]
    fig = plt.figure(figsize=(7.0, 8.0))
    ax = fig.add_subplot(2, 1, 1, projection="3d")
    both = np.vstack([p, r])
    lo, hi = both.min(axis=0), both.max(axis=0)
    pad = np.maximum(0.15 * (hi - lo), 0.5)
    lo, hi = lo - pad, hi + pad
    for data, color, style in ((r, REF_COLOR, "-"), (p, FLIGHT_COLOR, "-")):
        ax.plot(data[:, 0], data[:, 1], data[:, 2], color=color, ls=style, lw=1.5)
        proj_style = "--" if color == REF_COLOR else "-"
        ax.plot(data[:, 0], data[:, 1], np.full(len(data), lo[2]), color="0.6", ls=proj_style,
                lw=0.8)
        ax.plot(data[:, 0], np.full(len(data), hi[1]), data[:, 2], color="0.6", ls=proj_style,
                lw=0.8)
        ax.plot(np.full(len(data), lo[0]), data[:, 1], data[:, 2], color="0.6", ls=proj_style,
                lw=0.8)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]),
           xlabel="x (cm)", ylabel="y (cm)", zlabel="z (cm)")
    ax.set_title(_title(log, title, "3-D path: reference (red), flight (blue)"), fontsize=9)
    axes = [fig.add_subplot(6, 1, 4 + i) for i in range(3)]
    for i, a in enumerate(axes):
        a.plot(t, r[:, i], color=REF_COLOR, lw=1.2, label="reference")
        a.plot(t, p[:, i], color=FLIGHT_COLOR, lw=1.0, label="flight")
        a.set_ylabel(f"{'xyz'[i]} (cm)")
        if i < 2:
            a.tick_params(labelbottom=False)
    axes[0].legend(loc="upper right", fontsize=8, ncol=2)
    axes[-1].set_xlabel("t (s)")
    _mark_crash(log, axes)
    fig.tight_layout()
    return fig


def plot_attitude(log, *, title: str = ""):
    """Roll, pitch and yaw (deg) against time, with the yaw reference.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    title : str
        Figure title.
    """
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 5.0), sharex=True)
    labels = ("roll (°)", "pitch (°)", "yaw (°)")
    for i, a in enumerate(axes):
        a.plot(log.t, log.euler[:, i] * DEG, color=FLIGHT_COLOR, lw=1.0)
        a.set_ylabel(labels[i])
        a.grid(alpha=0.3)
    axes[2].plot(log.t, log.reference_yaw * DEG, color=REF_COLOR, lw=1.0, ls="--",
                 label="reference")
    axes[2].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(_title(log, title, "attitude"), fontsize=9)
    _mark_crash(log, axes)
    fig.tight_layout()
    return fig


def plot_yaw(log, *, title: str = "", t0: float | None = None):
    """Yaw reference psi_d and yaw psi (deg), and the error psi_d - psi (Bena Figs. 8-9).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    title : str
        Figure title.
    t0 : float, optional
        Start of the plotted window (s).
    """
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.0, 4.5), sharex=True,
                               gridspec_kw={"height_ratios": [2, 1]})
    a.plot(log.t, log.reference_yaw * DEG, color=REF_COLOR, lw=1.2, label=r"$\psi_d$")
    a.plot(log.t, log.euler[:, 2] * DEG, color=FLIGHT_COLOR, lw=1.0, label=r"$\psi$")
    a.set_ylabel("yaw (°)")
    a.legend(loc="upper right", fontsize=8)
    a.grid(alpha=0.3)
    err = (log.reference_yaw - log.euler[:, 2] + math.pi) % (2 * math.pi) - math.pi
    b.plot(log.t, err * DEG, color="k", lw=0.8)
    b.set_ylabel(r"$\psi_d - \psi$ (°)")
    b.set_xlabel("t (s)")
    b.grid(alpha=0.3)
    if t0 is not None:
        for ax in (a, b):
            ax.axvline(t0, color="0.5", ls=":", lw=1)
    a.set_title(_title(log, title, "yaw tracking"), fontsize=9)
    _mark_crash(log, (a, b))
    fig.tight_layout()
    return fig


#: Styles of :func:`plot_compare` (one meaning each; colours are the pairs).
RMS_STYLE = dict(ls="-", marker="o", ms=4)
MAX_STYLE = dict(ls=":", marker="", lw=1.2)
THRESHOLD_STYLE = dict(ls="-.", lw=0.8, alpha=0.7)
DEGRADES_MARKER = dict(marker="v", ms=10, mfc="none", mew=1.6, ls="none")
BREAKS_MARKER = dict(marker="X", ms=10, ls="none")


def _rows_first(groups: list[list], ncols: int) -> list:
    """Legend handles that read row by row, each group starting on a row of its own (rows padded
    with blank entries), reordered for a legend that fills column by column."""
    from matplotlib.lines import Line2D

    rows = []
    for g in groups:
        rows += [g[i:i + ncols] for i in range(0, len(g), ncols)]
    blank = Line2D([], [], ls="none", label=" ")
    rows = [r + [blank] * (ncols - len(r)) for r in rows]
    return [r[c] for c in range(ncols) for r in rows]


def plot_compare(result):
    """Errors, saturation and crash rate against aggressiveness, one column per path family.

    Rows: mean RMS error (solid, round markers) and largest error (dotted, no markers),
    saturation fraction, control effort, crash rate; one colour per (robot, controller) pair; a
    dash-dotted line is each pair's degradation threshold; an open triangle marks the level where
    the pair degrades and a cross where it breaks down (>= 50 % crashes), on every row.  Two
    legends below the panels, outside the data: the pairs (colours) and the styles.

    Parameters
    ----------
    result : CompareResult
        What :func:`experiments.compare` returned.
    """
    from matplotlib.lines import Line2D

    fams = result.families
    fig, axes = plt.subplots(4, len(fams), figsize=(max(4.2 * len(fams), 7.5), 9.6),
                             squeeze=False, sharex="col", layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    pairs = []
    for j, f in enumerate(fams):
        fam = result.family(f)
        scale, unit = (DEG, "°") if fam.error == "yaw" else (CM, "cm")
        for k, (r, c) in enumerate(result.pairs):
            pts = result.series(r, c, f)
            if not pts:
                continue
            x = np.array([p.aggressiveness for p in pts])
            col = colors[k % len(colors)]
            if (r, c) not in [q for q, _ in pairs]:
                pairs.append(((r, c), col))
            rows = ([p.rms_error * scale for p in pts], [100 * p.saturation for p in pts],
                    [p.effort for p in pts], [100 * p.crash_rate for p in pts])
            axes[0, j].plot(x, [p.max_error * scale for p in pts], color=col, **MAX_STYLE)
            for i, y in enumerate(rows):
                axes[i, j].plot(x, y, color=col, **RMS_STYLE)
            axes[0, j].axhline(result.threshold(r, c, f) * scale, color=col, **THRESHOLD_STYLE)
            for marks, style in ((result.degradations, DEGRADES_MARKER),
                                 (result.breakdowns, BREAKS_MARKER)):
                lv = marks.get((r, c, f))
                if lv is None:
                    continue
                at = next(n for n, p in enumerate(pts) if p.level == lv)
                for i, y in enumerate(rows):
                    if np.isfinite(y[at]):
                        axes[i, j].plot([x[at]], [y[at]], color=col, **style)
        axes[0, j].set_title(f"{f} ({fam.level_name.split(' (')[0]})")
        axes[0, j].set_ylabel(f"RMS / max error ({unit})")
        axes[0, j].set_yscale("log")
        axes[1, j].set_ylabel("saturation (%)")
        axes[2, j].set_ylabel("effort (torque / limit)")
        axes[3, j].set_ylabel("crash rate (%)")
        axes[3, j].set_ylim(-5, 105)
        axes[3, j].set_xlabel(fam.aggressiveness_name)
        axes[3, j].set_xscale("log")
        # Label only the decades: on a short log span matplotlib labels the minor ticks too, and
        # those labels run into one another.
        axes[3, j].xaxis.set_minor_formatter(NullFormatter())
        for i in range(4):
            axes[i, j].grid(alpha=0.3)
    grey = "0.3"
    styles = [Line2D([], [], color=grey, label="mean RMS error (and other rows)", **RMS_STYLE),
              Line2D([], [], color=grey, label="largest error", **MAX_STYLE),
              Line2D([], [], color=grey, label="degradation threshold", **THRESHOLD_STYLE),
              Line2D([], [], color=grey, label="degrades", **DEGRADES_MARKER),
              Line2D([], [], color=grey, label="breaks down (>= 50 % crashes)", **BREAKS_MARKER)]
    colours = [Line2D([], [], color=col, lw=2.5, label=f"{r} / {c}") for (r, c), col in pairs]
    fig.legend(handles=_rows_first([colours, styles], 3), ncols=3, fontsize=8,
               loc="outside lower center")
    n = len(result.seeds)
    head = (f"Controllers vs path aggressiveness ({n} seed{'s' * (n != 1)}, "
            f"{result.sensing} sensing, disturbances: {result.disturbances})")
    fig.suptitle(textwrap.fill(head, int(11 * fig.get_figwidth())), fontsize=10)
    return fig


def plot_yaw_drift(logs_off, logs_on, *, title: str = ""):
    """Yaw angle with yaw control off (psi_d = psi) and on (Bena et al. 2022, Fig. 7).

    Parameters
    ----------
    logs_off : list of plant.FlightLog
        Flights with yaw control off.
    logs_on : list of plant.FlightLog
        The same seeds with yaw control on.
    title : str
        Figure title.
    """
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    for k, log in enumerate(logs_off):
        ax.plot(log.t, log.euler[:, 2] * DEG, color="tab:orange", lw=1.0,
                label="yaw control off" if k == 0 else None)
    for k, log in enumerate(logs_on):
        ax.plot(log.t, log.euler[:, 2] * DEG, color=FLIGHT_COLOR, lw=1.0,
                label="yaw control on" if k == 0 else None)
    ax.set(xlabel="t (s)", ylabel="yaw (°)", title=title or "yaw with and without yaw control")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def scenario_figures(result) -> dict:
    """The paper figure(s) of a scenario result, redrawn from its first flight: ``stem -> fig``.

    Parameters
    ----------
    result : ScenarioResult
        A scenario's result (its first flight is drawn; the claim scenario's error-vs-duration
        plot, :func:`experiments.papers.claim.plot_claim`).
    """
    name = result.scenario
    label = f"{result.description} ({result.sensing} sensing)"
    if name == "robobee_claim":
        from experiments.papers.claim import plot_claim

        return {f"{name}_errors": plot_claim(result)}
    log = result.logs[0]
    if name == "bena_yaw_off":
        return {f"{name}_fig7": plot_yaw_drift(result.logs, result.extra["logs_on"],
                                               title=label)}
    if name in ("bena_yaw_steps", "bena_yaw_sine"):
        return {f"{name}_fig8": plot_yaw(log, title=label)}
    if name == "bena_yaw_pointing":
        return {f"{name}_fig9": plot_yaw(log, title=label, t0=2.0)}
    if name == "bena_hover":
        return {f"{name}_fig6b": plot_path_3d(log, title=label),
                f"{name}_fig6c": plot_attitude(log, title=label)}
    return {f"{name}_path": plot_path_3d(log, title=label)}


def save(fig, path) -> Path:
    """Save ``fig`` to ``path`` (parent folders created; no suffix: ``.png``) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed afterwards).
    path : str or pathlib.Path
        Output file; a folder is refused.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    if not path.suffix:
        path = path.with_suffix(".png")
    if path.is_dir():
        raise InvalidInput(f"path: {path} is a folder; give a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _mark_crash(log, axes) -> None:
    if getattr(log, "crashed", False):
        for a in axes:
            a.axvline(log.t[-1], color="k", lw=1.2)
        axes[0].text(log.t[-1], axes[0].get_ylim()[1], f" crash: {log.crash_reason}",
                     fontsize=7, va="top")
