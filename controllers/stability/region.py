"""Region of attraction of the Bee++ attitude loop by simulation of the derived eq. 12.

Many initial errors are integrated at once: one RK4 step of the derived vector field
(:func:`controllers.stability.attitude_vector_field`) is folded over the time steps with
``Function.fold`` and the fold is mapped over the samples with ``Function.map`` -- one CasADi
call, no Python loop per step.  Alongside the state the fold accumulates the rotation travelled
``∫|ω_e| dt`` (unwinding shows as a path much longer than the initial physical error), the time
spent outside the convergence ball, and, when a Lyapunov function is given, the largest ``V̇``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from controllers.stability._inputs import (
    MAX_STEPS,
    as_matrix,
    axis_angle_quaternions,
    check_inertia,
    check_steps,
    rate_scale,
)
from controllers.stability.attitude import attitude_vector_field
from controllers.stability.equilibria import attitude_equilibria
from microflight import InvalidInput

#: Convergence ball: ``2 (1 - |m_e|) + |ω_e / s|^2`` below this (zero *physical* error: q_e = ±1).
CONVERGED = 1e-6


@dataclass(frozen=True)
class AttitudeSimulation:
    """Final states and accumulated diagnostics of many trajectories of eq. 12 (K samples).

    Attributes
    ----------
    x0, x_final : (K, 7) array
        Initial and final ``[q_e; ω_e]``.
    path_angle : (K,) array
        ``∫|ω_e| dt`` (rad).
    flipped : (K,) bool array
        ``m_e`` changed sign.
    time_outside : (K,) array
        Time spent outside the convergence ball (s).
    max_vdot : (K,) array
        Largest ``V̇`` (1/s; nan without a Lyapunov function).
    v0 : (K,) array
        ``V`` at t = 0.
    dt, duration : float
        RK4 step and integration time (s).
    converged : (K,) bool array
        Ended inside the convergence ball.
    """

    x0: np.ndarray  # (K, 7)
    x_final: np.ndarray  # (K, 7)
    path_angle: np.ndarray  # (K,) rad, ∫|ω_e| dt
    flipped: np.ndarray  # (K,) bool, m_e changed sign (passed the 180°-error attitude)
    time_outside: np.ndarray  # (K,) s spent outside the convergence ball
    max_vdot: np.ndarray  # (K,) 1/s (nan without a Lyapunov function)
    v0: np.ndarray  # (K,) V at t = 0 (nan without a Lyapunov function)
    dt: float
    duration: float
    converged: np.ndarray  # (K,) bool


def _default_horizon(J, Kq, Kw, x0: np.ndarray, **kwargs) -> tuple[float, float]:
    """Step and duration: 1/15 of the fastest time scale, 25 slowest time constants (of the
    stable equilibria; 25 fastest ones when none is stable)."""
    eqs = attitude_equilibria(J, Kq, Kw, n_starts=8, **kwargs)
    rates = [np.abs(e.tangent_eigenvalues).max() for e in eqs]
    slow = [(-e.tangent_eigenvalues.real).min() for e in eqs if e.stable]
    fast = max(rates + [np.abs(x0[:, 4:]).max(initial=0.0)])
    if not slow:  # nothing to settle to: a horizon long enough to watch the divergence
        return 1.0 / (15 * fast), 25.0 / fast
    return 1.0 / (15 * fast), 25.0 / min(slow)


def simulate_attitude_error(J, Kq, Kw, x0, *, dt: float | None = None,
                            duration: float | None = None, lyapunov: ca.Function | None = None,
                            max_steps: int = MAX_STEPS, **kwargs) -> AttitudeSimulation:
    """Integrate eq. 12 (reference at rest) from each row of ``x0`` (K, 7) with RK4.

    ``lyapunov`` is a ``(q_e, ω_e, ω_d, ω̇_d) -> (V, V̇, ...)`` function
    (:func:`controllers.stability.lyapunov_rate_function`); its largest ``V̇`` along each
    trajectory is returned.  ``dt``/``duration`` default to 1/15 of the fastest and 25 times the
    slowest time constant of the linearization.  More than ``max_steps`` steps
    (``MAX_STEPS`` = 20 000 by default) raise :class:`TooSlowToAnalyse`: a loop whose slowest time
    constant is that far from its fastest cannot be simulated in bounded memory and time.  Other
    keywords go to the dynamics.

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    x0 : (K, 7) array
        Initial states ``[q_e; ω_e]``.
    dt, duration : float, optional
        RK4 step and integration time (s).
    lyapunov : casadi.Function, optional
        ``V`` and ``V̇`` tracked along the paths.
    max_steps : int
        Most RK4 steps allowed (default ``MAX_STEPS`` = 20 000).
    **kwargs
        As for :func:`~controllers.stability.attitude_error_dynamics_general`.
    """
    J, Kq, Kw = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    check_inertia(J)
    x0 = np.atleast_2d(np.asarray(x0, float))
    if x0.shape[1] != 7 or not np.all(np.isfinite(x0)):
        raise InvalidInput(f"x0 must be a finite (K, 7) array, got shape {x0.shape}")
    if dt is None or duration is None:
        dt0, dur0 = _default_horizon(J, Kq, Kw, x0, **kwargs)
        dt = dt0 if dt is None else dt
        duration = dur0 if duration is None else duration
    if not (dt > 0 and duration > 0 and np.isfinite(dt) and np.isfinite(duration)):
        raise InvalidInput(f"dt and duration must be positive and finite, got dt={dt}, "
                               f"duration={duration}")
    n_steps = max(1, int(np.ceil(duration / dt)))
    check_steps("simulating eq. 12", n_steps, max_steps,
                f"a {duration:.3g}-s horizon at a {dt:.3g}-s step")
    s = rate_scale(J, Kq, Kw)
    f = attitude_vector_field(J, Kq, Kw, **kwargs)

    z = ca.SX.sym("z", 12)  # [x (7), path angle, time outside, max Vdot, flipped, m_e(0)]
    x = z[:7]
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    dist = 2 * (1 - ca.fabs(x[0])) + ca.sumsqr(x[4:] / s)
    if lyapunov is not None:
        _, vdot, *_ = lyapunov(x[:4], x[4:], ca.DM.zeros(3), ca.DM.zeros(3))
        vmax = ca.fmax(z[9], vdot)
    else:
        vmax = z[9]
    zn = ca.vertcat(xn, z[7] + dt * ca.norm_2(x[4:]), z[8] + dt * (dist > CONVERGED), vmax,
                    ca.fmax(z[10], xn[0] * z[11] < 0), z[11])
    step = ca.Function("rk4_step", [z], [zn])
    K = x0.shape[0]
    z0 = np.hstack([x0, np.zeros((K, 2)), np.full((K, 1), -np.inf), np.zeros((K, 1)),
                    x0[:, :1]])
    zf = np.array(step.fold(n_steps).map(K)(z0.T).full()).T
    xf = zf[:, :7]
    if lyapunov is not None:
        v0 = np.array(lyapunov.map(K)(x0[:, :4].T, x0[:, 4:].T, np.zeros((3, K)),
                                      np.zeros((3, K)))[0].full()).ravel()
        vmax_out = zf[:, 9]
    else:
        v0 = vmax_out = np.full(K, np.nan)
    dist_f = 2 * (1 - np.abs(xf[:, 0])) + np.sum((xf[:, 4:] / s) ** 2, axis=1)
    ok = np.all(np.isfinite(xf), axis=1) & (dist_f < CONVERGED)
    return AttitudeSimulation(x0, xf, zf[:, 7], zf[:, 10] > 0.5, zf[:, 8], vmax_out, v0,
                              float(dt),
                              float(n_steps * dt), ok)


@dataclass(frozen=True)
class RegionOfAttraction:
    """Fraction of initial attitude errors that converge, per initial error angle.

    ``angle_deg[i]`` is the rotation angle θ of the initial ``q_e = [cos θ/2, sin θ/2 a]``
    (random axes a) as the *controller* sees it: θ in (180°, 360°] means ``m_e < 0``, the same
    physical error as 360° - θ.  ``mean_path_ratio`` is the rotation travelled divided by the
    physical error angle: about 1 for a direct return, ≫ 1 when the loop unwinds.
    ``fraction_unwinding`` is the fraction whose ``m_e`` changes sign: the body turns through the
    180°-error attitude on its way back although the initial error is the same rotation as a
    smaller one the short way.

    Attributes
    ----------
    angle_deg : (A,) array
        Initial error angles (deg).
    fraction_converged : (A,) array
        Fraction converged per angle.
    mean_settle_time : (A,) array
        Mean time to converge (s).
    mean_path_ratio, fraction_unwinding : (A,) array
        See above.
    n_per_angle : int
        Initial states per angle.
    duration, dt : float
        Integration time and step (s).
    """

    angle_deg: np.ndarray
    fraction_converged: np.ndarray
    mean_settle_time: np.ndarray
    mean_path_ratio: np.ndarray
    fraction_unwinding: np.ndarray
    n_per_angle: int
    duration: float
    dt: float


DEFAULT_ANGLES_DEG = (10.0, 45.0, 90.0, 135.0, 170.0, 180.0, 190.0, 225.0, 270.0, 315.0, 350.0,
                      359.0, 359.9)


def region_of_attraction(J, Kq, Kw, *, rng: np.random.Generator,
                         angles_deg=DEFAULT_ANGLES_DEG, n_per_angle: int = 48,
                         omega_scale: float = 0.0, duration: float | None = None,
                         dt: float | None = None, **kwargs) -> RegionOfAttraction:
    """Estimate the attitude loop's region of attraction by simulating eq. 12 (reference at rest).

    For each angle θ, ``n_per_angle`` initial errors with random axes and initial rate error
    ``ω_e ~ N(0, (omega_scale s)^2)`` (s the loop's rate scale) are integrated over ``duration``
    (default: 25 slowest time constants).  A sample converges when it ends inside the ball
    ``2 (1 - |m_e|) + |ω_e/s|^2 < 1e-6`` around ``q_e = ±[1, 0, 0, 0]`` (zero physical error; with
    the printed law only +1 attracts, with ``shortest=True`` both do).  A sample *unwinds* when its
    ``m_e`` changes sign (it turns through the 180°-error attitude).

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    rng : numpy.random.Generator
        Draws the initial axes.
    angles_deg : sequence of float
        Initial attitude-error angles (deg).
    n_per_angle : int
        Initial states per angle.
    omega_scale : float
        Scale of random initial rate errors (rad/s).
    duration, dt : float, optional
        Integration time and RK4 step (s); default from the loop's time scale.
    **kwargs
        As for :func:`~controllers.stability.attitude_error_dynamics_general`.
    """
    angles = np.asarray(angles_deg, float).ravel()
    if angles.size == 0 or np.any((angles < 0) | (angles > 360)):
        raise InvalidInput("angles_deg must be angles in [0, 360] degrees")
    if n_per_angle < 1:
        raise InvalidInput(f"n_per_angle must be >= 1, got {n_per_angle}")
    J_, Kq_, Kw_ = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    s = rate_scale(J_, Kq_, Kw_)
    th = np.repeat(np.deg2rad(angles), n_per_angle)
    axis = rng.normal(size=(th.size, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q0 = axis_angle_quaternions(axis, th)
    w0 = rng.normal(scale=omega_scale * s, size=(th.size, 3))
    sim = simulate_attitude_error(J_, Kq_, Kw_, np.hstack([q0, w0]), dt=dt, duration=duration,
                                  **kwargs)
    phys = np.minimum(th, 2 * np.pi - th)
    ratio = sim.path_angle / np.maximum(phys, 1e-3)
    unwind = sim.flipped
    A = angles.size
    shape = (A, n_per_angle)
    conv = sim.converged.reshape(shape)
    settle = np.where(conv, sim.time_outside.reshape(shape), np.nan)
    with np.errstate(invalid="ignore"):
        mean_settle = np.array([np.nanmean(r) if np.any(np.isfinite(r)) else np.nan
                                for r in settle])
    return RegionOfAttraction(
        angle_deg=angles, fraction_converged=conv.mean(axis=1), mean_settle_time=mean_settle,
        mean_path_ratio=ratio.reshape(shape).mean(axis=1),
        fraction_unwinding=unwind.reshape(shape).mean(axis=1), n_per_angle=n_per_angle,
        duration=sim.duration, dt=sim.dt,
    )
