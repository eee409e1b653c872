"""The registry's entry types: a robot or a controller known by name, with its facts.

:class:`RobotEntry` and :class:`ControllerEntry` are what :mod:`experiments.registry` stores
(and what a plugin may declare as its entry point); :class:`RegistryError` is every error of the
registry. Import them from :mod:`experiments.registry`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from microflight import InvalidInput


class RegistryError(InvalidInput):
    """An unknown or conflicting robot/controller name."""


@dataclass(frozen=True)
class RobotEntry:
    """A robot known by name.

    Parameters
    ----------
    name
        Short name used on the command line and in tables (``"bee++"``).
    factory
        Zero-argument callable returning a fresh :class:`plant.Robot`.
    display_name
        Name for figures and tables; default ``name``.
    description
        One line for ``--help`` listings.
    """

    name: str
    factory: Callable[[], Any]
    display_name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        _check_name("name", self.name)
        if not callable(self.factory):
            raise RegistryError(f"factory: robot {self.name!r} needs a callable, got "
                                f"{type(self.factory).__name__}")
        if not self.display_name:
            object.__setattr__(self, "display_name", self.name)

    def make(self) -> Any:
        """A new robot object from ``factory`` (a :class:`plant.Robot`, checked)."""
        import plant

        made = self.factory()
        if not isinstance(made, plant.Robot):
            raise RegistryError(f"robot {self.name!r}: its factory returned a "
                                f"{type(made).__name__}, not a plant.Robot")
        return made


@dataclass(frozen=True)
class ControllerEntry:
    """A controller known by name, with the facts the experiments need about it.

    Parameters
    ----------
    name
        Short name used on the command line and in tables (``"cascaded"``).
    factory
        ``factory(robot, **options)`` returning a controller (:class:`plant.Controller`) designed
        for ``robot``; usually the controller class itself.
    display_name
        Name for figures and tables; default ``name``.
    tracks_yaw
        Whether the controller regulates the yaw angle (``compare`` flies yaw paths only with
        controllers that do).
    robots
        Short names of the robots it can fly; ``None`` (default) means any robot for which its
        factory succeeds (default gains exist or are given).
    description
        One line for ``--help`` listings.
    """

    name: str
    factory: Callable[..., Any]
    display_name: str = ""
    tracks_yaw: bool = True
    robots: tuple[str, ...] | None = None
    description: str = ""

    def __post_init__(self) -> None:
        _check_name("name", self.name)
        if not callable(self.factory):
            raise RegistryError(f"factory: controller {self.name!r} needs a callable, got "
                                f"{type(self.factory).__name__}")
        if not self.display_name:
            object.__setattr__(self, "display_name", self.name)
        object.__setattr__(self, "tracks_yaw", bool(self.tracks_yaw))
        if self.robots is not None:
            object.__setattr__(self, "robots", tuple(str(r) for r in self.robots))

    def can_fly(self, robot_name: str) -> bool:
        """Whether this controller is declared to fly the robot ``robot_name``.

        Parameters
        ----------
        robot_name : str
            A registered robot's short name.

        Returns
        -------
        bool
            True when :attr:`robots` is ``None`` or lists it.
        """
        return self.robots is None or robot_name in self.robots

    def make(self, robot: Any, **options: Any) -> Any:
        """A controller for ``robot`` from ``factory``.

        Parameters
        ----------
        robot : plant.Robot
            The robot it is designed for.
        **options
            Passed to the factory (``gains=...``, ``yaw=...``).

        Returns
        -------
        plant.Controller
            The controller.
        """
        return self.factory(robot, **options)


def _check_name(arg: str, name: Any) -> None:
    if not isinstance(name, str) or not name or any(c.isspace() or c == "," for c in name):
        raise RegistryError(f"{arg}: a short name is a non-empty string without spaces or commas, "
                            f"got {name!r}")

