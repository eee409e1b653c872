"""The MPC's prediction model: the robot's own CasADi dynamics linearized about hover.

Nothing here is a second copy of the physics: the continuous-time matrices are CasADi Jacobians
of the simulator's own right-hand side (:func:`plant.rigid_body.rigid_body_rhs` driven by the
robot's actuator model, :meth:`plant.Robot.actuator_function`, parasitic forces included), and
the reference states and inputs along a path are the Jacobian, at hover, of the differential
flatness map the cascaded controller's feedforward uses
(:func:`plant.flatness.flat_outputs_to_state`).

Reduced state ``z`` (``12 + n_a``) about hover at yaw 0::

    [p (3), v (3), theta (3), omega (3), xa - xa_hover (n_a)]

with ``theta = 2 vec(q)`` the small rotation vector of the attitude (the same attitude
coordinates as the stability tools' loop break).  Input ``du = u - u_hover``,
``u_hover = [m g, 0, 0, 0]``.  Only Jacobians are taken: a constant offset of the robot's
actuators (the RoboBee's ``tau_o``, ``T_o``) drops out of the model and is left to the MPC's
integral action, as a controller that does not know it must.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import casadi as ca
import numpy as np
import scipy.linalg

from plant import rigid_body as rb
from plant.signals import GRAVITY

#: Rigid-body part of the reduced state.
N_BODY = 12
#: Entries of the reference jet ``rho`` (heading frame): ``v, a, j, s`` (12), ``dpsi, ddpsi``.
N_JET = 14


@dataclasses.dataclass(frozen=True)
class HoverModel:
    """Continuous-time linearization about hover (module docstring).

    Attributes
    ----------
    A, B : numpy.ndarray
        ``dz/dt = A z + B du`` (SI units).
    u_hover : numpy.ndarray
        (4,) hover command ``[m g, 0, 0, 0]``.
    n_actuator : int
        Actuator states of the robot (``z[12:]``).
    """

    A: np.ndarray
    B: np.ndarray
    u_hover: np.ndarray
    n_actuator: int

    @property
    def n_state(self) -> int:
        """Size of ``z``."""
        return self.A.shape[0]


def hover_model(robot) -> HoverModel:
    """Jacobians of the robot's dynamics at hover in the reduced coordinates (module docstring).

    Parameters
    ----------
    robot : plant.Robot
        The robot (its own actuator model and parameters).

    Returns
    -------
    HoverModel
    """
    n_a = int(robot.n_actuator_state)
    z = ca.SX.sym("z", N_BODY + n_a)
    du = ca.SX.sym("du", 4)
    u_hover = np.array([robot.hover_thrust, 0.0, 0.0, 0.0])
    xa0 = np.asarray(robot.hover_actuator_state(), dtype=float)
    th = z[6:9]
    q = ca.vertcat(1, th / 2)
    q = q / ca.norm_2(q)
    x = ca.vertcat(z[0:6], q, z[9:12])
    xa = z[12:] + xa0
    force, torque, dxa, _ = robot.actuator_function(parasitic=True)(u_hover + du, xa)
    w = ca.vertcat(force, torque, ca.DM.zeros(3))
    dx = rb.rigid_body_rhs(x, w, ca.DM(robot.rigid_body_parameters()))
    # theta = 2 vec(q) to first order: d theta / dt = 2 vec(dq/dt)
    dz = ca.vertcat(dx[0:6], 2 * dx[7:10], dx[10:13], dxa)
    jac = ca.Function("hover_jacobians", [z, du], [ca.jacobian(dz, z), ca.jacobian(dz, du)])
    A, B = (np.array(m.full()) for m in jac(np.zeros(z.numel()), np.zeros(4)))
    return HoverModel(A=A, B=B, u_hover=u_hover, n_actuator=n_a)


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization of ``z' = A z + B u`` with ``u`` held over ``dt``.

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous-time matrices.
    dt : float
        Sample period (s).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A_d, B_d)`` from the matrix exponential of ``[[A, B], [0, 0]] dt``.
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


@lru_cache(maxsize=8)
def _flatness_jacobians(mass: float, inertia: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians at hover (yaw 0) of ``(theta, omega, du)`` w.r.t. the jet ``(flat, yaw)``."""
    from plant.flatness import flat_outputs_to_state

    flat, yaw = ca.SX.sym("flat", 15), ca.SX.sym("yaw", 3)
    J = ca.DM(np.array(inertia).reshape(3, 3))
    q, w, _, f, tau = flat_outputs_to_state(flat, yaw, mass, J)
    out = ca.vertcat(2 * q[1:4], w, f, tau)
    jet = ca.vertcat(flat, yaw)
    fun = ca.Function("flat_jac", [jet], [ca.jacobian(out, jet)])
    Jm = np.array(fun(np.zeros(18)).full())
    return Jm[0:6], Jm[6:10]


def reference_maps(robot, model: HoverModel, dt: float, steps: int):
    """Reference states and inputs over the horizon as linear maps of the jet ``rho``.

    The reference is predicted from the current sample by its Taylor expansion (position up to
    snap, yaw up to its second derivative), ``tau = k dt`` ahead; position and yaw are relative
    to the current reference, vectors in the heading frame.  Attitude, rates and inputs along
    it come from the linearized flatness map, the actuator states from the actuator rows'
    steady state.

    Parameters
    ----------
    robot : plant.Robot
        The robot (mass, inertia).
    model : HoverModel
        Its hover linearization.
    dt : float
        MPC sample period (s).
    steps : int
        Number of samples (``k = 0 .. steps - 1``).

    Returns
    -------
    tuple of numpy.ndarray
        ``Z (steps, n_z, N_JET)`` and ``U (steps, 4, N_JET)``: ``z_ref,k = Z[k] rho``,
        ``du_ref,k = U[k] rho``.
    """
    Jz, Ju = _flatness_jacobians(float(robot.mass), tuple(np.asarray(robot.inertia).ravel()))
    nz, na = model.n_state, model.n_actuator
    Z = np.zeros((steps, nz, N_JET))
    U = np.zeros((steps, 4, N_JET))
    for k in range(steps):
        tau = k * dt
        # flat jet at tau (p rel, v, a, j, s; psi rel, dpsi, ddpsi) as a map of rho
        T = np.zeros((18, N_JET))
        for d in range(5):  # derivative d of position at tau from derivatives d..4 at 0
            for e in range(max(d, 1), 5):
                c = tau ** (e - d) / math.factorial(e - d)
                T[3 * d:3 * d + 3, 3 * (e - 1):3 * e] += c * np.eye(3)
        for d in range(3):
            for e in range(max(d, 1), 3):
                T[15 + d, 12 + e - 1] += tau ** (e - d) / math.factorial(e - d)
        Z[k, 0:6] = T[0:6]
        Z[k, 6:12] = Jz @ T
        Z[k, 8] = T[15]  # yaw relative to the current reference (the flatness map's psi)
        U[k] = Ju @ T
        if na:
            A_aa, A_az = model.A[N_BODY:, N_BODY:], model.A[N_BODY:, :N_BODY]
            B_a = model.B[N_BODY:]
            Z[k, N_BODY:] = -np.linalg.solve(A_aa, A_az @ Z[k, :N_BODY] + B_a @ U[k])
    return Z, U


def hover_thrust_check(robot, model: HoverModel) -> float:
    """Vertical acceleration per unit thrust at hover (1/m for a thrust along b3), a sanity
    figure of the model for the tests.

    Parameters
    ----------
    robot : plant.Robot
        The robot.
    model : HoverModel
        Its linearization.

    Returns
    -------
    float
        ``dv_z / df`` at steady state (m/s^2 per N).
    """
    Ac, Bc = model.A, model.B
    if model.n_actuator:
        A_aa = Ac[N_BODY:, N_BODY:]
        xa = -np.linalg.solve(A_aa, Bc[N_BODY:, 0])
        return float(Ac[5, N_BODY:] @ xa + Bc[5, 0])
    return float(Bc[5, 0]) + 0.0 * GRAVITY
