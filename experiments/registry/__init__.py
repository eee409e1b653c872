"""The one place robots and controllers are known by name.

Every tool that takes a robot or a controller by name (``compare``, ``sweep``, ``reproduce``,
``stability``, campaigns, the ``microflight`` command) resolves it here, and nowhere else. The
package's own variants are registered in ``experiments/registry/_builtin.py``, one line each; a
user's own come in two ways:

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
(then the entry point's name is the short name and the defaults of the entry types apply).

Modules: :mod:`experiments.registry.entries` (what an entry is), :mod:`experiments.registry.table`
(the one process-wide table: registration, entry-point discovery, look-up by name) and
``_builtin`` (the package's own robots and controllers, registered when this package is
imported). Import the names from here.
"""

from experiments.registry import _builtin  # noqa: F401  (importing it registers the built-ins)
from experiments.registry.entries import ControllerEntry, RegistryError, RobotEntry
from experiments.registry.table import (
    ENTRY_POINT_GROUPS,
    controller,
    controller_names,
    load_entry_points,
    make_controller,
    make_robot,
    register_controller,
    register_robot,
    robot,
    robot_names,
    unregister,
)

#: What a tool flies when no robot / controller is named (``microflight fly``, ``sweep``).
DEFAULT_ROBOT = "bee++"
DEFAULT_CONTROLLER = "cascaded"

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
