"""Closed-loop attitude error dynamics of the Bee++ law and their equilibria (Bena et al. 2022).

The error dynamics (Bena et al. 2022, eq. 12) are *derived* here, not typed in: the plant's rigid
body rotation (eq. 3), the attitude error (eq. 7) and the attitude law (eq. 8) are composed
symbolically with CasADi, and the time derivative of ``q_e = q^-1 ⊗ q_d`` is taken by the chain
rule (``casadi.jtimes``).  Change the plant, the law or the error definition and the dynamics, the
equilibria and every Jacobian follow.

Derivation (what the composition computes, for reference).  With ``q' = ½ q ⊗ [0, ω]``,
``q_d' = ½ q_d ⊗ [0, ω_d^D]`` (``ω_d^D`` the desired rate in the desired frame) and
``ω_d = R(q_e) ω_d^D`` the desired rate in the body frame B (the ``ω_d`` of eq. 8)::

    q_e' = -½ [0, ω] ⊗ q_e + ½ q_e ⊗ [0, ω_d^D] = ½ [0, ω_e] ⊗ q_e,     ω_e = ω_d - ω,
    ω_e' = ω_d' - J^-1 (τ - ω × J ω) = -J^-1 (K_q n_e + K_ω ω_e)     (τ of eq. 8),

which is eq. 12 as printed.  Deviation: the Jacobian printed as eq. 13 is *not* the Jacobian of
eq. 12: its blocks ``-½ Ω_e`` and ``½ (N_e + m_e I)`` are those of ``½ q_e ⊗ [0, ω_e]`` (right
multiplication).  The Jacobian of eq. 12 has ``+½ Ω_e`` and ``½ (m_e I - N_e)`` there.  Both agree
at the equilibria (ω_e = 0, n_e = 0), so eq. 14 and the stability verdicts are unaffected.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controllers.stability._inputs import as_matrix, check_inertia, rate_scale
from plant.quaternion import quat_kinematics, quat_multiply, rotation_matrix

TorqueLaw = Callable[..., ca.SX]
RigidBody = Callable[[ca.SX, ca.SX, ca.SX], tuple[ca.SX, ca.SX]]
ErrorLaw = Callable[[ca.SX, ca.SX], ca.SX]

IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def _default_torque_law(J, Kq, Kw, gyroscopic: bool, shortest: bool) -> TorqueLaw:
    from controllers.cascaded.attitude import shortest_desired_quaternion
    from controllers.cascaded.controller import attitude_torque

    def law(q, omega, q_d, omega_d, domega_d):
        target = shortest_desired_quaternion(q, q_d) if shortest else q_d
        return attitude_torque(q, omega, target, omega_d, domega_d, ca.DM(J), ca.DM(Kq),
                               ca.DM(Kw), gyroscopic=gyroscopic)

    return law


def _default_error_law() -> ErrorLaw:
    from controllers.cascaded.controller import attitude_error

    return attitude_error


def _default_rigid_body(J) -> RigidBody:
    from plant.rigid_body import rotational_dynamics

    return rotational_dynamics(np.asarray(J, float))


def attitude_error_dynamics_general(
    J,
    Kq,
    Kw,
    *,
    gyroscopic: bool = True,
    shortest: bool = False,
    torque_law: TorqueLaw | None = None,
    rigid_body: RigidBody | None = None,
    error_law: ErrorLaw | None = None,
) -> ca.Function:
    """Closed-loop attitude error dynamics for any reference, derived from plant and law.

    Bena et al. 2022, eq. 12, obtained by composing eq. 3 (rotation), eq. 7 (error) and eq. 8
    (law); see the module docstring for the derivation and the deviation from eq. 13.

    Parameters
    ----------
    J, Kq, Kw
        (3, 3) arrays or (3,) diagonals: inertia (kg m^2) and the gains of eq. 8.
    gyroscopic
        Whether the law cancels ``ω × J ω`` (``False`` as flown, Bena et al. Sec. IV-A).
    shortest
        Let the law aim at ``±q_d`` whichever gives ``m_e >= 0``
        (``controllers.cascaded.attitude.shortest_desired_quaternion``, as ``BeeCascaded``
        flies).  The
        state stays the printed ``q_e = q^-1 ⊗ q_d``; ``False`` (default) is the law as printed.
    torque_law
        ``(q, ω, q_d, ω_d, ω̇_d) -> τ``; default ``controllers.cascaded.controller.attitude_torque``
        with ``J, Kq, Kw``, ``gyroscopic`` and ``shortest``.  Pass your own law to analyse it.
    rigid_body
        ``(q, ω, τ) -> (q̇, ω̇)`` of the rigid body; default
        ``plant.rigid_body.rotational_dynamics(J)`` (Bena et al. eq. 3, lines 3-4).
    error_law
        ``(q, q_d) -> q_e``; default ``controllers.cascaded.controller.attitude_error`` (eq. 7).

    Returns
    -------
    casadi.Function
        ``attitude_error_dynamics_general(q_e, omega_e, q, omega_d, domega_d) -> (dq_e, domega_e)``
        where ``q`` is the body attitude, ``omega_d`` the desired rate in the body frame and
        ``domega_d`` its derivative.  The desired attitude is ``q_d = q ⊗ q_e`` and the body rate
        ``ω = ω_d - ω_e``.  When the loop is autonomous in ``(q_e, ω_e)`` (eq. 12), the outputs do
        not depend on the last three inputs; :func:`reference_dependence` measures it.
    """
    J = as_matrix("J", J)
    Kq = as_matrix("Kq", Kq)
    Kw = as_matrix("Kw", Kw)
    check_inertia(J)
    law = torque_law or _default_torque_law(J, Kq, Kw, gyroscopic, shortest)
    body = rigid_body or _default_rigid_body(J)
    err = error_law or _default_error_law()

    q_e, omega_e = ca.SX.sym("q_e", 4), ca.SX.sym("omega_e", 3)
    q, omega_d, domega_d = ca.SX.sym("q", 4), ca.SX.sym("omega_d", 3), ca.SX.sym("domega_d", 3)

    q_d = quat_multiply(q, q_e)
    omega = omega_d - omega_e
    # Desired rate in the desired frame: R(q_e) maps desired-frame vectors into B.
    dq_d = quat_kinematics(q_d, rotation_matrix(q_e).T @ omega_d)
    tau = law(q, omega, q_d, omega_d, domega_d)
    dq, domega = body(q, omega, tau)

    # Chain rule on the error law with independent symbols for q and q_d.
    qs, qds = ca.SX.sym("qs", 4), ca.SX.sym("qds", 4)
    vs, vds = ca.SX.sym("vs", 4), ca.SX.sym("vds", 4)
    rate = ca.Function("err_rate", [qs, qds, vs, vds],
                       [ca.jtimes(err(qs, qds), ca.vertcat(qs, qds), ca.vertcat(vs, vds))])
    dq_e = rate(q, q_d, dq, dq_d)
    domega_e = domega_d - domega
    return ca.Function(
        "attitude_error_dynamics_general",
        [q_e, omega_e, q, omega_d, domega_d],
        [ca.simplify(dq_e), ca.simplify(domega_e)],
        ["q_e", "omega_e", "q", "omega_d", "domega_d"],
        ["dq_e", "domega_e"],
    )


def attitude_error_dynamics(J, Kq, Kw, **kwargs) -> ca.Function:
    """Bena et al. 2022, eq. 12: ``(q_e, ω_e) -> (q̇_e, ω̇_e)``, derived from plant and law.

    :func:`attitude_error_dynamics_general` evaluated for a reference at rest (``ω_d = ω̇_d = 0``)
    with the body at ``q = [1, 0, 0, 0]`` -- regulation, the case of the paper's proof.  Keyword
    arguments are those of :func:`attitude_error_dynamics_general`.

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    **kwargs
        Options of :func:`attitude_error_dynamics_general` (``gyroscopic``, ``shortest``, ...).


    Returns
    -------
    casadi.Function
        ``attitude_error_dynamics(q_e, omega_e) -> (dq_e, domega_e)``;
        :func:`attitude_vector_field` is the stacked 7-state form ``x = [q_e; ω_e]``.
    """
    g = attitude_error_dynamics_general(J, Kq, Kw, **kwargs)
    q_e, omega_e = ca.SX.sym("q_e", 4), ca.SX.sym("omega_e", 3)
    dq_e, domega_e = g(q_e, omega_e, ca.DM(IDENTITY_QUAT), ca.DM.zeros(3), ca.DM.zeros(3))
    return ca.Function("attitude_error_dynamics", [q_e, omega_e], [dq_e, domega_e],
                       ["q_e", "omega_e"], ["dq_e", "domega_e"])


def attitude_vector_field(J, Kq, Kw, **kwargs) -> ca.Function:
    """Eq. 12 stacked: ``f(x) -> ẋ`` with ``x = [q_e (4); ω_e (3)]`` (see
    :func:`attitude_error_dynamics`).

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    **kwargs
        As for :func:`attitude_error_dynamics`.
    """
    f = attitude_error_dynamics(J, Kq, Kw, **kwargs)
    x = ca.SX.sym("x", 7)
    dq, dw = f(x[:4], x[4:])
    return ca.Function("attitude_vector_field", [x], [ca.vertcat(dq, dw)], ["x"], ["dx"])


def attitude_jacobian(J, Kq, Kw, **kwargs) -> ca.Function:
    """The 7x7 Jacobian ``A(q_e, ω_e)`` of eq. 12, taken symbolically by CasADi (eq. 13, with the
    sign corrections of the module docstring): ``attitude_jacobian(x) -> A``.

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    **kwargs
        As for :func:`attitude_error_dynamics`.
    """
    f = attitude_vector_field(J, Kq, Kw, **kwargs)
    x = ca.SX.sym("x", 7)
    return ca.Function("attitude_jacobian", [x], [ca.jacobian(f(x), x)], ["x"], ["A"])


@dataclass(frozen=True)
class ReferenceDependence:
    """How much eq. 12 depends on the reference, i.e. whether it is really autonomous.

    ``max_sensitivity`` is the largest entry of ``∂f/∂(q, ω_d, ω̇_d)`` over the samples, in units
    of the loop's rate scale; 0 (to rounding) means eq. 12 holds for every reference.

    Attributes
    ----------
    autonomous : bool
        ``max_sensitivity`` is zero to ``tol``.
    max_sensitivity : float
        Largest entry of the sensitivity (rate-scale units).
    worst_state : dict
        The sample where it is largest.
    """

    autonomous: bool
    max_sensitivity: float
    worst_state: dict[str, np.ndarray] = field(default_factory=dict)


def reference_dependence(J, Kq, Kw, *, rng: np.random.Generator, n_samples: int = 256,
                         tol: float = 1e-9, **kwargs) -> ReferenceDependence:
    """Check that eq. 12 does not depend on the body attitude or the reference rates.

    The law of eq. 8 cancels ``ω × J ω`` and feeds ``J ω̇_d`` forward, which makes the error
    dynamics autonomous.  Switch either off (``gyroscopic=False``, as flown) and eq. 12 no longer
    holds for a moving reference: this reports the largest Jacobian entry with respect to
    ``(q, ω_d, ω̇_d)`` on random states and the state where it occurs.

    Parameters
    ----------
    J, Kq, Kw : (3, 3) or (3,) array
        Inertia (kg m^2) and the gains of eq. 8.
    rng : numpy.random.Generator
        Draws the sampled states.
    n_samples : int
        Number of sampled states.
    tol : float
        Largest sensitivity still counted as zero.
    **kwargs
        As for :func:`attitude_error_dynamics_general`.
    """
    J_, Kq_, Kw_ = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    s = rate_scale(J_, Kq_, Kw_)
    g = attitude_error_dynamics_general(J_, Kq_, Kw_, **kwargs)
    syms = [ca.SX.sym(n, k) for n, k in (("q_e", 4), ("w_e", 3), ("q", 4), ("w_d", 3), ("dw_d", 3))]
    # The body attitude enters through q/|q|: only directions along the unit sphere count.
    q_unit = syms[2] / ca.norm_2(syms[2])
    out = ca.vertcat(*g(syms[0], syms[1], q_unit, syms[3], syms[4]))
    sens = ca.Function("sens", syms, [ca.jacobian(out, ca.vertcat(syms[2], syms[3], syms[4]))])
    X = _sample_states(rng, n_samples, s)
    q = _random_unit_quaternions(rng, n_samples)
    wd = rng.normal(scale=s, size=(n_samples, 3))
    dwd = rng.normal(scale=s * s, size=(n_samples, 3))
    # Normalize: a column for q is per unit, for ω_d per s, for ω̇_d per s^2; rows per s / s^2.
    col = np.r_[np.ones(4), np.full(3, 1 / s), np.full(3, 1 / s**2)]
    row = np.r_[np.full(4, 1 / s), np.full(3, 1 / s**2)]
    S = sens.map(n_samples)(X[:, :4].T, X[:, 4:].T, q.T, wd.T, dwd.T).full()
    S = S.reshape(7, n_samples, 10).transpose(1, 0, 2)
    S = np.abs(S) * row[None, :, None] / col[None, None, :]
    per = S.reshape(n_samples, -1).max(axis=1)
    k = int(np.argmax(per))
    worst = {"q_e": X[k, :4], "omega_e": X[k, 4:], "q": q[k], "omega_d": wd[k], "domega_d": dwd[k]}
    return ReferenceDependence(bool(per.max() <= tol), float(per.max()), worst)


def _random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` quaternions uniform on S^3 (normalized Gaussians), (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _sample_states(rng: np.random.Generator, n: int, rate: float) -> np.ndarray:
    """``n`` states ``[q_e; ω_e]`` with q_e uniform on S^3 and ω_e ~ N(0, rate^2), (n, 7)."""
    return np.hstack([_random_unit_quaternions(rng, n), rng.normal(scale=rate, size=(n, 3))])
