"""``microflight fly``: fly one paper scenario, a built-in path, or a trajectory file."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from experiments.cli import FIGURE_SUFFIXES, UserError, check_output
from experiments.cli import flight_options as C
from experiments.cli.flight_options import GAINS_HELP, add_flight_options, flight_conditions
from experiments.registry import DEFAULT_CONTROLLER, DEFAULT_ROBOT, controller_names, robot_names

HELP = "fly one scenario of the papers, a built-in path, or a trajectory file, and report errors"

#: Built-in paths flown with --robot/--controller: name -> (help, default duration in s).
PATHS = {
    "hover": ("hover at [0, 0, 15] cm, yaw 0", 5.0),
    "infinity": ("infinity path of Bena et al. eq. 21", 2 * math.pi),
    "yaw-steps": ("hover with yaw steps 0/90/0/-90 deg every 2 s", 8.0),
    "yaw-sine": ("hover with yaw (pi/4) sin(4t), Bena et al. eq. 19", 5.0),
    "yaw-pointing": ("hover pointing b1 at [10, 0, 15] cm from t = 2 s, eq. 20", 6.0),
    "waypoints": ("three-waypoint minimum-snap path in 1.5 s (Chirarattananon et al.)", 3.5),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight fly``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    from experiments.papers.scenarios import SCENARIOS

    p.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO",
                   help="a paper scenario (" + ", ".join(SCENARIOS) + ") flown exactly as in "
                   "`reproduce`, or a built-in path (" + ", ".join(PATHS) + ") flown with "
                   "--robot/--controller")
    p.add_argument("--trajectory", type=Path, default=None, metavar="FILE",
                   help="a trajectory JSON file written by `microflight trajectory --out`")
    p.add_argument("--robot", choices=list(robot_names()), default=None,
                   help=f"robot (default {DEFAULT_ROBOT})")
    p.add_argument("--controller", choices=list(controller_names()), default=None,
                   help=f"controller (default {DEFAULT_CONTROLLER})")
    p.add_argument("--duration", type=float, default=None,
                   help="flight time in s (default: the path's; trajectories +1 s)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    add_flight_options(p, workers=None, gains=GAINS_HELP, wind=True, latency=True)
    p.add_argument("--plot", type=Path, default=None, metavar="FILE",
                   help="write the 3-D path figure to FILE (and FILE_attitude.png next to it)")
    p.add_argument("--animate", type=Path, default=None, metavar="FILE",
                   help="write an animation of the flight to FILE (.gif, or .mp4 with the "
                        "video extra)")
    p.add_argument("--log", type=Path, default=None, metavar="FILE",
                   help="keep the flight: FILE.npz (every array; plant.FlightLog.load reads it) "
                   "or FILE.csv (one row per sample)")
    p.add_argument("--fail-on-crash", action="store_true",
                   help="exit 1 when the flight crashes (for scripts and CI)")


def _reference(args):
    from experiments.papers.bena import (
        HOVER_POSITION,
        POINTING_TARGET,
        YAW_STEP_ANGLES,
        YAW_STEP_TIMES,
    )
    from experiments.papers.chirarattananon import min_snap_trajectory
    from trajgen import references as R

    name = args.scenario
    if name == "hover":
        return R.hover(HOVER_POSITION)
    if name == "infinity":
        return R.infinity()
    if name == "yaw-steps":
        return R.hover(HOVER_POSITION, yaw=R.yaw_steps(YAW_STEP_TIMES, YAW_STEP_ANGLES))
    if name == "yaw-sine":
        return R.hover(HOVER_POSITION, yaw=R.yaw_sine())
    if name == "yaw-pointing":
        return R.hover(HOVER_POSITION, yaw=R.yaw_pointing(POINTING_TARGET, t_on=2.0))
    return min_snap_trajectory(1.5)


def _check_trajectory_size(path: Path) -> None:
    """Refuse, before reading it, a trajectory file whose reading would exceed the flights'
    memory limit (``MICROFLIGHT_MEMORY_LIMIT`` or half the available memory): a JSON file takes
    :data:`microflight.inputs.JSON_MEMORY_PER_BYTE` times its size to parse, an .npz file at
    least its size."""
    from microflight.inputs import JSON_MEMORY_PER_BYTE
    from plant._sim_options import check_memory

    size = path.stat().st_size
    need = size * (JSON_MEMORY_PER_BYTE if path.suffix == ".json" else 1)
    check_memory(need, f"--trajectory: {path} ({size / 1e9:.3g} GB) needs about "
                 f"{need / 1e9:.3g} GB to read", "split the path into shorter ones, or raise "
                 "MICROFLIGHT_MEMORY_LIMIT")


def _load_trajectory(path: Path):
    import trajgen

    if not path.is_file():
        raise UserError(f"--trajectory: no such file {str(path)!r}")
    _check_trajectory_size(path)
    try:
        traj = trajgen.PiecewisePolynomial.load(path)
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"--trajectory: {path} is not a trajectory file ({exc})") from None
    if traj.dim not in (3, 4):
        raise UserError(f"--trajectory: {path} has dimension {traj.dim}; a flight needs 3 "
                        "(x, y, z) or 4 (x, y, z, yaw)")
    if traj.times[0] < 0:
        raise UserError(f"--trajectory: {path} starts at t = {traj.times[0]:g} s; a flight "
                        "starts at t = 0, so its times must be >= 0")
    return traj


def _percent(fraction: float) -> str:
    """``0.016 %``: never ``0.0 %`` for a fraction that is not zero."""
    return "0 %" if fraction == 0 else f"{100 * fraction:.2g} %"


#: Next to the RMS yaw error of a controller that leaves yaw free (as ``compare`` says).
YAW_FREE_NOTE = "(yaw left free by this controller)"


def _print_log(log, label: str, robot=None, yaw_free: bool = False) -> None:
    from experiments import metrics as M

    e = log.rms_position_error() * 100
    print(label)
    print(f"  flight time      {log.t[-1]:.3f} s")
    print(f"  RMS error x/y/z  {e[0]:.2f} / {e[1]:.2f} / {e[2]:.2f} cm")
    print(f"  max pos. error   {100 * M.max_position_error(log):.2f} cm")
    print(f"  RMS yaw error    {math.degrees(log.rms_yaw_error()):.2f} deg"
          + (f" {YAW_FREE_NOTE}" if yaw_free else ""))
    rp = M.rms_roll_pitch(log)
    print(f"  RMS roll/pitch   {math.degrees(rp[0]):.2f} / {math.degrees(rp[1]):.2f} deg")
    print(f"  saturated        {_percent(log.saturation_fraction())} of the steps")
    if robot is None:
        eff = log.control_effort()
        print(f"  RMS command      thrust {1e3 * eff[0]:.3f} mN, torque "
              + " / ".join(f"{1e6 * x:.3f}" for x in eff[1:]) + " uN m")
    else:  # what the actuators produced, and how far the command went beyond them
        tau = M.rms(log.torque)
        print(f"  RMS thrust       {1e3 * M.rms(log.force[:, 2]):.3f} mN; torque produced "
              + " / ".join(f"{1e6 * x:.3f}" for x in tau) + " uN m")
        ex = M.command_excess(log, robot)
        beyond = ": beyond the actuators, saturated" if ex.ratio > 1 + 1e-9 else ""
        print(f"  peak torque cmd  {ex.ratio:.3g} x the axis-{ex.axis + 1} limit "
              f"({1e6 * ex.limit:.3g} uN m) at t = {ex.t:.3f} s{beyond}")
    print(f"  crashed          {'yes: ' + str(log.crash_reason) if log.crashed else 'no'}")


#: Built-in paths that command a yaw motion.
YAW_PATHS = ("yaw-steps", "yaw-sine", "yaw-pointing")


def _check_yaw(controller: str, scenario: str | None, ref) -> None:
    """Refuse a yaw motion for a controller that leaves yaw free (its yaw error means nothing)."""
    import numpy as np

    from experiments import registry

    if registry.controller(controller).tracks_yaw:
        return
    moves = scenario in YAW_PATHS
    if getattr(ref, "dim", 0) == 4:
        t = np.linspace(ref.times[0], ref.times[-1], 200)
        moves = float(np.ptp(ref(t)[:, 3])) > 1e-6
    if moves:
        raise UserError(f"--controller {controller}: it leaves the yaw angle free "
                        "(Chirarattananon et al. 2014, Sec. III), so a path with a yaw motion "
                        "would report a meaningless yaw error; fly a path without yaw, or "
                        "--controller cascaded")


def run(args: argparse.Namespace) -> int:
    """Fly and print the errors; optionally draw the figures.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from experiments.papers.scenarios import SCENARIOS, run_scenario

    if (args.scenario is None) == (args.trajectory is None):
        raise UserError("give exactly one of SCENARIO or --trajectory FILE")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be positive, got {args.duration}")
    conditions = flight_conditions(args)
    check_output(args.plot, "--plot", suffixes=(*FIGURE_SUFFIXES, ""))
    check_output(args.log, "--log", suffixes=(".npz", ".csv"))
    check_output(args.animate, "--animate", suffixes=(".gif", ".mp4"))
    wind = C.wind_vector(args.wind)
    C.latency_seconds(args.latency)
    if args.scenario in SCENARIOS:
        if args.robot or args.controller or args.duration:
            raise UserError(f"{args.scenario} is a paper scenario with its own robot, controller "
                            "and duration; use a built-in path or --trajectory to choose them")
        given = [o for o, v in (("--gains", args.gains), ("--wind", args.wind),
                                ("--latency", args.latency)) if v is not None]
        if given:
            raise UserError(f"{args.scenario} is a paper scenario flown as in the paper; "
                            f"{', '.join(given)} apply to a built-in path or --trajectory")
        result = run_scenario(args.scenario, conditions=conditions)
        log = result.logs[0]
        heading = (f"{result.description}: {result.robot} / {result.controller}, "
                   f"{conditions.sensing} sensing, seed {result.seeds[0]}")
        _print_log(log, heading)
        for m in result.metrics.values():
            paper = "" if m.paper is None else f"   (paper: {m.paper.value:g} {m.paper.unit})"
            print(f"  {m.name:22s} {m.ours:8.2f} {m.unit}{paper}")
    else:
        import plant
        from experiments import registry
        from experiments.registry import make_controller, make_robot

        if args.trajectory is not None:
            ref = _load_trajectory(args.trajectory)
            duration = args.duration or float(ref.times[-1]) + 1.0
            label = str(args.trajectory)
        elif args.scenario in PATHS:
            ref, duration = _reference(args), args.duration or PATHS[args.scenario][1]
            label = PATHS[args.scenario][0]
        else:
            raise UserError(f"unknown scenario {args.scenario!r}; choose a paper scenario "
                            f"({', '.join(SCENARIOS)}) or a path ({', '.join(PATHS)})")
        ctrl_key = args.controller or DEFAULT_CONTROLLER
        _check_yaw(ctrl_key, args.scenario, ref)
        nominal = make_robot(args.robot or DEFAULT_ROBOT)
        ctrl = make_controller(ctrl_key, nominal)
        if args.gains is not None and getattr(ctrl, "gains", None) is None:
            raise UserError(f"--gains: controller {ctrl_key!r} has no gains (a 'gains' "
                            "dataclass with replace()) for a gains file to change")
        gains = C.load_gains(args.gains, getattr(ctrl, "gains", None))
        if gains is not None:
            ctrl = make_controller(ctrl_key, nominal, gains=gains)
        # the controller is designed for the nominal robot; --latency changes what it flies
        robot = C.with_latency(nominal, args.latency)
        options = conditions.simulate_options(robot)
        options["disturbances"] = C.with_wind(options["disturbances"], wind)
        log = plant.simulate(robot, ctrl, ref, duration, seed=args.seed, **options)
        extra = "".join(f", {k} {v}" for k, v, in (
            ("gains", args.gains), ("wind", f"{args.wind} m/s" if args.wind else None),
            ("latency", f"{args.latency:g} ms" if args.latency is not None else None))
            if v is not None)
        heading = (f"{label}: {robot.name} / {ctrl.name}, {conditions.sensing} sensing, "
                   f"seed {args.seed}{extra}")
        _print_log(log, heading, robot,
                   yaw_free=not registry.controller(ctrl_key).tracks_yaw)
    if args.plot is not None:
        from experiments.figures import plot_attitude, plot_path_3d, save

        path = save(plot_path_3d(log, title=heading), args.plot)
        att = save(plot_attitude(log, title=heading),
                   path.with_name(path.stem + "_attitude" + path.suffix))
        print(f"figures: {path}, {att}")
    if args.animate is not None:
        print(f"animation: {log.animate(args.animate, fps=15)}")
    if args.log is not None:
        written = log.to_npz(args.log) if args.log.suffix == ".npz" else log.to_csv(args.log)
        print(f"log: {written}")
    if args.fail_on_crash and log.crashed:
        print(f"fly: the flight crashed ({log.crash_reason}) and --fail-on-crash is set",
              file=sys.stderr)
        return 1
    return 0
