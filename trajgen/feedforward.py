"""Feedforward inputs of a trajectory for a given robot, and the robot's actuator limits.

A trajectory through the flat outputs (position and yaw) fixes, through differential flatness, the
thrust, attitude, body rates and body torques the robot must produce to fly it exactly
(Chirarattananon et al. 2014, Sec. IV; Bena et al. 2022, eq. 3).  This module evaluates them with
the robot's own CasADi flat map :func:`plant.flatness.flat_function` (never a copy of it) and
compares them with the robot's actuator limits, so that minimum-snap and minimum-torque
trajectories can be put side by side.

Limits are expressed as a vector of signals ``g(thrust, torque)`` with lower and upper bounds,
which each robot describes itself (:meth:`plant.Robot.actuator_limit_signals`):

- ``thrust`` in ``[0, robot.max_thrust]``;
- ``torque[i]`` in ``[-robot.max_torque[i], robot.max_torque[i]]`` (body frame);
- for a robot with per-wing force limits (the Bee++), the cycle-averaged force of each wing, from
  the direct actuator mapping (Bena et al. 2022, eqs. 9-11, implemented by the plant), in
  ``[0, wing_force_max]``.

Every signal is normalized by the width of its range, so a margin of 0 means "on the limit" and a
negative margin is a violation in units of that range.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from microflight import InvalidInput

__all__ = ["ActuatorLimits", "Feedforward", "actuator_limits", "feedforward", "flat_map"]


def flat_map(robot: object) -> ca.Function:
    """The robot's flat map ``(flat (15), yaw (3)) -> q, omega, domega, thrust, torque``.

    Thin accessor of :func:`plant.flatness.flat_function` (imported lazily so that trajgen does
    not need plant unless a robot is involved).

    Parameters
    ----------
    robot : plant.Robot
        The robot (mass, inertia).
    """
    from plant.flatness import flat_function

    return flat_function(robot)


@dataclass(frozen=True)
class ActuatorLimits:
    """Actuator limits of a robot as normalized CasADi signals.

    Attributes
    ----------
    function : casadi.Function
        ``(thrust (1), torque (3)) -> values (m,)``, the limited signals in SI units.
    lower, upper : (m,) arrays
        Bounds of each signal (SI).
    names : tuple of str
        Name of each signal (``"thrust"``, ``"torque_roll"``, ..., ``"wing_force_1"``, ...).
    """

    function: ca.Function
    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of limited signals m."""
        return int(self.lower.size)

    @property
    def width(self) -> np.ndarray:
        """Range widths ``upper - lower`` (m,), the normalization of the margins."""
        return self.upper - self.lower

    def normalized(self, thrust: ca.SX | ca.MX, torque: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """Signals mapped so that the limits are ``[0, 1]`` (symbolic or numeric).

        Parameters
        ----------
        thrust : casadi.SX or casadi.MX
            Thrust (N).
        torque : (3,) casadi.SX or casadi.MX
            Body torque (N m).
        """
        g = self.function(thrust, torque)
        return (g - ca.DM(self.lower)) / ca.DM(self.width)

    def margins(self, values: np.ndarray) -> np.ndarray:
        """Normalized margins ``min(v - lower, upper - v) / width`` of samples (K, m).

        Parameters
        ----------
        values : (K, m) array
            Limited signals (SI), one row per sample.
        """
        v = np.asarray(values, dtype=float)
        return np.minimum(v - self.lower, self.upper - v) / self.width


def actuator_limits(robot: object) -> ActuatorLimits:
    """The actuator limits of ``robot`` as one CasADi function of ``(thrust, torque)``.

    The robot describes its own limits (:meth:`plant.Robot.actuator_limit_signals`: thrust and
    torque for every robot, plus the per-wing forces of the Bee++); this wraps them for the
    feedforward and minimum-torque tools.

    Parameters
    ----------
    robot : plant.Robot
        Any robot with ``actuator_limit_signals(thrust, torque)``.

    Returns
    -------
    ActuatorLimits
        The limited signals, their bounds and names.
    """
    signals = getattr(robot, "actuator_limit_signals", None)
    if not callable(signals):
        raise InvalidInput(f"robot: a {type(robot).__name__} has no actuator_limit_signals "
                               "(derive it from plant.Robot)")
    f = ca.SX.sym("thrust")
    tau = ca.SX.sym("torque", 3)
    sig = signals(f, tau)
    func = ca.Function(
        "actuator_limits", [f, tau], [sig.values], ["thrust", "torque"], ["values"]
    )
    return ActuatorLimits(func, np.array(sig.lower), np.array(sig.upper), tuple(sig.names))


@dataclass(frozen=True)
class Feedforward:
    """Feedforward inputs of a trajectory on a grid (samples along axis 0).

    Attributes
    ----------
    t : (K,) times (s).
    thrust : (K,) thrust along b3 (N).
    torque : (K, 3) body torque (N m).
    omega, domega : (K, 3) body rates (rad/s) and their derivative (rad/s^2).
    quaternion : (K, 4) attitude ``[w, x, y, z]``.
    limit_values : (K, m) the limited signals (see :class:`ActuatorLimits`).
    margins : (K, m) normalized margins (negative: violated).
    limit_names : names of the m signals.
    torque_objective : ``(1/T) int sum_i (tau_i / tau_max_i)^2 dt`` (Gauss quadrature).
    """

    t: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    omega: np.ndarray
    domega: np.ndarray
    quaternion: np.ndarray
    limit_values: np.ndarray
    margins: np.ndarray
    limit_names: tuple[str, ...]
    torque_objective: float

    @property
    def peak_torque(self) -> np.ndarray:
        """Largest ``|torque|`` per body axis (3,) on the grid (N m)."""
        return np.max(np.abs(self.torque), axis=0)

    @property
    def peak_thrust(self) -> float:
        """Largest thrust on the grid (N)."""
        return float(np.max(self.thrust))

    @property
    def min_margin(self) -> float:
        """Smallest normalized margin over all limits and samples."""
        return float(np.min(self.margins))

    @property
    def binding_limit(self) -> str:
        """Name of the limit with the smallest margin."""
        return self.limit_names[int(np.argmin(np.min(self.margins, axis=0)))]

    @property
    def feasible(self) -> bool:
        """Whether every limit holds on the grid (margin >= -1e-6)."""
        return self.min_margin >= -1e-6


def _flat_samples(traj: object, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked flat inputs (15, K) and yaw inputs (3, K) of ``traj`` at times ``t``."""
    dim = int(traj.dim)  # type: ignore[attr-defined]
    if dim not in (3, 4):
        raise InvalidInput(
            f"traj: dimension must be 3 (x, y, z) or 4 (x, y, z, yaw), got {dim}"
        )
    d = [np.atleast_2d(traj(t, r)) for r in range(5)]  # type: ignore[operator]
    flat = np.vstack([di[:, :3].T for di in d])
    if dim == 4:
        yaw = np.vstack([d[r][:, 3] for r in range(3)])
    else:
        yaw = np.zeros((3, t.size))
    return flat, yaw


def _segment_grid(times: np.ndarray, per_segment: int) -> np.ndarray:
    """Uniform grid with ``per_segment`` intervals per segment, knots included once."""
    parts = [
        np.linspace(times[i], times[i + 1], per_segment + 1)[:-1] for i in range(times.size - 1)
    ]
    return np.concatenate([*parts, times[-1:]])


def _gauss_nodes(times: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights, ``n`` per segment (interior points only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    h = np.diff(times)
    t = (times[:-1, None] + h[:, None] * (x[None, :] + 1) / 2).ravel()
    wt = (h[:, None] * w[None, :] / 2).ravel()
    return t, wt


def feedforward(
    traj: object,
    robot: object,
    *,
    t: np.ndarray | None = None,
    samples_per_segment: int = 200,
    quadrature_nodes: int = 48,
) -> Feedforward:
    """Feedforward thrust, torque, body rates and actuator margins of ``traj`` for ``robot``.

    Parameters
    ----------
    traj : PiecewisePolynomial (or anything with ``traj(t, derivative)``, ``times``, ``dim``)
        Dimension 3 (x, y, z; yaw 0) or 4 (x, y, z, yaw).
    robot : plant Robot
        Any robot accepted by :func:`plant.flatness.flat_function` with actuator limits
        (see :func:`actuator_limits`).
    t : (K,) array, optional
        Sample times; default a uniform grid with ``samples_per_segment`` points per segment.
    quadrature_nodes : int
        Gauss-Legendre nodes per segment for ``torque_objective``.
    samples_per_segment : int
        Grid points per segment of the default ``t``.

    Returns
    -------
    Feedforward
        All samples evaluated with one mapped call of the robot's flat map.
    """
    times = np.asarray(getattr(traj, "times", None), dtype=float)
    if times.ndim != 1 or times.size < 2:
        raise InvalidInput("traj: needs a times array of at least two knots")
    if not isinstance(samples_per_segment, int | np.integer) or samples_per_segment < 1:
        raise InvalidInput(
            f"samples_per_segment: must be an integer >= 1, got {samples_per_segment}"
        )
    if not isinstance(quadrature_nodes, int | np.integer) or quadrature_nodes < 1:
        raise InvalidInput(f"quadrature_nodes: must be an integer >= 1, got {quadrature_nodes}")
    if t is None:
        tt = _segment_grid(times, int(samples_per_segment))
    else:
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        if tt.size == 0 or not np.all(np.isfinite(tt)):
            raise InvalidInput("t: must be a non-empty array of finite times")
    fmap = flat_map(robot)
    lim = actuator_limits(robot)
    taumax = lim.upper[1:4]

    flat, yaw = _flat_samples(traj, tt)
    out = fmap.map(tt.size)(flat, yaw)
    q, om, dom, thr, tau = (np.array(o) for o in out)
    values = np.array(lim.function.map(tt.size)(thr, tau)).T

    tq, wq = _gauss_nodes(times, int(quadrature_nodes))
    fq, yq = _flat_samples(traj, tq)
    tau_q = np.array(fmap.map(tq.size)(fq, yq)[4]).T
    obj = float(np.sum(wq * np.sum((tau_q / taumax) ** 2, axis=1)) / (times[-1] - times[0]))

    return Feedforward(
        t=tt,
        thrust=thr.ravel(),
        torque=tau.T,
        omega=om.T,
        domega=dom.T,
        quaternion=q.T,
        limit_values=values,
        margins=lim.margins(values),
        limit_names=lim.names,
        torque_objective=obj,
    )
