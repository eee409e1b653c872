"""Disturbances: constant and random torques, a constant force, wind with body drag, ISP force.

Bena et al. 2022 (Sec. IV-C) blame the tether and airflow for the yaw drift of their hover flights;
both papers leave such effects unmodelled.  Each effect here is switchable and off by default,
except the Bee++'s parasitic inclined-stroke-plane force (Bena et al. 2022, Sec. II-B), which is
physics of the robot rather than a disturbance and is on unless ``parasitic=False``.

- constant body torque ``torque`` (N m),
- random body torque: a first-order Gauss-Markov process per axis with standard deviation
  ``random_torque_std`` (N m) and correlation time ``random_torque_time`` (s), updated once per
  controller step from standard-normal inputs ``w``: ``d+ = a d + sqrt(1 - a^2) sigma w``,
  ``a = exp(-h / T_c)`` (exact discretization, stationary from the first step),
- random vertical force: the same Gauss-Markov process (same correlation time) on the inertial
  ``n3`` axis with standard deviation ``random_vertical_force_std`` (N), the tether's pull and the
  stroke-to-stroke thrust fluctuation that the altitude errors of both papers show (near hover
  the thrust is vertical); its state starts at zero and its standard-normal input is the last
  noise row, drawn after all others, so that a flight with it off is the flight of earlier
  versions bit for bit,
- constant inertial force ``force`` (N), e.g. a tether pull,
- wind ``wind`` (m/s, inertial) with linear body drag ``drag`` (N s/m): ``F = drag (wind - v)``
  (flapping-wing drag is linear in airspeed, see ``plant.parameters.FLAPPING_DRAG``),
- the power tether ``tether`` (a :class:`plant.Tether`, ``plant.tether``): bending, torsion and
  hanging weight of the wire bundle.  ``None`` (default) builds the flight without it, exactly as
  before; with one, the flight has one more state (the accumulated twist, last in the state) and
  the tether's numbers are the tail of the parameter vector.

The numeric values enter the simulation as a parameter vector (``vector``), so one built flight
serves every disturbance set and ``simulate_batch`` can sweep them.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import parameters as P
from plant.tether import TETHER_PARAM_DIM, Tether

#: Size of :meth:`Disturbances.vector`.
PARAM_DIM = 15


def _vec3(value, name: str) -> tuple[float, float, float]:
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    except (TypeError, ValueError):
        raise InvalidInput(f"Disturbances.{name} must be a number or 3 numbers, got "
                               f"{value!r}") from None
    if not np.all(np.isfinite(v)):
        raise InvalidInput(f"Disturbances.{name} must be finite (a number or 3 numbers)")
    return tuple(float(a) for a in v)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Disturbances:
    """Switchable disturbances (all off by default; the ISP force on).

    A robot's flight arena is one of these (``Robot.arena``, e.g. ``plant.bee_plus_plus().arena``).

    Parameters
    ----------
    torque : float or (3,) array_like
        Constant body torque (N m).
    random_torque_std : float or (3,) array_like
        Standard deviation of the random (Gauss-Markov) body torque per axis (N m).
    random_torque_time : float
        Correlation time of the random torque and of the random vertical force (s).
    force : float or (3,) array_like
        Constant inertial force (N).
    wind : float or (3,) array_like
        Wind velocity (m/s, inertial frame).
    drag : float
        Linear body drag coefficient (N s/m) in the relative wind.
    parasitic : bool
        The Bee++'s parasitic in-plane (ISP) force.
    random_vertical_force_std : float
        Standard deviation of the random (Gauss-Markov) vertical force on ``n3`` (N); 0 (off)
        by default, and then every flight is that of the toolkit without it, bit for bit.
    tether : Tether or None
        The power tether (``plant.tether``); ``None`` (default): no tether.
    """

    torque: tuple = (0.0, 0.0, 0.0)
    random_torque_std: tuple = (0.0, 0.0, 0.0)
    random_torque_time: float = P.RANDOM_TORQUE_CORRELATION_TIME
    force: tuple = (0.0, 0.0, 0.0)
    wind: tuple = (0.0, 0.0, 0.0)
    drag: float = 0.0
    parasitic: bool = True
    random_vertical_force_std: float = 0.0
    tether: Tether | None = None

    def __post_init__(self) -> None:
        if self.tether is not None and not isinstance(self.tether, Tether):
            raise InvalidInput(f"Disturbances.tether must be a plant.Tether or None, got "
                               f"{type(self.tether).__name__}")
        for name in ("torque", "random_torque_std", "force", "wind"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        if min(self.random_torque_std) < 0:
            raise InvalidInput("Disturbances.random_torque_std must be >= 0")
        if not self.random_torque_time > 0:
            raise InvalidInput("Disturbances.random_torque_time must be positive")
        std_z = self.random_vertical_force_std
        if not (isinstance(std_z, int | float) and math.isfinite(std_z) and std_z >= 0):
            raise InvalidInput("Disturbances.random_vertical_force_std must be a finite "
                                   f"number >= 0 (N), got {std_z!r}")
        object.__setattr__(self, "random_vertical_force_std", float(std_z))
        if not (self.drag >= 0 and math.isfinite(self.drag)):
            raise InvalidInput("Disturbances.drag must be finite and >= 0")

    @classmethod
    def none(cls) -> Disturbances:
        """No disturbance at all, not even the parasitic ISP force (ideal conditions)."""
        return cls(parasitic=False)

    def vector(self, step: float) -> np.ndarray:
        """``[torque (3), sigma (3), force (3), wind (3), drag, a, sigma_z]`` for controller step
        ``h``, then :meth:`Tether.vector` when there is a tether (:func:`param_dim`)."""
        a = math.exp(-step / self.random_torque_time)
        v = np.array([*self.torque, *self.random_torque_std, *self.force, *self.wind,
                      self.drag, a, self.random_vertical_force_std])
        return v if self.tether is None else np.concatenate([v, self.tether.vector()])


def param_dim(tethered: bool) -> int:
    """Size of :meth:`Disturbances.vector`: :data:`PARAM_DIM`, plus the tether's numbers."""
    return PARAM_DIM + (TETHER_PARAM_DIM if tethered else 0)


def random_torque_update(d, delta, w):
    """One Gauss-Markov step ``d+ = a d + sqrt(1 - a^2) sigma w`` (module docstring)."""
    a = delta[13]
    return a * d + ca.sqrt(1 - a**2) * delta[3:6] * w


def random_vertical_force_update(f, delta, w):
    """One Gauss-Markov step of the vertical force: ``f+ = a f + sqrt(1 - a^2) sigma_z w``."""
    a = delta[13]
    return a * f + ca.sqrt(1 - a**2) * delta[14] * w


def disturbance_torque(d, delta):
    """Total body disturbance torque: constant plus the random state ``d``."""
    return delta[0:3] + d


def external_force(velocity, delta, vertical=0.0):
    """Inertial force: constant plus linear drag in the relative wind, ``drag (wind - v)``, plus
    the random vertical force ``vertical`` (N) on ``n3``."""
    return delta[6:9] + delta[12] * (delta[9:12] - velocity) + ca.vertcat(0, 0, vertical)
