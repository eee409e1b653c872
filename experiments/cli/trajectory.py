"""``microflight trajectory``: a minimum-derivative trajectory through waypoints.

Waypoints and times are SI (m, rad, s).  With no arguments a built-in default is used: a
RoboBee-scale path (Chirarattananon et al. 2014, Sec. IV: three waypoints, about 10 cm apart,
at hover height) with times allocated for a 0.1 m/s cruise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from experiments.cli import FIGURE_SUFFIXES, check_output
from microflight import InvalidInput
from microflight.inputs import MAX_NUMBER_LENGTH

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


def _number(text: str, where: str) -> float:
    if len(text) > MAX_NUMBER_LENGTH:
        raise InvalidInput(f"{where}: {_excerpt(text)} ({len(text)} characters) is not a "
                           f"number; at most {MAX_NUMBER_LENGTH} characters are accepted")
    try:
        return float(text)
    except ValueError:
        raise InvalidInput(f"{where}: {_excerpt(text)} is not a number") from None


def _excerpt(text: str, width: int = 40) -> str:
    """``repr(text)``, cut to about ``width`` characters: a message quotes, never echoes, a long
    argument."""
    return repr(text) if len(text) <= width else repr(text[:width]) + "..."


def _is_file_name(spec: str) -> bool:
    """Whether ``spec`` names an existing file system entry (a name too long for the file
    system, or otherwise impossible, names none: it is inline waypoints)."""
    try:
        return Path(spec).exists()
    except (OSError, ValueError):
        return False


def _parse_rows(text: str, name: str) -> np.ndarray:
    """``"x,y,z; x,y,z"`` -> rows; messages name the option and the row."""
    rows = []
    for i, r in enumerate(t for t in text.split(";") if t.strip()):
        rows.append([_number(v, f"{name}, row {i + 1}") for v in r.replace(",", " ").split()])
    if not rows:
        raise InvalidInput(f"{name}: no numbers given")
    _check_rows(rows, name, "row")
    return np.array(rows)


def _check_rows(rows: list[list[float]], where: str, unit: str, lines=None) -> None:
    """Every row the same length (messages name the row or line)."""
    lines = lines or list(range(1, len(rows) + 1))
    for r, ln in zip(rows, lines, strict=True):
        if len(r) != len(rows[0]):
            raise InvalidInput(f"{where}, {unit} {ln}: {len(r)} values, but {unit} "
                                   f"{lines[0]} has {len(rows[0])}")


#: Memory one waypoint takes through ``microflight trajectory`` (allocation, solve, peaks), in
#: bytes: measured 2.2 kB per waypoint at 10^5 waypoints (340 MB peak RSS, 119 MB without them),
#: rounded up.  A waypoint file is sized with it before it is parsed.
BYTES_PER_WAYPOINT = 2500


def _read_waypoint_file(path: Path, rows_of) -> str:
    """The text of a waypoint file, refused before parsing when the file, or the trajectory of
    the most waypoints it can hold (``rows_of(text)``), would exceed the flights' memory limit
    (:func:`plant._sim_options.memory_limit`: ``MICROFLIGHT_MEMORY_LIMIT`` or half the
    available memory)."""
    from microflight.inputs import read_text
    from plant._sim_options import check_memory, memory_limit

    what = f"--waypoints: {path}"
    ways = "split the path into shorter ones, or raise MICROFLIGHT_MEMORY_LIMIT"
    size = path.stat().st_size
    check_memory(size, f"{what} is {size / 1e9:.3g} GB", ways)
    text = read_text(path, what, max_bytes=max(int(memory_limit()[0]), 1))
    rows = rows_of(text)
    check_memory(rows * BYTES_PER_WAYPOINT, f"{what} holds up to {rows} waypoints, whose "
                 f"trajectory needs about {rows * BYTES_PER_WAYPOINT / 1e9:.3g} GB", ways)
    return text


def _read_table(path: Path) -> np.ndarray:
    """Rows of numbers from a .csv/.txt file; '#' comments and one header line of names are
    skipped; messages name the file and the line.  NumPy parses the rows; only a file it
    refuses is read again line by line, for the message."""
    text = _read_waypoint_file(path, lambda t: t.count("\n") + 1)
    lines = text.splitlines(keepends=True)
    first = next((i for i, ln in enumerate(lines) if ln.split("#", 1)[0].strip()), None)
    if first is not None:
        cells = lines[first].split("#", 1)[0].replace(",", " ").split()
        body = lines[first + 1:] if all(_is_name(c) for c in cells) else lines[first:]
        try:
            if not any(ln.split("#", 1)[0].strip() for ln in body):
                raise ValueError("a header and no rows")
            rows = np.loadtxt([ln.replace(",", " ") for ln in body], comments="#", ndmin=2)
        except ValueError:
            pass
        else:
            if rows.size:
                return rows
    return _read_table_lines(path, lines)


def _read_table_lines(path: Path, text_lines: list[str]) -> np.ndarray:
    """:func:`_read_table` line by line, whose messages name the line at fault."""
    rows, lines = [], []
    for ln, line in enumerate(text_lines, start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = line.replace(",", " ").split()
        if not rows and not lines and all(_is_name(c) for c in cells):
            lines.append(0)  # a header row such as "x,y,z,yaw"
            continue
        rows.append([_number(c, f"--waypoints: {path}, line {ln}") for c in cells])
        lines.append(ln)
    lines = [ln for ln in lines if ln]
    if not rows:
        raise InvalidInput(f"--waypoints: {path} holds no waypoints")
    _check_rows(rows, f"--waypoints: {path}", "line", lines)
    return np.array(rows)


def _is_name(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return True
    return False


def _read_json(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    from microflight.inputs import parse_json

    text = _read_waypoint_file(path, lambda t: t.count("["))
    data = parse_json(text, f"--waypoints: {path}")
    times = None
    if isinstance(data, dict):
        if "waypoints" not in data:
            raise InvalidInput(f"--waypoints: {path} has no 'waypoints' entry")
        times = data.get("times")
        data = data["waypoints"]
    if not isinstance(data, list) or not data:
        raise InvalidInput(f"--waypoints: {path} holds no waypoints (expected a list of rows)")
    rows = []
    for i, r in enumerate(data):
        if not isinstance(r, list):
            raise InvalidInput(f"--waypoints: {path}, row {i + 1}: expected a list of "
                                   f"numbers, got {r!r}")
        rows.append([_number(str(v), f"--waypoints: {path}, row {i + 1}") for v in r])
    _check_rows(rows, f"--waypoints: {path}", "row")
    if times is not None:
        if not isinstance(times, list):
            raise InvalidInput(f"--waypoints: {path}: 'times' must be a list of numbers")
        times = np.array([_number(str(v), f"--waypoints: {path}, times") for v in times])
    return np.array(rows), times


def read_waypoints(spec: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Waypoints (and times if the file has them) from a string or a file.

    Parameters
    ----------
    spec : str
        Inline ``x,y,z;...`` waypoints or a file path.
    """
    if not spec.strip():
        raise InvalidInput("--waypoints: empty; give \"x,y,z; x,y,z; ...\" or a file")
    path = Path(spec)
    if path.suffix in {".json", ".csv", ".txt"} or _is_file_name(spec):
        if path.is_dir():
            raise InvalidInput(f"--waypoints: {spec} is a folder, not a waypoint file")
        if not path.exists():
            raise InvalidInput(f"--waypoints: no such file {_excerpt(spec, 200)}")
        if path.suffix == ".json":
            return _read_json(path)
        return _read_table(path), None
    return _parse_rows(spec, "--waypoints"), None


def check_waypoints(waypoints: np.ndarray, times: np.ndarray | None,
                    source: str = "--waypoints") -> list[str]:
    """Validate up front: columns x, y, z[, yaw], times matching, starting at t >= 0.

    Parameters
    ----------
    waypoints : (N+1, D) array
        The waypoints read.
    times : (N+1,) array or None
        Their times, when given.
    source : str
        Where they came from, for the messages.

    Returns
    -------
    list of str
        Warnings: the waypoints outside the arena (all of them), consecutive identical
        waypoints.
    """
    from plant.parameters import ARENA_HIGH, ARENA_LOW

    cols = waypoints.shape[1]
    if cols not in (3, 4):
        raise InvalidInput(f"{source}: {cols} column{'s' * (cols != 1)}; waypoints are "
                               "x,y,z (m) or x,y,z,yaw (m, rad)")
    if waypoints.shape[0] < 2:
        raise InvalidInput(f"{source}: {waypoints.shape[0]} waypoint; a trajectory "
                               "needs at least 2")
    if not np.all(np.isfinite(waypoints)):
        raise InvalidInput(f"{source}: contains non-finite values")
    if times is not None:
        if times.shape != (waypoints.shape[0],):
            raise InvalidInput(f"--times: {times.size} times for {waypoints.shape[0]} "
                                   "waypoints; give one time per waypoint")
        if times[0] < 0:
            raise InvalidInput(f"--times: starts at {times[0]:g} s; a flight starts at "
                                   "t = 0, so the times must be >= 0")
        bad = np.flatnonzero(~(np.diff(times) > 0))
        if bad.size:
            i = int(bad[0]) + 1
            raise InvalidInput(f"--times: must be strictly increasing, but time {i + 1} "
                               f"({times[i]:g} s) <= time {i} ({times[i - 1]:g} s)")
    warnings = []
    low, high = np.array(ARENA_LOW), np.array(ARENA_HIGH)
    out = np.flatnonzero(((waypoints[:, :3] < low) | (waypoints[:, :3] > high)).any(axis=1))
    if out.size:
        i = int(out[0])
        which = (f"waypoint {i + 1} {np.round(waypoints[i, :3], 4).tolist()} m lies"
                 if out.size == 1 else
                 f"{out.size} of {waypoints.shape[0]} waypoints ({_ranges(out + 1)}) lie")
        warnings.append(f"{which} outside the arena x, y in [{low[0]:g}, {high[0]:g}] m, z in "
                        f"[{low[2]:g}, {high[2]:g}] m: a flight there ends as a crash")
    same = np.flatnonzero(np.all(waypoints[1:] == waypoints[:-1], axis=1))
    if same.size:
        pairs = ", ".join(f"{i + 1} and {i + 2}" for i in same[:5])
        more = f" (and {same.size - 5} more pairs)" if same.size > 5 else ""
        warnings.append(f"waypoints {pairs}{more} are identical: the segment between them is a "
                        "hover in place; drop the repeated waypoint unless the robot should "
                        "stop there")
    return warnings


def _ranges(numbers: np.ndarray) -> str:
    """``[3, 4, 5, 7]`` -> ``"3-5, 7"``."""
    nums = [int(n) for n in numbers]
    parts, start = [], nums[0]
    for prev, cur in zip(nums, [*nums[1:], None], strict=True):
        if cur is None or cur != prev + 1:
            parts.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = cur
    return ", ".join(parts)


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
            raise InvalidInput(f"--bounds: expected derivative=value, got {item!r}")
        r = DERIVATIVE_NAMES.get(key)
        if r is None:
            if not key.isdigit():
                raise InvalidInput(
                    f"--bounds: unknown derivative {key!r} (use v, a, j, s or 1..)"
                )
            r = int(key)
        try:
            out[r] = float(value)
        except ValueError:
            raise InvalidInput(f"--bounds: {value!r} is not a number") from None
    return out


def _order(text: str) -> int:
    if text.lower() in ORDERS:
        return ORDERS[text.lower()]
    if text.isdigit():
        return int(text)
    raise InvalidInput(f"--order: expected snap, jerk, acc or 1..6, got {text!r}")


#: Unit of each bounded derivative, for the printout.
UNITS = {0: "m", 1: "m/s", 2: "m/s^2", 3: "m/s^3", 4: "m/s^4"}
#: Largest total stretch of the allocated times searched for feasible --bounds.
MAX_STRETCH = 1e3


def _positive(name: str, value: float | None) -> float | None:
    if value is not None and not (np.isfinite(value) and value > 0):
        raise InvalidInput(f"{name}: must be a positive number, got {value}")
    return value


def _check_limits(args: argparse.Namespace, file_times: bool) -> None:
    """Every limit given is enforced: refuse the ones fixed times leave no way to meet."""
    _positive("--v-max", args.v_max)
    _positive("--a-max", args.a_max)
    fixed = "--times" if args.times is not None else "the times in --waypoints"
    if args.a_max is not None and (args.times is not None or file_times):
        raise InvalidInput(
            f"--a-max: the timing is fixed by {fixed}, so an acceleration limit cannot be met "
            "by choosing it; drop the times to let them be allocated, or bound each axis with "
            "--bounds a=VALUE")
    if args.v_max is not None and file_times and args.times is None:
        raise InvalidInput(
            f"--v-max: the timing is fixed by {fixed}, so a cruise speed cannot be met by "
            "choosing it; remove 'times' from the file, or bound each axis with --bounds v=VALUE")


#: Relative width of the final bracket of the stretch bisection (as ``fastest_feasible``).
STRETCH_RTOL = 1e-3


def _solve(trajgen, waypoints, times, allocated: bool, **kw):
    """``minimum_derivative``; with allocated times and infeasible bounds, the times stretched
    (x1.5 per try, at most :data:`MAX_STRETCH`) until the bounds are feasible, then the stretch
    bisected between the last infeasible and the first feasible factor to
    :data:`STRETCH_RTOL` (feasibility is monotone: a slower copy of a feasible trajectory
    meets every bound), so the bounds are (nearly) reached rather than met with room."""

    def attempt(stretch):
        t = times[0] + stretch * (times - times[0])
        try:
            return trajgen.minimum_derivative(waypoints, t, **kw)
        except trajgen.InfeasibleError as exc:
            return exc

    stretch, infeasible = 1.0, None
    while isinstance(found := attempt(stretch), trajgen.InfeasibleError):
        if not allocated:
            raise InvalidInput(
                f"--bounds: {found}; the times are fixed (--times or the file): lengthen them, "
                "or drop them so that they are chosen to fit the bounds") from None
        if stretch * 1.5 > MAX_STRETCH:
            raise InvalidInput(
                f"--bounds: still infeasible with the times stretched {stretch:.0f}-fold "
                f"({found}); loosen the bounds") from None
        infeasible, stretch = stretch, stretch * 1.5
    while infeasible is not None and stretch / infeasible > 1 + STRETCH_RTOL:
        mid = float(np.sqrt(infeasible * stretch))
        trial = attempt(mid)
        if isinstance(trial, trajgen.InfeasibleError):
            infeasible = mid
        else:
            stretch, found = mid, trial
    return found, stretch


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
    if traj.dim == 4:  # the yaw column: its rate and acceleration, like the others
        rate, acc = (float(trajgen.max_abs_derivative(traj, r)[3]) for r in (1, 2))
        print(f"  peak yaw rate {rate:.4g} rad/s ({np.degrees(rate):.4g} deg/s), peak yaw "
              f"acceleration {acc:.4g} rad/s^2 ({np.degrees(acc):.4g} deg/s^2)")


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
    source = "--waypoints" if args.waypoints is None or not _is_file_name(args.waypoints) \
        else f"--waypoints: {args.waypoints}"
    for warning in check_waypoints(np.asarray(waypoints, float), times, source):
        print(f"microflight trajectory: warning: {warning}", file=sys.stderr)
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
    """The waypoint times, the first and last few only when there are many."""
    cells = [f"{x:.4g}" for x in t]
    if len(cells) > 2 * edge + 1:
        cells = [*cells[:edge], f"... ({len(cells) - 2 * edge} more)", *cells[-edge:]]
    return "[" + ", ".join(cells) + "]"
