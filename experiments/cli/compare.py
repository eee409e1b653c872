"""``microflight compare``: both controllers on each robot over increasingly aggressive paths."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from experiments.cli import UserError, add_cluster_options, check_output, positive_int
from experiments.cli.flight_options import (
    COMPARE_GAINS_HELP,
    add_flight_options,
    flight_conditions,
    gain_sections,
    latency_seconds,
    read_gains_file,
    wind_vector,
)
from experiments.paths import FAMILIES
from experiments.registry import controller_names, robot_names

HELP = ("compare the controllers on paths made more aggressive step by step "
        "(table, figure and JSON summary under out/)")

#: Levels of the quick preview (``--quick``): the gentlest and the hardest, one seed.
QUICK_LEVELS = {"waypoints": (2.0, 0.5), "infinity": (1.0, 6.0), "yaw_sine": (4.0, 24.0)}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight compare``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robots", nargs="+", choices=list(robot_names()), default=list(robot_names()),
                   help="robots to fly (default: all)")
    p.add_argument("--controllers", nargs="+", choices=list(controller_names()),
                   default=list(controller_names()), help="controllers to compare (default: all)")
    p.add_argument("--families", nargs="+", choices=list(FAMILIES), default=None,
                   help="path families (default: all, or none with --trajectory)")
    p.add_argument("--trajectory", type=Path, default=None, metavar="FILE",
                   help="also fly one's own path (a file of `microflight trajectory --out`), "
                   "faster and faster by time scaling")
    p.add_argument("--speeds", default=None, metavar="S1,S2,...",
                   help="speed factors of --trajectory (default 1,1.5,2,3: 1 is the file's "
                   "timing)")
    p.add_argument("--levels", action="append", default=[], metavar="FAMILY=L1,L2,...",
                   help="override a family's levels, e.g. waypoints=2,1,0.5 (repeatable)")
    p.add_argument("--seeds", type=positive_int, default=3, help="seeds per level (default 3)")
    add_flight_options(p, quick="two levels per family and one seed (a preview)",
                       gains=COMPARE_GAINS_HELP, wind=True, latency=True)
    add_cluster_options(p)
    p.add_argument("--out", type=Path, default=Path("out"),
                   help="folder for compare.png, compare.json, compare.txt (default out/)")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")


def parse_levels(items: list[str]) -> dict[str, tuple[float, ...]]:
    """``["waypoints=2,1"]`` -> ``{"waypoints": (2.0, 1.0)}``, or a UserError.

    Parameters
    ----------
    items : list of str
        ``--levels`` values.
    """
    out = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or name not in FAMILIES:
            raise UserError(f"--levels: expected FAMILY=L1,L2,... with FAMILY one of "
                            f"{', '.join(FAMILIES)}, got {item!r}")
        try:
            levels = tuple(float(v) for v in values.split(","))
        except ValueError:
            raise UserError(
                f"--levels: {values!r} is not a comma-separated list of numbers"
            ) from None
        if not levels or not all(v > 0 for v in levels):
            raise UserError(f"--levels: levels must be positive numbers, got {values!r}")
        out[name] = levels
    return out


def _speeds(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        speeds = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UserError(f"--speeds: {text!r} is not a comma-separated list of numbers") from None
    if not speeds or not all(v > 0 and v < float("inf") for v in speeds):
        raise UserError(f"--speeds: speed factors must be positive numbers, got {text!r}")
    return speeds


def gains_by_controller(path: Path, robots: list[str], controllers: list[str]) -> dict:
    """The gain fields ``--gains FILE`` sets on each compared controller.

    Each controller takes the section of the file whose keys are all its gain fields
    (:func:`experiments.cli.flight_options.gain_sections`, the ``export --gains`` rule); one
    with no such section keeps its designed gains.

    Parameters
    ----------
    path : pathlib.Path
        The ``--gains`` file.
    robots, controllers : list of str
        The robots and controllers compared (a controller's gains dataclass is that of the
        first robot it can be built for).

    Returns
    -------
    dict of str to dict
        Controller name -> ``{field: value}``; never empty.

    Raises
    ------
    UserError
        A file that fits none of the controllers, fits one twice, or has a value a
        controller's gains refuse.
    """
    from experiments.flights import nominal_controller

    data = read_gains_file(path)
    out, seen = {}, []
    for c in controllers:
        gains = None
        for r in robots:
            try:
                gains = getattr(nominal_controller(r, c), "gains", None)
            except (ValueError, TypeError, NotImplementedError):
                continue
            break
        if gains is None or not dataclasses.is_dataclass(gains):
            continue
        seen.append(f"{c}: {type(gains).__name__}")
        sections = gain_sections(data, gains)
        if len(sections) > 1:
            raise UserError(f"--gains: {path} has {len(sections)} sections whose keys are all "
                            f"{type(gains).__name__} fields (controller {c}); keep one")
        if sections:
            try:
                gains.replace(**sections[0])
            except (TypeError, ValueError) as exc:
                raise UserError(f"--gains: {path}: controller {c}: {exc}") from None
            out[c] = sections[0]
    if not out:
        raise UserError(f"--gains: no section of {path} has keys that are all gain fields of a "
                        f"compared controller ({'; '.join(seen) or 'none has a gains dataclass'})")
    return out


def run(args: argparse.Namespace) -> int:
    """Run the comparison, print the table, write the figure and the JSON summary.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from experiments.compare import compare

    levels = dict(QUICK_LEVELS) if args.quick else {}
    levels.update(parse_levels(args.levels))
    seeds = range(1 if args.quick else args.seeds)
    speeds = _speeds(args.speeds)
    latency = latency_seconds(args.latency)
    wind = wind_vector(args.wind)
    if speeds is not None and args.trajectory is None:
        raise UserError("--speeds: give --trajectory FILE to fly at these speeds")
    trajectory = None
    if args.trajectory is not None:
        from experiments.cli.fly import _load_trajectory

        trajectory = _load_trajectory(args.trajectory)
    check_output(args.out, "--out", folder=True)
    gains = None
    if args.gains is not None:
        gains = gains_by_controller(args.gains, args.robots, args.controllers)
        kept = [c for c in args.controllers if c not in gains]
        print(f"--gains {args.gains}: set on "
              + "; ".join(f"{c} ({', '.join(g)})" for c, g in gains.items())
              + (f"; {', '.join(kept)} keep their designed gains" if kept else ""),
              file=sys.stderr)
    start = time.perf_counter()
    result = compare(robots=args.robots, controllers=args.controllers, families=args.families,
                     levels=levels, seeds=seeds, conditions=flight_conditions(args),
                     workers=args.workers,
                     scheduler=args.scheduler, trajectory=trajectory,
                     speeds=speeds, latency=latency, gains=gains, wind=wind)
    table = result.table()
    print(table)
    (args.out / "compare.txt").write_text(table + "\n")
    result.to_json(args.out / "compare.json")
    written = [args.out / "compare.txt", args.out / "compare.json"]
    if not args.no_figure:
        from experiments.figures import plot_compare, save

        written.append(save(plot_compare(result), args.out / "compare.png"))
    print(f"\n{len(result.summaries)} flights in {time.perf_counter() - start:.1f} s; wrote "
          + ", ".join(str(w) for w in written), file=sys.stderr)
    return 0
