"""The ``microflight`` command line.

Each subcommand lives in its own module ``experiments.cli.<name>`` exposing

* ``HELP``: one line for the subcommand list,
* ``add_arguments(parser)``: its options,
* ``run(args) -> int``: the work, returning the exit status.

Errors a user can fix (bad arguments, unreadable files, infeasible problems) are reported as one
line on stderr with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from microflight import MicroflightError

#: Subcommands in the order ``--help`` lists them.
SUBCOMMANDS: tuple[str, ...] = ("trajectory", "compare", "reproduce", "fly", "stability", "sweep",
                               "cache", "export")


class UserError(MicroflightError):
    """An error in the user's input, reported as one line without a traceback."""


def positive_int(text: str) -> int:
    """``argparse`` type for counts (seeds, samples, workers): a whole number >= 1.

    Parameters
    ----------
    text : str
        The command-line value.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block), exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = _OneLineParser(
        prog="microflight",
        description="Trajectories, simulation, control and stability of insect-scale "
        "flapping-wing robots (Bee++ and RoboBee).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"experiments.cli.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``microflight`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except (UserError, ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"microflight {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a library error a user can act on, e.g. trajgen.InfeasibleError
        if type(exc).__name__.endswith("Error") and type(exc).__module__.split(".")[0] in {
            "trajgen",
            "plant",
            "controllers",
            "experiments",
        }:
            print(f"microflight {args.command}: error: {exc}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
