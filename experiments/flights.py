"""Small helpers shared by the scenarios: nominal controllers by name, fly many seeds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import plant
from experiments.conditions import FlightConditions
from experiments.registry import make_controller, make_robot
from microflight import InvalidInput

_CONTROLLERS: dict[tuple, object] = {}


def nominal_controller(robot_name: str, controller_name: str, **kwargs):
    """The controller ``controller_name`` designed for the nominal robot ``robot_name``.

    One object per arguments and process: ``plant.simulate`` caches its built flight functions
    per controller object, so reusing it makes every later flight start at once. Flights of a
    perturbed robot keep this nominal controller, as a real controller designed for the
    nominal model would fly a robot that differs from it.

    Parameters
    ----------
    robot_name, controller_name : str
        Registered names.
    **kwargs
        Options of the controller's factory (``yaw="off"``, ``gains=...``).

    Returns
    -------
    plant.Controller
        The shared controller object.
    """
    key = (robot_name, controller_name, tuple(sorted(kwargs.items())))
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = make_controller(controller_name, make_robot(robot_name), **kwargs)
    return _CONTROLLERS[key]


def fly_seeds(
    robot: str,
    controller,
    reference,
    duration: float,
    seeds: Sequence[int],
    *,
    conditions: FlightConditions = FlightConditions(),
    **options: Any,
) -> list:
    """One ``FlightLog`` per seed of the robot ``robot`` (a short name: the nominal robot).

    Uses ``plant.simulate_batch`` for several seeds.

    Parameters
    ----------
    robot : str or plant.Robot
        Registered robot name, or a robot object (e.g. a variant of the nominal robot).
    controller : plant.Controller
        The controller flown.
    reference : object
        Any reference :func:`plant.simulate` accepts.
    duration : float
        Flight time (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and arena disturbances.
    **options
        Further :func:`plant.simulate` options.

    Returns
    -------
    list of plant.FlightLog
        One per seed, in order.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise InvalidInput("seeds: at least one seed is needed")
    rb = make_robot(robot) if isinstance(robot, str) else robot
    kw = conditions.simulate_options(rb)
    if len(seeds) > 1:
        return list(plant.simulate_batch(rb, controller, reference, duration, seeds=seeds,
                                         **kw, **options))
    return [plant.simulate(rb, controller, reference, duration, seed=seeds[0], **kw, **options)]
