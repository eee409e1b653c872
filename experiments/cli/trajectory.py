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
    order = _order(args.order)
    if args.times is not None:
        times = _parse_rows(args.times, "--times").ravel()
    allocated = times is None
    v_max = DEFAULT_V_MAX if args.v_max is None else args.v_max
    if allocated:
        times = trajgen.allocate_times(waypoints, v_max=v_max, a_max=args.a_max, order=order)
    bounds = parse_bounds(args.bounds) if args.bounds else None
    traj = trajgen.minimum_derivative(
        waypoints,
        times,
        order=order,
        degree=args.degree,
        continuity=args.continuity,
        bounds=bounds,
        solver=args.solver,
    )
    if bounds is None and allocated:
        # the allocation's shape, stretched or shrunk so the peak speed is exactly v_max
        traj = trajgen.scale_to_limits(traj, v_max=v_max, a_max=args.a_max, shrink=True)
    speed = trajgen.max_norm_derivative(traj, 1)
    acc = trajgen.max_norm_derivative(traj, 2)
    print(
        f"trajectory: {traj.num_segments} segments, degree {traj.degree}, dim {traj.dim}, "
        f"duration {traj.duration:.3f} s"
    )
    print(f"  times (s): {np.array2string(traj.times, precision=3, separator=', ')}")
    print(f"  cost (order {order}): {traj.cost(order):.6g}")
    print(f"  peak speed {speed:.4g} m/s, peak acceleration {acc:.4g} m/s^2")
    if args.out is not None:
        print(f"  wrote {traj.save(args.out)}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        fig = traj.plot()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=120)
        print(f"  wrote {args.plot}")
    return 0
