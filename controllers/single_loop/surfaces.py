"""The sliding surfaces of the single-loop adaptive controller and the references they are built on.

Chirarattananon, Ma, Wood, ICRA 2014, Sec. III: the altitude surface ``S_Gamma`` of
eq. (6) and the lateral surface ``S^_tau`` of eqs. (8)-(10), (16)-(17), built on the third
derivative of position, with the jerk estimate (eqs. 9, 16) and the estimated rate of the
reference jerk (eq. 18) that the torque law needs.  The thrust and torque laws are in
:mod:`controllers.single_loop.commands`, the regressors, predictor and adaptive laws in
:mod:`controllers.single_loop.adaptation`; :mod:`controllers.single_loop.laws` re-exports every
function and lists where the printed equations are wrong (the "module docstring" of the notes
below).
"""

from __future__ import annotations

import casadi as ca

from plant.quaternion import hat
from plant.signals import (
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
