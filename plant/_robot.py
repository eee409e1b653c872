"""The ``Robot`` base class: what the simulator needs from a robot model.

A robot is a frozen dataclass of physical parameters plus a CasADi *actuator model* that turns the
common command ``u = [f, tau_1, tau_2, tau_3]`` (``plant.signals``) and the robot's actuator state
``xa`` into the body-frame wrench it really produces::

    actuator(u, xa, theta) -> (force_body (3), torque_body (3), dxa (n_actuator_state), saturated)

``theta`` is the robot's actuator-parameter vector (:meth:`Robot.actuator_parameters`), an input of
the function so that one built simulation serves every robot of the same class (batches over
parameters, sensitivity Jacobians).  ``saturated`` is 1 when the command could not be produced.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant._disturbances import Disturbances
from plant._sensing import Sensing
from plant.rigid_body import rigid_body_parameters
from plant.signals import CMD_DIM

#: ``actuator_function(parasitic=False, parametric=True)`` per robot class (``max_torque``).
_PARAMETRIC_ACTUATOR: dict = {}


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class Robot:
    """Common parameters of a flapping-wing robot (SI units).

    Attributes
    ----------
    name : str
        Short name for logs and tables.
    mass : float
        Total mass (kg).
    inertia : numpy.ndarray
        (3, 3) inertia matrix about the centre of mass, body frame (kg m^2).
    controller_rate : float
        Default controller rate of the robot's set-up (Hz).
    sensing : Sensing
        The set-up's default (realistic) motion-capture sensing.
    short_name : str
        Name on the command line and in tables (``"bee++"``); default ``name.lower()``.
    arena : Disturbances or None
        The disturbances of this robot's flight arena (``FlightConditions(disturbances="lab")``
        flies with them): a :class:`plant.Disturbances` whose fields were sized for this robot.
        ``None`` (default): no arena model is known for it, and asking for one raises.
    """

    name: str
    mass: float
    inertia: np.ndarray
    controller_rate: float
    sensing: Sensing
    short_name: str = ""
    arena: Disturbances | None = None

    #: Number of actuator states (overridden by subclasses).
    n_actuator_state = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia", np.array(self.inertia, dtype=float))
        rigid_body_parameters(self.mass, self.inertia)  # validates
        if not self.controller_rate > 0:
            raise InvalidInput(f"controller_rate must be positive, got {self.controller_rate}")
        if not self.short_name:
            object.__setattr__(self, "short_name", str(self.name).lower())
        if self.arena is not None and not isinstance(self.arena, Disturbances):
            raise InvalidInput(f"arena must be a plant.Disturbances or None, got "
                                   f"{type(self.arena).__name__}")

    def arena_disturbances(self) -> Disturbances:
        """The disturbances of this robot's flight arena (:attr:`arena`).

        Returns
        -------
        Disturbances
            :attr:`arena`; a robot without one raises :class:`microflight.MicroflightError`.
        """
        if self.arena is None:
            raise InvalidInput(
                f"robot: {self.name!r} ({type(self).__name__}) has no arena disturbance model; "
                "give it one (arena=plant.Disturbances(...)) or fly with disturbances='none'")
        return self.arena

    # -- parameters ---------------------------------------------------------------------------
    def rigid_body_parameters(self) -> np.ndarray:
        """``[m, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz]`` (``plant.rigid_body`` layout)."""
        return rigid_body_parameters(self.mass, self.inertia)

    def actuator_parameters(self) -> np.ndarray:
        """The actuator-parameter vector ``theta`` of :meth:`actuator_wrench`."""
        raise NotImplementedError

    def key(self) -> tuple:
        """Hashable identity of every parameter (for caches)."""
        return (type(self).__name__, self.name, tuple(self.rigid_body_parameters()),
                tuple(self.actuator_parameters()), self.controller_rate, self.sensing)

    # -- actuator model -------------------------------------------------------------------------
    def actuator_wrench(self, u, xa, theta, mass, parasitic: bool = True):
        """Symbolic actuator model: ``(force_body, torque_body, dxa, saturated)``.

        Parameters
        ----------
        u : casadi.SX
            (4,) command ``[f, tau_1, tau_2, tau_3]`` (``plant.signals``).
        xa : casadi.SX
            (:attr:`n_actuator_state`,) actuator state.
        theta : casadi.SX
            Actuator parameters (layout of :meth:`actuator_parameters`).
        mass : casadi.SX
            Robot mass (kg).
        parasitic : bool
            Include parasitic forces of the actuation (the Bee++'s in-plane force).
        """
        raise NotImplementedError

    def actuator_function(self, parasitic: bool = True, parametric: bool = False) -> ca.Function:
        """``Function('actuator', [u, xa(, theta, mass)], [force, torque, dxa, saturated])``.

        Parameters
        ----------
        parasitic : bool
            See :meth:`actuator_wrench`.
        parametric : bool
            Make the actuator parameters and the mass inputs; otherwise this robot's values are
            built in.
        """
        u = ca.SX.sym("u", CMD_DIM)
        xa = ca.SX.sym("xa", self.n_actuator_state)
        theta = ca.SX.sym("theta", self.actuator_parameters().size)
        mass = ca.SX.sym("mass")
        out = self.actuator_wrench(u, xa, theta, mass, parasitic)
        names_out = ["force", "torque", "dxa", "saturated"]
        if parametric:
            return ca.Function("actuator", [u, xa, theta, mass], list(out),
                               ["u", "xa", "theta", "mass"], names_out)
        subs = ca.substitute(ca.vertcat(*out), ca.vertcat(theta, mass),
                             ca.vertcat(ca.DM(self.actuator_parameters()), self.mass))
        n = self.n_actuator_state
        parts = [subs[0:3], subs[3:6], subs[6:6 + n], subs[6 + n]]
        return ca.Function("actuator", [u, xa], parts, ["u", "xa"], names_out)

    def hover_actuator_state(self) -> np.ndarray:
        """Actuator state in steady hover (the default initial actuator state)."""
        return np.zeros(self.n_actuator_state)

    @property
    def hover_thrust(self) -> float:
        """Weight ``m g`` (N): the thrust of steady hover."""
        from plant.signals import GRAVITY

        return self.mass * GRAVITY

    @cached_property
    def max_torque(self) -> np.ndarray:
        """(3,) largest torque magnitude (N m) each axis reaches alone at hover thrust.

        Computed from the actuator model itself: the torque it produces when commanded hover
        thrust and a torque far beyond the limit on one axis (the others zero).
        """
        # The parametric actuator map, built once per robot class (as the simulator's flights
        # assume: a robot's numbers enter its actuator model only through actuator_parameters
        # and mass): a campaign's perturbed robots each need this, and building the map per
        # instance cost as much as a third of a 20-s flight.
        key = (type(self), self.n_actuator_state, self.actuator_parameters().size)
        if key not in _PARAMETRIC_ACTUATOR:
            _PARAMETRIC_ACTUATOR[key] = self.actuator_function(parasitic=False, parametric=True)
        act = _PARAMETRIC_ACTUATOR[key]
        xa, theta = self.hover_actuator_state(), self.actuator_parameters()
        out = np.zeros(3)
        for i in range(3):
            u = np.zeros(CMD_DIM)
            u[0] = self.hover_thrust
            u[1 + i] = 1.0  # 1 N m: orders of magnitude past any limit
            out[i] = float(act(u, xa, theta, self.mass)[1][i])
        return out

    @property
    def wing_positions(self) -> np.ndarray:
        """(n, 3) body-frame wing force centres (m), for drawings; none by default."""
        return np.zeros((0, 3))

    def actuator_limit_signals(self, thrust: ca.SX, torque: ca.SX) -> ActuatorSignals:
        """The signals the actuators limit, as expressions of the demanded thrust and torque.

        Trajectory tools (``trajgen.feedforward``, minimum-torque refinement) check a flight's
        flatness-derived thrust and torque against these.  The base class limits the thrust to
        ``[0, max_thrust]`` and each torque axis to ``+-max_torque``; a robot whose actuators
        have further limits (the Bee++'s per-wing forces) extends the list.

        Parameters
        ----------
        thrust : casadi.SX
            Scalar symbol of the thrust along b3 (N).
        torque : casadi.SX
            (3,) symbol of the body torque (N m).

        Returns
        -------
        ActuatorSignals
            The limited signals (SI) with their bounds and names.
        """
        try:
            tmax = float(self.max_thrust)  # type: ignore[attr-defined]
            taumax = np.asarray(self.max_torque, dtype=float).reshape(3)
        except (AttributeError, TypeError, ValueError) as exc:
            raise InvalidInput(f"robot: needs max_thrust and max_torque (3,) ({exc})") from None
        if not (np.isfinite(tmax) and tmax > 0 and np.all(np.isfinite(taumax))
                and np.all(taumax > 0)):
            raise InvalidInput("robot: max_thrust and max_torque must be positive and finite")
        return ActuatorSignals(
            values=ca.vertcat(thrust, torque), lower=np.array([0.0, *(-taumax)]),
            upper=np.array([tmax, *taumax]),
            names=("thrust", "torque_roll", "torque_pitch", "torque_yaw"))


@dataclasses.dataclass(frozen=True)
class ActuatorSignals:
    """Signals an actuator limits, with their bounds (:meth:`Robot.actuator_limit_signals`).

    Attributes
    ----------
    values : casadi.SX
        (m,) expressions of the thrust and torque symbols, SI units.
    lower, upper : numpy.ndarray
        (m,) bounds of each signal.
    names : tuple of str
        Name of each signal (``"thrust"``, ``"torque_roll"``, ..., ``"wing_force_1"``, ...).
    """

    values: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, dtype=float).ravel()
        hi = np.asarray(self.upper, dtype=float).ravel()
        m = int(self.values.numel())
        if lo.shape != (m,) or hi.shape != (m,) or len(self.names) != m:
            raise InvalidInput(f"ActuatorSignals: values, lower, upper and names must all "
                                   f"have {m} entries")
        if not np.all(hi > lo):
            raise InvalidInput("ActuatorSignals: every upper bound must exceed its lower one")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "names", tuple(self.names))

    def extend(self, values: ca.SX, lower, upper, names) -> ActuatorSignals:
        """These signals followed by more.

        Parameters
        ----------
        values : casadi.SX
            (k,) further expressions.
        lower, upper : array_like
            (k,) their bounds.
        names : sequence of str
            Their names.

        Returns
        -------
        ActuatorSignals
            The m + k signals.
        """
        return ActuatorSignals(ca.vertcat(self.values, values),
                               np.concatenate([self.lower, np.ravel(lower)]),
                               np.concatenate([self.upper, np.ravel(upper)]),
                               (*self.names, *names))
