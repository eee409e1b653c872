"""The Bee++ cascaded controller (Bena et al. 2022, Sec. III-B and IV-A).

One discrete CasADi step is the whole controller::

    step(xc, y, r) -> (xc_next, u)

``xc`` (3,) is the integral of the position error of eq. 4 (m s), ``y`` the measurement and
``r`` the reference sample (:mod:`plant.signals`), ``u = [f, tau]`` the desired thrust along b3
and body torque.  The step is built from the one-equation functions of
:mod:`controllers.cascaded.attitude` (eqs. 6-8, 18), which are re-exported here
(:func:`attitude_error`, :func:`attitude_torque`) for the stability tools.

Actuator mapping
    The controller stops at the desired ``[f, tau]`` of eqs. 5 and 8.  The actuator mapping of
    eqs. 9-11 (``[f, tau] -> gamma_i``) and its saturation belong to the robot's actuator model
    in :mod:`plant` (so the same command also drives the RoboBee through *its* actuator model).
    For the Bee++ that is :func:`plant.bee.prioritized_allocation`: thrust first (clipped to
    ``[0, 4 k_f]`` and split equally), then the roll/pitch torque scaled down along its direction
    until every wing is feasible, then yaw with the room left.  This priority is the one the
    controller is designed for: position and tilt (which carry the position loop) are never
    traded for yaw, as Bena et al. 2022 (Sec. IV-D) observe in flight; a large yaw step
    therefore saturates its torque at ≈ 7.6e-7 N m at hover (``robot.max_torque``) instead of
    tilting the robot.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from controllers._guards import all_finite, checked_initial_state, nan_unless
from controllers.cascaded import gains as _gains
from controllers.cascaded.attitude import (
    attitude_error,
    attitude_torque,
    body_frame_reference,
    desired_quaternion,
    shortest_desired_quaternion,
    yaw_rate_reference,
)
from controllers.cascaded.gains import BeeCascadedGains, default_gains
from microflight import InvalidInput
from plant import signals as sg
from plant.quaternion import euler_zyx, rotation_matrix

__all__ = [
    "BeeCascaded",
    "attitude_error",
    "attitude_torque",
    "position_force",
]

YAW_MODES = ("track", "off")
FEEDFORWARD_MODES = ("flatness", "yaw", "none")
N_STATE = 3
#: Size of :meth:`BeeCascaded.parameter_vector`.
N_PARAMETERS = 28
_PARAMETRIC: dict[tuple, ca.Function] = {}


@lru_cache(maxsize=1)
def _flatness() -> ca.Function:
    """:func:`plant.flatness.flat_outputs_to_state` with mass and inertia as inputs:
    ``Function(flat (15), yaw (3), m, J (3, 3)) -> (q, omega, domega, thrust, torque)``."""
    from plant.flatness import flat_outputs_to_state

    flat, yaw = ca.SX.sym("flat", 15), ca.SX.sym("yaw", 3)
    m, J = ca.SX.sym("m"), ca.SX.sym("J", 3, 3)
    return ca.Function("flatness", [flat, yaw, m, J], list(flat_outputs_to_state(flat, yaw, m, J)))


def position_force(
    r_e: Any, v_e: Any, xi: Any, a_d: Any, mass: float, Kp: Any, Ki: Any, Kd: Any
) -> Any:
    """Desired force ``f_a`` of the position stage (Bena et al. 2022, eq. 4).

    ``f_a = Kp r_e + Ki xi + Kd v_e + m a_d + m g n3`` with ``r_e = r_d - r``, ``v_e = v_d - v``
    and ``xi`` the integral of ``r_e`` (the controller state; see :class:`BeeCascaded` for its
    discretization).  The printed ``m g n3`` term is the weight compensation (gravity is
    ``-g n3``).

    Parameters
    ----------
    r_e, v_e : (3,) casadi vector
        Position (m) and velocity (m/s) errors ``r_d - r``, ``v_d - v``.
    xi : (3,) casadi vector
        Integral of ``r_e`` (m s).
    a_d : (3,) casadi vector
        Reference acceleration (m/s^2).
    mass : float
        Mass (kg).
    Kp, Ki, Kd : (3, 3) casadi matrix
        PID gains of eq. 4.
    """
    n3 = ca.vertcat(0, 0, 1)
    return (ca.mtimes(Kp, r_e) + ca.mtimes(Ki, xi) + ca.mtimes(Kd, v_e) + mass * a_d
            + mass * sg.GRAVITY * n3)


def thrust_command(f_a: Any, q: Any) -> Any:
    """Thrust ``f = f_a^T b3`` along the measured body axis b3 (Bena et al. 2022, eq. 5).

    ``b3`` is the third column of ``R(q)`` for the (unit) measured attitude ``q``.

    Parameters
    ----------
    f_a : (3,) casadi vector
        Desired force (N).
    q : (4,) casadi vector
        Measured attitude.
    """
    return ca.dot(f_a, rotation_matrix(q)[:, 2])


class BeeCascaded:
    """Bee++ cascaded position/attitude controller (Bena et al. 2022, eqs. 4-8 and 18).

    Parameters
    ----------
    robot
        A ``plant`` robot (``.mass``, ``.inertia``, ``.controller_rate``); either robot works,
        both take the command ``[f, tau]``.
    gains
        :class:`~controllers.cascaded.gains.BeeCascadedGains`, a dict of fields that override the
        robot's default gains, or ``None`` for :func:`~controllers.cascaded.gains.default_gains`.
    yaw
        ``"track"``: follow the reference yaw (constant, steps, sine, or the pointing yaw of
        eq. 20 from the measured position, via :func:`plant.signals.resolve_yaw`).  ``"off"``:
        ``psi_d = psi`` (the measured Z-Y-X yaw) and no yaw feedforward, the open-loop-yaw
        experiment of Bena et al. 2022, Fig. 7; yaw rate is still damped by ``Kw``.
    feedforward
        Source of ``omega_d`` and ``domega_d`` in eq. 8.  ``"flatness"`` (default): the angular
        velocity and acceleration of the reference trajectory from differential flatness
        (:func:`plant.flatness.flat_function`, with the yaw of the mode above), expressed in the
        body frame (:func:`~controllers.cascaded.attitude.body_frame_reference`).  ``"yaw"``: eq. 18
        of Sec. IV-A, ``omega_d = R^T n3 dpsi_d`` and ``domega_d`` from ``ddpsi_d``.  ``"none"``:
        ``omega_d = domega_d = 0`` (feedforward off).  For the real-time pointing yaw the yaw
        derivatives are zero in every mode (Sec. IV-A: "J w_d is turned off").
    gyroscopic
        Keep ``omega x J omega`` in eq. 8 (default); ``False`` is the Sec. IV-A modification.
    rate
        Controller rate (Hz); default ``robot.controller_rate`` (2 kHz for the Bee++).

    Notes
    -----
    Integral of eq. 4: forward Euler at ``1/rate``, ``xi+ = clip(xi + r_e / rate, -L, L)`` with
    ``L = gains.integral_limit`` (clamping anti-windup).  Desired attitude: eq. 6 with the
    singularity-free fallbacks of :func:`~controllers.cascaded.attitude.desired_rotation`,
    converted with Shepperd's method, then the hemisphere with ``m_e >= 0`` (short-way
    rotation).  The measured quaternion is normalized before use (a zero quaternion is garbage
    and yields NaN).  A non-finite measurement, reference or state makes the whole output NaN
    (never a plausible finite command), which the simulator reports as a crash;
    :meth:`initial_state` raises.
    """

    name = "BeeCascaded"

    @classmethod
    def register_default_gains(cls, robot_class: type, gains: Any) -> None:
        """Default gains for robots of ``robot_class``
        (:func:`controllers.cascaded.gains.register_default_gains`).

        Parameters
        ----------
        robot_class : type
            The robot class.
        gains : BeeCascadedDesign, BeeCascadedGains or callable
            Bandwidths, fixed gains, or ``gains(robot)``.
        """
        _gains.register_default_gains(robot_class, gains)

    def __init__(
        self,
        robot: Any,
        *,
        gains: BeeCascadedGains | dict | None = None,
        yaw: str = "track",
        feedforward: str = "flatness",
        gyroscopic: bool = True,
        rate: float | None = None,
    ) -> None:
        for attr in ("mass", "inertia"):
            if not hasattr(robot, attr):
                raise InvalidInput(f"robot must have .{attr}; got {type(robot).__name__}")
        if yaw not in YAW_MODES:
            raise InvalidInput(f"yaw must be one of {YAW_MODES}, got {yaw!r}")
        if feedforward not in FEEDFORWARD_MODES:
            raise InvalidInput(
                f"feedforward must be one of {FEEDFORWARD_MODES}, got {feedforward!r}"
            )
        if not isinstance(gyroscopic, bool):
            raise InvalidInput(f"gyroscopic must be a bool, got {gyroscopic!r}")
        if gains is None:
            gains = default_gains(robot)
        elif isinstance(gains, dict):
            gains = default_gains(robot).replace(**gains)
        elif not isinstance(gains, BeeCascadedGains):
            raise InvalidInput(
                f"gains must be BeeCascadedGains, a dict or None, got {type(gains)}"
            )
        if rate is None:
            rate = getattr(robot, "controller_rate", None)
        if rate is None or not np.isfinite(rate) or rate <= 0:
            raise InvalidInput(
                f"rate must be a positive number (or robot.controller_rate): {rate}"
            )
        J = np.asarray(robot.inertia, dtype=float)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise InvalidInput(f"robot.inertia must be a finite (3, 3) array, got {J!r}")
        self.robot = robot
        self.gains = gains
        self.yaw = yaw
        self.feedforward = feedforward
        self.gyroscopic = gyroscopic
        self.rate = float(rate)
        self.mass = float(robot.mass)
        self.inertia = J
        self._step: ca.Function | None = None

    @property
    def n_state(self) -> int:
        """3: the integral of the position error of eq. 4 (m s)."""
        return N_STATE

    def __repr__(self) -> str:
        return (f"BeeCascaded(robot={getattr(self.robot, 'name', '?')!r}, yaw={self.yaw!r}, "
                f"feedforward={self.feedforward!r}, gyroscopic={self.gyroscopic})")

    def initial_state(self, y0: np.ndarray, r0: np.ndarray) -> np.ndarray:
        """As :meth:`plant.Controller.initial_state`: the zero integral
        (:meth:`initial_state_function`).

        Raises :class:`microflight.MicroflightError` for a malformed or non-finite ``y0`` or
        ``r0``.
        """
        return checked_initial_state(self.initial_state_function(), y0, r0)

    def initial_state_function(self) -> ca.Function:
        """``Function('initial_state', [y0, r0], [xc0])``: the integral of eq. 4 starts at zero."""
        y0, r0 = ca.SX.sym("y0", sg.MEAS_DIM), ca.SX.sym("r0", sg.REF_DIM)
        return ca.Function("initial_state", [y0, r0], [ca.SX.zeros(N_STATE)], ["y0", "r0"],
                           ["xc0"])

    @property
    def state_names(self) -> list[str]:
        """Names of the state entries: the integral ``xi`` of the position error (m s)."""
        return ["xi_x", "xi_y", "xi_z"]

    # -- the controller ------------------------------------------------------------------------
    def _feedforward_rates(self, q, omega, r, psi_d, dpsi_d, ddpsi_d, mass, J):
        """``(omega_d, domega_d)`` in the body frame, per ``self.feedforward``."""
        if self.feedforward == "none":
            return ca.SX.zeros(3), ca.SX.zeros(3)
        if self.feedforward == "yaw":
            return yaw_rate_reference(q, omega, dpsi_d, ddpsi_d)
        q_ff, w_ff, dw_ff, _, _ = _flatness()(r[0:15], ca.vertcat(psi_d, dpsi_d, ddpsi_d), mass, J)
        R_ff = rotation_matrix(q_ff)
        return body_frame_reference(q, omega, ca.mtimes(R_ff, w_ff), ca.mtimes(R_ff, dw_ff))

    # -- numbers of the step: the nominal model and the gains ---------------------------------
    def parameter_vector(self) -> np.ndarray:
        """The step's numbers ``[m, J (9, row-major), kp, ki, kd, kq, kw, integral_limit]``
        (``N_PARAMETERS`` = 28): the nominal model and the gains.  The parametric step
        takes them as an input, so a campaign over gains reuses one compiled flight."""
        g = self.gains
        return np.concatenate([[self.mass], self.inertia.ravel(), g.kp, g.ki, g.kd, g.kq, g.kw,
                               g.integral_limit])

    def structure_key(self) -> tuple:
        """What the parametric step depends on besides :meth:`parameter_vector` (options)."""
        return (type(self).__name__, self.yaw, self.feedforward, self.gyroscopic, self.rate)

    def _build(self, pc) -> ca.Function:
        """The step with the numbers ``pc`` (:meth:`parameter_vector`): a ``DM`` gives
        ``step(xc, y, r)``, an ``SX`` symbol the parametric ``step(xc, y, r, pc)``."""
        mass = pc[0]
        J = ca.reshape(pc[1:10], 3, 3).T  # row-major
        Kp, Ki, Kd, Kq, Kw = (ca.diag(pc[10 + 3 * i:13 + 3 * i]) for i in range(5))
        lim = pc[25:28]
        dt = 1.0 / self.rate

        xc = ca.SX.sym("xc", N_STATE)
        y = ca.SX.sym("y", sg.MEAS_DIM)
        r = ca.SX.sym("r", sg.REF_DIM)
        p, v = y[sg.MEAS_POS], y[sg.MEAS_VEL]
        q_raw = y[sg.MEAS_QUAT]
        q = q_raw / ca.norm_2(q_raw)
        omega = y[sg.MEAS_OMEGA]

        # Position stage: eqs. 4-5.
        r_e = r[sg.REF_POS] - p
        v_e = r[sg.REF_VEL] - v
        f_a = position_force(r_e, v_e, xc, r[sg.REF_ACC], mass, Kp, Ki, Kd)
        f = thrust_command(f_a, q)

        # Yaw reference.
        if self.yaw == "track":
            psi_d, dpsi_d, ddpsi_d = sg.resolve_yaw(r, p)
        else:
            psi_d, dpsi_d, ddpsi_d = euler_zyx(q)[2], 0, 0

        # Attitude stage: eqs. 6-8 (and 18).
        q_d = shortest_desired_quaternion(q, desired_quaternion(f_a, psi_d))
        omega_d, domega_d = self._feedforward_rates(q, omega, r, psi_d, dpsi_d, ddpsi_d, mass, J)
        tau = attitude_torque(q, omega, q_d, omega_d, domega_d, J, Kq, Kw,
                              gyroscopic=self.gyroscopic)

        xc_next = ca.fmin(ca.fmax(xc + dt * r_e, -lim), lim)
        u = ca.vertcat(f, tau)
        ok = all_finite(xc, y, r)
        xc_next = nan_unless(ok, xc_next)
        u = nan_unless(ok, u)
        if isinstance(pc, ca.SX):
            return ca.Function("step", [xc, y, r, pc], [xc_next, u],
                               ["xc", "y", "r", "pc"], ["xc_next", "u"])
        return ca.Function("step", [xc, y, r], [xc_next, u], ["xc", "y", "r"], ["xc_next", "u"])

    def parametric_step_function(self) -> ca.Function:
        """CasADi ``Function('step', [xc, y, r, pc], [xc_next, u])``: :meth:`step_function` with
        the numbers of :meth:`parameter_vector` as the input ``pc``; one per
        :meth:`structure_key` and process."""
        key = self.structure_key()
        if key not in _PARAMETRIC:
            _PARAMETRIC[key] = self._build(ca.SX.sym("pc", N_PARAMETERS))
        return _PARAMETRIC[key]

    def step_function(self) -> ca.Function:
        """CasADi ``Function('step', [xc, y, r], [xc_next, u])``, built once and cached."""
        if self._step is None:
            self._step = self._build(ca.DM(self.parameter_vector()))
        return self._step
