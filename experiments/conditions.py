"""Flight conditions as a type: how the robot senses and what the arena does to it.

Every experiment (a paper scenario, ``compare``, ``sweep``, a campaign) flies under one
:class:`FlightConditions`, validated once when it is made::

    FlightConditions()                                  # realistic motion capture, the lab arena
    FlightConditions(sensing="ideal", disturbances="none")

``sensing``
    ``"realistic"``: the robot's own motion-capture model (rate, latency, noise, filters;
    ``Robot.sensing``); ``"ideal"``: the controller sees the true state.
``disturbances``
    ``"lab"``: the robot's arena model (``Robot.arena``, a :class:`plant.Disturbances` sized
    for that robot); ``"none"``: still air, so the controller and sensing alone show.

The public experiment functions take ``conditions=FlightConditions(...)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from microflight import InvalidInput

__all__ = ["DISTURBANCES", "SENSING", "FlightConditions", "with_wind"]

#: Allowed values of :attr:`FlightConditions.sensing`.
SENSING = ("realistic", "ideal")
#: Allowed values of :attr:`FlightConditions.disturbances`.
DISTURBANCES = ("lab", "none")


@dataclass(frozen=True)
class FlightConditions:
    """Sensing and disturbances of a flight (validated once, at construction).

    Parameters
    ----------
    sensing : {"realistic", "ideal"}
        The robot's motion-capture model, or the true state.
    disturbances : {"lab", "none"}
        The robot's arena model (:attr:`plant.Robot.arena`), or none.
    """

    sensing: str = "realistic"
    disturbances: str = "lab"

    def __post_init__(self) -> None:
        if self.sensing not in SENSING:
            raise InvalidInput(f"sensing: must be 'realistic' or 'ideal', not "
                                   f"{self.sensing!r}")
        if self.disturbances not in DISTURBANCES:
            raise InvalidInput(f"disturbances: must be 'lab' or 'none', not "
                                   f"{self.disturbances!r}")

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the true state."""
        return self.sensing == "ideal"

    def disturbances_for(self, robot: Any) -> Any:
        """The :class:`plant.Disturbances` a flight of ``robot`` gets under these conditions.

        Parameters
        ----------
        robot : plant.Robot
            The robot flown; ``"lab"`` uses its own arena model
            (:meth:`plant.Robot.arena_disturbances`, which raises for a robot without one).

        Returns
        -------
        plant.Disturbances
            The robot's arena, or ``plant.Disturbances()`` (still air) for ``"none"``.
        """
        import plant

        if self.disturbances == "none":
            return plant.Disturbances()
        return robot.arena_disturbances()

    def simulate_options(self, robot: Any) -> dict[str, Any]:
        """``sensing=`` and ``disturbances=`` keyword arguments of :func:`plant.simulate`.

        Parameters
        ----------
        robot : plant.Robot
            The robot flown (see :meth:`disturbances_for`).

        Returns
        -------
        dict
            ``{"sensing": ..., "disturbances": plant.Disturbances}``.
        """
        return {"sensing": self.sensing, "disturbances": self.disturbances_for(robot)}

    def describe(self) -> str:
        """One line for tables: ``"realistic sensing, disturbances: lab"``."""
        return f"{self.sensing} sensing, disturbances: {self.disturbances}"


def with_wind(disturbances: Any, wind: Any) -> Any:
    """``disturbances`` with a steady wind acting through the flapping-wing body drag.

    Parameters
    ----------
    disturbances : plant.Disturbances
        The disturbances of the flight.
    wind : (3,) sequence of float or None
        Wind velocity, m/s, inertial frame (``None``: ``disturbances`` unchanged).

    Returns
    -------
    plant.Disturbances
        The disturbances with ``wind`` and the body drag ``plant.parameters.FLAPPING_DRAG``
        (N s/m): ``F = drag (wind - v)``.
    """
    if wind is None:
        return disturbances
    import dataclasses

    from plant.parameters import FLAPPING_DRAG

    return dataclasses.replace(disturbances, wind=tuple(float(w) for w in wind),
                               drag=FLAPPING_DRAG)
