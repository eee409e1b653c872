"""Quaternion and rotation helpers, written once in CasADi (they accept SX, MX or DM).

Hamilton convention, scalar first ``q = [w, x, y, z]``; ``rotation_matrix(q)`` maps body vectors
into the inertial frame N.  Numeric callers wrap these in ``casadi.Function`` or call them on
``casadi.DM``; there is no NumPy copy of this maths.
"""

from __future__ import annotations

import casadi as ca

Sym = ca.SX | ca.MX | ca.DM


def quat_multiply(p: Sym, q: Sym) -> Sym:
    """Hamilton product ``p ⊗ q``.

    Parameters
    ----------
    p, q : (4,) casadi vector
        Quaternions ``[w, x, y, z]``.
    """
    pw, pv = p[0], p[1:4]
    qw, qv = q[0], q[1:4]
    w = pw * qw - ca.dot(pv, qv)
    v = pw * qv + qw * pv + ca.cross(pv, qv)
    return ca.vertcat(w, v)


def quat_conjugate(q: Sym) -> Sym:
    """Conjugate ``q*`` (the inverse of a unit quaternion).

    Parameters
    ----------
    q : (4,) casadi vector
        Quaternion ``[w, x, y, z]``.
    """
    return ca.vertcat(q[0], -q[1], -q[2], -q[3])


def rotation_matrix(q: Sym) -> Sym:
    """Rotation matrix of a unit quaternion (body -> inertial), columns ``[b1 b2 b3]``.

    Parameters
    ----------
    q : (4,) casadi vector
        Unit quaternion ``[w, x, y, z]``.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def quat_from_rotation_matrix(R: Sym) -> Sym:
    """Unit quaternion (w >= 0) of a rotation matrix, robust everywhere on SO(3).

    Shepperd's method: the largest of the four candidates ``4w², 4x², 4y², 4z²`` is used as the
    pivot, so no division by a small number happens anywhere on SO(3).  The branch is chosen with
    ``if_else`` so the expression stays a single symbolic graph.  The sign is fixed to ``w >= 0``.

    Parameters
    ----------
    R : (3, 3) casadi matrix
        Rotation matrix (body -> inertial).
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cands = [1 + tr, 1 + R[0, 0] - R[1, 1] - R[2, 2], 1 - R[0, 0] + R[1, 1] - R[2, 2],
             1 - R[0, 0] - R[1, 1] + R[2, 2]]

    def from_w():
        s = 2 * ca.sqrt(ca.fmax(cands[0], 1e-300))
        return ca.vertcat(s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s,
                          (R[1, 0] - R[0, 1]) / s)

    def from_x():
        s = 2 * ca.sqrt(ca.fmax(cands[1], 1e-300))
        return ca.vertcat((R[2, 1] - R[1, 2]) / s, s / 4, (R[0, 1] + R[1, 0]) / s,
                          (R[0, 2] + R[2, 0]) / s)

    def from_y():
        s = 2 * ca.sqrt(ca.fmax(cands[2], 1e-300))
        return ca.vertcat((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, s / 4,
                          (R[1, 2] + R[2, 1]) / s)

    def from_z():
        s = 2 * ca.sqrt(ca.fmax(cands[3], 1e-300))
        return ca.vertcat((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s,
                          (R[1, 2] + R[2, 1]) / s, s / 4)

    best_w = ca.logic_and(cands[0] >= cands[1], ca.logic_and(cands[0] >= cands[2],
                                                             cands[0] >= cands[3]))
    best_x = ca.logic_and(cands[1] >= cands[2], cands[1] >= cands[3])
    best_y = cands[2] >= cands[3]
    q = ca.if_else(best_w, from_w(), ca.if_else(best_x, from_x(),
                                                ca.if_else(best_y, from_y(), from_z())))
    return ca.if_else(q[0] < 0, -q, q)


def quat_from_axis_angle(axis: Sym, angle: Sym) -> Sym:
    """Quaternion of a rotation by ``angle`` (rad) about the unit vector ``axis``.

    Parameters
    ----------
    axis : (3,) casadi vector
        Unit rotation axis.
    angle : casadi.SX or float
        Rotation angle (rad).
    """
    return ca.vertcat(ca.cos(angle / 2), ca.sin(angle / 2) * axis)


def quat_kinematics(q: Sym, omega_body: Sym) -> Sym:
    """``q̇ = ½ q ⊗ [0, ω]`` with ``ω`` in the body frame.

    Parameters
    ----------
    q : (4,) casadi vector
        Attitude.
    omega_body : (3,) casadi vector
        Body angular velocity (rad/s).
    """
    return 0.5 * quat_multiply(q, ca.vertcat(0, omega_body))


def quat_from_euler_zyx(roll: Sym, pitch: Sym, yaw: Sym) -> Sym:
    """Quaternion of Z-Y-X (yaw, then pitch, then roll) Euler angles.

    Parameters
    ----------
    roll, pitch, yaw : casadi.SX or float
        Euler angles (rad).
    """
    cr, sr = ca.cos(roll / 2), ca.sin(roll / 2)
    cp, sp = ca.cos(pitch / 2), ca.sin(pitch / 2)
    cy, sy = ca.cos(yaw / 2), ca.sin(yaw / 2)
    return ca.vertcat(
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_zyx(q: Sym) -> Sym:
    """Z-Y-X Euler angles ``[roll, pitch, yaw]`` of a unit quaternion (yaw wrapped to (-pi, pi]).

    Parameters
    ----------
    q : (4,) casadi vector
        Unit quaternion ``[w, x, y, z]``.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = ca.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = ca.asin(ca.fmin(ca.fmax(2 * (w * y - z * x), -1), 1))
    yaw = ca.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return ca.vertcat(roll, pitch, yaw)


def hat(v: Sym) -> Sym:
    """Skew-symmetric matrix with ``hat(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : (3,) casadi vector
        The vector a.
    """
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def vee(M: Sym) -> Sym:
    """Inverse of ``hat`` for a skew-symmetric matrix.

    Parameters
    ----------
    M : (3, 3) casadi matrix
        Skew-symmetric matrix.
    """
    return ca.vertcat(M[2, 1], M[0, 2], M[1, 0])
