"""Generic gain-design helpers (python-control), shared by both controllers.

Nothing here knows about a particular robot or controller: the helpers take masses, inertias,
bandwidths and sample times, and return gains or stability figures.  Gains are designed on
linearized models and then *checked* on the discretized loop with the sensing latency, because
the continuous design alone says nothing about the delay margin.

All designs are done on per-axis models in consistent SI units; for the tiny inertias
(~1e-9 kg m^2) the attitude loop is designed on the normalized model ``theta'' = u`` (u in
rad/s^2) and scaled by ``J`` afterwards, so no solver sees a 1e-9 entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from microflight import InvalidInput

#: Integrator-augmented double integrator, states ``[∫e, e, e']``, input acceleration.
_A_PID = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
_B_PID = np.array([[0.0], [0.0], [1.0]])
#: Double integrator, states ``[theta, theta']``, input angular acceleration.
_A_PD = np.array([[0.0, 1.0], [0.0, 0.0]])
_B_PD = np.array([[0.0], [1.0]])


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise InvalidInput(f"{name} must be a finite positive number, got {value!r}")
    return value


def pid_poles(bandwidth: float, damping: float = 0.8, integral_ratio: float = 0.3) -> np.ndarray:
    """Closed-loop poles ``-a*w`` and ``w(-zeta ± j sqrt(1-zeta^2))`` for an integral-PD loop.

    ``bandwidth`` (rad/s) is the natural frequency ``w`` of the dominant pair, ``damping`` its
    damping ratio and ``integral_ratio`` = ``a`` puts the integrator pole at ``-a w``
    (slower than the pair, so the integral only removes steady offsets).

    Parameters
    ----------
    bandwidth : float
        Natural frequency ``w`` of the dominant pair (rad/s).
    damping : float
        Its damping ratio ``zeta``.
    integral_ratio : float
        ``a``: the integrator pole at ``-a w``.
    """
    w = _positive("bandwidth", bandwidth)
    z = _positive("damping", damping)
    a = _positive("integral_ratio", integral_ratio)
    if z >= 1:
        pair = [-w * (z - np.sqrt(z * z - 1)), -w * (z + np.sqrt(z * z - 1))]
    else:
        pair = [complex(-z * w, w * np.sqrt(1 - z * z)), complex(-z * w, -w * np.sqrt(1 - z * z))]
    return np.array([-a * w, *pair])


def integral_pd_gains_place(mass: float, poles: np.ndarray) -> tuple[float, float, float]:
    """``(kp, ki, kd)`` of ``u = kp e + ki ∫e + kd e'`` for ``m e'' = -u``, by pole placement.

    Uses ``control.place`` on the integrator-augmented double integrator (unit mass), then
    scales by ``mass`` so that the closed loop ``m x'' = -(kp x + ki ∫x + kd x')`` has exactly
    ``poles``.

    Parameters
    ----------
    mass : float
        Mass (kg).
    poles : (3,) array
        Closed-loop poles (one real, one complex pair).
    """
    m = _positive("mass", mass)
    poles = np.asarray(poles)
    if poles.shape != (3,) or not np.all(np.isfinite(poles)) or np.any(poles.real >= 0):
        raise InvalidInput(
            f"poles must be 3 finite poles in the open left half plane, got {poles}"
        )
    K = np.asarray(control.place(_A_PID, _B_PID, poles)).ravel()
    ki, kp, kd = (m * K).tolist()
    return kp, ki, kd


def integral_pd_gains_lqr(
    mass: float, q_weights: tuple[float, float, float], r_weight: float
) -> tuple[float, float, float]:
    """``(kp, ki, kd)`` by LQR on the integrator-augmented double integrator (``control.lqr``).

    ``q_weights`` weight ``[∫e, e, e']``, ``r_weight`` the acceleration input (per unit mass).

    Parameters
    ----------
    mass : float
        Mass (kg).
    q_weights : (float, float, float)
        State weights of ``[∫e, e, e']``.
    r_weight : float
        Input weight.
    """
    m = _positive("mass", mass)
    q = np.asarray(q_weights, dtype=float)
    if q.shape != (3,) or np.any(~np.isfinite(q)) or np.any(q < 0):
        raise InvalidInput(f"q_weights must be 3 finite non-negative numbers, got {q_weights}")
    r = _positive("r_weight", r_weight)
    K, _, _ = control.lqr(_A_PID, _B_PID, np.diag(q), np.array([[r]]))
    ki, kp, kd = (m * np.asarray(K).ravel()).tolist()
    return kp, ki, kd


def quaternion_pd_gains(inertia: float, bandwidth: float, damping: float) -> tuple[float, float]:
    """``(kq, kw)`` for ``tau = kq n_e + kw omega_e`` on one axis of inertia ``inertia``.

    For small errors ``n_e ≈ theta_e / 2``, so ``J theta_e'' = -(kq/2) theta_e - kw theta_e'``.
    The normalized PD ``u = -(k0 theta + k1 theta')`` is placed with ``control.place`` at the
    roots of ``s^2 + 2 zeta w s + w^2`` and scaled: ``kq = 2 J k0``, ``kw = J k1``.

    Parameters
    ----------
    inertia : float
        Axis inertia (kg m^2).
    bandwidth : float
        Natural frequency (rad/s).
    damping : float
        Damping ratio.
    """
    J = _positive("inertia", inertia)
    w = _positive("bandwidth", bandwidth)
    z = _positive("damping", damping)
    poles = pid_poles(w, z, 1.0)[1:]
    if z == 1:  # place() cannot assign a repeated pole to a single-input system
        poles = np.array([-w * 0.999, -w * 1.001])
    k0, k1 = np.asarray(control.place(_A_PD, _B_PD, poles)).ravel()
    return 2 * J * k0, J * k1


@dataclass(frozen=True)
class DelayedLoopCheck:
    """Result of :func:`delayed_loop_check`.

    Attributes
    ----------
    spectral_radius : float
        Of the delayed sampled loop.
    spectral_radius_no_delay : float
        Without the delay.
    delay_margin : float
        Extra delay (s) the loop tolerates.
    """

    #: Largest ``|eigenvalue|`` of the sampled, delayed closed loop (< 1 means stable).
    spectral_radius: float
    #: The same loop without delay, for comparison.
    spectral_radius_no_delay: float
    #: Largest extra delay (s, whole samples) keeping the loop stable (bisection, up to max_margin;
    #: assumes stability is lost once and for all as the delay grows).
    delay_margin: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


def _delayed_radius(Ad: np.ndarray, Bd: np.ndarray, K: np.ndarray, n_delay: int) -> float:
    n, m = Bd.shape
    # Augmented state [x_k, x_{k-1}, ..., x_{k-n_delay}], u_k = -K x_{k-n_delay}.
    size = n * (n_delay + 1)
    F = np.zeros((size, size))
    F[:n, :n] = Ad
    F[:n, n_delay * n:] += -Bd @ K
    for i in range(1, n_delay + 1):
        F[i * n:(i + 1) * n, (i - 1) * n:i * n] = np.eye(n)
    return float(np.max(np.abs(np.linalg.eigvals(F))))


def delayed_loop_check(
    A: np.ndarray, B: np.ndarray, K: np.ndarray, dt: float, delay: float, *,
    max_margin: float = 0.05,
) -> DelayedLoopCheck:
    """Stability of ``x' = A x + B u`` under ``u_k = -K x(t_k - delay)``, zero-order hold ``dt``.

    The plant is discretized exactly with ``control.c2d(..., "zoh")``; ``delay`` is rounded up to
    whole samples of ``dt`` (sample-and-hold of a slower sensor is a delay of up to one sensor
    period: pass half of it, the mean, or all of it, the worst case).  The delay margin is
    searched up to ``max_margin`` (s).  The cost grows with ``(delay + max_margin) / dt``
    cubed: ``dt`` need not be the controller period (a 30-rad/s loop is checked well at 1 ms).

    Parameters
    ----------
    A, B : array
        Continuous-time plant ``x' = A x + B u``.
    K : array
        State feedback ``u = -K x``.
    dt : float
        Zero-order-hold period (s).
    delay : float
        Loop delay (s).
    max_margin : float
        Largest extra delay searched for the margin (s).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    K = np.asarray(K, dtype=float).reshape(B.shape[1], A.shape[0])
    dt = _positive("dt", dt)
    if not np.isfinite(delay) or delay < 0:
        raise InvalidInput(f"delay must be finite and >= 0, got {delay!r}")
    sysd = control.c2d(control.ss(A, B, np.eye(A.shape[0]), 0), dt, "zoh")
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)
    n_delay = int(np.ceil(delay / dt - 1e-9))
    rho = _delayed_radius(Ad, Bd, K, n_delay)
    rho0 = _delayed_radius(Ad, Bd, K, 0)
    # Bisection on the number of extra samples (the first unstable one), up to max_margin.
    lo, hi = 0, int(np.ceil(max_margin / dt))
    if rho >= 1.0:
        return DelayedLoopCheck(rho, rho0, 0.0)
    if _delayed_radius(Ad, Bd, K, n_delay + hi) < 1.0:
        return DelayedLoopCheck(rho, rho0, hi * dt)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _delayed_radius(Ad, Bd, K, n_delay + mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return DelayedLoopCheck(rho, rho0, lo * dt)


def attitude_loop_matrices(inertia: float, kq: float, kw: float) -> tuple[np.ndarray, ...]:
    """``(A, B, K)`` of one linearized attitude axis, states ``[theta, theta']``, input accel.

    ``K = [kq / (2 J), kw / J]`` (normalized by J so that the delayed-loop check is well scaled).

    Parameters
    ----------
    inertia : float
        Axis inertia (kg m^2).
    kq, kw : float
        Gains of eq. 8 on that axis.
    """
    J = _positive("inertia", inertia)
    return _A_PD, _B_PD, np.array([[kq / (2 * J), kw / J]])


def position_loop_matrices(mass: float, kp: float, ki: float, kd: float) -> tuple[np.ndarray, ...]:
    """``(A, B, K)`` of one linearized position axis, states ``[∫e, e, e']``, input accel.

    Parameters
    ----------
    mass : float
        Mass (kg).
    kp, ki, kd : float
        PID gains of eq. 4 on that axis.
    """
    m = _positive("mass", mass)
    return _A_PID, _B_PID, np.array([[ki / m, kp / m, kd / m]])
