"""Lyapunov function of the Bee++ attitude loop, checked numerically (Bena et al. 2022, eqs. 15-17).

``V`` (eq. 15) is evaluated along the *derived* closed-loop vector field (eq. 12, from
:func:`controllers.stability.attitude_error_dynamics_general`) and ``V̇`` is CasADi's directional
derivative ``∇V · f`` (``casadi.jtimes``), never the printed eq. 17.  The check then compares the
two.  The printed proof of eq. 17 silently needs

* ``K_q^-1 J`` symmetric (positive definite for V > 0): with ``J`` and ``K_q`` not commuting the
  cross terms in eq. 16 do not cancel ``-2 ṁ_e``;
* ``sym(K_q^-1 K_ω) > 0`` for eq. 17 to be non-positive;
* the gyroscopic cancellation ``ω × J ω`` in the law (switched off as flown, Sec. IV-A: then
  ``V̇`` gains ``ω_e^T K_q^-1 (ω × J ω)``, zero only when ``K_q`` is a multiple of the identity or
  ``J ω`` is parallel to ``ω``), and a reference at rest when the loop is not autonomous.

Each failure is reported with the state where it happens.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controllers.stability._inputs import as_matrix, check_inertia, check_invertible, rate_scale
from controllers.stability.attitude import (
    _random_unit_quaternions,
    attitude_error_dynamics_general,
)
from microflight import InvalidInput


def bena_lyapunov_function(q_e, omega_e, J, Kq):
    """Bena et al. 2022, eq. 15: ``V = ½ ω_e^T K_q^-1 J ω_e + 2 (1 - m_e)`` (dimensionless).

    Parameters
    ----------
    q_e : (4,) casadi vector
        Attitude error quaternion.
    omega_e : (3,) casadi vector
        Rate error (rad/s).
    J, Kq : (3, 3) array
        Inertia and attitude gain.
    """
    P = ca.solve(ca.DM(as_matrix("Kq", Kq)), ca.DM(as_matrix("J", J)))
    return 0.5 * ca.dot(omega_e, P @ omega_e) + 2 * (1 - q_e[0])


def bena_lyapunov_rate_claim(omega_e, Kq, Kw):
    """Bena et al. 2022, eq. 17 as printed: ``V̇ = -ω_e^T K_q^-1 K_ω ω_e`` (1/s).

    Parameters
    ----------
    omega_e : (3,) casadi vector
        Rate error (rad/s).
    Kq, Kw : (3, 3) array
        Gains of eq. 8.
    """
    M = ca.solve(ca.DM(as_matrix("Kq", Kq)), ca.DM(as_matrix("Kw", Kw)))
    return -ca.dot(omega_e, M @ omega_e)


def bena_lyapunov_assumptions(J, Kq, Kw, *, gyroscopic: bool = True) -> dict[str, bool]:
    """The hypotheses under which eq. 17 follows from eqs. 12, 15, 16 (named, True = satisfied).

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    gyroscopic : bool
        The law cancels ``ω × J ω``.
    """
    J, Kq, Kw = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    P = np.linalg.solve(Kq, J)
    M = np.linalg.solve(Kq, Kw)
    return {
        "Kq^-1 J symmetric": bool(np.linalg.norm(P - P.T) <= 1e-9 * np.linalg.norm(P)),
        "Kq^-1 J positive definite": bool(np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0),
        "sym(Kq^-1 Kw) positive definite": bool(np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0),
        "omega x J omega cancelled by the law": bool(gyroscopic),
    }


@dataclass(frozen=True)
class LyapunovCheck:
    """Result of :func:`lyapunov_check`.

    Attributes
    ----------
    holds
        ``V̇ <= 0`` (to rounding) on every sampled state and along every trajectory.
    identity_holds
        ``V̇ == -ω_e^T K_q^-1 K_ω ω_e`` (eq. 17) on every sampled state.
    positive_definite
        ``V`` of eq. 15 is positive away from ``q_e = [1, 0, 0, 0], ω_e = 0``
        (``sym(K_q^-1 J) > 0``).
    max_vdot
        Largest ``V̇`` (1/s) on the sampled states.
    max_vdot_trajectories
        Largest ``V̇`` (1/s) seen along the simulated trajectories of eq. 12.
    max_identity_error
        Largest ``|V̇ - eq. 17|`` in units of the rate scale times ``(1 + V)``.
    counterexample
        ``None`` when everything holds; else the sampled state (``q_e``, ``omega_e``, ``omega_d``,
        ``domega_d``) with the largest violation, with ``V``, ``Vdot`` and ``Vdot_eq17`` there.
    assumptions
        :func:`bena_lyapunov_assumptions`.
    n_samples, n_trajectories : int
        Sampled states and simulated trajectories.
    """

    holds: bool
    identity_holds: bool
    positive_definite: bool
    max_vdot: float
    max_vdot_trajectories: float
    max_identity_error: float
    counterexample: dict[str, np.ndarray | float] | None
    assumptions: dict[str, bool] = field(default_factory=dict)
    n_samples: int = 0
    n_trajectories: int = 0


def lyapunov_rate_function(J, Kq, Kw, **kwargs) -> ca.Function:
    """``(q_e, ω_e, ω_d, ω̇_d) -> (V, V̇, V̇_eq17)`` with ``V̇ = ∇V · f`` along the derived eq. 12.

    The body attitude is the identity (eq. 12 does not depend on it; see
    :func:`controllers.stability.reference_dependence`).  Keyword arguments go to
    :func:`controllers.stability.attitude_error_dynamics_general`.

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    **kwargs
        As for :func:`~controllers.stability.attitude_error_dynamics_general`.
    """
    g = attitude_error_dynamics_general(J, Kq, Kw, **kwargs)
    q_e, w_e = ca.SX.sym("q_e", 4), ca.SX.sym("omega_e", 3)
    w_d, dw_d = ca.SX.sym("omega_d", 3), ca.SX.sym("domega_d", 3)
    dq, dw = g(q_e, w_e, ca.DM([1, 0, 0, 0]), w_d, dw_d)
    x = ca.vertcat(q_e, w_e)
    V = bena_lyapunov_function(q_e, w_e, J, Kq)
    Vdot = ca.jtimes(V, x, ca.vertcat(dq, dw))
    return ca.Function("bena_lyapunov_rate", [q_e, w_e, w_d, dw_d],
                       [V, Vdot, bena_lyapunov_rate_claim(w_e, Kq, Kw)],
                       ["q_e", "omega_e", "omega_d", "domega_d"], ["V", "Vdot", "Vdot_eq17"])


def lyapunov_check(
    J,
    Kq,
    Kw,
    *,
    rng: np.random.Generator,
    n_samples: int = 4000,
    n_trajectories: int = 32,
    reference_scale: float = 0.0,
    tol: float = 1e-9,
    **kwargs,
) -> LyapunovCheck:
    """Check eqs. 15-17 of Bena et al. 2022 on sampled states and along trajectories of eq. 12.

    Parameters
    ----------
    J, Kq, Kw
        (3, 3) arrays or (3,) diagonals.
    rng
        Seeded generator for the samples.
    n_samples
        States ``q_e`` uniform on S^3, ``ω_e = s 10^u N(0, I)`` with ``u ~ U(-3, 1)`` (s the loop's
        rate scale).
    n_trajectories
        Trajectories of eq. 12 (reference at rest) from sampled initial states, integrated with
        a CasADi RK4 fold; the largest ``V̇`` along each is reported.
    reference_scale
        Also sample a moving reference ``ω_d ~ N(0, (r s)^2)``, ``ω̇_d ~ N(0, (r s^2)^2)`` with
        ``r = reference_scale``; 0 (default) is regulation, the case of the proof.
    tol
        Relative tolerance of "holds" (in units of ``s (1 + V)``).
    **kwargs
        ``gyroscopic``, ``shortest``, ``torque_law``, ``rigid_body``, ``error_law`` (see
        :func:`controllers.stability.attitude_error_dynamics_general`).
    """
    from controllers.stability.region import simulate_attitude_error

    J, Kq, Kw = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    check_inertia(J)
    check_invertible("Kq", Kq)
    if n_samples < 1 or n_trajectories < 0:
        raise InvalidInput("n_samples must be >= 1 and n_trajectories >= 0")
    s = rate_scale(J, Kq, Kw)
    F = lyapunov_rate_function(J, Kq, Kw, **kwargs)
    q = _random_unit_quaternions(rng, n_samples)
    # Rate errors over four decades (10^-3 s .. 10 s): eq. 16's cross terms are linear in ω_e and
    # its damping term quadratic, so a violation may only show at small rates.
    w = rng.normal(size=(n_samples, 3)) * s * 10.0 ** rng.uniform(-3, 1, size=(n_samples, 1))
    wd = rng.normal(scale=reference_scale * s, size=(n_samples, 3))
    dwd = rng.normal(scale=reference_scale * s * s, size=(n_samples, 3))
    V, Vdot, Vc = (np.array(o.full()).ravel() for o in F.map(n_samples)(q.T, w.T, wd.T, dwd.T))
    scale = s * (1 + np.abs(V))
    viol = Vdot / scale
    ident = np.abs(Vdot - Vc) / scale
    holds_samples = bool(viol.max() <= tol)
    identity_holds = bool(ident.max() <= tol)

    traj_max = -np.inf
    if n_trajectories:
        q0 = _random_unit_quaternions(rng, n_trajectories)
        w0 = rng.normal(scale=s, size=(n_trajectories, 3))
        sim = simulate_attitude_error(J, Kq, Kw, np.hstack([q0, w0]), lyapunov=F, **kwargs)
        traj_max = float(np.max(sim.max_vdot))
        holds_traj = bool(np.all(sim.max_vdot / (s * (1 + sim.v0)) <= tol))
    else:
        holds_traj = True

    P = np.linalg.solve(Kq, J)
    positive_definite = bool(np.linalg.eigvalsh(0.5 * (P + P.T)).min() > 0)
    counter = None
    if not (holds_samples and identity_holds):
        k = int(np.argmax(viol)) if not holds_samples else int(np.argmax(ident))
        counter = {"q_e": q[k], "omega_e": w[k], "omega_d": wd[k], "domega_d": dwd[k],
                   "V": float(V[k]), "Vdot": float(Vdot[k]), "Vdot_eq17": float(Vc[k])}
    return LyapunovCheck(
        holds=holds_samples and holds_traj,
        identity_holds=identity_holds,
        positive_definite=positive_definite,
        max_vdot=float(Vdot.max()),
        max_vdot_trajectories=traj_max,
        max_identity_error=float(ident.max()),
        counterexample=counter,
        assumptions=bena_lyapunov_assumptions(J, Kq, Kw,
                                              gyroscopic=kwargs.get("gyroscopic", True)),
        n_samples=n_samples,
        n_trajectories=n_trajectories,
    )
