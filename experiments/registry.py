"""The one place robots and controllers are known by name.

Every tool that takes a robot or a controller by name (``compare``, ``sweep``, ``reproduce``,
``stability``, campaigns, the ``microflight`` command) resolves it here, and nowhere else. The
package's own variants are registered below, one line each; a user's own come in two ways:

* in Python: :func:`register_robot` / :func:`register_controller` (a notebook, a script);
* as a package: Python entry points in the groups ``microflight.robots`` and
  ``microflight.controllers`` (the packaging convention ``pytest`` plugins use), discovered the
  first time a name is looked up, so a ``pip install`` makes a robot appear in
  ``microflight compare --help``::

      [project.entry-points."microflight.robots"]
      heavy-bee = "mypkg.robots:heavy_bee"          # a zero-argument robot factory ...
      [project.entry-points."microflight.controllers"]
      pd = "mypkg.control:PD_ENTRY"                 # ... or a ControllerEntry

An entry point may name a :class:`RobotEntry` / :class:`ControllerEntry` (or a zero-argument
callable returning one), or directly a factory: ``factory()`` returning a :class:`plant.Robot`
for robots, ``factory(robot, **options)`` returning a :class:`plant.Controller` for controllers
(then the entry point's name is the short name and the defaults below apply).
"""

from __future__ import annotations

import logging
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from microflight import MicroflightError

__all__ = [
    "ControllerEntry",
    "DEFAULT_CONTROLLER",
    "DEFAULT_ROBOT",
    "ENTRY_POINT_GROUPS",
    "RegistryError",
    "RobotEntry",
    "controller",
    "controller_names",
    "load_entry_points",
    "make_controller",
    "make_robot",
    "register_controller",
    "register_robot",
    "robot",
    "robot_names",
    "unregister",
]

log = logging.getLogger(__name__)

#: Entry-point groups scanned for third-party robots and controllers.
ENTRY_POINT_GROUPS: dict[str, str] = {
    "robot": "microflight.robots",
    "controller": "microflight.controllers",
}


class RegistryError(MicroflightError):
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


_ROBOTS: dict[str, RobotEntry] = {}
_CONTROLLERS: dict[str, ControllerEntry] = {}
_LOCK = threading.RLock()
_PLUGINS_LOADED = False


def register_robot(
    name: str | RobotEntry,
    factory: Callable[[], Any] | None = None,
    *,
    display_name: str = "",
    description: str = "",
    replace: bool = False,
) -> RobotEntry:
    """Make a robot known by ``name`` to every tool of the toolkit.

    Parameters
    ----------
    name
        Short name, or a complete :class:`RobotEntry` (then leave the other arguments out).
    factory
        Zero-argument callable returning the robot.
    display_name, description
        See :class:`RobotEntry`.
    replace
        Replace an existing entry of that name instead of raising :class:`RegistryError`.

    Returns
    -------
    RobotEntry
        The registered entry.
    """
    entry = name if isinstance(name, RobotEntry) else RobotEntry(
        name, factory, display_name, description)  # type: ignore[arg-type]
    with _LOCK:
        _add(_ROBOTS, entry, "robot", replace)
    return entry


def register_controller(
    name: str | ControllerEntry,
    factory: Callable[..., Any] | None = None,
    *,
    display_name: str = "",
    tracks_yaw: bool = True,
    robots: tuple[str, ...] | list[str] | None = None,
    description: str = "",
    replace: bool = False,
) -> ControllerEntry:
    """Make a controller known by ``name`` to every tool of the toolkit.

    Parameters
    ----------
    name
        Short name, or a complete :class:`ControllerEntry` (then leave the other arguments out).
    factory
        ``factory(robot, **options)`` returning the controller (usually its class).
    display_name, tracks_yaw, robots, description
        See :class:`ControllerEntry`.
    replace
        Replace an existing entry of that name instead of raising :class:`RegistryError`.

    Returns
    -------
    ControllerEntry
        The registered entry.
    """
    entry = name if isinstance(name, ControllerEntry) else ControllerEntry(
        name, factory, display_name, tracks_yaw,  # type: ignore[arg-type]
        None if robots is None else tuple(robots), description)
    with _LOCK:
        _add(_CONTROLLERS, entry, "controller", replace)
    return entry


def unregister(kind: str, name: str) -> None:
    """Forget the robot (``kind="robot"``) or controller (``"controller"``) ``name``.

    Parameters
    ----------
    kind
        ``"robot"`` or ``"controller"``.
    name
        Its short name; an unknown name raises :class:`RegistryError`.
    """
    table = _table(kind)
    with _LOCK:
        if name not in table:
            raise RegistryError(f"name: no {kind} {name!r} is registered")
        del table[name]


def _table(kind: str) -> dict:
    if kind == "robot":
        return _ROBOTS
    if kind == "controller":
        return _CONTROLLERS
    raise RegistryError(f"kind: must be 'robot' or 'controller', not {kind!r}")


def _add(table: dict, entry: Any, kind: str, replace: bool) -> None:
    old = table.get(entry.name)
    if old is not None and not replace and old != entry:
        raise RegistryError(f"name: a {kind} named {entry.name!r} is already registered "
                            f"(pass replace=True to replace it)")
    table[entry.name] = entry


def load_entry_points(*, force: bool = False) -> None:
    """Register the robots and controllers that installed packages declare as entry points.

    Called on the first look-up; a plugin that fails to load is skipped with a warning (it must
    not break the toolkit), and a plugin never replaces a name registered before it.

    Parameters
    ----------
    force
        Scan again even if the entry points were loaded already (after installing a package in
        a running process).
    """
    global _PLUGINS_LOADED
    with _LOCK:
        if _PLUGINS_LOADED and not force:
            return
        _PLUGINS_LOADED = True
        for kind, group in ENTRY_POINT_GROUPS.items():
            for ep in metadata.entry_points(group=group):
                try:
                    entry = _entry_from_plugin(kind, ep.name, ep.load())
                    table = _table(kind)
                    if entry.name in table and table[entry.name] != entry:
                        warnings.warn(f"microflight plugin {ep.value!r} ({group}) declares the "
                                      f"{kind} {entry.name!r}, which is already registered; "
                                      "ignored", stacklevel=2)
                        continue
                    table[entry.name] = entry
                    log.debug("registered %s %r from entry point %s", kind, entry.name, ep.value)
                except Exception as exc:  # a broken plugin must not break the toolkit
                    warnings.warn(f"microflight plugin {ep.value!r} ({group}) failed to load: "
                                  f"{type(exc).__name__}: {exc}", stacklevel=2)


def _entry_from_plugin(kind: str, name: str, obj: Any) -> Any:
    cls = RobotEntry if kind == "robot" else ControllerEntry
    if isinstance(obj, cls):
        return obj
    if isinstance(obj, type) and kind == "controller":
        return ControllerEntry(name, obj)  # a controller class is its own factory
    if callable(obj) and kind == "robot":
        made = obj()
        if isinstance(made, RobotEntry):
            return made
        return RobotEntry(name, obj)
    if callable(obj):
        return ControllerEntry(name, obj)
    raise RegistryError(f"entry point {name!r}: expected a {cls.__name__} or a factory, got "
                        f"{type(obj).__name__}")


def robot(name: str) -> RobotEntry:
    """The registered robot ``name``.

    Parameters
    ----------
    name
        Short name; an unknown one raises :class:`RegistryError` listing the known names.

    Returns
    -------
    RobotEntry
        Its entry.
    """
    load_entry_points()
    try:
        return _ROBOTS[name]
    except (KeyError, TypeError):
        raise RegistryError(f"robot: unknown robot {name!r}; choose one of "
                            f"{', '.join(robot_names())}") from None


def controller(name: str) -> ControllerEntry:
    """The registered controller ``name``.

    Parameters
    ----------
    name
        Short name; an unknown one raises :class:`RegistryError` listing the known names.

    Returns
    -------
    ControllerEntry
        Its entry.
    """
    load_entry_points()
    try:
        return _CONTROLLERS[name]
    except (KeyError, TypeError):
        raise RegistryError(f"controller: unknown controller {name!r}; choose one of "
                            f"{', '.join(controller_names())}") from None


def robot_names() -> tuple[str, ...]:
    """Short names of every registered robot, built-ins first, in registration order."""
    load_entry_points()
    return tuple(_ROBOTS)


def controller_names() -> tuple[str, ...]:
    """Short names of every registered controller, built-ins first, in registration order."""
    load_entry_points()
    return tuple(_CONTROLLERS)


def make_robot(name: str) -> Any:
    """A new robot object of the registered robot ``name``.

    Parameters
    ----------
    name
        Short name (``"bee++"``, ``"robobee"`` or a registered one).

    Returns
    -------
    plant.Robot
        A fresh robot from the entry's factory.
    """
    return robot(name).make()


def make_controller(name: str, robot_obj: Any, **options: Any) -> Any:
    """A new controller ``name`` designed for ``robot_obj``.

    Parameters
    ----------
    name
        Short name (``"cascaded"``, ``"adaptive"`` or a registered one).
    robot_obj
        The robot object it is designed for.
    **options
        Passed to the controller's factory (``gains=...``, ``yaw=...``).

    Returns
    -------
    plant.Controller
        The controller.
    """
    return controller(name).make(robot_obj, **options)


# --- the package's own variants: one line each -------------------------------------------------


def _bee_plus_plus() -> Any:
    from plant import bee_plus_plus

    return bee_plus_plus()


def _robobee() -> Any:
    from plant import robobee

    return robobee()


def _bee_cascaded(robot_obj: Any, **options: Any) -> Any:
    from controllers import BeeCascaded

    return BeeCascaded(robot_obj, **options)


def _cascaded_adaptive(robot_obj: Any, **options: Any) -> Any:
    from controllers import CascadedAdaptive

    return CascadedAdaptive(robot_obj, **options)


def _single_loop_adaptive(robot_obj: Any, **options: Any) -> Any:
    from controllers import SingleLoopAdaptive

    return SingleLoopAdaptive(robot_obj, **options)


#: What a tool flies when no robot / controller is named (``microflight fly``, ``sweep``).
DEFAULT_ROBOT = "bee++"
DEFAULT_CONTROLLER = "cascaded"

register_robot("bee++", _bee_plus_plus, display_name="Bee++",
               description="95-mg four-wing Bee++ (Bena et al. 2022)")
register_robot("robobee", _robobee, display_name="RoboBee",
               description="80-mg two-wing RoboBee (Chirarattananon et al. 2014)")
register_controller("cascaded", _bee_cascaded, display_name="cascaded PID + quaternion",
                    tracks_yaw=True, description="Bena et al. 2022, eqs. 4-8 and 18")
register_controller("adaptive", _single_loop_adaptive, display_name="single-loop adaptive",
                    tracks_yaw=False, description="Chirarattananon et al. 2014, Sec. III")
register_controller("cascaded-adaptive", _cascaded_adaptive, display_name="cascaded adaptive",
                    tracks_yaw=False, description="Chirarattananon et al. 2014, ref. [10], Fig. 3")
