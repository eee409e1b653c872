"""Default gains of a controller for a robot class, and how to give them for a new robot.

Each controller looks its default gains up by the robot's *class* (``functools.singledispatch``:
a subclass inherits its base's unless it registers its own); a robot class without a default
raises :class:`microflight.MicroflightError` naming the fix. A new robot gets defaults without
editing the package::

    controllers.register_default_gains(BeeCascaded, HeavyBee, BeeCascadedDesign(...))
    controllers.register_default_gains(SingleLoopAdaptive, HeavyBee, lambda robot: ...)

or flies with explicit gains (``BeeCascaded(robot, gains=BeeCascadedGains(...))``).
"""

from __future__ import annotations

from typing import Any

from microflight import InvalidInput

__all__ = ["register_default_gains"]


def register_default_gains(controller_class: type, robot_class: type, gains: Any) -> None:
    """Give ``controller_class`` default ``gains`` for robots of ``robot_class``.

    Parameters
    ----------
    controller_class : type
        A controller class with a ``register_default_gains(robot_class, gains)`` class method
        (:class:`controllers.BeeCascaded`, :class:`controllers.SingleLoopAdaptive`).
    robot_class : type
        The robot class (a :class:`plant.Robot` subclass); its subclasses inherit the default.
    gains : object
        What that controller accepts: for :class:`~controllers.BeeCascaded` a
        :class:`~controllers.BeeCascadedDesign` (bandwidths, designed for each robot's own mass
        and inertia), :class:`~controllers.BeeCascadedGains` or a callable ``robot -> gains``;
        for :class:`~controllers.SingleLoopAdaptive` a :class:`~controllers.SingleLoopGains` or
        a callable.
    """
    register = getattr(controller_class, "register_default_gains", None)
    if not callable(register):
        raise InvalidInput(f"controller_class: {controller_class!r} has no default-gains "
                               "table (a register_default_gains class method)")
    register(robot_class, gains)
