"""The equations of the single-loop adaptive controller, one function each.

Chirarattananon, Ma, Wood, "Single-Loop Control and Trajectory Following of a Flapping-Wing
Microrobot", IEEE ICRA 2014 (seed 002), Sec. III, eqs. (6)-(27).  Every function takes and returns
CasADi expressions (SX, MX or DM); :mod:`controllers.single_loop` composes them into the discrete
controller step, and ``tests/test_single_loop_symbolic.py`` checks, by differentiating the
sliding variables along the closed-loop vector field, that the laws give exactly the closed-loop
identities the paper claims.

Model the laws are written for (the "nominal model", paper eqs. 1, 13 and the thrust lag)::

    r''   = Gamma (z + eps_x x - eps_y y) - g n3          (x, y, z: body axes in N, R = [x y z])
    Gamma' = gamma (T_c - T_o - Gamma)                    (normalized thrust, m/s^2)
    J w'  = tau_c + tau_o - w x J w                       (body torque, N m; tau = tau_c + tau_o)

with the unknown parameters ``a = [T_o, eps_x, eps_y]`` and ``tau_o``.  Estimation errors are
``a~ = a^ - a`` (paper notation).

Deviations from the printed text (all found by the symbolic checks)
-------------------------------------------------------------------
* Eq. (13) prints ``Gamma(zdot + eps_x x - eps_y y)``; the thrust axis is ``z``, not ``zdot``.
* Torque offset sign: the paper writes ``tau = tau_c + tau_o`` (the plant's convention, kept here)
  but its law ``tau_c = tau^_o + ...`` then gives ``J S'^_tau = ... + tau^_o + tau_o``, not the
  claimed ``+ tau~_o`` of eq. (20) (the printed signs fit ``tau = tau_c - tau_o``).  We keep
  ``tau = tau_c + tau_o`` and flip the two printed signs: ``tau_c = -tau^_o + ...`` and
  ``tau^_o' = +Psi S^_tau``, which gives ``J S'^_tau = ... - tau~_o`` and the same ``V'`` (eq. 28).
* Eq. (14) prints ``Gamma^-1`` where ``gamma^-1`` (the thrust-lag rate) is meant, and a
  first-order expansion ``R33^-1 (1 - eps_x R31/R33 + eps_y R32/R33)`` of ``1/c^`` with
  ``c^ = R33 + eps^_x R31 - eps^_y R32``; we use the exact ``1/c^`` so eq. (15) holds exactly.
* Eq. (15): with the exact law the regressor entries of ``eps~_x, eps~_y`` are
  ``+R31 (mu + K_G S_G)/c^ + Gamma (R33 w_y - R32 w_z)`` and
  ``-R32 (mu + K_G S_G)/c^ + Gamma (R33 w_x - R31 w_z)``; the print has ``-R31 mu / R33`` and
  ``-R32 mu / R33`` (wrong sign on the first, ``K_G S_G`` dropped, ``c^`` linearized).
  Eq. (15) assumes the controller knows ``Gamma``; the symbolic check sets ``Gamma^ = Gamma``.
* Eq. (18) prints ``+ lambda_1 (r^(3) - r(3))`` in its second line (and ``lambda`` for
  ``lambda_1`` in the first); differentiating eq. (8) gives ``- lambda_1``, as eq. (19) has.
* The torque law after eq. (19) prints ``[eps^_x w_z', -eps^_y w_z', 0]`` and the ``eps^'`` term
  without ``J``; both must be multiplied by ``J`` (they come from ``J d/dt S^_tau``).  ``w_z'`` is
  not measured: we use the model prediction ``w_z'^`` (eq. 1 with ``tau~_o = 0``), which leaves
  ``-B tau~_o`` instead of ``-tau~_o`` in eq. (20), ``B = I + [[0, 0, -J_x eps^_x/J_z],
  [0, 0, J_y eps^_y/J_z], [0, 0, 0]]`` (:func:`torque_offset_input_matrix`); the offset law
  becomes ``tau^_o' = +Psi B^T S^_tau`` so that eq. (28) still holds exactly.
* Eq. (20): the paper's law keeps ``-(S^_tau x J w)`` in ``J S'^_tau``; it drops out of ``V'``
  because ``S^T (S x J w) = 0`` (as in the non-adaptive ``V'_tau`` after eq. 12).  The matrix
  printed after eq. (20) as ``Y_Gamma`` is ``Y_tau``.  Like the paper (Sec. III-B) the lateral
  law neglects ``Gamma'``.
* Eq. (22): the columns ``T_f x``, ``T_f y`` of ``W`` neglect ``O(eps T_o)``; we use
  ``Gamma^ = T_f - T^_o`` in their place, which makes the predictor exact (no bias of the
  ``eps`` estimates), see :func:`predictor_signals`.
* Eq. (23) prints ``epsilon = f^2(...) + W a^``; with eq. (22) ``f^2(...) = W a`` the prediction
  error ``W a~`` is ``W a^ - f^2(r'' - T_f z - g)``.  Below eq. (21) ``Gamma_f = f(T_c)`` means
  ``T_f``.
* Eq. (24) prints ``1/2 T a~^T ...`` (a stray transpose ``T``) and ``S^_tau J S^_tau`` without
  the transpose.
* Eq. (25) prints the cross term without ``S_Gamma``: it is
  ``S_Gamma gamma T~_o (-R31 eps~_x + R32 eps~_y)``.  Eq. (27) puts ``R32`` in the
  ``(eps_x, eps_y)`` slots; to cancel that cross term it must sit in the ``(T_o, eps_y)`` slots
  and carry ``S_Gamma``: ``Sigma = gamma S_Gamma / 2 [[0, -R31, R32], [-R31, 0, 0], [R32, 0, 0]]``.
* Eq. (26) prints ``Y_Gamma S_Gamma + Y_tau S_tau``; the transposes ``Y^T`` are meant.
"""

from __future__ import annotations

import casadi as ca

from plant.quaternion import hat
from plant.signals import (
    GRAVITY,
    REF_ACC,
    REF_JERK,
    REF_POS,
    REF_SNAP,
    REF_VEL,
)

Sym = ca.SX | ca.MX | ca.DM


def body_axis_rates(R: Sym, omega: Sym) -> tuple[Sym, Sym, Sym]:
    """Time derivatives of the body axes ``x, y, z`` (columns of ``R``), Sec. II-B (eq. after 1).

    ``R' = R hat(w)``: ``x' = w_z y - w_y z``, ``y' = w_x z - w_z x``, ``z' = w_y x - w_x y``.

    Parameters
    ----------
    R : (3, 3) casadi matrix
        Attitude ``[x y z]`` (body axes in N).
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    """
    Rd = R @ hat(omega)
    return Rd[:, 0], Rd[:, 1], Rd[:, 2]


def altitude_reference(p: Sym, v: Sym, a: Sym, r: Sym, lam1: Sym, lam2: Sym) -> tuple[Sym, Sym]:
    """``Z''_r`` and its time derivative ``d/dt Z''_r`` of the altitude surface, eq. (6).

    ``Z''_r = Z''_d - L1 (Z' - Z'_d) - L2 (Z - Z_d)``, so
    ``d/dt Z''_r = Z'''_d - L1 (Z'' - Z''_d) - L2 (Z' - Z'_d)`` with the measured ``Z''``.

    Parameters
    ----------
    p, v, a : (3,) casadi vector
        Measured position (m), velocity (m/s), acceleration (m/s^2).
    r : (22,) casadi vector
        Reference sample (``plant.signals`` layout).
    lam1, lam2 : casadi.SX
        Altitude gains ``Lambda_1`` (1/s), ``Lambda_2`` (1/s^2).
    """
    pd, vd, ad, jd = r[REF_POS], r[REF_VEL], r[REF_ACC], r[REF_JERK]
    zdd_r = ad[2] - lam1 * (v[2] - vd[2]) - lam2 * (p[2] - pd[2])
    dzdd_r = jd[2] - lam1 * (a[2] - ad[2]) - lam2 * (v[2] - vd[2])
    return zdd_r, dzdd_r


def altitude_sliding_variable(a: Sym, zdd_r: Sym) -> Sym:
    """``S_Gamma = Z'' - Z''_r``, eq. (6).

    Parameters
    ----------
    a : (3,) casadi vector
        Measured acceleration (m/s^2).
    zdd_r : casadi.SX
        ``Z''_r`` of :func:`altitude_reference`.
    """
    return a[2] - zdd_r


def lateral_reference_jerk(p: Sym, v: Sym, a: Sym, r: Sym, lam: Sym) -> Sym:
    """Reference jerk ``r_r^(3)`` of eq. (8).

    ``r_r^(3) = r_d^(3) - l1 (r'' - r''_d) - l2 (r' - r'_d) - l3 (r - r_d)``.

    ``lam = [lambda_1, lambda_2, lambda_3]``; ``e = r^(3) - r_r^(3)``.

    Parameters
    ----------
    p, v, a : (3,) casadi vector
        Measured position (m), velocity (m/s), acceleration (m/s^2).
    r : (22,) casadi vector
        Reference sample (``plant.signals`` layout).
    lam : (3,) casadi vector
        ``[lambda_1, lambda_2, lambda_3]``.
    """
    pd, vd, ad, jd = r[REF_POS], r[REF_VEL], r[REF_ACC], r[REF_JERK]
    return jd - lam[0] * (a - ad) - lam[1] * (v - vd) - lam[2] * (p - pd)


def jerk_estimate(gamma_thrust: Sym, R: Sym, omega: Sym, eps: Sym) -> Sym:
    """``r^(3)^ = Gamma (z' + eps^_x x' - eps^_y y')`` (``Gamma'`` neglected), eqs. (9), (16).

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
    """
    dx, dy, dz = body_axis_rates(R, omega)
    return gamma_thrust * (dz + eps[0] * dx - eps[1] * dy)


def lateral_reference_jerk_rate(r3_hat: Sym, v: Sym, a: Sym, r: Sym, lam: Sym) -> Sym:
    """Estimated ``d/dt r_r^(3)``, eq. (18), with ``-lambda_1`` (the print has ``+``, see module).

    ``r_d^(4) - l1 (r^(3)^ - r_d^(3)) - l2 (r'' - r''_d) - l3 (r' - r'_d)``.

    Parameters
    ----------
    r3_hat : (3,) casadi vector
        Estimated jerk (:func:`jerk_estimate`).
    v, a : (3,) casadi vector
        Measured velocity and acceleration.
    r : (22,) casadi vector
        Reference sample.
    lam : (3,) casadi vector
        ``[lambda_1, lambda_2, lambda_3]``.
    """
    vd, ad, jd, sd = r[REF_VEL], r[REF_ACC], r[REF_JERK], r[REF_SNAP]
    return sd - lam[0] * (r3_hat - jd) - lam[1] * (a - ad) - lam[2] * (v - vd)


def lateral_sliding_offset(R: Sym, omega: Sym, gamma_thrust: Sym, rho: Sym, eps: Sym) -> Sym:
    """``v = S^_tau - w`` of eq. (17).

    ``v = [-eps^_x w_z + (rho.y)/Gamma, eps^_y w_z - (rho.x)/Gamma, 0]``.

    ``rho`` is ``r_r^(3)``.  With ``eps^ = 0`` this is eq. (10).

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
    eps : (2,) casadi vector
        Estimated misalignment ``[eps^_x, eps^_y]`` (rad).
    """
    x, y = R[:, 0], R[:, 1]
    return ca.vertcat(
        -eps[0] * omega[2] + ca.dot(rho, y) / gamma_thrust,
        eps[1] * omega[2] - ca.dot(rho, x) / gamma_thrust,
        0,
    )


def lateral_sliding_variable(R: Sym, omega: Sym, gamma_thrust: Sym, rho: Sym, eps: Sym) -> Sym:
    """Lateral sliding variable ``S^_tau = [-e^.y/Gamma, e^.x/Gamma, w_z]``, eqs. (10), (17).

    The third entry drives the yaw *rate* to zero: the yaw angle itself is not regulated.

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
    eps : (2,) casadi vector
        Estimated misalignment ``[eps^_x, eps^_y]`` (rad).
    """
    return omega + lateral_sliding_offset(R, omega, gamma_thrust, rho, eps)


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
