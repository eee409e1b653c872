"""Small helpers shared by the scenarios: build robots and controllers by name, fly many seeds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import plant

#: Command-line / table names of the robots -> factory names in ``plant``.
ROBOTS: dict[str, str] = {"bee++": "bee_plus_plus", "robobee": "robobee"}
#: Names of the controllers -> class names in ``controllers``.
CONTROLLERS: dict[str, str] = {"cascaded": "BeeCascaded", "adaptive": "SingleLoopAdaptive"}
SENSING = ("realistic", "ideal")


def make_robot(name: str):
    """A robot by its short name (``"bee++"`` or ``"robobee"``)."""
    if name not in ROBOTS:
        raise ValueError(f"robot: unknown robot {name!r}; choose one of {', '.join(ROBOTS)}")
    return getattr(plant, ROBOTS[name])()


def make_controller(name: str, robot, **kwargs):
    """A controller by its short name (``"cascaded"`` or ``"adaptive"``) for ``robot``."""
    import controllers

    if name not in CONTROLLERS:
        raise ValueError(
            f"controller: unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}"
        )
    return getattr(controllers, CONTROLLERS[name])(robot, **kwargs)


def robot_key(robot) -> str:
    """Short name of a robot object (for tables)."""
    for key, factory in ROBOTS.items():
        if getattr(robot, "name", None) == getattr(plant, factory)().name:
            return key
    return str(getattr(robot, "name", robot))


def check_sensing(sensing: str) -> str:
    """``sensing`` if valid, else a ValueError naming it."""
    if sensing not in SENSING:
        raise ValueError(f"sensing: must be 'realistic' or 'ideal', not {sensing!r}")
    return sensing


def fly_seeds(
    robot,
    controller,
    reference,
    duration: float,
    seeds: Sequence[int],
    *,
    sensing: str = "realistic",
    **options: Any,
) -> list:
    """One ``FlightLog`` per seed: ``plant.simulate_batch`` when available, else one by one."""
    check_sensing(sensing)
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: at least one seed is needed")
    batch = getattr(plant, "simulate_batch", None)
    if batch is not None and len(seeds) > 1:
        return list(
            batch(robot, controller, reference, duration, seeds=seeds, sensing=sensing, **options)
        )
    return [
        plant.simulate(robot, controller, reference, duration, seed=s, sensing=sensing, **options)
        for s in seeds
    ]
