"""Attitude stage of the Bee++ cascaded controller (Bena et al. 2022, eqs. 6-8 and 18).

Every function here is CasADi-only (SX, MX or DM in, the same out) and is the one definition of
its equation: the controller step, the stability tools and the tests all call these.

Frames (Bena et al. 2022, Fig. 2(a) and eq. 3): inertial N with n3 up; body B; the desired
frame D = {b1d, b2d, b3d} of eq. 6.  Quaternions are Hamilton ``[w, x, y, z]``, body -> inertial.
"""

from __future__ import annotations

import casadi as ca

from plant.flatness import (  # noqa: F401  (constants re-exported for the controller's users)
    FORCE_DIRECTION_EPS,
    HEADING_CROSS_EPS,
    heading_frame,
    thrust_axis,
)
from plant.quaternion import (
    quat_conjugate,
    quat_from_rotation_matrix,
    quat_multiply,
    rotation_matrix,
)

Sym = ca.SX | ca.MX | ca.DM

def desired_thrust_axis(f_a: Sym) -> Sym:
    """``b3d = f_a / ||f_a||`` (Bena et al. 2022, eq. 6, first line), with a safe fallback.

    The one definition is :func:`plant.flatness.thrust_axis` (shared with the flatness map);
    deviation from the printed equation: below ``FORCE_DIRECTION_EPS`` (a commanded free fall)
    it returns ``n3`` (level attitude) instead of dividing by zero.

    Parameters
    ----------
    f_a : (3,) casadi vector
        Desired force of eq. 4 (N).
    """
    return thrust_axis(f_a)


def desired_rotation(f_a: Sym, psi_d: Sym) -> Sym:
    """Desired attitude ``R_d = [b1d b2d b3d]`` from ``f_a`` and ``psi_d`` (Bena 2022, eq. 6).

    The one definition is :func:`plant.flatness.heading_frame`, which the flatness feedforward
    differentiates, so the controller's ``q_d`` and the feedforward ``omega_d`` come from the
    same frame.  ``b1d = (y_psi x b3d) / ||y_psi x b3d||`` with ``y_psi = [-sin psi_d, cos psi_d,
    0]`` and ``b2d = b3d x b1d``, as printed.  Deviation: eq. 6 divides by zero when ``b3d`` is
    parallel to ``y_psi`` (the robot rolled by 90 deg).  When ``||y_psi x b3d|| <
    HEADING_CROSS_EPS`` the frame is built from ``x_psi = [cos psi_d, sin psi_d, 0]`` instead:
    ``b2d = (b3d x x_psi) / ||b3d x x_psi||``, ``b1d = b2d x b3d`` (see ``heading_frame``).

    Parameters
    ----------
    f_a : (3,) casadi vector
        Desired force of eq. 4 (N).
    psi_d : casadi.SX
        Desired yaw (rad).
    """
    return heading_frame(f_a, psi_d)


def desired_quaternion(f_a: Sym, psi_d: Sym) -> Sym:
    """Unit quaternion (``w >= 0``) of the eq. 6 attitude, via Shepperd's robust conversion.

    Parameters
    ----------
    f_a : (3,) casadi vector
        Desired force of eq. 4 (N).
    psi_d : casadi.SX
        Desired yaw (rad).
    """
    return quat_from_rotation_matrix(desired_rotation(f_a, psi_d))


def attitude_error(q: Sym, q_d: Sym) -> Sym:
    """Attitude error ``q_e = q^-1 ⊗ q_d = [m_e, n_e]`` (Bena et al. 2022, eq. 7).

    ``q_e`` is the attitude of the desired frame D relative to the true body frame B.  Exactly
    the printed equation: no sign change (``q_e`` and ``-q_e`` are the same rotation; see
    :func:`shortest_desired_quaternion` for the hemisphere choice the controller makes).

    Parameters
    ----------
    q : (4,) casadi vector
        Measured attitude.
    q_d : (4,) casadi vector
        Desired attitude.
    """
    return quat_multiply(quat_conjugate(q), q_d)


def shortest_desired_quaternion(q: Sym, q_d: Sym) -> Sym:
    """``q_d`` or ``-q_d``, whichever makes ``m_e = (q^-1 ⊗ q_d)_w >= 0``.

    Both represent the same attitude; with ``m_e >= 0`` the torque of eq. 8 turns the robot the
    short way (angle <= pi) and the unstable equilibrium ``q_e = [-1, 0, 0, 0]`` of eq. 12 /
    eq. 14 is never the target.  The choice switches without hysteresis at ``m_e = 0`` (an
    error of exactly 180 deg), where both directions are equally short.

    Parameters
    ----------
    q : (4,) casadi vector
        Measured attitude.
    q_d : (4,) casadi vector
        Desired attitude.
    """
    m_e = ca.dot(q, q_d)  # = w of q^-1 ⊗ q_d for unit quaternions
    return ca.if_else(m_e < 0, -q_d, q_d)


def attitude_torque(
    q: Sym,
    omega: Sym,
    q_d: Sym,
    omega_d: Sym,
    domega_d: Sym,
    J: Sym,
    Kq: Sym,
    Kw: Sym,
    *,
    gyroscopic: bool = True,
) -> Sym:
    """Attitude feedback law ``tau`` (Bena et al. 2022, eq. 8).

    ``tau = Kq n_e + Kw (omega_d - omega) + J domega_d + omega x J omega``, with ``n_e`` the
    vector part of ``q_e = attitude_error(q, q_d)`` (eq. 7).

    Parameters
    ----------
    q, omega
        Measured attitude (4,) and body-frame angular velocity (3,) of B relative to N.
    q_d
        Desired attitude (4,).  No hemisphere change is made here (pass
        :func:`shortest_desired_quaternion` output for the short-way rotation).
    omega_d
        Angular-velocity reference of D relative to N, **expressed in the current body frame B**:
        ``omega_d = R(q)^T R(q_d) omega_d^D``.  This is the frame for which eq. 12,
        ``q_e' = 1/2 [0, omega_e] ⊗ q_e`` with ``omega_e = omega_d - omega``, holds exactly
        (derivation: ``d/dt(q^-1 ⊗ q_d) = -1/2 [0, omega] ⊗ q_e + 1/2 q^-1 ⊗ q_d ⊗ [0,
        omega_d^D]`` and ``q^-1 ⊗ q_d ⊗ [0, omega_d^D] = [0, R_e omega_d^D] ⊗ q_e`` with
        ``R_e = R(q_e) = R^T R_d``; checked symbolically in
        tests/controllers/test_bee_cascaded_symbolic.py).
    domega_d
        Time derivative of the B-frame components of ``omega_d``:
        ``d/dt (R^T omega_d^N) = R^T domega_d^N - omega x omega_d``.  With this, eq. 8 in eq. 3
        gives exactly ``omega_e' = -J^-1 (Kq n_e + Kw omega_e)`` (eq. 12, second line; checked
        symbolically).  :func:`body_frame_reference` computes both from inertial quantities.
    J, Kq, Kw
        (3, 3) inertia (kg m^2) and gain matrices (N m per unit ``n_e``; N m s/rad).
    gyroscopic
        Include ``omega x J omega`` (default).  ``False`` is the real-time modification of
        Bena et al. 2022, Sec. IV-A ("implemented ... with the nonlinear gyroscopic coupling term
        off"); eq. 12 then holds only up to that term.

    Returns
    -------
    (3,) body torque (N m).
    """
    n_e = attitude_error(q, q_d)[1:4]
    tau = ca.mtimes(Kq, n_e) + ca.mtimes(Kw, omega_d - omega) + ca.mtimes(J, domega_d)
    if gyroscopic:
        tau = tau + ca.cross(omega, ca.mtimes(J, omega))
    return tau


def body_frame_reference(
    q: Sym, omega: Sym, omega_d_inertial: Sym, domega_d_inertial: Sym
) -> tuple[Sym, Sym]:
    """Express an inertial angular-velocity reference in B, as :func:`attitude_torque` needs.

    Returns ``omega_d = R^T w_N`` and ``domega_d = R^T w_N' - omega x omega_d`` (the derivative
    of the B components, since ``d/dt R^T = -hat(omega) R^T``).

    Parameters
    ----------
    q : (4,) casadi vector
        Measured attitude.
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    omega_d_inertial, domega_d_inertial : (3,) casadi vector
        Desired inertial rate (rad/s) and its derivative (rad/s^2).
    """
    Rt = rotation_matrix(q).T
    omega_d = ca.mtimes(Rt, omega_d_inertial)
    domega_d = ca.mtimes(Rt, domega_d_inertial) - ca.cross(omega, omega_d)
    return omega_d, domega_d


def yaw_rate_reference(q: Sym, omega: Sym, dpsi_d: Sym, ddpsi_d: Sym) -> tuple[Sym, Sym]:
    """Yaw-only reference rates for :func:`attitude_torque` (Bena et al. 2022, eq. 18).

    The paper replaces the references by ``S^T [0, 0, dpsi_d]`` with ``S = [b1 b2 b3] = R(q)``,
    i.e. the inertial yaw rate ``dpsi_d n3`` expressed in B.  The printed text calls the left
    side the "angular-acceleration reference" but applies the yaw *rate*; we read eq. 18 as
    ``omega_d^N = dpsi_d n3`` and, for the ``J domega_d`` feedforward, ``domega_d^N = ddpsi_d
    n3`` (both known analytically for an a-priori yaw reference), then map both to B with
    :func:`body_frame_reference`.

    Parameters
    ----------
    q : (4,) casadi vector
        Measured attitude.
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    dpsi_d, ddpsi_d : casadi.SX
        Desired yaw rate (rad/s) and acceleration (rad/s^2).
    """
    n3 = ca.vertcat(0, 0, 1)
    return body_frame_reference(q, omega, dpsi_d * n3, ddpsi_d * n3)
