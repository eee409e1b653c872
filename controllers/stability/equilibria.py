"""Equilibria of the closed-loop attitude error dynamics and their linear stability.

Bena et al. 2022, Sec. III-D: eq. 12 has two equilibria, ``q_e = [±1, 0, 0, 0]``, ``ω_e = 0``;
the Jacobian (eq. 13) at ``q_e = -1`` (eq. 14) has an eigenvalue with positive real part.  Here
the equilibria are *solved for* (Newton from many seeded starts on the unit sphere), not assumed,
and the Jacobian is CasADi's symbolic one of the derived vector field.

The unit-quaternion constraint.  Eq. 12 lives on S^3 x R^3 (six dimensions) but is written in R^7.
The flow keeps ``|q_e|`` constant, so ``[q_e; 0]`` is a left eigenvector of the 7x7 Jacobian with
eigenvalue ``n^T A n = 0``: the zero eigenvalue says nothing about stability, it is the direction
that leaves the sphere.  The verdict uses the six eigenvalues of ``A`` restricted to the tangent
space of the sphere (``T^T A T`` for an orthonormal tangent basis ``T``); the seven eigenvalues
are those six and the constraint's zero.

The double cover.  ``q_e`` and ``-q_e`` are the same rotation, so both equilibria are the *same
physical attitude*: zero attitude error.  The law feeds back ``n_e`` without the sign of ``m_e``,
so it treats them differently: one is stable, the other a saddle, and a robot that starts close
to zero error but with ``m_e < 0`` rotates the long way, through up to a full turn, to reach
``m_e = +1`` (unwinding; :mod:`controllers.stability.region` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from controllers.stability._inputs import as_matrix, check_inertia, rate_scale
from controllers.stability.attitude import (
    _random_unit_quaternions,
    attitude_jacobian,
    attitude_vector_field,
)
from microflight import InvalidInput
from plant.quaternion import rotation_matrix

#: Where the unit-quaternion constraint shows up, attached to every equilibrium.
CONSTRAINT_NOTE = (
    "one eigenvalue of the 7x7 Jacobian belongs to the direction normal to the unit sphere "
    "|q_e| = 1 (left eigenvector [q_e; 0], eigenvalue 0): it is the constraint, not a marginal "
    "mode; the verdict uses the six tangent-space eigenvalues"
)
DOUBLE_COVER_NOTE = (
    "q_e and -q_e are the same rotation: both equilibria are zero physical attitude error; "
    "the law does not use sign(m_e), so starting near q_e = [-1, 0, 0, 0] unwinds a full turn"
)


@dataclass(frozen=True)
class AttitudeEquilibrium:
    """One equilibrium of Bena et al. 2022, eq. 12, with its linearization.

    Attributes
    ----------
    q_e, omega_e
        The equilibrium (4,) and (3,) as solved for.
    jacobian
        (7, 7) CasADi Jacobian of eq. 12 at the equilibrium (eq. 13 / eq. 14).
    eigenvalues
        (7,) eigenvalues of ``jacobian``, sorted by decreasing real part.
    stable
        True when every tangent-space eigenvalue has negative real part (asymptotically stable
        by Lyapunov's indirect method on S^3 x R^3).
    tangent_eigenvalues
        (6,) eigenvalues of the Jacobian restricted to the tangent space of the unit sphere.
    constraint_eigenvalue
        The eigenvalue along the normal ``[q_e; 0]`` (0 for a norm-preserving flow).
    verdict
        ``"asymptotically stable"``, ``"unstable"`` or ``"inconclusive (eigenvalue on the
        imaginary axis)"``.
    residual
        ``|f(x*)|`` in units of the loop's rate scale (how well the equation was solved).
    rotation
        (3, 3) rotation matrix of ``q_e``: the identity for both equilibria (same attitude).
    constraint_note, double_cover_note : str
        How to read the constraint eigenvalue and the two equilibria of the double cover.
    """

    q_e: np.ndarray
    omega_e: np.ndarray
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    stable: bool
    tangent_eigenvalues: np.ndarray
    constraint_eigenvalue: complex
    verdict: str
    residual: float
    rotation: np.ndarray
    constraint_note: str = CONSTRAINT_NOTE
    double_cover_note: str = DOUBLE_COVER_NOTE

    @property
    def physical_error_angle(self) -> float:
        """Rotation angle (rad) of ``q_e`` in [0, pi]: 0 for both equilibria."""
        return float(2 * np.arccos(min(1.0, abs(self.q_e[0]) / np.linalg.norm(self.q_e))))


def _sorted_eigs(A: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, -ev.real))]


def linearize_at(x_eq: np.ndarray, jac: ca.Function, field: ca.Function, scale: float,
                 eig_tol: float = 1e-9) -> AttitudeEquilibrium:
    """Linearization of eq. 12 at the state ``x_eq = [q_e; ω_e]`` (an equilibrium).

    Parameters
    ----------
    x_eq : (7,) array
        Equilibrium ``[q_e; ω_e]``.
    jac : casadi.Function
        :func:`attitude_jacobian`.
    field : casadi.Function
        :func:`attitude_vector_field`.
    scale : float
        Rate scale that nondimensionalizes the eigenvalues.
    eig_tol : float
        Tolerance on the real parts.
    """
    A = np.array(jac(x_eq).full())
    q = x_eq[:4] / np.linalg.norm(x_eq[:4])
    n = np.r_[q, np.zeros(3)]
    # Orthonormal basis of the tangent space: complement of n (QR of [n, I]).
    Q, _ = np.linalg.qr(np.column_stack([n, np.eye(7)]))
    T = Q[:, 1:7]
    tangent = _sorted_eigs(T.T @ A @ T)
    worst = tangent.real.max() / scale
    if worst < -eig_tol:
        verdict = "asymptotically stable"
    elif worst > eig_tol:
        verdict = "unstable"
    else:
        verdict = "inconclusive (eigenvalue on the imaginary axis)"
    f = np.array(field(x_eq).full()).ravel()
    residual = float(np.linalg.norm(np.r_[f[:4] / scale, f[4:] / scale**2]))
    R = np.array(rotation_matrix(ca.DM(q)).full())
    return AttitudeEquilibrium(
        q_e=np.asarray(x_eq[:4], float), omega_e=np.asarray(x_eq[4:], float), jacobian=A,
        eigenvalues=_sorted_eigs(A), stable=verdict == "asymptotically stable",
        tangent_eigenvalues=tangent, constraint_eigenvalue=complex(n @ A @ n), verdict=verdict,
        residual=residual, rotation=R,
    )


def attitude_equilibria(J, Kq, Kw, *, n_starts: int = 64, seed: int = 0, tol: float = 1e-9,
                        **kwargs) -> list[AttitudeEquilibrium]:
    """Equilibria of Bena et al. 2022, eq. 12, solved for, with symbolic Jacobians and verdicts.

    Solves ``f(q_e, ω_e) = 0`` on ``|q_e| = 1`` by Newton's method (CasADi ``fast_newton``) from
    ``n_starts`` seeded starts uniform on S^3 x N(0, s^2) (s: the loop's rate scale).  The square
    system is ``f_q + λ q_e = 0, f_ω = 0, |q_e|^2 = 1`` in ``(q_e, ω_e, λ)`` -- a Lagrange form that
    needs no chart of the sphere; a root is kept only when ``f`` itself vanishes.  Unknowns and
    residuals are scaled by s so that tolerances are robot independent.

    Parameters
    ----------
    J, Kq, Kw
        (3, 3) arrays or (3,) diagonals (kg m^2, N m, N m s).
    n_starts, seed
        Number of Newton starts and the seed of their generator.
    tol
        Residual below which a root is accepted, and the distance below which two are the same.
    **kwargs
        Passed to :func:`controllers.stability.attitude_error_dynamics` (``gyroscopic``,
        ``shortest``, ``torque_law``, ``rigid_body``, ``error_law``).

    Returns
    -------
    list of AttitudeEquilibrium
        Distinct equilibria, sorted by decreasing ``q_e[0]``.  For the law of eq. 8 with ``K_q``
        invertible: ``[1, 0, 0, 0]`` (stable) and ``[-1, 0, 0, 0]`` (unstable, eq. 14).
    """
    J, Kq, Kw = as_matrix("J", J), as_matrix("Kq", Kq), as_matrix("Kw", Kw)
    check_inertia(J)
    if n_starts < 1:
        raise InvalidInput(f"n_starts must be >= 1, got {n_starts}")
    s = rate_scale(J, Kq, Kw)
    field = attitude_vector_field(J, Kq, Kw, **kwargs)
    jac = attitude_jacobian(J, Kq, Kw, **kwargs)

    z = ca.SX.sym("z", 8)
    q, w, lam = z[:4], z[4:7] * s, z[7]
    f = field(ca.vertcat(q, w))
    res = ca.vertcat(f[:4] / s + lam * q, f[4:] / s**2, ca.dot(q, q) - 1)
    G = ca.Function("G", [z], [res])
    rf = ca.rootfinder("equilibria", "fast_newton", G, {"error_on_fail": False, "max_iter": 100})
    rng = np.random.default_rng(seed)
    starts = np.hstack([_random_unit_quaternions(rng, n_starts),
                        rng.normal(size=(n_starts, 3)), np.zeros((n_starts, 1))])
    sols = np.array(rf.map(n_starts)(starts.T).full()).T

    found: list[np.ndarray] = []
    for zs in sols:
        if not np.all(np.isfinite(zs)):
            continue
        x = np.r_[zs[:4], zs[4:7] * s]
        fx = np.array(field(x).full()).ravel()
        r = np.linalg.norm(np.r_[fx[:4] / s, fx[4:] / s**2])
        if r > tol or abs(np.linalg.norm(x[:4]) - 1) > tol:
            continue
        key = np.r_[x[:4], x[4:] / s]
        if all(np.linalg.norm(key - np.r_[y[:4], y[4:] / s]) > 1e3 * tol for y in found):
            found.append(x)
    found.sort(key=lambda x: -x[0])
    return [linearize_at(x, jac, field, s) for x in found]
