"""The RoboBee: two wings, thrust lag and the unknown offsets of Chirarattananon et al. 2014.

The plant is built so that the adaptive controller's model (Sec. III-C, eqs. (13)-(20)) is exact
for it while no limit is reached:

- thrust lag with offset ``Gamma' = gamma (T_c - T_o - Gamma)`` (Sec. III-C.1; ``Gamma`` is the
  normalized thrust, an acceleration; ``T_c = f / m`` is the command),
- thrust misaligned from b3, ``r'' = Gamma (z + eps_x x - eps_y y) - g`` (eq. (13); the printed
  ``\\dot{\\hat z}`` is a typo for ``\\hat z``, as eq. (4) and eq. (21) show), i.e. the body-frame
  force ``m Gamma [eps_x, -eps_y, 1]``,
- torque offset ``tau = tau_c + tau_o`` (before eq. (20)).

Limits: the produced thrust ``T_c - T_o`` is clipped to ``[0, T_max]`` and the total torque
``tau_c + tau_o`` to ``+-tau_max`` per axis (the wings cannot go beyond their largest stroke).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import parameters as P
from plant._disturbances import Disturbances
from plant._robot import Robot
from plant._sensing import Sensing
from plant.signals import GRAVITY


def thrust_lag(Gamma, thrust_input, gamma):
    """``Gamma' = gamma (T - Gamma)`` (Chirarattananon et al. 2014, Sec. III-A).

    Parameters
    ----------
    Gamma : casadi.SX
        Normalized thrust state (m/s^2).
    thrust_input : casadi.SX
        Normalized thrust input T (m/s^2).
    gamma : casadi.SX or float
        Lag coefficient (1/s).
    """
    return gamma * (thrust_input - Gamma)


def misaligned_thrust_force(Gamma, eps_x, eps_y, mass):
    """Body-frame force ``m Gamma [eps_x, -eps_y, 1]`` (Chirarattananon et al. 2014, eq. (13)).

    Parameters
    ----------
    Gamma : casadi.SX
        Normalized thrust (m/s^2).
    eps_x, eps_y : casadi.SX
        Thrust misalignment (rad).
    mass : casadi.SX
        Mass (kg).
    """
    return mass * Gamma * ca.vertcat(eps_x, -eps_y, 1)


def _clip(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class RoboBee(Robot):
    """RoboBee parameters; every default is cited in ``plant.parameters``.

    Attributes
    ----------
    thrust_lag : float
        gamma (1/s) of the thrust lag.
    max_thrust : float
        Largest produced thrust (N).
    torque_limit : tuple
        (3,) largest total torque magnitude per axis (N m).  ``max_torque`` (base class) equals it
        at any thrust: the limit does not depend on thrust in this model.
    torque_offset : tuple
        True tau_o (N m), body frame.
    misalignment : tuple
        True (eps_x, eps_y) (rad).
    thrust_offset : float
        True T_o (m/s^2, normalized thrust units).
    """

    thrust_lag: float = P.ROBOBEE_THRUST_LAG
    max_thrust: float = P.ROBOBEE_THRUST_TO_WEIGHT * P.ROBOBEE_MASS * GRAVITY
    torque_limit: tuple = P.ROBOBEE_TORQUE_MAX
    torque_offset: tuple = P.ROBOBEE_TORQUE_OFFSET
    misalignment: tuple = P.ROBOBEE_MISALIGNMENT
    thrust_offset: float = P.ROBOBEE_THRUST_OFFSET

    n_actuator_state = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        for name, n in (("torque_limit", 3), ("torque_offset", 3), ("misalignment", 2)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise InvalidInput(f"{name} must be a finite sequence of {n} numbers")
            object.__setattr__(self, name, tuple(float(a) for a in v))
        if not self.thrust_lag > 0:
            raise InvalidInput(f"thrust_lag must be positive, got {self.thrust_lag}")
        if not self.max_thrust > 0:
            raise InvalidInput(f"max_thrust must be positive, got {self.max_thrust}")

    @property
    def wing_positions(self) -> np.ndarray:
        """(2, 3) the wing pair's force centres (m, body frame), for drawings only.

        The model has no wing geometry (Chirarattananon et al. 2014 give none): the two wings
        sit on top, left and right, about 1 cm from the centre of mass, as in the paper's photos.
        """
        return np.array([[0.0, 0.01, 0.01], [0.0, -0.01, 0.01]])

    def actuator_parameters(self) -> np.ndarray:
        """``theta = [gamma, T_o, eps_x, eps_y, tau_o (3), T_max (m/s^2), tau_max (3)]``."""
        return np.array([self.thrust_lag, self.thrust_offset, *self.misalignment,
                         *self.torque_offset, self.max_thrust / self.mass, *self.torque_limit])

    def actuator_wrench(self, u, xa, theta, mass, parasitic: bool = True):
        """Thrust lag, misalignment and offsets (module docstring).

        Parameters
        ----------
        u, xa, theta, mass
            See :meth:`plant.Robot.actuator_wrench`; ``theta`` in the layout of
            :meth:`actuator_parameters`.
        parasitic : bool
            Unused (the RoboBee has no parasitic actuator force).
        """
        gamma, T_o, eps_x, eps_y = theta[0], theta[1], theta[2], theta[3]
        tau_o, T_max, tau_max = theta[4:7], theta[7], theta[8:11]
        Gamma = xa[0]
        T_c = u[0] / mass
        T_in = _clip(T_c - T_o, 0, T_max)
        tau_in = u[1:4] + tau_o
        torque = _clip(tau_in, -tau_max, tau_max)
        saturated = ca.logic_or(ca.fabs(T_in - (T_c - T_o)) > 0,
                                ca.mmax(ca.fabs(torque - tau_in)) > 0)
        force = misaligned_thrust_force(Gamma, eps_x, eps_y, mass)
        return force, torque, thrust_lag(Gamma, T_in, gamma), saturated

    def hover_actuator_state(self) -> np.ndarray:
        """``Gamma = g``: the normalized thrust of steady hover."""
        return np.array([GRAVITY])


def robobee(**overrides) -> RoboBee:
    """The 80-mg RoboBee of Chirarattananon et al. 2014; keyword overrides any field.

    Parameters
    ----------
    **overrides
        Any :class:`RoboBee` field (SI units), e.g. ``mass``, ``torque_offset``.

    Returns
    -------
    RoboBee
        Defaults cited in :mod:`plant.parameters`.
    """
    fields = dict(
        name="RoboBee",
        mass=P.ROBOBEE_MASS,
        inertia=np.diag([P.ROBOBEE_JXX, P.ROBOBEE_JYY, P.ROBOBEE_JZZ]),
        controller_rate=P.ROBOBEE_CONTROLLER_RATE,
        sensing=Sensing(latency=P.ROBOBEE_LATENCY),
        arena=Disturbances(random_torque_std=P.ROBOBEE_ARENA_TORQUE_STD,
                           random_vertical_force_std=P.ROBOBEE_ARENA_VERTICAL_FORCE_STD),
    )
    fields.update(overrides)
    if "mass" in overrides and "max_thrust" not in overrides:
        fields["max_thrust"] = P.ROBOBEE_THRUST_TO_WEIGHT * fields["mass"] * GRAVITY
    return RoboBee(**fields)
