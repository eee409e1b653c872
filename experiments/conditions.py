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

The public experiment functions take ``conditions=FlightConditions(...)``; for compatibility
they also accept the two strings as ``sensing=...`` / ``disturbances=...`` keyword arguments
(:func:`accepts_conditions`), which build the same :class:`FlightConditions`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from microflight import InvalidInput

__all__ = ["DISTURBANCES", "SENSING", "FlightConditions", "accepts_conditions", "with_wind"]

#: Allowed values of :attr:`FlightConditions.sensing`.
SENSING = ("realistic", "ideal")
#: Allowed values of :attr:`FlightConditions.disturbances`.
DISTURBANCES = ("lab", "none")

F = TypeVar("F", bound=Callable[..., Any])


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

    @classmethod
    def of(cls, conditions: FlightConditions | None = None, *, sensing: str | None = None,
           disturbances: str | None = None) -> FlightConditions:
        """``conditions``, or the conditions the two strings describe (defaults for the rest).

        Parameters
        ----------
        conditions : FlightConditions or None
            Returned as it is when given.
        sensing, disturbances : str or None
            The old keyword arguments; giving them together with ``conditions`` is an error.

        Returns
        -------
        FlightConditions
            The validated conditions.
        """
        if conditions is not None:
            if not isinstance(conditions, FlightConditions):
                raise InvalidInput(f"conditions: must be a FlightConditions, got "
                                       f"{type(conditions).__name__}")
            if sensing is not None or disturbances is not None:
                raise InvalidInput("conditions: give conditions=FlightConditions(...) or "
                                       "sensing=/disturbances=, not both")
            return conditions
        return cls(sensing="realistic" if sensing is None else sensing,
                   disturbances="lab" if disturbances is None else disturbances)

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


def accepts_conditions(func: F) -> F:
    """Let ``func(..., conditions=FlightConditions(...))`` also take ``sensing=``/``disturbances=``.

    The wrapped function has a keyword parameter ``conditions``; the wrapper turns the old
    string keyword arguments into a :class:`FlightConditions` (:meth:`FlightConditions.of`), so
    the strings are validated once, here, and never travel further.

    Parameters
    ----------
    func : callable
        A function with a keyword parameter ``conditions: FlightConditions``.

    Returns
    -------
    callable
        The wrapper (same name, docstring and signature).
    """

    @functools.wraps(func)
    def wrapper(*args: Any, sensing: str | None = None, disturbances: str | None = None,
                **kwargs: Any) -> Any:
        kwargs["conditions"] = FlightConditions.of(kwargs.get("conditions"), sensing=sensing,
                                                   disturbances=disturbances)
        return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
