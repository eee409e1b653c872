"""Regressors, predictor, adaptive laws and Lyapunov function of the single-loop controller.

Chirarattananon, Ma, Wood, ICRA 2014, Sec. III: the regressors ``Y_Gamma``, ``Y_tau``
through which the estimation errors enter the closed-loop sliding dynamics (eqs. 15, 20), the
predictor of the filtered acceleration (eqs. 21-23), the composite adaptive law (eqs. 26-27), the
torque-offset law (after eq. 25) and the Lyapunov function candidate (eq. 24) whose derivative
they make ``-K_G S_G^2 - S^_tau^T K_tau S^_tau - a~^T Delta a~`` (eq. 28).
:mod:`controllers.single_loop.laws` re-exports every function and lists where the printed
equations are wrong (the "module docstring" of the notes below).
"""

from __future__ import annotations

import casadi as ca

from controllers.single_loop.surfaces import Sym
from plant.signals import GRAVITY


def altitude_regressor(
    gamma_thrust: Sym, R: Sym, omega: Sym, lag: Sym, c_hat: Sym, mu: Sym, k_gamma: Sym,
    s_gamma: Sym,
) -> Sym:
    """Row ``Y_Gamma`` (1 x 3) of eq. (15).

    ``S'_G = -K_G S_G + Y_G a~ + gamma T~_o (-R31 eps~_x + R32 eps~_y)``.

    Derived for the exact law :func:`thrust_command`; the printed entries differ (module docstring).

    Parameters
    ----------
    gamma_thrust : casadi.SX
        Normalized thrust ``Gamma`` (m/s^2).
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    lag : casadi.SX
        Thrust-lag rate ``gamma`` (1/s).
    c_hat : casadi.SX
        :func:`thrust_axis_gain` with the estimates.
    mu : casadi.SX
        :func:`altitude_feedforward`.
    k_gamma : casadi.SX
        Altitude gain ``K_Gamma`` (1/s).
    s_gamma : casadi.SX
        Altitude sliding variable ``S_Gamma``.
    """
    wx, wy, wz = omega[0], omega[1], omega[2]
    m = (mu + k_gamma * s_gamma) / c_hat
    return ca.horzcat(
        lag * c_hat,
        R[2, 0] * m + gamma_thrust * (R[2, 2] * wy - R[2, 1] * wz),
        -R[2, 1] * m + gamma_thrust * (R[2, 2] * wx - R[2, 0] * wz),
    )


def lateral_regressor(lam1: Sym, J: Sym, omega: Sym) -> Sym:
    """``Y_tau`` (3 x 3) of eq. (20) (printed there as ``Y_Gamma``).

    ``[[0, l1 J_x w_z, 0], [0, 0, -l1 J_y w_z], [0, 0, 0]]``.

    Parameters
    ----------
    lam1 : casadi.SX
        ``lambda_1`` (1/s).
    J : (3, 3) casadi matrix
        Inertia (kg m^2).
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    """
    z = 0 * omega[2]
    return ca.vertcat(
        ca.horzcat(z, lam1 * J[0, 0] * omega[2], z),
        ca.horzcat(z, z, -lam1 * J[1, 1] * omega[2]),
        ca.horzcat(z, z, z),
    )


def torque_offset_input_matrix(J: Sym, eps: Sym) -> Sym:
    """``B`` of ``J S'^_tau = -K S^ - S^ x J w - B tau~_o + Y_tau a~`` (our eq. 20, see module).

    ``B = I + [[0, 0, -J_x eps^_x / J_z], [0, 0, J_y eps^_y / J_z], [0, 0, 0]]``: it comes from
    using
    the predicted yaw acceleration ``w_z'^`` in the torque law instead of the unmeasured ``w_z'``.

    Parameters
    ----------
    J : (3, 3) casadi matrix
        Inertia (kg m^2).
    eps : (2,) casadi vector
        Estimated misalignment ``[eps^_x, eps^_y]`` (rad).
    """
    return ca.vertcat(
        ca.horzcat(1, 0, -J[0, 0] * eps[0] / J[2, 2]),
        ca.horzcat(0, 1, J[1, 1] * eps[1] / J[2, 2]),
        ca.horzcat(0, 0, 1),
    )


def predictor_signals(a: Sym, t_f: Sym, R: Sym, gamma_thrust: Sym | None = None) -> tuple[Sym, Sym]:
    """Unfiltered predictor quantities of eqs. (21)-(22).

    Returns ``(q, M)`` with ``q = r'' - T_f z - g = r'' + g n3 - T_f z`` (3,) and
    ``M = [-z, G x, -G y]`` (3 x 3).  Filtering both twice with ``f_gamma`` gives ``f^2(q)`` and
    ``W = f^2(M)`` of eq. (22).  The paper uses ``G = T_f`` and neglects the ``O(eps T_o)`` term, so
    ``q = M a + O(eps T_o)`` and the estimates of ``eps`` converge to ``eps (T_f - T_o) / T_f``
    (about 5 % low for the RoboBee).  Passing ``gamma_thrust = Gamma^ = T_f - T^_o`` (what the
    controller does; a deviation) makes ``q = M a`` exact once ``T^_o = T_o``, since
    ``r'' + g n3 = (T_f - T_o)(z + eps_x x - eps_y y)``.

    Parameters
    ----------
    a : (3,) casadi vector
        Measured acceleration (m/s^2).
    t_f : casadi.SX
        Filtered thrust command ``T_f``.
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    gamma_thrust : casadi.SX, optional
        ``Gamma^`` used in the ``x``, ``y`` columns; default ``T_f`` (as printed).
    """
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    g = t_f if gamma_thrust is None else gamma_thrust
    q = a + ca.vertcat(0, 0, GRAVITY) - t_f * z
    M = ca.horzcat(-z, g * x, -g * y)
    return q, M


def prediction_error(W: Sym, q_f: Sym, a_hat: Sym) -> Sym:
    """Prediction error ``epsilon = W a^ - f^2(r'' - T_f z - g) = W a~``, eq. (23) (sign fixed).

    Parameters
    ----------
    W : (3, 3) casadi matrix
        Filtered predictor matrix.
    q_f : (3,) casadi vector
        Filtered ``f^2(r'' - T_f z - g)``.
    a_hat : (3,) casadi vector
        Estimates ``[T^_o, eps^_x, eps^_y]``.
    """
    return W @ a_hat - q_f


def composite_cross_term_matrix(lag: Sym, s_gamma: Sym, R: Sym) -> Sym:
    """``Sigma`` of eq. (27), corrected (module docstring).

    ``Sigma = gamma S_G / 2 [[0, -R31, R32], [-R31, 0, 0], [R32, 0, 0]]``.

    ``a~^T Sigma a~ = S_G gamma T~_o (-R31 eps~_x + R32 eps~_y)``, the cross term of eq. (25).

    Parameters
    ----------
    lag : casadi.SX
        Thrust-lag rate ``gamma`` (1/s).
    s_gamma : casadi.SX
        Altitude sliding variable.
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    """
    c = lag * s_gamma / 2
    return c * ca.vertcat(
        ca.horzcat(0, -R[2, 0], R[2, 1]),
        ca.horzcat(-R[2, 0], 0, 0),
        ca.horzcat(R[2, 1], 0, 0),
    )


def parameter_rate(
    upsilon: Sym, delta: Sym, y_gamma: Sym, s_gamma: Sym, y_tau: Sym, s_tau: Sym, sigma: Sym,
    W: Sym, epsilon: Sym, reg: float = 0.0,
) -> Sym:
    """Composite adaptive law, eq. (26).

    ``a^' = -U (Y_G^T S_G + Y_tau^T S^_tau) - U (D + Sigma)(W^T W)^-1 W^T epsilon``.

    ``upsilon``, ``delta`` are (3,) diagonals.  ``(W^T W)^-1 W^T eps`` is solved as
    ``(W^T W + reg I) x = W^T eps``; ``reg`` (0 in the symbolic checks) only guards the numeric
    step.

    Parameters
    ----------
    upsilon, delta : (3,) casadi vector
        Diagonals of ``U`` and ``Delta``.
    y_gamma : (1, 3) casadi matrix
        Altitude regressor.
    s_gamma : casadi.SX
        Altitude sliding variable.
    y_tau : (3, 3) casadi matrix
        Lateral regressor.
    s_tau : (3,) casadi vector
        Lateral sliding variable.
    sigma : (3, 3) casadi matrix
        :func:`composite_cross_term_matrix`.
    W : (3, 3) casadi matrix
        Filtered predictor matrix of eq. (22).
    epsilon : (3,) casadi vector
        Prediction error of eq. (23).
    reg : float
        Tikhonov term of the least-squares solve.
    """
    ls = ca.solve(W.T @ W + reg * ca.DM.eye(3), W.T @ epsilon)
    grad = y_gamma.T * s_gamma + y_tau.T @ s_tau
    return -upsilon * grad - upsilon * ((ca.diag(delta) + sigma) @ ls)


def torque_offset_rate(psi: Sym, B: Sym, s_tau: Sym) -> Sym:
    """Torque-offset adaptive law ``tau^_o' = Psi B^T S^_tau`` (after eq. 25).

    Printed ``-Psi S^_tau``: the sign follows ``tau = tau_c + tau_o`` and ``B = I`` in the paper
    (module docstring).

    Parameters
    ----------
    psi : (3,) casadi vector
        Diagonal adaptation gain ``Psi``.
    B : (3, 3) casadi matrix
        :func:`torque_offset_input_matrix`.
    s_tau : (3,) casadi vector
        Lateral sliding variable.
    """
    return psi * (B.T @ s_tau)


def lyapunov_function(
    s_gamma: Sym, s_tau: Sym, a_tilde: Sym, tau_o_tilde: Sym, J: Sym, upsilon: Sym, psi: Sym
) -> Sym:
    """Lyapunov function candidate of eq. (24).

    ``V = S_G^2 / 2 + S^_tau^T J S^_tau / 2 + a~^T U^-1 a~ / 2 + tau~_o^T Psi^-1 tau~_o / 2``
    (``upsilon``, ``psi``: (3,) diagonals of the adaptation gains; ``J``: (3, 3)).  Works on SX, MX
    and DM; along the closed loop of the nominal model its derivative is
    ``-K_G S_G^2 - S^_tau^T K_tau S^_tau - a~^T Delta a~`` (eq. 28; checked in the tests).

    Parameters
    ----------
    s_gamma : casadi.SX
        Altitude sliding variable.
    s_tau : (3,) casadi vector
        Lateral sliding variable ``S^_tau``.
    a_tilde : (3,) casadi vector
        Estimation error of ``[T_o, eps_x, eps_y]``.
    tau_o_tilde : (3,) casadi vector
        Estimation error of ``tau_o``.
    J : (3, 3) casadi matrix
        Inertia (kg m^2).
    upsilon, psi : (3,) casadi vector
        Diagonals of the adaptation gains ``U`` and ``Psi``.
    """
    return (
        0.5 * s_gamma**2
        + 0.5 * ca.dot(s_tau, J @ s_tau)
        + 0.5 * ca.dot(a_tilde, a_tilde / upsilon)
        + 0.5 * ca.dot(tau_o_tilde, tau_o_tilde / psi)
    )
