"""What a campaign flies: the grid, the random perturbations, and one
:class:`~experiments.pipeline.FlightSpec` per flight.

Parameter names: those of :mod:`experiments.pipeline.spec` (the same names work in ``grid``,
as set values, and in ``vary``, as factors): a robot field (``mass``; an array field such as
``inertia`` only in ``vary``), ``latency``/``position_noise``/``attitude_noise`` (SI in a grid),
``disturbance`` (a factor on the arena's random torque) and ``gain.<field>`` (a factor on the
nominal controller's gain field).

Flight ``index = point * samples + sample`` flies grid point ``point`` (the product of the grid
axes, first axis slowest) with sample ``sample``.  Sample ``j`` draws its seed and its
perturbation factors ``1 + spread * u`` (``u ~ U[-1, 1]``, one per varied name, in order) from
``numpy.random.SeedSequence([seed, j])``, the same at every grid point (common random numbers:
a difference between grid points is the parameter's, not the noise's).  The same arguments give
the same flights, bit for bit, on any machine and any number of workers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.conditions import FlightConditions
from experiments.pipeline.spec import DISTURBANCE, FlightSpec, frozen_gains, parameter_kind
from microflight import InvalidInput

#: Units parameters are shown in (tables, figures): name -> (unit, factor from SI).
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "mass": ("mg", 1e6), "controller_rate": ("Hz", 1.0), "latency": ("ms", 1e3),
    "position_noise": ("mm", 1e3), "attitude_noise": ("deg", 180 / math.pi),
    DISTURBANCE: ("×", 1.0),
}


def display_unit(name: str) -> tuple[str, float]:
    """``(unit, factor)``: parameter ``name`` is shown as ``factor * value`` ``unit`` (paper
    units at the edges; ``"×"`` for a factor, ``""`` where the unit is not known: SI).

    Parameters
    ----------
    name : str
        A parameter name (module docstring).

    Returns
    -------
    tuple
        The unit's symbol and the factor from the SI value.
    """
    if parameter_kind(name) == "gain":
        return "×", 1.0
    return DISPLAY_UNITS.get(name, ("", 1.0))


@dataclass(frozen=True)
class CampaignSpec:
    """Everything that defines a campaign's flights (its rows are a function of this alone).

    Attributes
    ----------
    robot, controller : str
        Registry names.
    path : str
        Family name or trajectory file (absolute).
    level : float or None
        Family level (None for a file).
    duration : float or None
        Flight time (s); None: the path's.
    grid : tuple of (name, values)
        The grid axes, first slowest.
    vary : tuple of (name, spread)
        Relative spreads of the random perturbations.
    samples : int
        Flights per grid point.
    seed : int
        Base seed.
    sensing, disturbances : str
        The :class:`experiments.FlightConditions` fields.
    gains : tuple of (name, value)
        Gain fields of the controller set before any ``gain.<field>`` factor
        (:func:`experiments.pipeline.frozen_gains`; a tuned gains file's object); empty: the
        designed gains.
    """

    robot: str
    controller: str
    path: str
    level: float | None
    duration: float | None
    grid: tuple[tuple[str, tuple[float, ...]], ...]
    vary: tuple[tuple[str, float], ...]
    samples: int
    seed: int
    sensing: str
    disturbances: str
    gains: tuple[tuple[str, Any], ...] = ()

    @property
    def conditions(self) -> FlightConditions:
        """The flights' :class:`experiments.FlightConditions`."""
        return FlightConditions(self.sensing, self.disturbances)

    def to_json(self) -> dict:
        """JSON-friendly form (written next to the table; ``--resume`` compares it)."""
        d = dataclasses.asdict(self)
        d["grid"] = {k: list(v) for k, v in self.grid}
        d["vary"] = dict(self.vary)
        d["gains"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.gains}
        return d

    @classmethod
    def from_json(cls, record: Mapping) -> CampaignSpec:
        """The spec whose :meth:`to_json` is ``record``.

        Parameters
        ----------
        record : mapping
            ``campaign.json``, or a frame's ``attrs["campaign"]``; other keys are ignored.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        d = {k: record[k] for k in names if k != "gains"}
        d["gains"] = frozen_gains(record.get("gains"))
        d["grid"] = tuple((k, tuple(float(x) for x in v)) for k, v in record["grid"].items())
        d["vary"] = tuple((k, float(v)) for k, v in record["vary"].items())
        return cls(**d)

    def digest(self) -> str:
        """Short hash of :meth:`to_json` (names the Dask tasks of this campaign)."""
        text = json.dumps(self.to_json(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @property
    def n_points(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(len(v) for _, v in self.grid)

    def flights(self) -> list[FlightSpec]:
        """Every flight of the campaign, in index order (``FlightSpec.index``)."""
        names = [k for k, _ in self.grid]
        points = list(itertools.product(*(v for _, v in self.grid)))
        draws = [sample_draw(self.seed, j, self.vary) for j in range(self.samples)]
        conditions = self.conditions
        out = []
        for g, point in enumerate(points):
            values = tuple(zip(names, (float(x) for x in point), strict=True))
            for j, (seed, factors) in enumerate(draws):
                out.append(FlightSpec(self.robot, self.controller, self.path, self.level, seed,
                                      conditions, self.duration, parameters=values,
                                      perturbation=factors, gains=self.gains,
                                      index=g * self.samples + j, point=g, sample=j))
        return out


def sample_draw(seed: int, sample: int, vary: Sequence[tuple[str, float]]):
    """``(flight seed, ((name, factor), ...))`` of sample ``sample`` (module docstring).

    Parameters
    ----------
    seed : int
        The campaign's base seed.
    sample : int
        The sample number.
    vary : sequence of (name, spread)
        The perturbed parameters, in order.

    Returns
    -------
    tuple
        The flight's seed and its factors.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(sample)]))
    flight_seed = int(rng.integers(0, 2**63 - 1))
    factors = tuple((k, float(1.0 + v * rng.uniform(-1.0, 1.0))) for k, v in vary)
    return flight_seed, factors


def grid_values(name: str, values) -> tuple[float, ...]:
    """The grid axis ``values`` of parameter ``name`` as finite floats (at least one).

    Parameters
    ----------
    name : str
        The parameter (factors must be >= 0).
    values
        A number or a sequence of numbers.

    Returns
    -------
    tuple of float
        The values.
    """
    try:
        vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))
    except (TypeError, ValueError):
        raise InvalidInput(f"grid: {name!r} needs numbers, got {values!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InvalidInput(f"grid: {name!r} needs finite numbers, got {values!r}")
    if parameter_kind(name) in ("disturbance", "gain") and min(vals) < 0:
        raise InvalidInput(f"grid: {name!r} is a factor and must be >= 0, got {values!r}")
    return vals


def make_spec(*, robot: str, controller: str, path: str | Path, level: float | None,
              duration: float | None, grid: Mapping[str, Sequence[float]] | None,
              vary: Mapping[str, float] | None, samples: int, seed: int,
              conditions: FlightConditions = FlightConditions(),
              gains: Mapping[str, Any] | None = None) -> CampaignSpec:
    """A validated :class:`CampaignSpec` (errors name the argument).

    Parameters
    ----------
    robot, controller : str
        Registry names.
    path : str or Path
        Family name or trajectory file.
    level : float or None
        Family level (default the family's gentlest).
    duration : float or None
        Flight time (s).
    grid : mapping or None
        Parameter -> values.
    vary : mapping or None
        Parameter -> relative spread in [0, 1).
    samples : int
        Flights per grid point.
    seed : int
        Base seed (>= 0).
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    gains : mapping, optional
        Gain fields set on the controller (``{field: value}``, a tuned gains file's object).

    Returns
    -------
    CampaignSpec
        The spec; its first flight was set up once to check every name.

    Raises
    ------
    InvalidInput
        A bad argument, named; a family scored by its yaw error with a controller that leaves
        the yaw free (:func:`check_yaw_family`).
    """
    from experiments.paths import CAMPAIGN_FAMILIES as FAMILIES
    from experiments.pipeline.path import flight_path
    from experiments.pipeline.setup import flight_setup

    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise InvalidInput(f"samples: must be a whole number >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInput(f"seed: must be a whole number >= 0, got {seed!r}")
    path = str(path)
    if path in FAMILIES:
        check_yaw_family(path, controller)
        level = FAMILIES[path].default_levels[0] if level is None else float(level)
    else:
        if not Path(path).is_file():
            raise InvalidInput(f"path: {path!r} is neither a path family "
                                   f"({', '.join(FAMILIES)}) nor a trajectory file")
        path, level = str(Path(path).resolve()), None
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InvalidInput(f"duration: must be positive seconds, got {duration!r}")
    g = tuple((str(k), grid_values(str(k), v)) for k, v in (grid or {}).items())
    vy = []
    for k, v in (vary or {}).items():
        if not (isinstance(v, int | float) and math.isfinite(v) and 0 <= v < 1):
            raise InvalidInput(f"vary: spread of {k!r} must lie in [0, 1), got {v!r}")
        vy.append((str(k), float(v)))
    spec = CampaignSpec(robot, controller, path, level, None if duration is None
                        else float(duration), g, tuple(vy), int(samples), int(seed),
                        conditions.sensing, conditions.disturbances, frozen_gains(gains))
    probe = dataclasses.replace(spec.flights()[0], parameters=tuple((k, v[0]) for k, v in g),
                                perturbation=tuple((k, 1.0) for k, _ in vy))
    flight_setup(probe)
    flight_path(probe)
    return spec


def check_yaw_family(path: str, controller: str) -> None:
    """Refuse a family scored by its yaw error (``yaw_sine``) with a controller that leaves the
    yaw angle free (its registry entry's ``tracks_yaw``): the error would mean nothing.

    Parameters
    ----------
    path : str
        A family name (:data:`experiments.paths.CAMPAIGN_FAMILIES`) or a trajectory file (never
        refused).
    controller : str
        Registry name.

    Raises
    ------
    InvalidInput
        Naming the controller.
    """
    from experiments import registry
    from experiments.paths import CAMPAIGN_FAMILIES as FAMILIES

    fam = FAMILIES.get(path)
    if fam is not None and fam.error == "yaw" and not registry.controller(controller).tracks_yaw:
        raise InvalidInput(f"controller {controller}: it leaves the yaw angle free, so the "
                           f"{path} family's yaw error would mean nothing; choose another "
                           "family or a controller that tracks yaw (cascaded)")
