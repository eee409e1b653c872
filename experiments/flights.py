"""Small helpers shared by the scenarios: nominal controllers by name, fly many seeds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import plant
from experiments.registry import make_controller, make_robot
from microflight import MicroflightError

SENSING = ("realistic", "ideal")


_CONTROLLERS: dict[tuple, object] = {}


def nominal_controller(robot_name: str, controller_name: str, **kwargs):
    """The controller ``controller_name`` designed for the nominal robot ``robot_name``.

    One object per arguments and process: ``plant.simulate`` caches its built flight functions
    per controller object, so reusing it makes every later flight start at once. Flights of a
    perturbed robot keep this nominal controller, as a real controller designed for the
    nominal model would fly a robot that differs from it.
    """
    key = (robot_name, controller_name, tuple(sorted(kwargs.items())))
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = make_controller(controller_name, make_robot(robot_name), **kwargs)
    return _CONTROLLERS[key]


def check_sensing(sensing: str) -> str:
    """``sensing`` if valid, else a ValueError naming it."""
    if sensing not in SENSING:
        raise MicroflightError(f"sensing: must be 'realistic' or 'ideal', not {sensing!r}")
    return sensing


def fly_seeds(
    robot: str,
    controller,
    reference,
    duration: float,
    seeds: Sequence[int],
    *,
    sensing: str = "realistic",
    disturbances: str = "lab",
    **options: Any,
) -> list:
    """One ``FlightLog`` per seed of the nominal robot ``robot`` (short name).

    ``disturbances`` is ``"lab"`` (the arena model of :mod:`experiments.lab`) or ``"none"``.
    Uses ``plant.simulate_batch`` for several seeds.
    """
    from experiments.lab import disturbances as arena

    check_sensing(sensing)
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise MicroflightError("seeds: at least one seed is needed")
    rb = make_robot(robot)
    dist = arena(robot, disturbances)
    if len(seeds) > 1:
        return list(plant.simulate_batch(rb, controller, reference, duration, seeds=seeds,
                                         sensing=sensing, disturbances=dist, **options))
    return [plant.simulate(rb, controller, reference, duration, seed=seeds[0], sensing=sensing,
                           disturbances=dist, **options)]
