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

#: Gravitational acceleration (m/s^2); gravity is -GRAVITY n3 (DESIGN.md conventions).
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


def pointing_yaw(position: ca.SX | ca.MX, point: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Yaw that points b1 from ``position`` towards ``point`` (Bena et al. 2022, eq. 20).

    The paper prints ``tan^-1((r2p - r2) / (r1p - r1))``; we use the four-quadrant ``atan2`` so
    that targets behind the robot (r1p < r1) give the right heading instead of one off by pi.
    """
    return ca.atan2(point[1] - position[1], point[0] - position[0])


def resolve_yaw(
    ref: ca.SX | ca.MX, position: ca.SX | ca.MX
) -> tuple[ca.SX | ca.MX, ca.SX | ca.MX, ca.SX | ca.MX]:
    """Desired yaw and its two derivatives for one reference sample.

    When the pointing flag is set, yaw comes from eq. 20 evaluated at the measured ``position``
    and its derivatives are zero: a real-time yaw reference carries no feedforward, as in
    Bena et al. 2022, Sec. IV-A ("the controller term J w_d_hat is turned off").
    """
    w = ref[REF_POINTING]
    # The pointing yaw is only evaluated where the flag is set: atan2 has a 0/0 derivative when
    # the robot is right above the point, and 0 * NaN would poison Jacobians of a flight that
    # does not point at all (same values as the plain blend everywhere).
    pointing = ca.if_else(w != 0, pointing_yaw(position, ref[REF_POINT]), 0)
    psi = (1 - w) * ref[REF_YAW] + w * pointing
    return psi, (1 - w) * ref[REF_YAW_RATE], (1 - w) * ref[REF_YAW_ACC]
