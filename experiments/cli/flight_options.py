"""The flight options several subcommands share, declared once.

``--ideal`` and ``--disturbances`` make the :class:`experiments.FlightConditions` of the flights
(:func:`flight_conditions` reads them back), ``--workers`` the number of processes, ``--quick``
a shortened preview; ``--latency``, ``--wind`` and ``--gains`` change the robot, the air and the
controller of ``fly`` and ``compare`` (:func:`latency_seconds`, :func:`wind_vector` and
:func:`load_gains` check them).  Each subcommand calls :func:`add_flight_options` with the
options it has.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from experiments.cli import UserError, positive_int
from experiments.conditions import DISTURBANCES, FlightConditions, with_wind
from microflight.inputs import read_json

__all__ = ["add_flight_options", "flight_conditions", "gain_sections", "latency_seconds",
           "load_gains", "read_gains_file", "wind_vector", "with_latency", "with_wind"]

#: Help of ``--disturbances`` (the same wherever it appears).
DISTURBANCES_HELP = ("lab: the robot's arena model, a random body torque (Robot.arena, "
                     "default); none: controller and sensing alone")

#: Help of ``--latency``.
LATENCY_HELP = ("motion-capture latency in ms (default: the robot's own; rounded to whole "
                "capture periods)")

#: Help of ``--wind``.
WIND_HELP = ("steady wind (m/s, inertial) acting through the stroke-averaged body drag of a "
             "flapping-wing robot (plant.parameters.FLAPPING_DRAG)")

#: Help of ``--gains`` where several controllers fly (``compare``).
COMPARE_GAINS_HELP = (
    "JSON object of gain fields; a `microflight stability` gains file works too. Each compared "
    "controller takes the section whose keys are all its gain fields (BeeCascadedGains: the "
    "top-level entries; SingleLoopGains: under \"single_loop\"), as `microflight export "
    "--gains` decides; a controller with no such section keeps its designed gains; a file that "
    "fits none of them is refused. One file applies to every robot flown")

#: Help of ``--gains`` where one controller flies (``fly``).
GAINS_HELP = ("JSON object of the controller's gain fields (BeeCascadedGains: kp, ki, kd, kq, "
              "kw, ...; SingleLoopGains for the adaptive controller); the others keep their "
              "designed values")


def add_flight_options(
    p: argparse.ArgumentParser,
    *,
    workers: str | None = "worker processes (default: all local cores)",
    quick: str | None = None,
    latency: bool = False,
    wind: bool = False,
    gains: str | None = None,
) -> None:
    """Add ``--ideal``, ``--disturbances`` and the shared options the subcommand has.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    workers : str or None
        Help line of ``--workers`` (``None``: the subcommand has no such option).
    quick : str or None
        Help line of ``--quick`` (``None``: no such option).
    latency : bool
        Add ``--latency MS`` (read with :func:`latency_seconds`).
    wind : bool
        Add ``--wind VX,VY,VZ`` (read with :func:`wind_vector`).
    gains : str or None
        Help line of ``--gains FILE`` (``None``: no such option; ``GAINS_HELP`` where one
        controller flies); read with :func:`load_gains`.
    """
    p.add_argument("--ideal", action="store_true",
                   help="ideal sensing (true state) instead of realistic motion capture")
    p.add_argument("--disturbances", choices=DISTURBANCES, default="lab", help=DISTURBANCES_HELP)
    if workers is not None:
        p.add_argument("--workers", type=positive_int, default=None, help=workers)
    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)
    if gains is not None:
        p.add_argument("--gains", type=Path, default=None, metavar="FILE", help=gains)
    if wind:
        p.add_argument("--wind", default=None, metavar="VX,VY,VZ", help=WIND_HELP)
    if latency:
        p.add_argument("--latency", type=float, default=None, metavar="MS", help=LATENCY_HELP)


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


def latency_seconds(ms: float | None) -> float | None:
    """``--latency`` in s.

    Parameters
    ----------
    ms : float or None
        The option's value, ms (``None``: not given).

    Returns
    -------
    float or None
        The latency in s, ``None`` where not given.

    Raises
    ------
    UserError
        A negative or non-finite latency.
    """
    if ms is None:
        return None
    if not (math.isfinite(ms) and ms >= 0):
        raise UserError(f"--latency: must be a number of ms >= 0, got {ms:g}")
    return ms * 1e-3


def with_latency(robot, ms: float | None):
    """``robot`` with its sensing latency replaced by ``--latency``.

    Parameters
    ----------
    robot : plant.Robot
        The robot.
    ms : float or None
        ``--latency``, ms (``None``: the robot unchanged).

    Returns
    -------
    plant.Robot
        The robot flown.
    """
    from experiments.pipeline import apply_parameters  # not at import: the CLI starts lean

    lat = latency_seconds(ms)
    if lat is None:
        return robot
    return apply_parameters(robot, (("latency", lat),))


def wind_vector(text: str | None) -> tuple[float, float, float] | None:
    """``"0.1,0,0"`` -> ``(0.1, 0.0, 0.0)``.

    Parameters
    ----------
    text : str or None
        ``--wind`` (``None``: not given).

    Returns
    -------
    tuple of 3 float or None
        The wind velocity, m/s, inertial frame; ``None`` where not given.

    Raises
    ------
    UserError
        Not three finite comma-separated numbers.
    """
    if text is None:
        return None
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--wind: expected VX,VY,VZ in m/s, got {text!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise UserError(f"--wind: expected three finite numbers VX,VY,VZ in m/s, got {text!r}")
    return v


def gain_sections(data: dict, gains) -> list[dict]:
    """The sections of a gains file that set fields of ``gains`` (the ``export --gains`` rule).

    A section is the file's top-level non-object entries, or one of its object-valued entries
    (e.g. ``"single_loop"`` of a ``microflight stability`` file); it matches where it is not
    empty and every key is a field of ``gains``.

    Parameters
    ----------
    data : dict
        The file's JSON object.
    gains : dataclass
        A controller's gains (its field names decide).

    Returns
    -------
    list of dict
        The matching sections (one, for a file meant for this controller).
    """
    fields = {f.name for f in dataclasses.fields(gains)}
    flat = {k: v for k, v in data.items() if not isinstance(v, dict)}
    candidates = [flat] + [v for v in data.values() if isinstance(v, dict)]
    return [c for c in candidates if c and set(c) <= fields]


def read_gains_file(path: Path) -> dict:
    """The JSON object of a ``--gains`` file.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    dict
        Its object.

    Raises
    ------
    microflight.InvalidInput
        No such file, not a JSON object, or a file :func:`microflight.inputs.read_json`
        refuses (too large, not text, not valid JSON, nested too deep, a number too long).
    """
    if not path.is_file():
        raise UserError(f"--gains: no such file {str(path)!r}")
    data = read_json(path, f"--gains: {path}")
    if not isinstance(data, dict):
        raise UserError(f"--gains: {path} must hold a JSON object of gain fields")
    return data


def load_gains(path: Path | None, default):
    """``default`` with the fields of the JSON file ``--gains``.

    Parameters
    ----------
    path : pathlib.Path or None
        The file (``None``: not given).
    default : dataclass
        The controller's gains (a gains dataclass with ``replace``).

    Returns
    -------
    dataclass or None
        ``default`` with the file's fields replaced; ``None`` where no file is given.

    Raises
    ------
    UserError
        A missing file, one that is not JSON or not an object (:func:`read_gains_file`), or
        one that names a field ``default`` lacks.
    """
    if path is None:
        return None
    data = read_gains_file(path)
    try:
        return default.replace(**data)
    except (TypeError, ValueError) as exc:
        raise UserError(f"--gains: {path}: {exc}") from None
