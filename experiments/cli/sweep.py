"""``microflight sweep``: a campaign -- a grid of parameters crossed with seeds and perturbed
robot parameters -- on Dask, every finished flight a row of a Parquet table."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from experiments.cli import UserError, add_cluster_options, check_output, positive_int
from experiments.cli.flight_options import add_flight_options, flight_conditions
from experiments.paths import CAMPAIGN_FAMILIES as FAMILIES
from experiments.registry import DEFAULT_CONTROLLER, DEFAULT_ROBOT, controller_names, robot_names
from microflight import InvalidInput

HELP = ("campaign: fly one path over a parameter grid, seeds and perturbed robot parameters, "
        "on local cores or a Dask cluster, every flight a row on disk")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight sweep``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robot", choices=list(robot_names()), default=DEFAULT_ROBOT,
                   help=f"robot (default {DEFAULT_ROBOT})")
    p.add_argument("--controller", choices=list(controller_names()), default=DEFAULT_CONTROLLER,
                   help=f"controller (default {DEFAULT_CONTROLLER})")
    p.add_argument("--family", choices=list(FAMILIES), default="infinity",
                   help="path family (default infinity)")
    p.add_argument("--trajectory", type=Path, default=None, metavar="FILE",
                   help="fly a trajectory file written by `microflight trajectory --out` "
                        "instead of a family")
    p.add_argument("--level", type=float, default=None,
                   help="family level: maneuver time (waypoints), omega (infinity, yaw_sine) "
                        "or hover time in s (hover); default the family's gentlest")
    p.add_argument("--duration", type=float, default=None,
                   help="flight time in s (default the path's)")
    p.add_argument("--samples", type=positive_int, default=16,
                   help="flights per grid point (default 16)")
    p.add_argument("--vary", action="append", default=[], metavar="PARAM=SPREAD",
                   help="perturb a parameter by a uniform relative spread, e.g. mass=0.1, "
                        "inertia=0.2, latency=0.5, gain.kq=0.2 (repeatable)")
    p.add_argument("--grid", action="append", default=[], metavar="PARAM=VALUES",
                   help="a grid axis: PARAM=V1,V2,... or PARAM=START:STOP:N; robot fields and "
                        "latency/position_noise/attitude_noise in SI (s, m, rad), "
                        "disturbance and gain.<field> as factors (repeatable: the product)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="JSON object of gain fields set on the controller (a `microflight "
                        "tune --out` file; the section whose keys are all its gain fields, as "
                        "for compare --gains); gain.<field> grid factors apply on top")
    add_flight_options(p, workers="local worker processes (default: all local cores; 1: in this "
                                  "process)")
    add_cluster_options(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write every finished flight to DIR/flights (Parquet: "
                        "pandas.read_parquet('DIR/flights')), DIR/campaign.json and, with a "
                        "grid, DIR/campaign.png")
    p.add_argument("--resume", action="store_true",
                   help="fly only the flights not yet in --out DIR (same arguments)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="cancel a flight running longer than S seconds (an error row)")
    p.add_argument("--retries", type=int, default=2,
                   help="reruns of a flight whose worker died (default 2)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="write every flight and the statistics to FILE")


def parse_vary(items: list[str]) -> dict[str, float]:
    """``["mass=0.1"]`` -> ``{"mass": 0.1}``, or a UserError.

    Parameters
    ----------
    items : list of str
        ``--vary`` values.
    """
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            spread = float(value)
        except ValueError:
            spread = None
        if not sep or not name or spread is None:
            raise UserError(f"--vary: expected PARAM=SPREAD (e.g. mass=0.1), got {item!r}")
        out[name] = spread
    return out


def parse_grid(items: list[str]) -> dict[str, list[float]]:
    """``["mass=1e-4,2e-4", "gain.kq=0.5:2:4"]`` -> ``{name: values}``, or a UserError.

    Parameters
    ----------
    items : list of str
        The ``--grid`` options.

    Returns
    -------
    dict
        Parameter -> values, in the order given.
    """
    out: dict[str, list[float]] = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            if not sep or not name or not text:
                raise ValueError
            if ":" in text:
                a, b, n = text.split(":")
                if int(n) < 1:
                    raise ValueError
                values = [float(v) for v in np.linspace(float(a), float(b), int(n))]
            else:
                values = [float(v) for v in text.split(",")]
        except ValueError:
            raise UserError(f"--grid: expected PARAM=V1,V2,... or PARAM=START:STOP:N, got "
                            f"{item!r}") from None
        if name in out:
            raise UserError(f"--grid: {name!r} given twice")
        out[name] = values
    return out


@contextlib.contextmanager
def _one_line_warnings():
    """Show the campaign's own warnings (an unreadable part moved aside, another toolkit
    version) as one line each: ``microflight sweep: warning: ...``."""
    from experiments.campaigns.run import CampaignWarning
    from experiments.campaigns.table import UnreadablePartWarning

    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        if issubclass(category, (UnreadablePartWarning, CampaignWarning)):
            print(f"microflight sweep: warning: {message}", file=sys.stderr)
        else:
            previous(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def run(args: argparse.Namespace) -> int:
    """Run the campaign, print the statistics; on Ctrl-C keep the finished rows, exit 130.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Returns
    -------
    int
        0, or 130 after Ctrl-C.
    """
    with _one_line_warnings():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """:func:`run` (its warnings one line each)."""
    from experiments.campaigns import CampaignInterrupted, campaign
    from experiments.campaigns.spec import check_yaw_family
    from experiments.cli.compare import gains_by_controller
    from experiments.sweep import SweepResult

    if args.resume and args.out is None:
        raise UserError("--resume needs --out DIR (the campaign to finish)")
    check_output(args.json, "--json")
    check_output(args.out, "--out", folder=True)
    if args.out is not None:  # where the rows go (it may be read-only in a writable --out)
        check_output(args.out / "flights", "--out", folder=True)
    if args.trajectory is None:
        try:  # the library's rule, refused before anything starts, named by its option
            check_yaw_family(args.family, args.controller)
        except InvalidInput as exc:
            raise UserError(f"--{exc}") from None
    if args.trajectory is not None and not args.trajectory.is_file():
        raise UserError(f"--trajectory: no such file {str(args.trajectory)!r}")
    path = str(args.trajectory) if args.trajectory is not None else args.family
    grid = parse_grid(args.grid)
    vary = parse_vary(args.vary)
    gains = (None if args.gains is None else
             gains_by_controller(args.gains, [args.robot], [args.controller])[args.controller])
    start = time.perf_counter()
    try:
        frame = campaign(path, robot=args.robot, controller=args.controller, level=args.level,
                         duration=args.duration, grid=grid, vary=vary, samples=args.samples,
                         seed=args.seed, conditions=flight_conditions(args), gains=gains,
                         workers=args.workers,
                         scheduler=args.scheduler, out=args.out, resume=args.resume,
                         retries=args.retries, timeout=args.timeout)
    except CampaignInterrupted as stop:
        where = (f" in {stop.out / 'flights'}; --resume to fly the rest" if stop.out is not None
                 else " (no --out: nothing saved)")
        print(f"microflight sweep: interrupted: {stop.saved} of {stop.total} flights saved"
              f"{where}", file=sys.stderr)
        return 130
    result = SweepResult.of_campaign(frame, time.perf_counter() - start,
                                     None if args.trajectory is None else str(args.trajectory))
    print(result.table())
    if grid:
        print(result.point_table())
    errors = frame["error"].dropna()
    if len(errors):
        print(f"  {len(errors)} flights raised, e.g.: {errors.iloc[0]}")
    if args.out is not None:
        print(f"wrote {len(frame)} rows to {args.out / 'flights'}", file=sys.stderr)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.to_dict(), indent=1))
        print(f"wrote {args.json}")
    return 0
