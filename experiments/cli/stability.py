"""``microflight stability``: the papers' stability claims re-checked numerically, as a table."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from experiments.cli import FIGURE_SUFFIXES, UserError, check_output
from experiments.registry import robot_names

HELP = ("equilibria, eigenvalues, Lyapunov checks, region of attraction and loop margins of both "
        "controllers (Bena et al. 2022 eqs. 12-17, Chirarattananon et al. 2014 eqs. 24-28)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight stability``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robot", choices=[*robot_names(), "all"], default="all",
                   help="robot (default: all)")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="JSON file: BeeCascadedGains fields (kp, ki, kd, kq, kw, integral_limit; "
                   "kq/kw may be 3x3 matrices for the attitude analyses) and optionally "
                   '"single_loop": {SingleLoopGains fields}')
    p.add_argument("--json", action="store_true", help="print the full results as JSON")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="every table after the summary (equilibria, Lyapunov, region of "
                   "attraction, margins of every loop, latency sweep)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the samples (default 0)")
    p.add_argument("--samples", type=int, default=2000,
                   help="sampled states per Lyapunov check (default 2000)")
    p.add_argument("--roa-samples", type=int, default=12,
                   help="initial errors per angle for the region of attraction (default 12)")
    p.add_argument("--latency", type=str, default=None, metavar="MS,MS,...",
                   help="latencies (ms) of the margin sweep (default: 0, nominal, 2x nominal)")
    p.add_argument("--no-linear", action="store_true",
                   help="skip the closed-loop linearizations and margins")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE",
                   help="write the margins-vs-latency figure(s) to FILE (one per robot)")
    p.add_argument("--fly", type=int, default=0, metavar="N",
                   help="also fly N seeds of `fly hover` (realistic sensing, the arena's "
                   "disturbances) with each controller and these gains, and count the crashes")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when a hover loop is unstable or a --fly flight crashes "
                   "(for scripts and CI; fragile margins are reported, not failed)")


def _load_gains(path: Path | None, robot):
    from controllers import default_gains
    from controllers.single_loop.gains import default_gains as sl_default

    g, sl, Kq, Kw = default_gains(robot), None, None, None
    if path is None:
        return g, sl, Kq, Kw
    from experiments.cli.flight_options import read_gains_file

    data = dict(read_gains_file(path))
    sl_over = data.pop("single_loop", None)
    for key in ("kq", "kw"):
        if key in data and np.asarray(data[key], float).shape == (3, 3):
            M = np.asarray(data.pop(key), float)
            if key == "kq":
                Kq = M
            else:
                Kw = M
    try:
        g = g.replace(**data) if data else g
        if sl_over:
            sl = sl_default(robot).replace(**sl_over)
    except (TypeError, ValueError) as exc:
        raise UserError(f"--gains: {exc}") from exc
    return g, sl, Kq, Kw


def _arena_flights(robot, rep, g, sl, n: int) -> dict[str, dict]:
    """``fly hover`` (5 s, realistic sensing, the arena's disturbances) for seeds ``0..n-1`` with
    both controllers and the report's gains (``BeeCascaded`` only for diagonal ``Kq``, ``Kw``):
    which seeds crashed, and why."""
    import plant
    from controllers import BeeCascaded, SingleLoopAdaptive
    from experiments.cli.fly import PATHS
    from experiments.conditions import FlightConditions
    from experiments.papers.bena import HOVER_POSITION
    from trajgen import references as R

    if n <= 0:
        return {}
    conditions = FlightConditions()
    duration = PATHS["hover"][1]
    make = {"SingleLoopAdaptive": lambda: SingleLoopAdaptive(robot, gains=sl)}
    if np.allclose(rep.Kq, np.diag(np.diag(rep.Kq))) and np.allclose(rep.Kw,
                                                                     np.diag(np.diag(rep.Kw))):
        gl = g.replace(kq=tuple(np.diag(rep.Kq)), kw=tuple(np.diag(rep.Kw)))
        make = {"BeeCascaded": lambda: BeeCascaded(robot, gains=gl), **make}
    out = {}
    for name, ctrl in make.items():
        logs = plant.simulate_batch(robot, ctrl(), R.hover(HOVER_POSITION), duration,
                                    seeds=list(range(n)), **conditions.simulate_options(robot))
        out[name] = {"n": n, "duration": duration, "conditions": conditions.describe(),
                     "crashed": {s: log.crash_reason for s, log in enumerate(logs)
                                 if log.crashed}}
    return out


def _adaptive_logs(robot):
    """One ideal-sensing hover flight from a 2-cm offset, single-loop controller (eqs. 24-28)."""
    import plant
    from controllers import SingleLoopAdaptive
    from trajgen import references as R

    if robot.n_actuator_state == 0:
        return []
    log = plant.simulate(robot, SingleLoopAdaptive(robot), R.hover((0.0, 0.0, 0.15)), 2.0,
                         sensing="ideal", position_offset=(0.02, -0.01, 0.01), compile=False)
    return [log]


@contextlib.contextmanager
def _progress(label: str):
    """``progress(stage)`` for :func:`stability_report`: a tqdm line on stderr, only on a
    terminal (no carriage returns in logs)."""
    from tqdm import tqdm

    bar = tqdm(total=None, desc=f"stability {label}", file=sys.stderr, leave=False,
               disable=not sys.stderr.isatty(), bar_format="{desc}: {postfix} {elapsed}")

    def show(stage: str) -> None:
        bar.set_postfix_str(stage)

    try:
        yield show
    finally:
        bar.close()


def run(args: argparse.Namespace) -> int:
    """Run ``microflight stability``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from controllers.stability import plot_latency_sweep
    from controllers.stability.report import stability_report
    from experiments.registry import make_robot

    names = list(robot_names()) if args.robot == "all" else [args.robot]
    if args.plot is not None and args.no_linear:
        raise UserError("--plot: the figure shows the margins of the linearizations, which "
                        "--no-linear skips; drop one of them")
    check_output(args.plot, "--plot", suffixes=FIGURE_SUFFIXES)
    if args.samples < 1 or args.roa_samples < 0:
        raise UserError("--samples must be >= 1 and --roa-samples >= 0")
    lats = None
    if args.latency is not None:
        try:
            lats = [float(s) * 1e-3 for s in args.latency.split(",") if s.strip()]
        except ValueError as exc:
            raise UserError(f"--latency: expected comma-separated numbers (ms), got "
                            f"{args.latency!r}") from exc
        if any(not (x >= 0 and math.isfinite(x)) for x in lats):
            raise UserError("--latency: latencies must be finite and >= 0")
    if args.fly < 0:
        raise UserError(f"--fly: the number of seeds must be >= 0, got {args.fly}")
    out, failed = [], []
    for name in names:
        robot = make_robot(name)
        g, sl, Kq, Kw = _load_gains(args.gains, robot)
        with _progress(robot.name) as bar:
            rep = stability_report(robot, Kq=Kq, Kw=Kw, bee_gains=g, single_loop_gains=sl,
                                   seed=args.seed, n_samples=args.samples,
                                   roa_per_angle=args.roa_samples, linear=not args.no_linear,
                                   latencies=lats, adaptive_logs=_adaptive_logs(robot),
                                   progress=bar)
        if args.plot is not None and rep.latency.get("BeeCascaded"):
            path = args.plot if len(names) == 1 else args.plot.with_name(
                f"{args.plot.stem}_{name.replace('+', 'p')}{args.plot.suffix}")
            path.parent.mkdir(parents=True, exist_ok=True)
            plot_latency_sweep(rep.latency["BeeCascaded"], path)
        flights = _arena_flights(robot, rep, g, sl, args.fly)
        failed += _check_failures(rep, flights)
        if args.json:
            out.append({**rep.to_dict(), "arena_flights": flights})
        else:
            print(rep.summary("default gains" if args.gains is None else f"gains {args.gains}",
                              flights, verbose=args.verbose))
            if args.verbose:
                print(rep.table())
    if args.json:
        print(json.dumps(out, indent=1))
    if args.check and failed:
        print(f"check failed: {'; '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def _check_failures(rep, flights: dict) -> list[str]:
    """What ``--check`` fails on: an unstable hover loop, a crashed ``--fly`` flight."""
    bad = [f"{rep.robot} {name} hover loop {lin.verdict}" for name, lin in rep.linear.items()
           if not isinstance(lin, str) and lin.verdict == "unstable"]
    bad += [f"{rep.robot} {name}: {len(res['crashed'])} of {res['n']} arena hovers crashed"
            for name, res in flights.items() if res["crashed"]]
    return bad
