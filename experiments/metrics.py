"""Flight metrics that the papers report and ``FlightLog`` does not compute itself.

All inputs and outputs are SI (m, rad, s). Position RMS errors come from
``FlightLog.rms_position_error`` and yaw RMS errors from ``FlightLog.rms_yaw_error``; this module
adds attitude RMS values, yaw-step response characteristics, the focal-point misalignment of a
pointing task, and whole-flight summaries used by the comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant.signals import pointing_yaw, wrap_angle


def window(t: np.ndarray, t0: float | None = None, t1: float | None = None) -> np.ndarray:
    """Boolean mask of the samples with ``t0 <= t <= t1`` (open ends when ``None``).

    Parameters
    ----------
    t : (K,) array
        Times (s).
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = np.ones(t.shape, dtype=bool)
    if t0 is not None:
        m &= t >= t0
    if t1 is not None:
        m &= t <= t1
    if not m.any():
        raise InvalidInput(
            f"window [{t0}, {t1}] contains no sample of a flight of {t[-1]:.3f} s"
        )
    return m


def rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square along ``axis``.

    Parameters
    ----------
    x : array
        Samples.
    axis : int
        Axis averaged over.
    """
    return np.sqrt(np.mean(np.square(x), axis=axis))


def rms_roll_pitch(log, t0: float | None = None, t1: float | None = None) -> np.ndarray:
    """RMS of roll and pitch (rad) about level flight, (2,).

    Bena et al. 2022 (Sec. IV-C) report "the RMS value of the control error" of roll and pitch
    during hover; the desired roll and pitch of a hovering robot are zero up to the small tilt the
    position loop commands, so we measure the attitude's deviation from level.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = window(log.t, t0, t1)
    return rms(log.euler[m, :2])


def pointing_yaw_series(position: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Yaw that points b1 at ``point`` from each row of ``position`` (K, 3) -> (K,).

    Evaluates :func:`plant.signals.pointing_yaw` (Bena et al. 2022, eq. 20), the one definition.

    Parameters
    ----------
    position : (K, 3) array
        Positions (m).
    point : (3,) array
        Target (m).
    """
    p = ca.SX.sym("p", 3)
    r = ca.SX.sym("r", 3)
    f = ca.Function("pointing_yaw", [p, r], [pointing_yaw(p, r)]).map(position.shape[0])
    return np.asarray(f(position.T, np.asarray(point, float))).ravel()


def pointing_errors(log, point: np.ndarray, t0: float | None = None, t1: float | None = None):
    """RMS pointing yaw error (rad) and RMS focal-point misalignment (m) of a flight.

    The error is the angle between b1's heading and the direction from the robot's true position
    to ``point`` (eq. 20 on the true state); the misalignment is the distance of ``point`` from
    the heading line in the horizontal plane, ``|r_p - r| sin(error)`` (Bena et al. 2022,
    Sec. IV-E: 11° at a 10-cm focal length is 1.9 cm).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    point : (3,) array
        Pointing target (m).
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = window(log.t, t0, t1)
    pos = log.position[m]
    err = wrap_angle(pointing_yaw_series(pos, point) - log.euler[m, 2])
    dist = np.linalg.norm((np.asarray(point) - pos)[:, :2], axis=1)
    return float(rms(err)), float(rms(dist * np.sin(err)))


@dataclass(frozen=True)
class StepResponse:
    """Characteristics of one yaw step (SI).

    Attributes
    ----------
    t_step : float
        Time of the step (s).
    size : float
        Step size (rad).
    rise_time : float
        10 % -> 90 % of the step (s); ``nan`` if never reached.
    turn_time : float
        Step onset -> first time within 10 % of the new set point (s); ``nan`` if never.
    overshoot : float
        Peak beyond the new set point as a fraction of the step size.
    """

    t_step: float
    size: float
    rise_time: float
    turn_time: float
    overshoot: float


def step_responses(
    t: np.ndarray, yaw: np.ndarray, step_times, step_values, t_end: float | None = None
) -> list[StepResponse]:
    """Rise time, turn time and overshoot of each step of a piecewise-constant yaw reference.

    ``step_values[i]`` is the set point from ``step_times[i]`` on; the response to step ``i`` is
    measured until the next step (or ``t_end``). Steps of zero size are skipped.

    Parameters
    ----------
    t : (K,) array
        Times (s).
    yaw : (K,) array
        Yaw angle (rad), unwrapped.
    step_times : sequence of float
        Times of the steps (s), the first the initial set point.
    step_values : sequence of float
        Set point from each step time on (rad).
    t_end : float, optional
        End of the last step's window (s); default the last sample.
    """
    out = []
    times = list(step_times) + [t_end if t_end is not None else t[-1]]
    for i in range(1, len(step_values)):
        size = step_values[i] - step_values[i - 1]
        if size == 0:
            continue
        m = (t >= times[i]) & (t <= times[i + 1])
        tt, frac = t[m], (yaw[m] - step_values[i - 1]) / size
        out.append(
            StepResponse(
                float(times[i]),
                float(size),
                _first(tt, frac >= 0.9) - _first(tt, frac >= 0.1),
                _first(tt, frac >= 0.9) - float(times[i]),
                float(max(frac.max() - 1.0, 0.0)) if frac.size else float("nan"),
            )
        )
    return out


def _first(t: np.ndarray, mask: np.ndarray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else float("nan")


def peak_yaw_rate_and_acceleration(log, t0=None, t1=None) -> tuple[float, float]:
    """Peak ``|yaw rate|`` (rad/s) and peak ``|yaw angular acceleration|`` (rad/s^2) of a flight.

    The rate is the body b3 angular velocity; the acceleration its finite-difference derivative
    (the paper, Sec. IV-D, differentiates motion-capture data the same way).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = window(log.t, t0, t1)
    wz = log.angular_velocity[m, 2]
    acc = np.gradient(wz, log.t[m])
    return float(np.max(np.abs(wz))), float(np.max(np.abs(acc)))


def max_position_error(log, t0=None, t1=None) -> float:
    """Largest distance (m) between the robot and its reference position.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = window(log.t, t0, t1)
    return float(np.max(np.linalg.norm(log.position[m] - log.reference_position[m], axis=1)))


def rms_position_norm(log, t0=None, t1=None) -> float:
    """RMS of the 3-D position error norm (m): the norm of ``rms_position_error``.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    return float(np.linalg.norm(log.rms_position_error(t0, t1)))


def max_yaw_error(log, t0=None, t1=None) -> float:
    """Largest ``|psi_d - psi|`` (rad, wrapped) of a flight.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    t0, t1 : float, optional
        Time window (s); open ends when ``None``.
    """
    m = window(log.t, t0, t1)
    return float(np.max(np.abs(wrap_angle(log.reference_yaw[m] - log.euler[m, 2]))))


@dataclass(frozen=True)
class CommandExcess:
    """How far a flight's torque command went beyond what the actuators can produce.

    Parameters
    ----------
    ratio : float
        Largest ``|tau_i| / max_torque_i`` over the samples and axes (above 1: the command could
        not be produced, the actuators saturated).
    axis : int
        Body axis (0, 1, 2) of that peak.
    t : float
        Its time (s).
    command : float
        That torque command's magnitude (N m).
    limit : float
        The axis's torque limit (N m).
    """

    ratio: float
    axis: int
    t: float
    command: float
    limit: float


def command_excess(log, robot, t0: float | None = None, t1: float | None = None) -> CommandExcess:
    """The largest torque command of ``log`` relative to ``robot.max_torque``, per axis.

    A command far beyond the actuators is saturation even where it lasts one sample (a
    vanishing trajectory segment's feedforward): the RMS of the command and the fraction of
    saturated steps both hide it, this does not.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown (its ``max_torque``).
    t0, t1 : float, optional
        Window (s).

    Returns
    -------
    CommandExcess
        The peak and where it happened.
    """
    m = window(log.t, t0, t1)
    limit = np.asarray(robot.max_torque, float)
    tau = np.abs(np.asarray(log.command, float)[m, 1:4])
    r = np.where(np.isfinite(tau), tau, np.inf) / limit
    k, i = np.unravel_index(int(np.argmax(r)), r.shape)
    return CommandExcess(float(r[k, i]), int(i), float(log.t[m][k]), float(tau[k, i]),
                         float(limit[i]))


def _limit_function(robot) -> ca.Function:
    """``Function('limit_excess', [u], [excess])`` over one command ``u = [f, tau]``: each of
    the robot's ``actuator_limit_signals`` beyond its bound, relative to the bound's size."""
    f, tau = ca.SX.sym("f"), ca.SX.sym("tau", 3)
    sig = robot.actuator_limit_signals(f, tau)
    scale = np.maximum(np.maximum(np.abs(sig.lower), np.abs(sig.upper)), 1e-300)
    lo, hi = ca.DM(sig.lower / scale), ca.DM(sig.upper / scale)
    rel = sig.values / ca.DM(scale)
    excess = ca.fmax(ca.fmax(rel - hi, lo - rel), 0)
    return ca.Function("limit_excess", [ca.vertcat(f, tau)], [excess])


def limit_excess(log, robot, t0: float | None = None, t1: float | None = None) -> float:
    """Largest excess of the commands of ``log`` over the robot's actuator limits.

    Every limited signal of :meth:`plant.Robot.actuator_limit_signals` (thrust, torques, and
    the Bee++'s per-wing forces) is evaluated on every logged command ``[f, tau]``; the excess
    of a signal beyond its bound is divided by the bound's magnitude.  ``0`` means every
    command lay within every limit (a controller that holds the limits, the MPC, shows it on
    every sample; the command is held between controller updates, and the log samples each
    held command when the log rate is at least the controller's update rate).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown.
    t0, t1 : float, optional
        Window (s).

    Returns
    -------
    float
        ``max`` over samples and signals of the relative excess; samples with a non-finite
        command (the last ones of a crash, where a controller's guard returns ``nan``) are
        left out, ``nan`` if every one is.
    """
    m = window(log.t, t0, t1)
    u = np.asarray(log.command, float)[m]
    u = u[np.all(np.isfinite(u), axis=1)]
    if not u.shape[0]:
        return float("nan")
    ex = np.array(_limit_function(robot).map(u.shape[0])(u.T).full())
    return float(ex.max()) if ex.size else 0.0
