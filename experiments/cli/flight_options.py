"""The flight options several subcommands share, declared once.

``--ideal`` and ``--disturbances`` make the :class:`experiments.FlightConditions` of the flights
(:func:`flight_conditions` reads them back), ``--workers`` the number of processes, ``--quick``
a shortened preview.  Each subcommand calls :func:`add_flight_options` with the options it has.
"""

from __future__ import annotations

import argparse

from experiments.cli import positive_int
from experiments.conditions import DISTURBANCES, FlightConditions

#: Help of ``--disturbances`` (the same wherever it appears).
DISTURBANCES_HELP = ("lab: the robot's arena model, a random body torque (Robot.arena, "
                     "default); none: controller and sensing alone")


def add_flight_options(
    p: argparse.ArgumentParser,
    *,
    workers: str | None = "worker processes (default: all local cores)",
    quick: str | None = None,
) -> None:
    """Add ``--ideal``, ``--disturbances`` and, where help is given, ``--workers``/``--quick``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    workers : str or None
        Help line of ``--workers`` (``None``: the subcommand has no such option).
    quick : str or None
        Help line of ``--quick`` (``None``: no such option).
    """
    p.add_argument("--ideal", action="store_true",
                   help="ideal sensing (true state) instead of realistic motion capture")
    p.add_argument("--disturbances", choices=DISTURBANCES, default="lab", help=DISTURBANCES_HELP)
    if workers is not None:
        p.add_argument("--workers", type=positive_int, default=None, help=workers)
    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)


def flight_conditions(args: argparse.Namespace) -> FlightConditions:
    """The :class:`FlightConditions` of parsed ``--ideal``/``--disturbances`` options.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of a parser given :func:`add_flight_options`.

    Returns
    -------
    FlightConditions
        ``sensing="ideal"`` with ``--ideal``, ``disturbances`` from ``--disturbances``.
    """
    return FlightConditions(sensing="ideal" if args.ideal else "realistic",
                            disturbances=args.disturbances)
