"""The flight arena's disturbances: what the papers blame for their errors.

Both papers fly tethered robots in still air and report errors far larger than sensing noise
alone produces in simulation (a disturbance-free Bee++ hover errs by ~0.002 cm). Each robot
carries its own arena model, ``Robot.arena`` (a :class:`plant.Disturbances`: a random body torque
and a random vertical force, first-order Gauss-Markov with 0.2-s correlation), sized once per robot
from one experiment each and held fixed for every other scenario and the comparison; the values
and how they were sized are in :mod:`plant.parameters` (``BEE_ARENA_TORQUE_STD``,
``ROBOBEE_ARENA_TORQUE_STD``, ``*_ARENA_VERTICAL_FORCE_STD``). A robot of one's own gets an arena
by passing ``arena=plant.Disturbances(...)`` to its constructor.

``disturbances="none"`` (:class:`experiments.FlightConditions`) flies without them, to show what
the controller and sensing alone give.
"""

from __future__ import annotations

from typing import Any

import plant
from experiments.conditions import FlightConditions


def disturbances(robot: Any, mode: str = "lab") -> plant.Disturbances:
    """The arena's disturbances for ``robot`` (``mode="lab"``) or none (``"none"``).

    Parameters
    ----------
    robot : plant.Robot or str
        The robot, or a registered robot name (``experiments.registry``).
    mode : {"lab", "none"}
        The robot's arena model (:attr:`plant.Robot.arena`), or still air.

    Returns
    -------
    plant.Disturbances
        What :func:`plant.simulate` takes as ``disturbances=``.
    """
    conditions = FlightConditions(disturbances=mode)
    if isinstance(robot, str):
        from experiments.registry import make_robot

        robot = make_robot(robot)
    return conditions.disturbances_for(robot)
