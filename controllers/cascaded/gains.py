"""Default gains of the Bee++ cascaded controller, designed per robot (python-control).

Neither paper prints gains.  The gains are *designed*, not tuned by hand, from a small set of
bandwidths per robot (:class:`BeeCascadedDesign`), with :mod:`controllers.design`:

Position loop (eq. 4)
    With the attitude loop much faster, each inertial axis is ``m e'' = -(kp e + ki ∫e + kd e')``
    (Bena et al. 2022, Sec. III-D, last paragraph).  The gains place the poles of that
    integrator-augmented double integrator (``control.place``) at a dominant pair of natural
    frequency ``position_bandwidth`` / ``altitude_bandwidth`` and damping ``position_damping``,
    and an integrator pole at ``integral_ratio`` times that frequency.
Attitude loop (eq. 8)
    Each body axis is ``J theta'' = -(kq/2) theta - kw theta'`` (``n_e ≈ theta/2``); the pair is
    placed at ``attitude_bandwidth`` (roll, pitch) and ``yaw_bandwidth`` (yaw).  The attitude
    bandwidth is ~5 times the position bandwidth (the time-scale separation eq. 4 relies on) and
    limited from above by the loop latency: the Bee++ set-up has 6 ms latency plus the 500-Hz
    sample-and-hold and a 40-Hz filtered angular velocity (about 11 ms in all, see
    ``plant/parameters.py``), and :func:`controllers.design.delayed_loop_check` must report a
    delay margin of at least 5 ms on top of that.  The yaw bandwidth is chosen so that the
    peak torque of a 90-deg step is not far above the ~7e-7 N m the Bee++ can spend on yaw while
    holding its weight (Bena et al. 2022, Sec. IV-D), so the step is fast but not wound up.
Anti-windup
    The integral state ``∫e`` (m s) is clamped per axis to ``integral_limit = integral_authority
    * m g / ki``: the integral term can never ask for more than ``integral_authority`` times the
    weight (clamping anti-windup).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers import design
from microflight import InvalidInput, MicroflightError
from plant import BeePlusPlus, RoboBee
from plant.signals import GRAVITY

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class BeeCascadedDesign:
    """Bandwidths (rad/s) and damping ratios from which :class:`BeeCascadedGains` are designed.

    Attributes
    ----------
    position_bandwidth, altitude_bandwidth : float
        Dominant-pole frequencies of the lateral and vertical position loops (rad/s).
    attitude_bandwidth, yaw_bandwidth : float
        Frequencies of the roll/pitch and yaw loops (rad/s).
    position_damping, attitude_damping, yaw_damping : float
        Damping ratios.
    integral_ratio : float
        Integrator pole at this times the position bandwidth.
    integral_authority : float
        Largest integral force as a fraction of the weight (anti-windup clamp).
    """

    position_bandwidth: float
    altitude_bandwidth: float
    attitude_bandwidth: float
    yaw_bandwidth: float
    position_damping: float = 0.8
    attitude_damping: float = 0.8
    yaw_damping: float = 0.9
    integral_ratio: float = 0.3
    integral_authority: float = 0.2


#: Bee++ (95 mg, J = diag(2.5, 2.5, 4) e-9 kg m^2, 6 ms latency).  Attitude 30 rad/s keeps a
#: delay margin of 12 ms over the ~11 ms effective sensing delay; position 6 rad/s (1/5 of it),
#: altitude 8 rad/s.  Yaw 24 rad/s, damping 0.9 (delay margin 16 ms): a 90-deg step asks
#: 2 J w^2 sin(45 deg) ≈ 3.3e-6 N m at the start and rides the ~7.6e-7 N m the prioritized
#: allocation leaves for yaw at hover, reaching 90 % in 0.18 s with < 1 % overshoot in simulation.
#: Swept 14-30 rad/s (damping 0.8-1): 90 % in 0.15-0.29 s; the yaw stiffness kq_z sets the
#: static yaw error under a torque disturbance (2 tau / kq_z), so yaw is made as stiff as a
#: delay margin >= 15 ms allows (30 rad/s would leave 11 ms).
BEE_PLUS_PLUS_DESIGN = BeeCascadedDesign(
    position_bandwidth=6.0, altitude_bandwidth=8.0, attitude_bandwidth=30.0, yaw_bandwidth=24.0
)
#: RoboBee (80 mg, J = diag(1.42, 1.34, 0.45) e-9, 12 ms latency, ~17 ms effective).  The
#: simulated RoboBee carries the unknown torque offsets and thrust misalignment of Chirarattananon
#: et al. 2014 (``plant/parameters.py``), which eq. 8 has no integral to cancel: the offset is
#: held by the proportional term, ``n_e = Kq^-1 tau_o``.  So the loops are as stiff as the
#: latency allows: attitude 25 rad/s (delay margin 11 ms), yaw 27 rad/s (J_zz is small; margin
#: 7 ms; the 3e-8 N m yaw offset leaves ≈ 6 deg of yaw error), position 5 rad/s, altitude 6 rad/s,
#: and an integral authority of 0.5 m g so that the position integral can absorb the lateral
#: force of the offset-induced tilt (at 0.2 m g it saturated: 4.8 cm lateral hover error).
ROBOBEE_DESIGN = BeeCascadedDesign(
    position_bandwidth=5.0, altitude_bandwidth=6.0, attitude_bandwidth=25.0, yaw_bandwidth=27.0,
    integral_authority=0.5,
)


def _vec3(name: str, value: Any) -> Vec3:
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInput(
            f"{name} must be a positive finite scalar or (3,) array, got {value!r}"
        )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class BeeCascadedGains:
    """Diagonal gains of Bena et al. 2022, eqs. 4 and 8 (SI units), per axis.

    Attributes
    ----------
    kp, ki, kd
        Position PID of eq. 4 (N/m, N/(m s), N s/m), inertial axes n1, n2, n3.
    kq, kw
        Attitude gains of eq. 8 (N m per unit quaternion vector part, N m s/rad), body axes.
    integral_limit
        Clamp on the eq.-4 integral state, per axis (m s).
    """

    kp: Vec3
    ki: Vec3
    kd: Vec3
    kq: Vec3
    kw: Vec3
    integral_limit: Vec3

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _vec3(f.name, getattr(self, f.name)))

    @classmethod
    def design(cls, mass: float, inertia: np.ndarray, spec: BeeCascadedDesign) -> BeeCascadedGains:
        """Gains for a robot of ``mass`` (kg) and ``inertia`` ((3, 3) or (3,)) from ``spec``.

        Parameters
        ----------
        mass : float
            Mass (kg).
        inertia : (3, 3) or (3,) array
            Inertia (kg m^2).
        spec : BeeCascadedDesign
            Bandwidths and dampings.
        """
        J = np.asarray(inertia, dtype=float)
        Jd = np.diag(J) if J.ndim == 2 else J
        if Jd.shape != (3,) or np.any(~np.isfinite(Jd)) or np.any(Jd <= 0):
            raise InvalidInput(f"inertia must be (3, 3) or (3,) positive, got {inertia!r}")
        pid = []
        for bw in (spec.position_bandwidth, spec.position_bandwidth, spec.altitude_bandwidth):
            poles = design.pid_poles(bw, spec.position_damping, spec.integral_ratio)
            pid.append(design.integral_pd_gains_place(mass, poles))
        kp, ki, kd = (tuple(g[i] for g in pid) for i in range(3))
        att = [
            design.quaternion_pd_gains(Jd[0], spec.attitude_bandwidth, spec.attitude_damping),
            design.quaternion_pd_gains(Jd[1], spec.attitude_bandwidth, spec.attitude_damping),
            design.quaternion_pd_gains(Jd[2], spec.yaw_bandwidth, spec.yaw_damping),
        ]
        kq = tuple(a[0] for a in att)
        kw = tuple(a[1] for a in att)
        limit = tuple(spec.integral_authority * mass * GRAVITY / k for k in ki)
        return cls(kp, ki, kd, kq, kw, limit)

    def replace(self, **changes: Any) -> BeeCascadedGains:
        """A copy with some fields changed (scalars broadcast to all three axes).

        Parameters
        ----------
        **changes
            Fields to change (scalars broadcast to the three axes).
        """
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise InvalidInput(f"gains: unknown field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)


def _no_default(robot: Any, what: str) -> MicroflightError:
    return MicroflightError(
        f"robot: no default {what} of the cascaded controller for a {type(robot).__name__} "
        f"({getattr(robot, 'name', robot)!r}); pass gains=BeeCascadedGains(...) or register "
        f"them: controllers.register_default_gains(BeeCascaded, {type(robot).__name__}, "
        "BeeCascadedDesign(...) or BeeCascadedGains(...))")


@functools.singledispatch
def design_spec(robot: Any) -> BeeCascadedDesign:
    """The design bandwidths of the default gains for ``robot``, looked up by its class.

    Registered: :class:`plant.BeePlusPlus` (:data:`BEE_PLUS_PLUS_DESIGN`) and
    :class:`plant.RoboBee` (:data:`ROBOBEE_DESIGN`); a subclass gets its base's design (then
    designed for its own mass and inertia).  Any other robot raises
    :class:`microflight.MicroflightError`: never another robot's numbers.  Add one with
    :func:`controllers.register_default_gains`.

    Parameters
    ----------
    robot : plant.Robot
        The robot (its class picks the design).

    Returns
    -------
    BeeCascadedDesign
        The bandwidths.
    """
    raise _no_default(robot, "design")


@functools.singledispatch
def default_gains(robot: Any) -> BeeCascadedGains:
    """Default :class:`BeeCascadedGains` for ``robot``, looked up by its class.

    By default designed for the robot's mass and inertia from :func:`design_spec`; a robot class
    registered with fixed gains (:func:`controllers.register_default_gains`) gets those.

    Parameters
    ----------
    robot : plant.Robot
        The robot.

    Returns
    -------
    BeeCascadedGains
        Its default gains.
    """
    return BeeCascadedGains.design(robot.mass, robot.inertia, design_spec(robot))


def register_default_gains(robot_class: type, gains: Any) -> None:
    """Make ``gains`` the cascaded controller's default for robots of ``robot_class``.

    Parameters
    ----------
    robot_class : type
        The robot class (subclasses inherit it unless they register their own).
    gains : BeeCascadedDesign, BeeCascadedGains or callable
        Bandwidths (designed for each robot's own mass and inertia), fixed gains, or
        ``gains(robot) -> BeeCascadedGains``.
    """
    if not isinstance(robot_class, type):
        raise InvalidInput(f"robot_class: must be a class, got {robot_class!r}")
    if isinstance(gains, BeeCascadedDesign):
        design_spec.register(robot_class, lambda robot, _spec=gains: _spec)
        default_gains.register(robot_class, default_gains.dispatch(object))
    elif isinstance(gains, BeeCascadedGains):
        default_gains.register(robot_class, lambda robot, _g=gains: _g)
    elif callable(gains):
        default_gains.register(robot_class, gains)
    else:
        raise InvalidInput(f"gains: must be a BeeCascadedDesign, BeeCascadedGains or a "
                               f"callable robot -> gains, got {type(gains).__name__}")


register_default_gains(BeePlusPlus, BEE_PLUS_PLUS_DESIGN)
register_default_gains(RoboBee, ROBOBEE_DESIGN)
