"""Lyapunov function of eq. 15 along attitude flights with a moving reference.

Eq. 12 is autonomous only when the law cancels ``ω × J ω`` and feeds ``J ω̇_d`` forward; the
proof of eqs. 15-17 assumes it.  Here the rigid body (``plant.rigid_body.rotational_dynamics``)
flies the attitude law (``controllers.cascaded.controller.attitude_torque``) along a time-varying
attitude reference -- the yaw sine of Bena et al. 2022, eq. 19, ``ψ_d = A sin(Ω t)`` -- from an
initial attitude error, and ``V`` (eq. 15) and its *total* time derivative (CasADi's directional
derivative in ``(q, ω, t)``, reference motion included) are evaluated at every step.  The whole
flight is one ``mapaccum`` call (RK4, the law re-evaluated at each stage: continuous time, the
setting of the proof).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from controllers.stability._inputs import (
    MAX_STEPS,
    as_matrix,
    check_inertia,
    check_steps,
    rate_scale,
)
from controllers.stability.lyapunov import bena_lyapunov_function, bena_lyapunov_rate_claim
from microflight import InvalidInput
from plant.quaternion import quat_from_axis_angle


@dataclass(frozen=True)
class AttitudeFlight:
    """One attitude flight (K samples) with eq. 15 evaluated along it.

    ``holds``: ``V̇ <= 0`` (to rounding) at every sample; ``identity_holds``: ``V̇`` equals eq. 17
    at every sample; ``worst`` the sample index of the largest ``V̇ - eq. 17``.

    Attributes
    ----------
    t : (K,) array
        Times (s).
    q, omega : (K, 4), (K, 3) array
        Attitude and body rate.
    q_e, omega_e : (K, 4), (K, 3) array
        Attitude and rate errors.
    V, Vdot, Vdot_eq17 : (K,) array
        Eq. 15, its derivative along the flight, and eq. 17.
    holds, identity_holds : bool
        See above.
    max_vdot : float
        Largest ``V̇`` (1/s).
    max_identity_error : float
        Largest ``|V̇ - eq. 17|``.
    worst : int
        Sample index of the largest ``V̇ - eq. 17``.
    """

    t: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    q_e: np.ndarray
    omega_e: np.ndarray
    V: np.ndarray
    Vdot: np.ndarray
    Vdot_eq17: np.ndarray
    holds: bool
    identity_holds: bool
    max_vdot: float
    max_identity_error: float
    worst: int


def yaw_sine_reference(t, amplitude: float = np.pi / 4, frequency: float = 4.0):
    """Bena et al. 2022, eq. 19 as an attitude reference: ``ψ_d = A sin(Ω t)`` about n3.

    Returns ``(q_d, ω_d^N, ω̇_d^N)``: the desired quaternion and the inertial desired rate and
    its derivative (pure yaw: ``ψ̇_d n3``, ``ψ̈_d n3``).

    Parameters
    ----------
    t : float or casadi.SX
        Time (s).
    amplitude : float
        A (rad).
    frequency : float
        Ω (rad/s).
    """
    from plant.signals import sine_yaw_derivatives

    d = sine_yaw_derivatives(ca.DM(t) if np.isscalar(t) else t, amplitude, frequency, 3)
    psi, dpsi, ddpsi = d[0], d[1], d[2]
    n3 = ca.DM([0, 0, 1])
    return quat_from_axis_angle(n3, psi), dpsi * n3, ddpsi * n3


def attitude_flight(J, Kq, Kw, *, gyroscopic: bool = True, duration: float = 2.0,
                    dt: float | None = None, initial_error_deg: float = 60.0,
                    initial_axis=(1.0, 1.0, 0.0), amplitude: float = np.pi / 4,
                    frequency: float = 4.0, tol: float = 1e-9) -> AttitudeFlight:
    """Fly the Bee++ attitude law on the rigid body along the yaw sine, evaluate eqs. 15-17.

    Parameters
    ----------
    J, Kq, Kw
        (3, 3) or (3,) inertia and gains.
    gyroscopic
        Law with (True) or without (False, as flown) the ``ω × J ω`` cancellation.
    duration, dt
        Flight time and RK4 step (default 1/20 of the loop's fastest time scale).
    initial_error_deg, initial_axis
        Initial attitude: the reference at t = 0 rotated by this angle about this body axis;
        initial rate equal to the reference rate.
    amplitude, frequency
        Yaw sine of eq. 19 (rad, rad/s).
    tol : float
        Tolerance of the checks of eqs. 15-17.
    """
    from controllers.cascaded.attitude import body_frame_reference
    from controllers.cascaded.controller import attitude_error, attitude_torque
    from plant.rigid_body import rotational_dynamics

    J, Kq, Kw = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    check_inertia(J)
    if not (duration > 0 and np.isfinite(duration)):
        raise InvalidInput(f"duration must be positive, got {duration}")
    s = rate_scale(J, Kq, Kw)
    dt = 1.0 / (20 * max(s, frequency)) if dt is None else float(dt)
    n = max(1, int(np.ceil(duration / dt)))
    check_steps("the yaw-sine attitude flight", n, MAX_STEPS,
                f"{duration:.3g} s at a {dt:.3g}-s step (1/20 of the loop's rate scale)")
    body = rotational_dynamics(J)
    Jd, Kqd, Kwd = ca.DM(J), ca.DM(Kq), ca.DM(Kw)

    x = ca.SX.sym("x", 7)
    t = ca.SX.sym("t")
    q, w = x[:4], x[4:]
    q_d, w_dN, dw_dN = yaw_sine_reference(t, amplitude, frequency)
    w_d, dw_d = body_frame_reference(q, w, w_dN, dw_dN)
    tau = attitude_torque(q, w, q_d, w_d, dw_d, Jd, Kqd, Kwd, gyroscopic=gyroscopic)
    dq, dw = body(q, w, tau)
    f = ca.Function("f", [x, t], [ca.vertcat(dq, dw)])
    q_e = attitude_error(q, q_d)
    w_e = w_d - w
    V = bena_lyapunov_function(q_e, w_e, J, Kq)
    Vdot = ca.jtimes(V, ca.vertcat(x, t), ca.vertcat(dq, dw, 1))
    claim = bena_lyapunov_rate_claim(w_e, Kq, Kw)

    k1 = f(x, t)
    k2 = f(x + dt / 2 * k1, t + dt / 2)
    k3 = f(x + dt / 2 * k2, t + dt / 2)
    k4 = f(x + dt * k3, t + dt)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    xn = ca.vertcat(xn[:4] / ca.norm_2(xn[:4]), xn[4:])
    out = ca.vertcat(q_e, w_e, V, Vdot, claim)
    step = ca.Function("attitude_flight_step", [x, t], [xn, out])
    flight = step.mapaccum("attitude_flight", n)

    q_d0 = np.array(yaw_sine_reference(0.0, amplitude, frequency)[0].full()).ravel()
    ax = np.asarray(initial_axis, float)
    if ax.shape != (3,) or not np.linalg.norm(ax) > 0:
        raise InvalidInput("initial_axis must be a non-zero (3,) vector")
    dq0 = np.array(quat_from_axis_angle(ca.DM(ax / np.linalg.norm(ax)),
                                        np.deg2rad(initial_error_deg)).full()).ravel()
    from plant.quaternion import quat_multiply

    q0 = np.array(quat_multiply(ca.DM(q_d0), ca.DM(dq0)).full()).ravel()
    w0 = np.array([0.0, 0.0, 0.0])  # at rest; the reference starts turning at A Ω
    ts = dt * np.arange(n)
    X, O = flight(np.r_[q0, w0], ts[None, :])
    X = np.hstack([np.r_[q0, w0][:, None], np.array(X.full())[:, :-1]]).T
    O = np.array(O.full()).T
    Vv, Vd, Vc = O[:, 7], O[:, 8], O[:, 9]
    scale = s * (1 + np.abs(Vv))
    viol, ident = Vd / scale, np.abs(Vd - Vc) / scale
    return AttitudeFlight(
        t=ts, q=X[:, :4], omega=X[:, 4:], q_e=O[:, :4], omega_e=O[:, 4:7], V=Vv, Vdot=Vd,
        Vdot_eq17=Vc, holds=bool(viol.max() <= tol), identity_holds=bool(ident.max() <= tol),
        max_vdot=float(Vd.max()), max_identity_error=float(ident.max()),
        worst=int(np.argmax(Vd - Vc)))
