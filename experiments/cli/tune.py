"""``microflight tune``: a controller's gains tuned on training paths, judged on held-out ones."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from experiments.cli import UserError, check_output, positive_int
from experiments.cli.flight_options import add_flight_options, flight_conditions, read_gains_file
from experiments.paths import FAMILIES
from experiments.registry import controller_names, robot_names

HELP = ("tune a controller's gains by exact gradients through the whole flight (or a black-box "
        "baseline on the same flight budget), with a stability gate, judged on held-out paths")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight tune``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robot", choices=list(robot_names()), default="bee++",
                   help="robot (default bee++)")
    p.add_argument("--controller", choices=list(controller_names()), default="cascaded",
                   help="controller (default cascaded)")
    p.add_argument("--family", choices=list(FAMILIES), default=None,
                   help="training path family (with --levels)")
    p.add_argument("--levels", default=None, metavar="L1,L2,...",
                   help="training levels of --family (default its two gentlest)")
    p.add_argument("--held-out", default=None, metavar="L1,L2,...",
                   help="held-out levels of --family (never tuned on)")
    p.add_argument("--trajectory", type=Path, action="append", default=[], metavar="FILE",
                   help="a training trajectory file (`microflight trajectory --out`; repeatable)")
    p.add_argument("--held-out-trajectory", type=Path, action="append", default=[],
                   metavar="FILE", help="a held-out trajectory file (repeatable)")
    p.add_argument("--method", choices=("gradient", "bayes"), default="gradient",
                   help="gradient: exact gradients + L-BFGS-B (default); bayes: Optuna TPE on "
                        "the Dask engine, the black-box baseline")
    p.add_argument("--budget", type=positive_int, default=100,
                   help="training flights the tuner may fly (default 100)")
    p.add_argument("--seeds", default="0,1", metavar="S1,S2,...",
                   help="noise seeds of every evaluation (default 0,1)")
    p.add_argument("--parameters", default=None, metavar="F1,F2,...",
                   help="gain fields to tune (default every positive numeric field)")
    p.add_argument("--gate", choices=("robust", "stable"), default="robust",
                   help="robust: reject unstable and fragile candidates (default); stable: "
                        "reject only unstable ones")
    p.add_argument("--start", type=Path, default=None, metavar="FILE",
                   help="start from the gain fields of this JSON file (default the design)")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="a controller option, e.g. feedforward=yaw (repeatable)")
    add_flight_options(p, workers="local worker processes of --method bayes (default: all "
                                  "local cores; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the bayes trials on an existing Dask cluster (see README)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bayes sampler (default 0)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="write the tuned gains to FILE (JSON: every --gains option reads it)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--every-controller", action="store_true",
                   help="the fair comparison: tune every controller of --robot alike on "
                        "--family --levels, then compare designed and tuned gains on the "
                        "--held-out levels (seeds 10, 11, 12)")


def _numbers(text: str | None, option: str, cast=float) -> list:
    if text is None:
        return []
    try:
        return [cast(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def _options(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--option: expected KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def _paths(args: argparse.Namespace) -> tuple[list, list]:
    from experiments.pipeline.path import flight_path_of

    if args.family is None and not args.trajectory:
        raise UserError("give a training --family (with --levels) or --trajectory FILE")
    if args.family is not None and args.trajectory:
        raise UserError("--family and --trajectory: give one of them")
    if args.family is not None:
        fam = FAMILIES[args.family]
        levels = _numbers(args.levels, "--levels") or list(fam.default_levels[:2])
        held = _numbers(args.held_out, "--held-out")
        return [(args.family, v) for v in levels], [(args.family, v) for v in held]
    if args.levels or args.held_out:
        raise UserError("--levels/--held-out go with --family; use --held-out-trajectory")
    train = [flight_path_of(str(check_file(f)), None) for f in args.trajectory]
    held = [flight_path_of(str(check_file(f)), None) for f in args.held_out_trajectory]
    return train, held


def check_file(path: Path) -> Path:
    """``path`` if it is a file, else a one-line error.

    Parameters
    ----------
    path : pathlib.Path
        A ``--trajectory`` file.
    """
    if not path.is_file():
        raise UserError(f"--trajectory: no such file {str(path)!r}")
    return path


def run(args: argparse.Namespace) -> int:
    """Run ``microflight tune``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.

    Returns
    -------
    int
        Exit status.
    """
    from experiments.tuning import tune

    if args.every_controller:
        return _fair(args)
    check_output(args.out, "--out", suffixes=(".json",))
    train, held = _paths(args)
    start = read_gains_file(args.start) if args.start is not None else None
    res = tune(args.robot, args.controller, train, held_out=held,
               parameters=args.parameters.split(",") if args.parameters else None,
               method=args.method, budget=args.budget,
               seeds=_numbers(args.seeds, "--seeds", int), gate=args.gate,
               conditions=flight_conditions(args), controller_options=_options(args.option),
               workers=args.workers, scheduler=args.scheduler, seed=args.seed, start=start)
    if args.out is not None:
        res.save(args.out)
    if args.json:
        print(json.dumps(res_json(res), indent=1))
    else:
        print(res.table())
        if args.out is not None:
            print(f"gains written to {args.out}")
    sys.stdout.flush()
    return 0


def res_json(res) -> dict:
    """The result as a JSON-ready object (scores in m, the history's curve).

    Parameters
    ----------
    res : experiments.TuneResult
        What :func:`experiments.tune` returned.
    """
    import dataclasses

    def scores(s):
        return None if s is None else dataclasses.asdict(s)

    return dict(robot=res.robot, controller=res.controller, method=res.method, gains=res.gains,
                start=res.start, train=scores(res.train), held_out=scores(res.held_out),
                verdict=dataclasses.asdict(res.verdict), gate=res.gate, flights=res.flights,
                reference=None if res.reference is None else dataclasses.asdict(res.reference),
                seconds=res.seconds, rejected=res.rejected,
                curve=[[f, v] for f, v in res.curve()])


def _fair(args: argparse.Namespace) -> int:
    """``--every-controller``: :func:`experiments.tuning.fair.fair_comparison`."""
    from experiments.tuning.fair import fair_comparison

    if args.family is None or not args.held_out:
        raise UserError("--every-controller needs --family and --held-out levels")
    for option, value in (("--out", args.out), ("--start", args.start),
                          ("--parameters", args.parameters), ("--option", args.option),
                          ("--trajectory", args.trajectory)):
        if value:
            raise UserError(f"{option} does not go with --every-controller")
    levels = _numbers(args.levels, "--levels") or list(FAMILIES[args.family].default_levels[:2])
    res = fair_comparison(args.robot, args.family, levels, _numbers(args.held_out, "--held-out"),
                          method=args.method, budget=args.budget,
                          seeds=_numbers(args.seeds, "--seeds", int), gate=args.gate,
                          conditions=flight_conditions(args), workers=args.workers or 1)
    print(res.table())
    return 0
