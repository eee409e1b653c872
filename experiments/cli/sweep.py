"""``microflight sweep``: Monte Carlo over seeds and robot-parameter perturbations."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments import registry
from experiments.cli import UserError, check_output, positive_int
from experiments.cli.flight_options import add_flight_options, flight_conditions
from experiments.paths import FAMILIES
from experiments.registry import DEFAULT_CONTROLLER, DEFAULT_ROBOT, controller_names, robot_names

HELP = ("Monte Carlo sweep: fly one path many times over seeds and perturbed robot "
        "parameters on the local cores")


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
    p.add_argument("--level", type=float, default=None,
                   help="family level: maneuver time (waypoints) or omega (infinity, yaw_sine); "
                        "default the family's gentlest")
    p.add_argument("--samples", type=positive_int, default=16,
                   help="number of flights (default 16)")
    p.add_argument("--vary", action="append", default=[], metavar="PARAM=SPREAD",
                   help="perturb a robot parameter by a uniform relative spread, e.g. mass=0.1, "
                        "inertia=0.2, latency=0.5 (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    add_flight_options(p)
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


def run(args: argparse.Namespace) -> int:
    """Run the sweep with a progress bar and print the statistics.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from experiments.batch import stderr_progress
    from experiments.sweep import sweep

    check_output(args.json, "--json")
    if FAMILIES[args.family].error == "yaw" and not registry.controller(args.controller).tracks_yaw:
        raise UserError(f"--controller {args.controller}: it leaves the yaw angle free, so the "
                        f"{args.family} family's yaw error would mean nothing; choose another "
                        "family or --controller cascaded")
    result = sweep(robot=args.robot, controller=args.controller, family_name=args.family,
                   level=args.level, samples=args.samples, vary=parse_vary(args.vary),
                   seed=args.seed, conditions=flight_conditions(args),
                   workers=args.workers, progress=stderr_progress("sweep"))
    print(result.table())
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.to_dict(), indent=1))
        print(f"wrote {args.json}")
    return 0
