"""What a flight flies: the robot with its parameters changed (:func:`apply_parameters`, the one
place any tool perturbs a robot), the controller with its gains set and scaled
(:func:`flight_controller`), and the :func:`plant.simulate` options of its conditions
(:func:`flight_setup`).

A worker process builds each robot, controller and compiled flight once and reuses them
(process-global caches here, in :func:`experiments.flights.nominal_controller` and in
:mod:`plant`): a flight of a robot class and controller structure it has flown before starts
at once.  With a controller that offers a parametric step (:mod:`plant.protocol`), its gains are
runtime inputs of the compiled flight, so every point of a gain grid reuses one compiled block.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from experiments.conditions import with_wind
from experiments.flights import nominal_controller
from experiments.pipeline.spec import GAIN, SENSING_FIELDS, FlightSpec, parameter_kind
from experiments.registry import make_controller, make_robot
from microflight import InvalidInput

_GAINED: dict = {}


def apply_parameters(robot: Any, parameters: Sequence[tuple[str, float]] = (),
                     perturbation: Sequence[tuple[str, float]] = ()) -> Any:
    """``robot`` with ``parameters`` set, then ``perturbation``'s factors applied.

    Parameters
    ----------
    robot : plant.Robot
        The robot (a dataclass; returned as it is when nothing changes).
    parameters : sequence of (str, float)
        ``(name, value)``: a scalar robot field (SI) or a motion-capture field
        (:data:`~experiments.pipeline.spec.SENSING_FIELDS`, s, m, rad) set to the value.
    perturbation : sequence of (str, float)
        ``(name, factor)``: a robot field (scalar or array) or a motion-capture field multiplied
        by the dimensionless factor (after ``parameters``, so a factor scales a set value).

    Returns
    -------
    plant.Robot
        The changed robot.

    Raises
    ------
    InvalidInput
        A name that is no field of the robot nor of its sensing (``disturbance`` and
        ``gain.<field>`` are no robot parameters: :func:`flight_setup` applies them), or an
        array field given a value.
    """
    fields = {f.name for f in dataclasses.fields(robot)}
    sensing = robot.sensing
    changes: dict[str, Any] = {}
    for name, value, is_factor in ([(k, v, False) for k, v in parameters]
                                   + [(k, f, True) for k, f in perturbation]):
        if parameter_kind(name) == "sensing":
            base = getattr(sensing, name)
            sensing = dataclasses.replace(sensing, **{name: base * value if is_factor
                                                      else value})
            continue
        if name not in fields or name == "sensing" or parameter_kind(name) != "robot":
            raise InvalidInput(
                f"{name}: robot {robot.name!r} has no parameter {name!r} (robot fields, "
                f"{', '.join(SENSING_FIELDS)}, disturbance, gain.<field>)")
        base = np.asarray(changes.get(name, getattr(robot, name)), dtype=float)
        if not is_factor and base.ndim:
            raise InvalidInput(f"{name}: {name!r} is an array; scale it (a factor) instead of "
                               "setting it")
        new = base * value if is_factor else np.asarray(value, dtype=float)
        changes[name] = float(new) if new.ndim == 0 else new
    if sensing is not robot.sensing:
        changes["sensing"] = sensing
    return dataclasses.replace(robot, **changes) if changes else robot


def flight_controller(robot: str, controller: str, gains: tuple[tuple[str, Any], ...] = (),
                      factors: Sequence[tuple[str, float]] = ()):
    """The controller designed for the nominal ``robot``, gain fields set to ``gains`` and then
    multiplied by ``factors``; one object per arguments and process (so that its built flight
    is reused).

    Parameters
    ----------
    robot, controller : str
        Registry names.
    gains : tuple of (name, value)
        ``FlightSpec.gains``: fields of the controller's ``gains`` dataclass set (own units).
    factors : sequence of (name, factor)
        Factors on gain fields (after ``gains``).

    Returns
    -------
    plant.Controller
        The shared controller object (the nominal one when nothing changes).

    Raises
    ------
    InvalidInput
        A controller without a gains dataclass, or a name that is not one of its fields.
    """
    nominal = nominal_controller(robot, controller)
    if not gains and not factors:
        return nominal
    g0 = getattr(nominal, "gains", None)
    if g0 is None or not dataclasses.is_dataclass(g0):
        raise InvalidInput(f"gains: controller {controller!r} has no gains dataclass to set or "
                           "scale")
    fields = {f.name for f in dataclasses.fields(g0)}
    unknown = sorted(k for k, _ in [*gains, *factors] if k not in fields)
    if unknown:
        raise InvalidInput(f"gains: controller {controller!r} has no gain field(s) {unknown}; "
                           f"it has {', '.join(sorted(fields))}")
    changes = dict(gains)
    for name, factor in factors:
        new = np.asarray(changes.get(name, getattr(g0, name)), dtype=float) * factor
        changes[name] = float(new) if new.ndim == 0 else tuple(float(x) for x in new)
    key = (robot, controller, tuple(sorted(changes.items())))
    if key not in _GAINED:
        new = g0.replace(**changes) if hasattr(g0, "replace") else dataclasses.replace(
            g0, **changes)
        if len(_GAINED) > 256:  # a long gain grid: keep memory bounded
            _GAINED.clear()
        _GAINED[key] = make_controller(controller, make_robot(robot), gains=new)
    return _GAINED[key]


def flight_setup(spec: FlightSpec):
    """``(robot, controller, options)`` of a spec: the robot with its parameters changed, the
    controller with its gains, and the :func:`plant.simulate` keyword options (``sensing``,
    ``disturbances`` of ``spec.conditions`` with the ``disturbance`` factor and the wind, and
    ``spec.options``).

    Parameters
    ----------
    spec : FlightSpec
        The flight.

    Returns
    -------
    tuple
        The robot, the controller and the options.

    Raises
    ------
    InvalidInput
        A parameter or gain the robot or controller does not have.
    """
    robot_changes: dict[str, list] = {"parameters": [], "perturbation": []}
    gain_factors: dict[str, float] = {}
    dist_scale = 1.0
    for group, pairs in (("parameters", spec.parameters), ("perturbation", spec.perturbation)):
        for name, value in pairs:
            kind = parameter_kind(name)
            if kind == "disturbance":
                dist_scale *= value
            elif kind == "gain":
                field = name[len(GAIN):]
                gain_factors[field] = gain_factors.get(field, 1.0) * value
            else:
                robot_changes[group].append((name, value))
    robot = apply_parameters(make_robot(spec.robot), robot_changes["parameters"],
                             robot_changes["perturbation"])
    dist = spec.conditions.disturbances_for(robot)
    if dist_scale != 1.0:
        dist = dataclasses.replace(dist, random_torque_std=tuple(
            dist_scale * s for s in dist.random_torque_std))
    ctrl = flight_controller(spec.robot, spec.controller, spec.gains,
                             tuple(sorted(gain_factors.items())))
    options = {"sensing": spec.conditions.sensing,
               "disturbances": with_wind(dist, spec.wind), **dict(spec.options)}
    return robot, ctrl, options
