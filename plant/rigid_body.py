"""Rigid-body dynamics of a flapping-wing robot, written once in CasADi.

State ``x`` (``STATE_DIM`` = 13): ``[p (3), v (3), q (4), omega (3)]`` -- inertial position and
velocity of the centre of mass, attitude quaternion (Hamilton, ``[w, x, y, z]``, body -> inertial)
and body-frame angular velocity.

Input ``w`` (``WRENCH_DIM`` = 9): ``[F_b (3), tau_b (3), F_n (3)]`` -- the actuator force and
torque in the body frame and an external force in the inertial frame (wind drag, tether).

Parameters ``p`` (``PARAM_DIM`` = 7): ``[m, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz]``.

The numeric dynamics are these functions compiled (``dynamics_function``), never a NumPy copy.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant.quaternion import quat_kinematics, rotation_matrix
from plant.signals import GRAVITY

STATE_DIM = 13
WRENCH_DIM = 9
PARAM_DIM = 7

X_POS = slice(0, 3)
X_VEL = slice(3, 6)
X_QUAT = slice(6, 10)
X_OMEGA = slice(10, 13)

W_FORCE = slice(0, 3)
W_TORQUE = slice(3, 6)
W_EXTERNAL = slice(6, 9)


def inertia_matrix(p: ca.SX | ca.MX, diagonal: bool = False) -> ca.SX | ca.MX:
    """Symmetric inertia matrix (3, 3) from the parameter vector ``p``.

    With ``diagonal`` the products of inertia are taken as structural zeros (a sparse diagonal
    matrix, which the simulator uses for robots whose inertia is diagonal: fewer operations).

    Parameters
    ----------
    p : (7,) casadi vector
        Rigid-body parameters ``[m, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz]``.
    diagonal : bool
        Products of inertia as structural zeros.
    """
    if diagonal:
        return ca.diag(p[1:4])
    return ca.vertcat(
        ca.horzcat(p[1], p[4], p[5]),
        ca.horzcat(p[4], p[2], p[6]),
        ca.horzcat(p[5], p[6], p[3]),
    )


def rigid_body_parameters(mass: float, inertia: np.ndarray) -> np.ndarray:
    """Parameter vector ``[m, J_xx, J_yy, J_zz, J_xy, J_xz, J_yz]`` of a mass and inertia matrix.

    Parameters
    ----------
    mass : float
        Mass (kg), positive.
    inertia : (3, 3) array_like
        Symmetric positive-definite inertia (kg m^2).
    """
    J = np.asarray(inertia, dtype=float)
    if J.shape != (3, 3) or not np.all(np.isfinite(J)):
        raise InvalidInput(f"inertia must be a finite (3, 3) array, got shape {J.shape}")
    scale = float(np.abs(J).max())
    # Relative tolerance: inertias are ~1e-9 kg m^2, far below allclose's default atol.
    if not np.allclose(J, J.T, rtol=1e-9, atol=1e-12 * scale):
        raise InvalidInput("inertia must be symmetric")
    if scale == 0 or np.linalg.eigvalsh(J).min() <= 0:
        raise InvalidInput("inertia must be positive definite")
    if not (mass > 0 and np.isfinite(mass)):
        raise InvalidInput(f"mass must be positive and finite, got {mass}")
    return np.array([mass, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])


def translational_acceleration(q, force_body, force_inertial, mass):
    """``v' = (R(q) F_b + F_n) / m - g n3``.

    Bena et al. 2022, eq. (3) line 2 (there ``F_b = f b3``) and Chirarattananon et al. 2014, eq. (2)
    / (13) (there ``F_b = m Gamma [eps_x, -eps_y, 1]``): the force is kept as a full body-frame
    vector so that the Bee++ parasitic ISP force and the RoboBee misalignment enter exactly.

    Parameters
    ----------
    q : (4,) casadi vector
        Attitude.
    force_body : (3,) casadi vector
        Body-frame force (N).
    force_inertial : (3,) casadi vector
        Inertial force (N).
    mass : casadi.SX or float
        Mass (kg).
    """
    return (rotation_matrix(q) @ force_body + force_inertial) / mass - ca.vertcat(0, 0, GRAVITY)


def angular_acceleration(J, J_inv, omega, torque):
    """Euler's equation ``omega' = J^-1 (tau - omega x J omega)``.

    Bena et al. 2022, eq. (3) line 4; Chirarattananon et al. 2014, eq. (1).

    Parameters
    ----------
    J : (3, 3) casadi matrix
        Inertia (kg m^2).
    J_inv : (3, 3) casadi matrix
        Its inverse.
    omega : (3,) casadi vector
        Body angular velocity (rad/s).
    torque : (3,) casadi vector
        Body torque (N m).
    """
    return J_inv @ (torque - ca.cross(omega, J @ omega))


def inverse_inertia(p, diagonal: bool = False):
    """``J^-1`` of the parameter vector (elementwise for a diagonal inertia).

    Parameters
    ----------
    p : (7,) casadi vector
        Rigid-body parameters.
    diagonal : bool
        See :func:`inertia_matrix`.
    """
    return ca.diag(1 / p[1:4]) if diagonal else ca.inv(inertia_matrix(p))


def rigid_body_rhs(x, w, p, J_inv=None, diagonal: bool = False):
    """Right-hand side ``x' = f(x, w, p)`` of the rigid body (Bena et al. 2022, eq. (3)).

    ``J_inv`` may be passed when it has already been formed (it is shared by RK4 stages);
    ``diagonal`` see :func:`inertia_matrix`.

    Parameters
    ----------
    x : (13,) casadi vector
        State ``[p, v, q, omega]``.
    w : (9,) casadi vector
        Body force (3), body torque (3) and inertial force (3).
    p : (7,) casadi vector
        Rigid-body parameters.
    J_inv : casadi matrix, optional
        Precomputed inverse inertia.
    diagonal : bool
        See :func:`inertia_matrix`.
    """
    J = inertia_matrix(p, diagonal)
    if J_inv is None:
        J_inv = inverse_inertia(p, diagonal)
    q, omega = x[X_QUAT], x[X_OMEGA]
    return ca.vertcat(
        x[X_VEL],
        translational_acceleration(q, w[W_FORCE], w[W_EXTERNAL], p[0]),
        quat_kinematics(q, omega),
        angular_acceleration(J, J_inv, omega, w[W_TORQUE]),
    )


@cache
def dynamics_function() -> ca.Function:
    """``Function('rigid_body', [x, w, p], [dx])`` -- the compiled rigid-body dynamics."""
    x = ca.SX.sym("x", STATE_DIM)
    w = ca.SX.sym("w", WRENCH_DIM)
    p = ca.SX.sym("p", PARAM_DIM)
    return ca.Function("rigid_body", [x, w, p], [rigid_body_rhs(x, w, p)],
                       ["x", "w", "p"], ["dx"])


def rotational_dynamics(J: np.ndarray) -> ca.Function:
    """``Function('rotational_dynamics', [q, omega, tau], [dq, domega])`` for a fixed inertia.

    The quaternion kinematics and Euler's equation of :func:`rigid_body_rhs`
    (Bena et al. 2022, eq. (3) lines 3-4), for the stability tools.

    Parameters
    ----------
    J : (3, 3) array
        Inertia (kg m^2).
    """
    Jn = np.asarray(J, dtype=float)
    if Jn.shape == (3,):
        Jn = np.diag(Jn)
    if Jn.shape != (3, 3):
        raise InvalidInput(f"J must be (3, 3) or (3,), got {Jn.shape}")
    q = ca.SX.sym("q", 4)
    omega = ca.SX.sym("omega", 3)
    tau = ca.SX.sym("tau", 3)
    Jd = ca.DM(Jn)
    return ca.Function(
        "rotational_dynamics", [q, omega, tau],
        [quat_kinematics(q, omega), angular_acceleration(Jd, ca.DM(np.linalg.inv(Jn)), omega, tau)],
        ["q", "omega", "tau"], ["dq", "domega"],
    )


def rk4(rhs, x, h):
    """One classical Runge-Kutta step of ``x' = rhs(x)`` of size ``h`` (symbolic).

    Parameters
    ----------
    rhs : callable
        ``rhs(x)`` (symbolic).
    x : casadi vector
        State.
    h : float
        Step (s).
    """
    k1 = rhs(x)
    k2 = rhs(x + h / 2 * k1)
    k3 = rhs(x + h / 2 * k2)
    k4 = rhs(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def normalize_quaternion(x):
    """Project the quaternion part of a rigid-body state back to unit norm.

    Parameters
    ----------
    x : (13,) casadi vector
        Rigid-body state.
    """
    q = x[X_QUAT]
    return ca.vertcat(x[0:6], q / ca.norm_2(q), x[X_OMEGA])


@cache
def rk4_function(normalize: bool = True) -> ca.Function:
    """``Function('rigid_body_rk4', [x, w, p, h], [x_next])``: one RK4 step, wrench held.

    With ``normalize`` the quaternion is projected back to unit norm after the step (what the
    simulator does); without it the raw RK4 map (used to measure the integrator's norm drift).
    """
    x = ca.SX.sym("x", STATE_DIM)
    w = ca.SX.sym("w", WRENCH_DIM)
    p = ca.SX.sym("p", PARAM_DIM)
    h = ca.SX.sym("h")
    J_inv = ca.inv(inertia_matrix(p))
    xn = rk4(lambda z: rigid_body_rhs(z, w, p, J_inv), x, h)
    if normalize:
        xn = normalize_quaternion(xn)
    return ca.Function("rigid_body_rk4", [x, w, p, h], [xn], ["x", "w", "p", "h"], ["x_next"])


def state_vector(position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                 quaternion=(1.0, 0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Assemble a rigid-body state (13,) from its parts (the quaternion is normalized).

    Parameters
    ----------
    position, velocity : (3,) array_like
        Inertial position (m) and velocity (m/s).
    quaternion : (4,) array_like
        Attitude ``[w, x, y, z]`` (normalized here).
    angular_velocity : (3,) array_like
        Body angular velocity (rad/s).
    """
    q = np.asarray(quaternion, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0:
        raise InvalidInput(f"quaternion must be a finite non-zero (4,) array, got {quaternion}")
    parts = [np.asarray(position, float), np.asarray(velocity, float), q / np.linalg.norm(q),
             np.asarray(angular_velocity, float)]
    for name, a in zip(("position", "velocity", "quaternion", "angular_velocity"), parts,
                       strict=True):
        if a.shape != ((4,) if name == "quaternion" else (3,)) or not np.all(np.isfinite(a)):
            raise InvalidInput(f"{name} must be a finite array of length 3 (4 for quaternion)")
    return np.concatenate(parts)
