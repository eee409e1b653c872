"""The equations of the cascaded adaptive controller that are not the single-loop controller's.

Chirarattananon, Ma, Wood (ICRA 2014), Sec. II-C and Fig. 3, describe the controller of
their ref. [10] (Chirarattananon et al., IROS 2013): "the lateral position of the robot is
regulated by changing the attitude setpoint of the robot, while the altitude is controlled
separately", the lateral controller assumes the closed-loop attitude dynamics are "a first order
lowpass system", and "the attitude controller attempts to realize the attitude setpoint and
minimize the angular velocity" -- it "always tries to minimize the rotational rate".  The same six
unknowns (``eps_x, eps_y, tau_o, T_o``) are estimated.

Only the three cascade-specific steps live here; altitude, sliding variable, torque law and every
adaptive law are the single-loop ones (:mod:`controllers.single_loop.laws`), imported, not copied:

1. lateral controller -> desired acceleration (:func:`lateral_acceleration_command`),
2. desired acceleration -> attitude set-point, the desired thrust direction
   (:func:`attitude_set_point`),
3. attitude error -> the rate the attitude controller asks for (:func:`tilt_rate_demand`) and its
   time derivative *with the set-point held constant* (:func:`tilt_rate_demand_rate`): the inner
   loop knows nothing of how the set-point moves, so its rate set-point is zero plus a correction
   proportional to the attitude error -- no angular-velocity feedforward.

The attitude controller is written in the single-loop form ``S = w + v``
(:func:`controllers.single_loop.laws.lateral_sliding_variable`) with ``rho`` = the tilt-rate
demand instead of the reference jerk ``r_r^(3)``: on ``S = 0`` the estimated thrust direction
``d^`` turns toward the set-point at rate ``Lambda_R`` (the "first order lowpass"), and the
single-loop torque law with ``rho'`` of step 3 gives ``J S' = -K S - S x J w - B tau~_o`` exactly
(``Y_tau = 0``: the attitude error is built on the *estimated* thrust direction, known to the
controller, so ``eps~`` does not enter the inner loop).  To first order in the tilt,
``Gamma (z_d - d^) = a_cmd - r''``, so ``rho = -Lambda_R (r'' - r''_d) - Lambda_R k_d (r' - r'_d)
- Lambda_R k_p (r - r_d)``: the single-loop ``r_r^(3)`` of eq. (8) without ``r_d^(3)``, which is
what the paper says the cascade lacks ("the property lacking in previous work [10]", after
eq. 12).

Choices where the paper is silent (ref. [10] is not in the seeds)
-----------------------------------------------------------------
* The lateral controller feeds the reference acceleration forward (``a_cmd = r''_d - ...``): the
  baseline gets the most a cascade can use without a rate set-point.
* The attitude set-point is the thrust direction only (yaw is not regulated; its rate is driven
  to zero, as in the single-loop controller).
* The attitude error is the tangential part of ``z_d - d^`` (the chord; ``sin`` of the tilt
  error for small errors), with the estimated thrust direction ``d^ = z + eps^_x x - eps^_y y``
  of eq. (13) unnormalized (``|d^| = 1 + O(eps^2)``, a tilt bias of ~1e-5 rad), so that its
  derivative, and with it the inner-loop identity, is exact.
"""

from __future__ import annotations

import casadi as ca

from controllers.single_loop import laws as single_loop_laws
from plant.signals import GRAVITY, REF_ACC, REF_POS, REF_VEL

Sym = ca.SX | ca.MX | ca.DM


def lateral_acceleration_command(p: Sym, v: Sym, r: Sym, k_d: Sym, k_p: Sym) -> Sym:
    """Desired acceleration of the lateral (outer) controller of ref. [10] (Fig. 3).

    ``a_cmd = r''_d - k_d (r' - r'_d) - k_p (r - r_d)``: a PD law with acceleration feedforward
    (our choice, module docstring).

    Parameters
    ----------
    p, v : (3,) Sym
        Measured position (m) and velocity (m/s).
    r : (22,) Sym
        Reference sample (:mod:`plant.signals` layout).
    k_d, k_p : Sym
        Velocity (1/s) and position (1/s^2) gains (:func:`~.gains.cascade_factors`).

    Returns
    -------
    (3,) Sym
        ``a_cmd`` (m/s^2).
    """
    return r[REF_ACC] - k_d * (v - r[REF_VEL]) - k_p * (p - r[REF_POS])


def attitude_set_point(a_cmd: Sym, min_thrust: float) -> Sym:
    """Attitude set-point: the unit thrust direction ``z_d`` that produces ``a_cmd``.

    ``z_d = (a_cmd + g n3) / |a_cmd + g n3|`` (translational dynamics, eq. 4); the norm is bounded
    below by ``min_thrust``, a guard inactive in flight.

    Parameters
    ----------
    a_cmd : (3,) Sym
        Desired acceleration (m/s^2).
    min_thrust : float
        Lower bound of the normalized thrust divided by (m/s^2).

    Returns
    -------
    (3,) Sym
        ``z_d``.
    """
    f = a_cmd + ca.vertcat(0, 0, GRAVITY)
    return f / ca.fmax(ca.norm_2(f), min_thrust)


def estimated_thrust_direction(R: Sym, eps: Sym) -> Sym:
    """Estimated thrust direction ``d^ = z + eps^_x x - eps^_y y`` (eq. 13; not normalized).

    Parameters
    ----------
    R : (3, 3) Sym
        Body-to-inertial rotation ``[x y z]``.
    eps : (2,) Sym
        Misalignment estimates ``[eps^_x, eps^_y]`` (rad).

    Returns
    -------
    (3,) Sym
        ``d^``.
    """
    return R[:, 2] + eps[0] * R[:, 0] - eps[1] * R[:, 1]


def tilt_rate_demand(gamma_thrust: Sym, tilt_rate: Sym, z_d: Sym, R: Sym, eps: Sym) -> Sym:
    """``rho = Gamma Lambda_R (z_d - d^)``: the attitude controller's rate demand.

    Used as ``rho`` in :func:`controllers.single_loop.laws.lateral_sliding_variable`, so that on
    ``S = 0`` the thrust direction turns toward ``z_d`` at ``Lambda_R`` (``tilt_rate``, 1/s):
    the first-order closed-loop attitude of ref. [10] as the RoboBee paper describes it.

    Parameters
    ----------
    gamma_thrust : Sym
        Thrust estimate ``Gamma^`` (m/s^2).
    tilt_rate : Sym
        ``Lambda_R`` (1/s).
    z_d : (3,) Sym
        Attitude set-point (:func:`attitude_set_point`).
    R : (3, 3) Sym
        Body-to-inertial rotation.
    eps : (2,) Sym
        Misalignment estimates (rad).

    Returns
    -------
    (3,) Sym
        ``rho`` (m/s^3).
    """
    return gamma_thrust * tilt_rate * (z_d - estimated_thrust_direction(R, eps))


def tilt_rate_demand_rate(
    gamma_thrust: Sym, tilt_rate: Sym, R: Sym, omega: Sym, eps: Sym, eps_dot: Sym
) -> Sym:
    """``rho'`` with the set-point held constant (the cascade's assumption; ``Gamma'`` neglected).

    ``rho' = -Gamma Lambda_R d/dt(z + eps^_x x - eps^_y y)
    = -Lambda_R (r^(3)^ + Gamma (eps^'_x x - eps^'_y y))`` with the jerk estimate of eqs. (9),
    (16) (:func:`controllers.single_loop.laws.jerk_estimate`).  Only the measured rotation
    enters: the attitude controller regulates the rate toward zero, never toward the
    set-point's own rate.

    Parameters
    ----------
    gamma_thrust : Sym
        Thrust estimate ``Gamma^`` (m/s^2).
    tilt_rate : Sym
        ``Lambda_R`` (1/s).
    R : (3, 3) Sym
        Body-to-inertial rotation.
    omega : (3,) Sym
        Measured body angular velocity (rad/s).
    eps, eps_dot : (2,) Sym
        Misalignment estimates (rad) and their rates (rad/s, from the adaptive law).

    Returns
    -------
    (3,) Sym
        ``rho'`` (m/s^4).
    """
    r3 = single_loop_laws.jerk_estimate(gamma_thrust, R, omega, eps)
    return -tilt_rate * (r3 + gamma_thrust * (eps_dot[0] * R[:, 0] - eps_dot[1] * R[:, 1]))
