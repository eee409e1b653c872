"""Gains of the single-loop adaptive controller (Chirarattananon et al. 2014), one set per robot.

The paper prints no gains.  They are designed here from bandwidths, with a stated method:

Position loops (``lambda_1..3`` lateral, ``Lambda_1, Lambda_2, K_Gamma`` altitude)
    On the sliding surfaces ``S^_tau = 0`` and ``S_Gamma = 0`` the position error of each axis obeys
    a third-order linear ODE driven by its jerk: the lateral surface (eq. 8) makes the jerk error
    ``e^(3) = -l1 e'' - l2 e' - l3 e``, and the altitude surface with ``S_G' = -K_G S_G`` makes
    ``(s^2 + L1 s + L2)(s + K_G) e_z = 0``.  Both gains are therefore designed as a state feedback
    for the linearized translational dynamics of one axis with jerk input, the triple integrator
    ``[e, e', e'']' = A x + B j``, by LQR (python-control ``lqr``) with ``Q = diag(w^6, 0, 0)``, ``R
    = 1``: the optimum is the third-order Butterworth polynomial ``s^3 + 2w s^2 + 2w^2 s + w^3 = (s
    + w)(s^2 + w s + w^2)``, so ``lambda = [2w, 2w^2, w^3]``, and for the altitude ``K_G = w``, ``L1
    = w``, ``L2 = w^2`` (the real root and the complex pair).
Attitude (``K_tau``)
    ``J S'^_tau = -K_tau S^_tau``: each body axis converges at ``w_att = K_tau,i / J_ii`` rad/s,
    several times the position bandwidth, and below the sensing limit: the loop sees the attitude
    ``L_eff`` = latency + angular-velocity filter lag (~4 ms) + half a capture period late, i.e. a
    phase lag ``w_att L_eff`` at crossover.
Adaptation
    ``tau^_o`` acts as an integrator on ``S^_tau``: ``J s^2 + K s + Psi``; ``Psi = K^2/(4 zeta^2
    J)`` gives that pair damping ``zeta = 0.7`` (natural frequency ``w_att / 1.4``): fast rejection
    of the offsets (a slow integrator lets the initial offset push the robot several cm away,
    measured in simulation).  On the predictor error ``a^' = -U Delta a~`` converges at rate ``U_i
    Delta_i`` (3 1/s); ``U`` (the weight of the tracking-error term ``U Y^T S``) is scaled per
    parameter to its units (``T_o`` in m/s^2, ``eps`` in rad).  With the default ``U`` the
    tracking-error terms are small (``Y_tau`` ~ ``lambda_1 J w_z`` ~ 1e-8) and the predictor drives
    the estimates.
Choosing the bandwidths
    Latency, not actuation, limits them (no saturation in any Table I flight).  We took the fastest
    ``(w_lat, w_att)`` on a coarse grid whose closed loop (default realistic sensing plus the arena
    torque disturbance of ``experiments.lab``) still flies with the latency raised by 50 %: RoboBee
    ``(8, 35)`` rad/s is stable at 18 ms and loses stability near 20 ms (``(6, 50)`` fails at 20
    ms, ``(10, 40)`` at 18 ms); the Bee++ (6-ms latency) takes the same design scaled by the
    latency ratio, ``(12, 52)`` rad/s, stable at 12 ms.  Altitude ``w_alt = w_lat``.

``thrust_lag`` is the controller's model of ``gamma`` (1/s): the RoboBee's plant value; the
Bee++ has no thrust lag, and a fast model lag (200 1/s, 5 ms) is used so the law stays defined.
"""

from __future__ import annotations

import dataclasses
import functools

import control
import numpy as np

from microflight import InvalidInput
from plant import BeePlusPlus, RoboBee

#: Triple integrator of one translational axis, states ``[e, e', e'']``, input jerk.
_A3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
_B3 = np.array([[0.0], [0.0], [1.0]])


def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInput(f"{name} must be finite and positive, got {value!r}")
    return arr


@dataclasses.dataclass(frozen=True, kw_only=True)
class SingleLoopGains:
    """Gains of :class:`controllers.SingleLoopAdaptive` (SI units; (3,) arrays are diagonals).

    Attributes
    ----------
    lam : (3,) lateral ``[lambda_1, lambda_2, lambda_3]`` of eq. (8) (1/s, 1/s^2, 1/s^3).
    Lam : (2,) altitude ``[Lambda_1, Lambda_2]`` of eq. (6).
    k_gamma : altitude sliding gain ``K_Gamma`` (1/s).
    k_tau : (3,) ``K_tau`` (N m s).
    thrust_lag : controller's thrust-lag rate ``gamma`` (1/s), also the filter ``f_gamma``.
    upsilon, delta : (3,) gains ``Upsilon``, ``Delta`` of eq. (26), for ``[T_o, eps_x, eps_y]``.
    psi : (3,) torque-offset adaptation gain ``Psi`` (N m / rad).
    a0, tau_o0 : initial estimates ``[T^_o, eps^_x, eps^_y]`` and ``tau^_o`` (default zero).
    min_thrust : lower guard on the thrust ``Gamma`` divided by in eqs. (10), (17) (m/s^2).
    method : how the gains were obtained (text, for reports).
    """

    lam: np.ndarray
    Lam: np.ndarray
    k_gamma: float
    k_tau: np.ndarray
    thrust_lag: float
    upsilon: np.ndarray
    delta: np.ndarray
    psi: np.ndarray
    a0: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    tau_o0: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    min_thrust: float = 2.0
    method: str = ""

    def __post_init__(self) -> None:
        for name, n in (("lam", 3), ("Lam", 2), ("k_tau", 3), ("upsilon", 3), ("delta", 3),
                        ("psi", 3)):
            object.__setattr__(self, name, _vec(name, getattr(self, name), n))
        for name in ("k_gamma", "thrust_lag", "min_thrust"):
            object.__setattr__(self, name, float(_vec(name, getattr(self, name), 1)[0]))
        for name in ("a0", "tau_o0"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InvalidInput(
                    f"{name} must be 3 finite numbers, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, arr)

    def replace(self, **changes) -> SingleLoopGains:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Fields of :class:`SingleLoopGains` to change.
        """
        return dataclasses.replace(self, **changes)


def jerk_feedback_lqr(bandwidth: float) -> np.ndarray:
    """LQR gain ``[k_0, k_1, k_2]`` of the triple integrator, ``Q = diag(w^6, 0, 0)``, ``R = 1``.

    The closed loop is ``s^3 + k_2 s^2 + k_1 s + k_0``; analytically the third-order Butterworth
    ``[w^3, 2 w^2, 2 w]`` (checked in the tests against python-control's Riccati solution).
    The problem is solved on the normalized time ``w t`` (so the Riccati equation is O(1)) and
    scaled back.

    Parameters
    ----------
    bandwidth : float
        ``w`` (rad/s), positive.
    """
    w = float(_vec("bandwidth", bandwidth, 1)[0])
    K, _, _ = control.lqr(_A3, _B3, np.diag([1.0, 0.0, 0.0]), np.array([[1.0]]))
    return np.asarray(K).ravel() * np.array([w**3, w**2, w])


def design_single_loop_gains(
    inertia: np.ndarray,
    *,
    thrust_lag: float,
    position_bandwidth: float,
    altitude_bandwidth: float,
    attitude_bandwidth: float,
    yaw_bandwidth: float,
    estimation_rate: float,
    upsilon: np.ndarray,
    offset_damping: float = 0.7,
    min_thrust: float = 2.0,
    label: str = "",
) -> SingleLoopGains:
    """Gains from bandwidths (rad/s) by the method of the module docstring.

    ``offset_damping`` is the damping ratio ``zeta`` of the torque-offset pair
    ``J s^2 + K s + Psi`` (``Psi = K^2 / (4 zeta^2 J)``); ``estimation_rate`` (1/s) the predictor
    convergence rate ``Upsilon_i Delta_i``; ``upsilon`` (3,) the adaptation gain.

    Parameters
    ----------
    inertia : (3, 3) or (3,) array
        Inertia (kg m^2).
    thrust_lag : float
        The controller's model of ``gamma`` (1/s).
    position_bandwidth, altitude_bandwidth : float
        ``w_lat`` and ``w_alt`` (rad/s) of the LQR designs.
    attitude_bandwidth : float
        ``w_att = K_tau / J`` of roll and pitch (rad/s).
    yaw_bandwidth : float
        Same for yaw (rad/s).
    estimation_rate : float
        Convergence rate ``U_i Delta_i`` of the estimates (1/s).
    upsilon : (3,) array
        Adaptation gains ``U`` for ``[T_o, eps_x, eps_y]``.
    offset_damping : float
        Damping of the torque-offset integrator pair.
    min_thrust : float
        Floor of the commanded normalized thrust (m/s^2).
    label : str
        Name stored in the gains (for reports).
    """
    J = np.asarray(inertia, dtype=float)
    if J.shape != (3, 3) or not np.all(np.isfinite(J)):
        raise InvalidInput(f"inertia must be a finite (3, 3) array, got shape {J.shape}")
    jd = np.diag(J)
    k_lat = jerk_feedback_lqr(position_bandwidth)
    k_alt = jerk_feedback_lqr(altitude_bandwidth)
    # (s + w)(s^2 + w s + w^2): K_G is the real root, (L1, L2) the quadratic factor.
    roots = np.roots([1.0, k_alt[2], k_alt[1], k_alt[0]])
    real = roots[np.argmin(np.abs(roots.imag))].real
    k_gamma = -real
    quad = np.polydiv([1.0, k_alt[2], k_alt[1], k_alt[0]], [1.0, k_gamma])[0]
    att = np.array([attitude_bandwidth, attitude_bandwidth, yaw_bandwidth], dtype=float)
    ups = _vec("upsilon", upsilon, 3)
    rate = float(_vec("estimation_rate", estimation_rate, 1)[0])
    zeta = float(_vec("offset_damping", offset_damping, 1)[0])
    method = (
        f"{label}: lateral and altitude LQR on the jerk-input triple integrator (Butterworth, "
        f"w_lat = {position_bandwidth:g}, w_alt = {altitude_bandwidth:g} rad/s); K_tau = J "
        f"[{attitude_bandwidth:g}, {attitude_bandwidth:g}, {yaw_bandwidth:g}] rad/s; "
        f"Psi = K^2 / (4 zeta^2 J), zeta = {zeta:g}; "
        f"Upsilon Delta = {rate:g} 1/s"
    )
    return SingleLoopGains(
        lam=k_lat[::-1].copy(), Lam=quad[1:].real.copy(), k_gamma=float(k_gamma),
        k_tau=jd * att, thrust_lag=thrust_lag, upsilon=ups, delta=rate / ups,
        psi=jd * (att / (2 * zeta)) ** 2,
        min_thrust=min_thrust, method=method,
    )


def robobee_gains(robot=None) -> SingleLoopGains:
    """Default gains for ``plant.robobee()`` (Chirarattananon et al. 2014 set-up).

    ``w_lat = w_alt = 8`` rad/s, attitude 35 rad/s, yaw rate 20 rad/s (module docstring: stable
    with the 12-ms latency raised to 18 ms); torque-offset pair damping 0.7; predictor convergence
    rate 3 1/s (estimates settle within ~2 s of hover).

    Parameters
    ----------
    robot : plant.RoboBee, optional
        The robot (inertia, thrust lag); default ``plant.robobee()``.
    """
    from plant import robobee

    robot = robot if robot is not None else robobee()
    return design_single_loop_gains(
        robot.inertia, thrust_lag=float(getattr(robot, "thrust_lag", 100.0)),
        position_bandwidth=8.0, altitude_bandwidth=8.0, attitude_bandwidth=35.0,
        yaw_bandwidth=20.0, estimation_rate=3.0,
        upsilon=np.array([1e-2, 1e-5, 1e-5]), label="RoboBee",
    )


def bee_plus_plus_gains(robot=None) -> SingleLoopGains:
    """Default gains for ``plant.bee_plus_plus()`` (the Bee++ flown by the single-loop law).

    Same method; the Bee++ set-up has half the latency (6 ms): the RoboBee bandwidths scaled by the
    effective-latency ratio (~1.5), ``w_lat = w_alt = 12``, attitude 52 rad/s (stable with the
    latency doubled to 12 ms).  No thrust lag in that plant: the controller models a 200-1/s lag.

    Parameters
    ----------
    robot : plant.BeePlusPlus, optional
        The robot (its inertia); default ``plant.bee_plus_plus()``.
    """
    from plant import bee_plus_plus

    robot = robot if robot is not None else bee_plus_plus()
    return design_single_loop_gains(
        robot.inertia, thrust_lag=200.0,
        position_bandwidth=12.0, altitude_bandwidth=12.0, attitude_bandwidth=52.0,
        yaw_bandwidth=20.0, estimation_rate=3.0,
        upsilon=np.array([1e-2, 1e-5, 1e-5]), label="Bee++",
    )


@functools.singledispatch
def default_gains(robot) -> SingleLoopGains:
    """The default gain set for ``robot``, looked up by its class.

    Registered: :class:`plant.RoboBee` (:func:`robobee_gains`) and :class:`plant.BeePlusPlus`
    (:func:`bee_plus_plus_gains`), each designed for the robot passed; a subclass gets its
    base's.  Any other robot raises :class:`microflight.MicroflightError` (never another
    robot's numbers); add one with :func:`controllers.register_default_gains`.

    Parameters
    ----------
    robot : plant.Robot
        The robot (its class picks the gain design).

    Returns
    -------
    SingleLoopGains
        Its default gains.
    """
    raise InvalidInput(
        f"robot: no default single-loop gains for a {type(robot).__name__} "
        f"({getattr(robot, 'name', robot)!r}); pass gains=SingleLoopGains(...) or register them: "
        f"controllers.register_default_gains(SingleLoopAdaptive, {type(robot).__name__}, ...)")


def register_default_gains(robot_class: type, gains) -> None:
    """Make ``gains`` the single-loop controller's default for robots of ``robot_class``.

    Parameters
    ----------
    robot_class : type
        The robot class (subclasses inherit it unless they register their own).
    gains : SingleLoopGains or callable
        Fixed gains, or ``gains(robot) -> SingleLoopGains`` (e.g. a call of
        :func:`design_single_loop_gains` with the robot's inertia).
    """
    if not isinstance(robot_class, type):
        raise InvalidInput(f"robot_class: must be a class, got {robot_class!r}")
    if isinstance(gains, SingleLoopGains):
        default_gains.register(robot_class, lambda robot, _g=gains: _g)
    elif callable(gains):
        default_gains.register(robot_class, gains)
    else:
        raise InvalidInput(f"gains: must be a SingleLoopGains or a callable robot -> gains, "
                               f"got {type(gains).__name__}")


register_default_gains(RoboBee, robobee_gains)
register_default_gains(BeePlusPlus, bee_plus_plus_gains)
