"""Signal layouts shared by the simulator, the controllers and the references.

Every closed-loop component exchanges flat CasADi/NumPy vectors; this module is the one place that
says what each entry means, so that ``plant``, ``controllers`` and ``trajgen.references`` agree.
All quantities are SI; quaternions are Hamilton, scalar first ``[w, x, y, z]``, body to inertial.

Measurement ``y`` (what a controller sees, ``MEAS_DIM`` = 16)
    ``[p (3), v (3), a (3), q (4), omega (3)]`` -- inertial position, velocity and acceleration,
    attitude quaternion and body-frame angular velocity.  With realistic sensing these are the
    motion-capture estimates (sampled, delayed, noisy, filtered derivatives); with
    ``sensing="ideal"`` they are the true state (acceleration from the dynamics).

Command ``u`` (what a controller outputs, ``CMD_DIM`` = 4)
    ``[f (N) along b3, tau_1, tau_2, tau_3 (N m, body frame)]``.  Both robots take this command;
    each robot's actuator model turns it into the wrench it can really produce.

Reference sample ``r`` (``REF_DIM`` = 22)
    ``[p_d, v_d, a_d, j_d, s_d (5 x 3), psi_d, dpsi_d, ddpsi_d (3), pointing (1), r_p (3)]`` --
    desired position with its derivatives up to snap, desired yaw with two derivatives, a flag
    (0 or 1) that switches on yaw pointing, and the point to look at (Bena et al. 2022, eq. 20).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: Gravitational acceleration (m/s^2); gravity is -GRAVITY n3 (n3 up; Bena et al. 2022, eq. 3).
GRAVITY = 9.81

MEAS_DIM = 16
CMD_DIM = 4
REF_DIM = 22

# Measurement slices.
MEAS_POS = slice(0, 3)
MEAS_VEL = slice(3, 6)
MEAS_ACC = slice(6, 9)
MEAS_QUAT = slice(9, 13)
MEAS_OMEGA = slice(13, 16)

# Command slices.
CMD_THRUST = 0
CMD_TORQUE = slice(1, 4)

# Reference slices.
REF_POS = slice(0, 3)
REF_VEL = slice(3, 6)
REF_ACC = slice(6, 9)
REF_JERK = slice(9, 12)
REF_SNAP = slice(12, 15)
REF_YAW = 15
REF_YAW_RATE = 16
REF_YAW_ACC = 17
REF_POINTING = 18
REF_POINT = slice(19, 22)


def wrap_angle(a):
    """Angles wrapped into (-pi, pi]: the one angle-wrapping convention of the toolkit.

    Computed as ``angle(exp(i a))`` (``atan2(sin a, cos a)``), accurate to an ulp of the wrapped
    angle even for small angles (``(a + pi) % 2 pi - pi`` loses the low bits of a small ``a``).

    Parameters
    ----------
    a : float or array_like
        Angles (rad).

    Returns
    -------
    numpy.ndarray
        The same angles in (-pi, pi], shaped like ``a``.
    """
    w = np.angle(np.exp(1j * np.asarray(a, dtype=float)))
    return np.where(w == -np.pi, np.pi, w)  # atan2(-0.0..., -1) gives -pi: keep (-pi, pi]


def pointing_yaw(position: ca.SX | ca.MX, point: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Yaw that points b1 from ``position`` towards ``point`` (Bena et al. 2022, eq. 20).

    The paper prints ``tan^-1((r2p - r2) / (r1p - r1))``; we use the four-quadrant ``atan2`` so
    that targets behind the robot (r1p < r1) give the right heading instead of one off by pi.

    Parameters
    ----------
    position : (3,) casadi vector
        Robot position (m).
    point : (3,) casadi vector
        Target (m).
    """
    return ca.atan2(point[1] - position[1], point[0] - position[0])


def sine_yaw_derivatives(t, amplitude, omega, count: int = 3):
    """``psi_d = A sin(omega t)`` and its derivatives 0..count-1 (Bena et al. 2022, eq. 19).

    The k-th derivative is ``A omega^k sin(omega t + k pi/2)``, written once and evaluated either
    by CasADi (symbolic ``t``: the stability tools) or by NumPy (sampled ``t``: the yaw-sine
    reference of :mod:`trajgen.references`).

    Parameters
    ----------
    t : casadi.SX, casadi.MX, casadi.DM, float or numpy.ndarray
        Time (symbolic scalar) or sample times (s).
    amplitude : float
        ``A`` (rad); pi/4 in the paper.
    omega : float
        Angular frequency (rad/s); 4 in the paper.
    count : int
        Number of derivatives (0 is the angle itself).

    Returns
    -------
    casadi.SX or casadi.MX or numpy.ndarray
        ``(1, count)`` row for a symbolic ``t``; ``(K, count)`` for K sample times.
    """

    def derivative(sin, time, k):
        return amplitude * omega**k * sin(omega * time + k * np.pi / 2)

    if isinstance(t, ca.SX | ca.MX | ca.DM):
        return ca.horzcat(*[derivative(ca.sin, t, k) for k in range(count)])
    tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    return derivative(np.sin, tt[:, None], np.arange(count))


def resolve_yaw(
    ref: ca.SX | ca.MX, position: ca.SX | ca.MX
) -> tuple[ca.SX | ca.MX, ca.SX | ca.MX, ca.SX | ca.MX]:
    """Desired yaw and its two derivatives for one reference sample.

    When the pointing flag is set, yaw comes from eq. 20 evaluated at the measured ``position``
    and its derivatives are zero: a real-time yaw reference carries no feedforward, as in
    Bena et al. 2022, Sec. IV-A ("the controller term J w_d_hat is turned off").

    Parameters
    ----------
    ref : (22,) casadi vector
        Reference sample.
    position : (3,) casadi vector
        Measured position (m).
    """
    w = ref[REF_POINTING]
    # The pointing yaw is only evaluated where the flag is set: atan2 has a 0/0 derivative when
    # the robot is right above the point, and 0 * NaN would poison Jacobians of a flight that
    # does not point at all (same values as the plain blend everywhere).
    pointing = ca.if_else(w != 0, pointing_yaw(position, ref[REF_POINT]), 0)
    psi = (1 - w) * ref[REF_YAW] + w * pointing
    return psi, (1 - w) * ref[REF_YAW_RATE], (1 - w) * ref[REF_YAW_ACC]
