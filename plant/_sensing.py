"""Motion-capture sensing: sample-and-hold, latency as a delay line, noise, filtered derivatives.

Realistic sensing (the default of both robots) models the Vicon set-ups of both papers
(Bena et al. 2022, Sec. IV-A; Chirarattananon et al. 2014, Sec. V-A): on each capture tick (500 Hz)
the true pose is sampled with noise and pushed into a delay line of ``n_d = round(latency * rate)``
samples; the sample leaving the line updates the estimates, which are held until the next tick.

Sensor state ``s`` (``7 n_d + 16``): ``[buffer (n_d x [p (3), q (4)], oldest first), y (16)]``
with ``y = [p, v, a, q, omega]`` the held measurement (``plant.signals`` layout).  Velocity,
acceleration and angular velocity are the filtered finite differences the papers use
("filtered derivatives", Chirarattananon et al. 2014, Sec. V-A), each a first-order low-pass
``e+ = alpha e + (1 - alpha) d`` with ``alpha = exp(-2 pi f_c T)`` at the capture period ``T``:

- ``v+ = LP_v[(p+ - p) / T]``,
- ``a+ = LP_a[(v+ - v) / T]`` (a second difference, so a lower cut-off),
- ``omega+ = LP_w[2 vec(q* (x) q+) / T]`` (the body-frame rotation increment).

The noise enters as inputs (standard normal, six per step: position, then a small body rotation)
drawn by the simulator from the caller's seeded ``numpy.random.Generator``.  ``Sensing(ideal=True)``
(``sensing="ideal"``) hands the controller the true state instead, with the acceleration computed
from the dynamics under the currently applied wrench.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from microflight import InvalidInput
from plant import parameters as P
from plant.quaternion import quat_conjugate, quat_multiply
from plant.signals import MEAS_DIM

POSE_DIM = 7
NOISE_DIM = 6
#: Largest sensing latency (s): a larger value is almost surely milliseconds typed as seconds.
MAX_LATENCY = 1.0
#: Longest delay line (capture samples): each adds 7 states to every closed-loop step.
MAX_DELAY_SAMPLES = 2000


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sensing:
    """Motion-capture model (frozen; hashable so built simulations can be cached).

    Attributes
    ----------
    ideal : bool
        True: the controller sees the true state (no sampling, latency or noise).
    rate : float
        Capture rate (Hz); the controller rate must be a whole multiple of it.
    latency : float
        Age of a sample when it reaches the controller (s), rounded to whole capture periods;
        sample-and-hold adds up to one period on top.  At most ``MAX_LATENCY`` (1 s: a larger
        value is milliseconds typed as seconds) and ``MAX_DELAY_SAMPLES`` capture periods.
    position_noise, attitude_noise : float
        Standard deviations of the position (m) and attitude (rad, per body axis) noise.
    velocity_cutoff, acceleration_cutoff, angular_velocity_cutoff : float
        Cut-off frequencies (Hz) of the low-pass filters on the finite differences.
    """

    ideal: bool = False
    rate: float = P.MOCAP_RATE
    latency: float = P.ROBOBEE_LATENCY
    position_noise: float = P.MOCAP_POSITION_NOISE
    attitude_noise: float = P.MOCAP_ATTITUDE_NOISE
    velocity_cutoff: float = P.VELOCITY_CUTOFF
    acceleration_cutoff: float = P.ACCELERATION_CUTOFF
    angular_velocity_cutoff: float = P.ANGULAR_VELOCITY_CUTOFF

    def __post_init__(self) -> None:
        for name in ("rate", "velocity_cutoff", "acceleration_cutoff", "angular_velocity_cutoff"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise InvalidInput(f"Sensing.{name} must be positive and finite, got {v}")
        for name in ("latency", "position_noise", "attitude_noise"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise InvalidInput(f"Sensing.{name} must be finite and >= 0, got {v}")
        if self.ideal:
            return
        if self.latency > MAX_LATENCY:
            raise InvalidInput(
                f"Sensing.latency is in seconds: {self.latency:g} s is above the "
                f"{MAX_LATENCY:g}-s limit (did you mean {self.latency:g} ms = "
                f"{self.latency / 1000:g} s?)")
        n_d = round(self.latency * self.rate)
        if n_d > MAX_DELAY_SAMPLES:
            raise InvalidInput(
                f"Sensing: latency {self.latency:g} s at rate {self.rate:g} Hz is a delay line of "
                f"{n_d} samples, above {MAX_DELAY_SAMPLES} (latency is in s, rate in Hz; "
                f"each sample is 7 states of the closed loop)")

    @classmethod
    def perfect(cls) -> Sensing:
        """The ideal sensing: the true state, no delay, no noise."""
        return cls(ideal=True, latency=0.0, position_noise=0.0, attitude_noise=0.0)

    @property
    def delay_samples(self) -> int:
        """Depth ``n_d`` of the delay line (capture samples)."""
        return 0 if self.ideal else int(round(self.latency * self.rate))

    @property
    def state_dim(self) -> int:
        """Size of the sensor state."""
        return 0 if self.ideal else POSE_DIM * self.delay_samples + MEAS_DIM

    def alphas(self) -> tuple[float, float, float]:
        """Filter coefficients ``(alpha_v, alpha_a, alpha_omega)`` at the capture period."""
        T = 1.0 / self.rate
        return tuple(math.exp(-2 * math.pi * fc * T) for fc in
                     (self.velocity_cutoff, self.acceleration_cutoff,
                      self.angular_velocity_cutoff))


def resolve_sensing(sensing, default: Sensing) -> Sensing:
    """``"realistic"`` -> the robot's default, ``"ideal"`` -> :meth:`Sensing.perfect`, or as is."""
    if isinstance(sensing, Sensing):
        return sensing
    if sensing == "realistic":
        return default
    if sensing == "ideal":
        return Sensing.perfect()
    raise InvalidInput(f"sensing must be 'realistic', 'ideal' or a Sensing, got {sensing!r}")


def small_rotation(rotvec):
    """Unit quaternion ``[1, v/2] / |[1, v/2]|`` of a small rotation vector ``v``.

    Its angle ``2 atan(|v|/2)`` equals ``|v|`` to third order (relative error |v|^2/12, 1e-7 for
    1e-3 rad noise); unlike the exponential map it is smooth at ``v = 0``, so Jacobians of the
    closed loop through the noise input stay finite.
    """
    qv = ca.vertcat(1, rotvec / 2)
    return qv / ca.sqrt(1 + ca.sumsqr(rotvec) / 4)


def noisy_pose(sensing: Sensing, position, quaternion, noise):
    """A motion-capture pose sample ``[p + sigma_p n_p, q (x) exp(sigma_a n_a)]`` (7,)."""
    p = position + sensing.position_noise * noise[0:3]
    q = quat_multiply(quaternion, small_rotation(sensing.attitude_noise * noise[3:6]))
    return ca.vertcat(p, q)


def filtered_derivatives(sensing: Sensing, y, pose):
    """New held measurement from the previous one ``y`` and the pose leaving the delay line.

    Implements the filtered finite differences of the module docstring; the new quaternion is
    put in the hemisphere of the previous one so that its difference is the short rotation.
    """
    T = 1.0 / sensing.rate
    av, aa, aw = sensing.alphas()
    p_old, v_old, a_old, q_old, w_old = y[0:3], y[3:6], y[6:9], y[9:13], y[13:16]
    p_new = pose[0:3]
    q_new = pose[3:7]
    q_new = ca.if_else(ca.dot(q_old, q_new) < 0, -q_new, q_new)
    v_new = av * v_old + (1 - av) * (p_new - p_old) / T
    a_new = aa * a_old + (1 - aa) * (v_new - v_old) / T
    dq = quat_multiply(quat_conjugate(q_old), q_new)
    w_new = aw * w_old + (1 - aw) * 2 * dq[1:4] / T
    return ca.vertcat(p_new, v_new, a_new, q_new, w_new)


def sensor_update(sensing: Sensing, s, position, quaternion, tick, noise):
    """Sensor state after one controller step: unchanged unless ``tick`` (0 or 1) is set.

    On a tick the noisy pose enters the delay line, the oldest sample leaves it and updates the
    held measurement through :func:`filtered_derivatives`.
    """
    n_d = sensing.delay_samples
    pose_in = noisy_pose(sensing, position, quaternion, noise)
    buf = s[0:POSE_DIM * n_d]
    y = s[POSE_DIM * n_d:]
    if n_d > 0:
        pose_out = buf[0:POSE_DIM]
        buf_new = ca.vertcat(buf[POSE_DIM:], pose_in)
    else:
        pose_out = pose_in
        buf_new = buf
    y_new = filtered_derivatives(sensing, y, pose_out)
    return tick * ca.vertcat(buf_new, y_new) + (1 - tick) * s


def sensor_measurement(sensing: Sensing, s):
    """The held measurement ``y`` (16,) in the sensor state."""
    return s[POSE_DIM * sensing.delay_samples:]


def initial_sensor_state(sensing: Sensing, position, quaternion):
    """Delay line filled with the (noise-free) initial pose, estimates at rest."""
    import numpy as np

    pose = np.concatenate([np.asarray(position, float), np.asarray(quaternion, float)])
    y = np.concatenate([position, np.zeros(6), quaternion, np.zeros(3)])
    return np.concatenate([np.tile(pose, sensing.delay_samples), y])
