"""``microflight trajectory``: a minimum-derivative trajectory through waypoints.

Waypoints and times are SI (m, rad, s).  With no arguments a built-in default is used: a
RoboBee-scale path (Chirarattananon et al. 2014, Sec. IV: three waypoints, about 10 cm apart,
at hover height) with times allocated for a 0.1 m/s cruise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from experiments.cli import FIGURE_SUFFIXES, check_output
from microflight import MicroflightError

HELP = "generate a minimum-snap (or -jerk, ...) trajectory through waypoints; plot and save it"

#: Built-in default waypoints (m): take off to 15 cm, two lateral legs, back above the start.
DEFAULT_WAYPOINTS = np.array(
    [[0.0, 0.0, 0.15], [0.1, 0.05, 0.2], [0.2, 0.0, 0.15], [0.1, -0.05, 0.1], [0.0, 0.0, 0.15]]
)
DEFAULT_V_MAX = 0.1  # m/s, cruise speed of the heuristic time allocation
ORDERS = {"acceleration": 2, "acc": 2, "jerk": 3, "snap": 4, "crackle": 5, "pop": 6}
DERIVATIVE_NAMES = {"p": 0, "v": 1, "a": 2, "j": 3, "s": 4}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    parser.add_argument(
        "--waypoints",
        help='"x,y,z; x,y,z; ..." (m; a 4th column is yaw in rad) or a file (.json list of '
        "rows or {'waypoints': ..., 'times': ...}; .csv/.txt rows). Default: built-in path.",
    )
    timing = parser.add_mutually_exclusive_group()
    timing.add_argument("--times", help='waypoint times "t0,t1,..." (s), strictly increasing')
    timing.add_argument(
        "--v-max",
        type=float,
        help=f"cruise speed (m/s) for time allocation (default {DEFAULT_V_MAX})",
    )
    parser.add_argument("--a-max", type=float, help="acceleration (m/s^2) for time allocation")
    parser.add_argument("--order", default="snap", help="snap (default), jerk, acc, or 1..6")
    parser.add_argument("--degree", type=int, help="segment degree (default 2*order-1)")
    parser.add_argument("--continuity", type=int, help="continuous derivatives at waypoints")
    parser.add_argument(
        "--bounds",
        help='"v=0.5,a=3" or "1=0.5,2=3": |derivative| <= value on every axis (QP, OSQP); '
        "continuity defaults to the order then, to leave room for the bounds",
    )
    parser.add_argument("--solver", default="auto", help="auto, closed_form or a qpsolvers name")
    parser.add_argument("--out", type=Path, help="write the trajectory (.json or .npz)")
    parser.add_argument("--plot", type=Path, help="write a figure (.png, .pdf, ...)")


def _parse_rows(text: str, name: str) -> np.ndarray:
    try:
        rows = [
            [float(v) for v in r.replace(",", " ").split()] for r in text.split(";") if r.strip()
        ]
    except ValueError:
        raise MicroflightError(f"{name}: could not read numbers from {text!r}") from None
    if not rows or len({len(r) for r in rows}) != 1:
        raise MicroflightError(
            f"{name}: rows must all have the same number of values, got {text!r}"
        )
    return np.array(rows)


def read_waypoints(spec: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Waypoints (and times if the file has them) from a string or a file.

    Parameters
    ----------
    spec : str
        Inline ``x,y,z;...`` waypoints or a file path.
    """
    path = Path(spec)
    if path.suffix in {".json", ".csv", ".txt"} or path.exists():
        if not path.exists():
            raise FileNotFoundError(f"--waypoints: no such file {spec!r}")
        if path.suffix == ".json":
            data = json.loads(path.read_text())
            if isinstance(data, dict):
                if "waypoints" not in data:
                    raise MicroflightError(f"--waypoints: {spec} has no 'waypoints' entry")
                t = data.get("times")
                return np.array(data["waypoints"], float), None if t is None else np.array(t, float)
            return np.array(data, float), None
        return np.atleast_2d(
            np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None)
        ), None
    return _parse_rows(spec, "--waypoints"), None


def parse_bounds(text: str) -> dict[int, float]:
    """``"v=0.5,a=3"`` or ``"1=0.5,2=3"`` -> ``{1: 0.5, 2: 3.0}``.

    Parameters
    ----------
    text : str
        The ``--bounds`` value.
    """
    out: dict[int, float] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep:
            raise MicroflightError(f"--bounds: expected derivative=value, got {item!r}")
        r = DERIVATIVE_NAMES.get(key)
        if r is None:
            if not key.isdigit():
                raise MicroflightError(
                    f"--bounds: unknown derivative {key!r} (use v, a, j, s or 1..)"
                )
            r = int(key)
        try:
            out[r] = float(value)
        except ValueError:
            raise MicroflightError(f"--bounds: {value!r} is not a number") from None
    return out


def _order(text: str) -> int:
    if text.lower() in ORDERS:
        return ORDERS[text.lower()]
    if text.isdigit():
        return int(text)
    raise MicroflightError(f"--order: expected snap, jerk, acc or 1..6, got {text!r}")


#: Unit of each bounded derivative, for the printout.
UNITS = {0: "m", 1: "m/s", 2: "m/s^2", 3: "m/s^3", 4: "m/s^4"}
#: Largest total stretch of the allocated times searched for feasible --bounds.
MAX_STRETCH = 1e3


def _positive(name: str, value: float | None) -> float | None:
    if value is not None and not (np.isfinite(value) and value > 0):
        raise MicroflightError(f"{name}: must be a positive number, got {value}")
    return value


def _check_limits(args: argparse.Namespace, file_times: bool) -> None:
    """Every limit given is enforced: refuse the ones fixed times leave no way to meet."""
    _positive("--v-max", args.v_max)
    _positive("--a-max", args.a_max)
    fixed = "--times" if args.times is not None else "the times in --waypoints"
    if args.a_max is not None and (args.times is not None or file_times):
        raise MicroflightError(
            f"--a-max: the timing is fixed by {fixed}, so an acceleration limit cannot be met "
            "by choosing it; drop the times to let them be allocated, or bound each axis with "
            "--bounds a=VALUE")
    if args.v_max is not None and file_times and args.times is None:
        raise MicroflightError(
            f"--v-max: the timing is fixed by {fixed}, so a cruise speed cannot be met by "
            "choosing it; remove 'times' from the file, or bound each axis with --bounds v=VALUE")


def _solve(trajgen, waypoints, times, allocated: bool, **kw):
    """``minimum_derivative``; with allocated times and infeasible bounds, the times stretched
    (x1.5 per try, at most :data:`MAX_STRETCH`) until the bounds are feasible."""
    stretch = 1.0
    while True:
        t = times[0] + stretch * (times - times[0])
        try:
            return trajgen.minimum_derivative(waypoints, t, **kw), stretch
        except trajgen.InfeasibleError as exc:
            if not allocated:
                raise MicroflightError(
                    f"--bounds: {exc}; the times are fixed (--times or the file): lengthen them, "
                    "or drop them so that they are chosen to fit the bounds") from None
            if stretch * 1.5 > MAX_STRETCH:
                raise MicroflightError(
                    f"--bounds: still infeasible with the times stretched {stretch:.0f}-fold "
                    f"({exc}); loosen the bounds") from None
            stretch *= 1.5


def _print_peaks(trajgen, traj, bounds: dict[int, float] | None) -> None:
    """Peak norms (speed, acceleration) and, per axis, the peaks next to the bounds."""
    axes = "xyz"[: min(traj.dim, 3)]
    speed = trajgen.max_norm_derivative(traj, 1)
    acc = trajgen.max_norm_derivative(traj, 2)
    print(f"  peak speed {speed:.4g} m/s, peak acceleration {acc:.4g} m/s^2 (norms over "
          f"{', '.join(axes)})")
    for r in sorted({1, 2, *(bounds or {})}):
        peaks = trajgen.max_abs_derivative(traj, r)[: len(axes)]
        cells = " / ".join(f"{v:.4g}" for v in peaks)
        line = f"  peak |d^{r}p/dt^{r}| per axis {'/'.join(axes)}: {cells} {UNITS.get(r, '')}"
        if bounds and r in bounds:
            ok = bool(np.all(peaks <= bounds[r] * (1 + 1e-6)))
            line += f"  (bound {bounds[r]:g} per axis: {'met' if ok else 'EXCEEDED'})"
        print(line)


def run(args: argparse.Namespace) -> int:
    """Build, report, save and plot the trajectory.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    import trajgen

    if args.waypoints is None:
        waypoints, times = DEFAULT_WAYPOINTS, None
    else:
        waypoints, times = read_waypoints(args.waypoints)
    _check_limits(args, file_times=times is not None)
    check_output(args.out, "--out", suffixes=(".json", ".npz"))
    check_output(args.plot, "--plot", suffixes=(*FIGURE_SUFFIXES, ""))
    order = _order(args.order)
    if args.times is not None:
        times = _parse_rows(args.times, "--times").ravel()
    allocated = times is None
    v_max = DEFAULT_V_MAX if args.v_max is None else args.v_max
    if allocated:
        times = trajgen.allocate_times(waypoints, v_max=v_max, a_max=args.a_max, order=order)
    bounds = parse_bounds(args.bounds) if args.bounds else None
    traj, stretch = _solve(trajgen, waypoints, np.asarray(times, float), allocated,
                           order=order, degree=args.degree, continuity=args.continuity,
                           bounds=bounds, solver=args.solver)
    if allocated:
        if bounds is None:
            # the allocation's shape, stretched or shrunk so the peak speed is exactly v_max
            traj = trajgen.scale_to_limits(traj, v_max=v_max, a_max=args.a_max, shrink=True)
        else:
            # slowing down keeps every per-axis bound; it also meets the norm limits given
            traj = trajgen.scale_to_limits(traj, v_max=args.v_max, a_max=args.a_max) \
                if (args.v_max or args.a_max) else traj
    print(
        f"trajectory: {traj.num_segments} segments, degree {traj.degree}, dim {traj.dim}, "
        f"duration {traj.duration:.3f} s"
    )
    if stretch > 1:
        print(f"  times stretched {stretch:.3g}-fold so that the bounds are feasible")
    print(f"  times (s): {_fmt_times(traj.times)}")
    print(f"  cost (order {order}): {traj.cost(order):.6g}")
    _print_peaks(trajgen, traj, bounds)
    if args.out is not None:
        print(f"  wrote {traj.save(args.out)}")
    if args.plot is not None:
        from experiments.figures import save

        print(f"  wrote {save(traj.plot(), args.plot)}")
    return 0


def _fmt_times(t: np.ndarray, edge: int = 4) -> str:
    """The waypoint times, the first and last few only when there are many (L11)."""
    cells = [f"{x:.4g}" for x in t]
    if len(cells) > 2 * edge + 1:
        cells = [*cells[:edge], f"... ({len(cells) - 2 * edge} more)", *cells[-edge:]]
    return "[" + ", ".join(cells) + "]"
