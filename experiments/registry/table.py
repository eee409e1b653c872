"""The registry's one table of robots and controllers: registration, discovery, look-up.

The process-wide state of :mod:`experiments.registry` lives here and only here (the two tables,
their lock, whether the entry points were scanned); every function that reads or writes it is in
this module, so there is one copy of it however the names are imported. Import the names from
:mod:`experiments.registry`.
"""

from __future__ import annotations

import logging
import threading
import warnings
from collections.abc import Callable
from importlib import metadata
from typing import Any

from experiments.registry.entries import ControllerEntry, RegistryError, RobotEntry

# the registry's log, under the name it had as one module
log = logging.getLogger("experiments.registry")

#: Entry-point groups scanned for third-party robots and controllers.
ENTRY_POINT_GROUPS: dict[str, str] = {
    "robot": "microflight.robots",
    "controller": "microflight.controllers",
}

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
    return _lookup(_ROBOTS, "robot", name)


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
    return _lookup(_CONTROLLERS, "controller", name)


def _lookup(table: dict, kind: str, name: str):
    """``table[name]`` after loading the entry points; an unknown name raises
    :class:`RegistryError` naming the known ones (registration order)."""
    load_entry_points()
    try:
        return table[name]
    except (KeyError, TypeError):
        raise RegistryError(f"{kind}: unknown {kind} {name!r}; choose one of "
                            f"{', '.join(table)}") from None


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

