"""What one flight is: :class:`FlightSpec`, small, frozen and picklable (it travels to the
workers of every multi-flight tool), and the names of the parameters it may change.

Parameter names (the same names work as set values, ``FlightSpec.parameters``, and as factors,
``FlightSpec.perturbation``):

==========================  ====================================  ==========================
name                        set value                             factor
==========================  ====================================  ==========================
a scalar robot field,       the value (SI: kg, ...)               on the field
e.g. ``mass``
an array robot field,       --                                    on the field
e.g. ``inertia``
``latency``,                the motion-capture value (s, m, rad)  on the sensing value
``position_noise``,
``attitude_noise``
``disturbance``             factor on the arena's random torque   on that factor
``gain.<field>``, e.g.      factor on the controller's gain       on that factor
``gain.kq``                 field
==========================  ====================================  ==========================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.conditions import FlightConditions
from microflight import InvalidInput

#: Motion-capture fields a flight can set or scale (``plant.Sensing``).
SENSING_FIELDS = ("latency", "position_noise", "attitude_noise")
#: Factor on the arena's random torque.
DISTURBANCE = "disturbance"
#: Prefix of a controller gain factor.
GAIN = "gain."


def parameter_kind(name: str) -> str:
    """``"sensing"``, ``"disturbance"``, ``"gain"`` or ``"robot"`` for a parameter name.

    Parameters
    ----------
    name : str
        A parameter name (module docstring).

    Returns
    -------
    str
        Its kind.
    """
    if name in SENSING_FIELDS:
        return "sensing"
    if name == DISTURBANCE:
        return "disturbance"
    if name.startswith(GAIN):
        return "gain"
    return "robot"


@dataclass(frozen=True)
class FlightSpec:
    """Everything needed to fly one flight, in any process (:func:`experiments.pipeline.fly`).

    The controller is the one designed for the nominal robot (with ``gains`` set and the
    ``gain.<field>`` factors applied); the robot flown has ``parameters`` set and then
    ``perturbation`` applied (a model error, as in a real set-up).

    Attributes
    ----------
    robot, controller : str
        Registry entries (:mod:`experiments.registry`).
    path : str
        A path family (:data:`experiments.paths.CAMPAIGN_FAMILIES`) or a trajectory file
        (``microflight trajectory --out``); with ``family`` given, that family's name.
    level : float or None
        The family's level (its aggressiveness parameter); None for a trajectory file.
    seed : int
        Seed of the flight's ``numpy.random.Generator``.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    duration : float or None
        Flight time (s); None: the path's own.  A periodic path measured to its end is then
        measured to the new end.
    parameters : tuple of (name, value)
        Parameters set (module docstring), in order.
    perturbation : tuple of (name, factor)
        Parameters multiplied by dimensionless factors (module docstring), after
        ``parameters``.
    gains : tuple of (name, value)
        Fields of the controller's ``gains`` dataclass set to these values (numbers or tuples,
        in the field's own units; :func:`frozen_gains`); empty: the designed gains.
    wind : tuple of 3 float or None
        Steady wind, m/s, inertial frame, through the flapping-wing body drag
        (:func:`experiments.conditions.with_wind`); None: still air.
    options : tuple of (name, value)
        Further :func:`plant.simulate` options (``log_rate``, ``compile``, ...).
    index, point, sample : int
        The flight's number, grid point and sample in its campaign (0 elsewhere).
    family : experiments.paths.PathFamily or None
        A family that is not in :data:`experiments.paths.CAMPAIGN_FAMILIES` (one's own
        trajectory, :func:`experiments.paths.trajectory_family`), flown instead; not compared.
    """

    robot: str
    controller: str
    path: str = "infinity"
    level: float | None = None
    seed: int = 0
    conditions: FlightConditions = FlightConditions()
    duration: float | None = None
    parameters: tuple[tuple[str, float], ...] = ()
    perturbation: tuple[tuple[str, float], ...] = ()
    gains: tuple[tuple[str, Any], ...] = ()
    wind: tuple[float, float, float] | None = None
    options: tuple[tuple[str, Any], ...] = ()
    index: int = 0
    point: int = 0
    sample: int = 0
    family: Any = field(default=None, repr=False, compare=False)

    def columns(self) -> dict[str, Any]:
        """The spec part of a campaign table row: ``flight``, ``point``, ``sample``, the names,
        ``level`` (NaN for a file), the conditions, ``seed``, every set parameter under its
        name and every factor as ``<name>_factor``.

        Returns
        -------
        dict
            Column -> value.
        """
        row = {"flight": self.index, "point": self.point, "sample": self.sample,
               "robot": self.robot, "controller": self.controller, "path": self.path,
               "level": float("nan") if self.level is None else self.level,
               "sensing": self.conditions.sensing, "disturbances": self.conditions.disturbances,
               "seed": self.seed}
        row.update(dict(self.parameters))
        row.update({f"{k}_factor": f for k, f in self.perturbation})
        return row

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (the pairs as dictionaries, tuples as lists)."""
        return {"robot": self.robot, "controller": self.controller, "path": self.path,
                "level": self.level, "seed": self.seed, "sensing": self.conditions.sensing,
                "disturbances": self.conditions.disturbances, "duration": self.duration,
                "parameters": dict(self.parameters), "perturbation": dict(self.perturbation),
                "gains": {k: list(v) if isinstance(v, tuple) else v for k, v in self.gains},
                "wind": None if self.wind is None else list(self.wind),
                "options": {k: v for k, v in self.options}, "flight": self.index,
                "point": self.point, "sample": self.sample}


def frozen_gains(gains: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """``FlightSpec.gains`` of a mapping: sorted ``(name, value)`` pairs, arrays as tuples.

    Parameters
    ----------
    gains : mapping of str to number or sequence, optional
        Gain field -> value (a number, or one per axis), in the field's own units.

    Returns
    -------
    tuple of (str, float or tuple of float)
        Small, hashable and picklable (it travels to the workers in every spec).

    Raises
    ------
    InvalidInput
        A value that is not a finite number or a sequence of them.
    """
    out = []
    for name, value in sorted((gains or {}).items()):
        arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
        if arr is None or arr.ndim > 1 or not np.all(np.isfinite(arr)):
            raise InvalidInput(f"gains: {name!r} must be a finite number or a list of them, "
                               f"got {value!r}")
        out.append((str(name), float(arr) if arr.ndim == 0 else tuple(float(x) for x in arr)))
    return tuple(out)
