"""``microflight export``: a controller (and the Bee++ drive-level map) as self-contained C99."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from experiments.cli import UserError
from experiments.registry import controller_names, robot_names

HELP = ("export a controller as self-contained C99 (NAME.c, NAME.h, NAME.json, example_main.c, "
        "Makefile): NAME_step, NAME_initial_state and, for the Bee++, NAME_actuator_map; "
        "--float --target cortex-m4f for a single-precision flight computer")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight export``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robot", choices=list(robot_names()), required=True, help="robot")
    p.add_argument("--controller", choices=list(controller_names()), required=True,
                   help="controller")
    p.add_argument("--name", required=True, metavar="NAME",
                   help="C prefix of the entry points and macros (a C identifier)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="JSON object of the controller's gain fields; a `microflight stability` "
                   "gains file (BeeCascadedGains fields, SingleLoopGains under \"single_loop\") "
                   "works too: the section whose keys are this controller's gains is used")
    p.add_argument("--float", action="store_true",
                   help="single precision (float) instead of double everywhere: float math "
                   "functions and literals, no promotion to double (for a single-precision "
                   "FPU such as the Cortex-M4F's)")
    p.add_argument("--target", choices=["host", "cortex-m4f"], default="host",
                   help="what the written Makefile builds: host (default; builds and runs the "
                   "example with cc) or cortex-m4f (cross-compiles NAME.o/libNAME.a with "
                   "arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 "
                   "-mfloat-abi=hard -O2; `make run-host` runs the example here)")
    p.add_argument("--link-solver", action="store_true",
                   help="for a controller whose step calls a QP solver library (mpc): write the "
                   "step as C with a Makefile and LINKS.txt that link the solver shipped with "
                   "CasADi (host, double; not self-contained)")
    p.add_argument("--force", action="store_true",
                   help="overwrite files in DIR that an earlier export did not write (by "
                   "default such a file, e.g. your own Makefile, stops the export)")


def _gain_overrides(path: Path, gains) -> dict:
    """The entries of the gains file that are fields of ``gains`` (a gains dataclass)."""
    from experiments.cli.flight_options import gain_sections, read_gains_file

    data = read_gains_file(path)

    fields = {f.name for f in dataclasses.fields(gains)}
    matching = gain_sections(data, gains)
    if len(matching) != 1:
        raise UserError(f"--gains: expected one JSON object whose keys are {type(gains).__name__} "
                        f"fields ({', '.join(sorted(fields))}); found {len(matching)} in {path}")
    return matching[0]


def run(args: argparse.Namespace) -> int:
    """Export and print the files written.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        Exit status 0.
    """
    from controllers.export import export_c
    from experiments.registry import make_controller, make_robot

    robot = make_robot(args.robot)
    controller = make_controller(args.controller, robot)
    if args.gains is not None:
        gains = getattr(controller, "gains", None)
        if gains is None or not dataclasses.is_dataclass(gains) or not hasattr(gains, "replace"):
            raise UserError(f"--gains: controller {args.controller!r} has no gains dataclass")
        overrides = _gain_overrides(args.gains, gains)
        try:
            gains = gains.replace(**overrides)
        except (TypeError, ValueError) as exc:
            raise UserError(f"--gains: {exc}") from None
        controller = make_controller(args.controller, robot, gains=gains)
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f"--out: {str(args.out)!r} exists and is not a directory")
    if args.link_solver:
        return _export_linked(controller, args)
    exported = export_c(controller, args.out, name=args.name,
                        precision="float" if args.float else "double", target=args.target,
                        force=args.force)
    for path in exported.files.values():
        print(path)
    if args.target == "cortex-m4f":
        print(f"cross-compile: make -C {exported.directory}; run the example here: "
              f"make -C {exported.directory} run-host")
        if not args.float:
            print("note: a double export on the Cortex-M4F's single-precision FPU runs every "
                  "operation in software; --float for the FPU", file=sys.stderr)
    else:
        print(f"build and run: make -C {exported.directory}")
    return 0


def _export_linked(controller, args: argparse.Namespace) -> int:
    """``--link-solver``: :func:`controllers.mpc.export.export_step_c` (the MPC's step, linking
    its QP solver), printing the files and the library it links."""
    from controllers.mpc import ModelPredictive
    from controllers.mpc.export import export_step_c

    if not isinstance(controller, ModelPredictive):
        raise UserError(f"--link-solver: controller {args.controller!r} calls no solver "
                        "library; its export is self-contained without the option")
    if args.float or args.target != "host":
        raise UserError("--link-solver: the solver library is the host's double-precision "
                        "build shipped with CasADi; --float and --target cortex-m4f do not "
                        "apply")
    out = export_step_c(controller, args.out, name=args.name)
    for key in ("source", "makefile", "links"):
        print(out[key])
    print(f"links: {out['library']}; build: make -C {args.out}")
    return 0

