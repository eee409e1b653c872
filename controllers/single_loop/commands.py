"""The thrust and torque commands of the single-loop adaptive controller.

Chirarattananon, Ma, Wood, ICRA 2014, Sec. III: the altitude law of eqs. (13)-(14)
(vertical component ``c^`` of the estimated thrust direction, feedforward ``mu``, commanded
thrust ``T_c``) and the torque law after eq. (19), which drives the lateral sliding variable of
:mod:`controllers.single_loop.surfaces` to zero.  With the estimates at zero they are the
non-adaptive laws of Sec. III-A/B.  :mod:`controllers.single_loop.laws` re-exports every function
and lists where the printed equations are wrong (the "module docstring" of the notes below).
"""

from __future__ import annotations

import casadi as ca

from controllers.single_loop.surfaces import Sym, body_axis_rates, lateral_sliding_offset


def thrust_axis_gain(R: Sym, eps: Sym) -> Sym:
    """``c = R33 + eps_x R31 - eps_y R32``: vertical component of the thrust direction, eq. (13).

    Parameters
    ----------
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    eps : (2,) casadi vector
        Misalignment ``[eps_x, eps_y]`` (rad).
    """
    return R[2, 2] + eps[0] * R[2, 0] - eps[1] * R[2, 1]


def altitude_feedforward(gamma_thrust: Sym, R: Sym, omega: Sym, eps: Sym, dzdd_r: Sym) -> Sym:
    """``mu`` defined before eq. (14).

    ``mu = Gamma eps^_x (-R33 w_y + R32 w_z) + Gamma eps^_y (-R33 w_x + R31 w_z)
    + Gamma (R31 w_y - R32 w_x) - d/dt Z''_r`` (the vertical rate of the estimated thrust
    direction times ``Gamma``, minus the reference).

    Parameters
    ----------
    gamma_thrust : casadi.SX
        Normalized thrust ``Gamma`` (m/s^2).
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    eps : (2,) casadi vector
        Estimated misalignment ``[eps^_x, eps^_y]`` (rad).
    dzdd_r : casadi.SX
        ``d/dt Z''_r`` of :func:`altitude_reference`.
    """
    wx, wy, wz = omega[0], omega[1], omega[2]
    return (
        gamma_thrust * eps[0] * (-R[2, 2] * wy + R[2, 1] * wz)
        + gamma_thrust * eps[1] * (-R[2, 2] * wx + R[2, 0] * wz)
        + gamma_thrust * (R[2, 0] * wy - R[2, 1] * wx)
        - dzdd_r
    )


def thrust_command(
    gamma_thrust: Sym, t_o: Sym, lag: Sym, c_hat: Sym, mu: Sym, k_gamma: Sym, s_gamma: Sym
) -> Sym:
    """Commanded normalized thrust ``T_c = T^_o + Gamma - (mu + K_G S_G) / (gamma c^)``, eq. (14).

    ``lag`` is the thrust-lag rate ``gamma`` (1/s).  Exact inverse ``1/c^`` instead of the printed
    first-order expansion, and ``gamma^-1`` for the printed ``Gamma^-1`` (module docstring).  With
    ``T^_o = eps^ = 0`` this is the non-adaptive law of Sec. III-A.

    Parameters
    ----------
    gamma_thrust : casadi.SX
        Normalized thrust ``Gamma`` (m/s^2).
    t_o : casadi.SX
        Estimated thrust offset ``T^_o``.
    lag : casadi.SX
        Thrust-lag rate ``gamma`` (1/s).
    c_hat : casadi.SX
        :func:`thrust_axis_gain` with the estimates.
    mu : casadi.SX
        :func:`altitude_feedforward`.
    k_gamma : casadi.SX
        ``K_Gamma`` (1/s).
    s_gamma : casadi.SX
        Altitude sliding variable.
    """
    return t_o + gamma_thrust - (mu + k_gamma * s_gamma) / (lag * c_hat)


def torque_command(
    R: Sym, omega: Sym, gamma_thrust: Sym, rho: Sym, rho_dot: Sym, eps: Sym, eps_dot: Sym,
    tau_o: Sym, J: Sym, k_tau: Sym,
) -> Sym:
    """Commanded body torque ``tau_c``, the law after eq. (19) (eq. 12 when ``eps^ = tau^_o = 0``).

    ``tau_c = -tau^_o - v x J w - J v'^ - K_tau S^_tau`` (sign of ``tau^_o``: module docstring)
    with ``v = S^_tau - w``
    (:func:`lateral_sliding_offset`) and ``v'^`` its time derivative evaluated with the estimated
    ``rho' `` (eq. 18), the measured ``w`` (body axis rates), ``eps^'`` from the adaptive law and
    the
    predicted yaw acceleration ``w_z'^ = (-(S^ x J w)_z - K_z w_z) / J_z``.  This is the printed law
    with the two ``eps^`` terms multiplied by ``J`` (module docstring).  ``k_tau`` is (3,) diagonal.

    Parameters
    ----------
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    gamma_thrust : casadi.SX
        Normalized thrust ``Gamma`` (m/s^2).
    rho : (3,) casadi vector
        Reference jerk ``r_r^(3)``.
    rho_dot : (3,) casadi vector
        Its estimated rate (:func:`lateral_reference_jerk_rate`).
    eps : (2,) casadi vector
        Estimated misalignment ``[eps^_x, eps^_y]`` (rad).
    eps_dot : (2,) casadi vector
        Rate of the misalignment estimates.
    tau_o : (3,) casadi vector
        Estimated torque offset (N m).
    J : (3, 3) casadi matrix
        Inertia (kg m^2).
    k_tau : (3,) casadi vector
        Diagonal torque gain ``K_tau``.
    """
    dx, dy, _ = body_axis_rates(R, omega)
    x, y = R[:, 0], R[:, 1]
    v = lateral_sliding_offset(R, omega, gamma_thrust, rho, eps)
    s_tau = omega + v
    jw = J @ omega
    gyro = ca.cross(s_tau, jw)
    wz_dot = (-gyro[2] - k_tau[2] * omega[2]) / J[2, 2]
    v_dot = ca.vertcat(
        -eps_dot[0] * omega[2] - eps[0] * wz_dot
        + (ca.dot(rho_dot, y) + ca.dot(rho, dy)) / gamma_thrust,
        eps_dot[1] * omega[2] + eps[1] * wz_dot
        - (ca.dot(rho_dot, x) + ca.dot(rho, dx)) / gamma_thrust,
        0,
    )
    return -tau_o - ca.cross(v, jw) - J @ v_dot - k_tau * s_tau
