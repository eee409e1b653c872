"""Differential flatness of the rigid body: from position and yaw to attitude, rates and inputs.

For the rigid body of Bena et al. 2022, eq. (3) (thrust along b3), the flat outputs are the
position ``p`` and the yaw ``psi``.  Given ``p`` with derivatives up to snap and ``psi`` with two
derivatives:

- ``t = a + g n3``, thrust ``f = m |t|``, ``b3 = t / |t|``;
- ``b1 = (y_c x b3) / |y_c x b3|`` with ``y_c = [-sin psi, cos psi, 0]``, ``b2 = b3 x b1``
  (:func:`heading_frame`, the one definition of the desired attitude of Bena et al. 2022,
  eq. (6), which the controller uses too; it makes ``psi`` exactly the Z-Y-X yaw);
- ``omega = vee(R^T R')`` and its derivative, where the time derivatives are taken
  symbolically by CasADi along the jet ``(a, psi) -> (j, psi')`` and
  ``(a, j, psi, psi') -> (j, s, psi', psi'')`` -- no hand-derived rate formula;
- torque ``tau = J omega' + omega x J omega`` (Euler's equation, eq. (3) line 4, solved for tau).

The printed map is singular in free fall (``t = 0``) and when b3 is horizontal along y_c;
:func:`heading_frame` replaces both by finite fallbacks (far outside any flyable trajectory).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant.quaternion import quat_from_rotation_matrix, vee
from plant.signals import GRAVITY, REF_DIM, REF_POS, REF_SNAP, resolve_yaw

FLAT_DIM = 15
YAW_DIM = 3


#: Below this norm the thrust vector carries no direction; ``b3`` falls back to ``n3``.
FORCE_DIRECTION_EPS = 1e-9
#: Below this norm of ``y_psi x b3`` (b3 within ~5.7 deg of the horizontal heading-normal axis)
#: eq. (6) is ill-conditioned; the frame is then built from ``x_psi`` instead.
HEADING_CROSS_EPS = 0.1


def thrust_axis(t):
    """``b3 = t / ||t||`` (Bena et al. 2022, eq. (6), first line), with a safe fallback.

    Deviation from the printed equation: when ``||t|| < FORCE_DIRECTION_EPS`` (free fall) the
    direction is undefined and the printed formula divides by zero; ``n3`` is returned instead
    (level attitude), so the expression is finite for every input.  ``t`` may be the commanded
    force ``f_a`` (controller) or ``a + g n3`` (flatness): only its direction matters.

    Parameters
    ----------
    t : (3,) casadi vector
        Desired force ``f_a`` or ``a + g n3``.
    """
    n2 = ca.sumsqr(t)  # squared norms, so that derivatives stay finite at t = 0
    safe = ca.sqrt(ca.fmax(n2, FORCE_DIRECTION_EPS**2))
    return ca.if_else(n2 > FORCE_DIRECTION_EPS**2, t / safe, ca.vertcat(0, 0, 1))


def heading_frame(t, psi):
    """Attitude ``R = [b1 b2 b3]`` of thrust direction ``t`` and yaw ``psi`` (Bena et al. 2022,
    eq. (6)); the one definition used by the controller's desired attitude and by flatness.

    ``b1 = (y_psi x b3) / ||y_psi x b3||`` with ``y_psi = [-sin psi, cos psi, 0]`` and
    ``b2 = b3 x b1``, as printed (``psi`` is then exactly the Z-Y-X yaw of ``R``).  Deviation:
    eq. (6) divides by zero when ``b3`` is parallel to ``y_psi`` (rolled by 90 deg).  When
    ``||y_psi x b3|| < HEADING_CROSS_EPS`` the frame is built from the heading axis
    ``x_psi = [cos psi, sin psi, 0]`` instead: ``b2 = (b3 x x_psi) / ||b3 x x_psi||``,
    ``b1 = b2 x b3``.  In that region ``||b3 x x_psi|| >= sqrt(1 - 0.1**2)``, so no division by
    a small number happens anywhere on SO(3), and both constructions agree on which way b1
    points (towards +x_psi).

    Parameters
    ----------
    t : (3,) casadi vector
        Thrust direction (any length).
    psi : casadi.SX
        Yaw (rad).
    """
    b3 = thrust_axis(t)
    c, s = ca.cos(psi), ca.sin(psi)
    y_psi = ca.vertcat(-s, c, 0)
    x_psi = ca.vertcat(c, s, 0)
    eps2 = HEADING_CROSS_EPS**2
    a = ca.cross(y_psi, b3)
    na2 = ca.sumsqr(a)  # squared norms: finite derivatives of both branches everywhere
    b1_main = a / ca.sqrt(ca.fmax(na2, eps2))
    b = ca.cross(b3, x_psi)
    b2_alt = b / ca.sqrt(ca.fmax(ca.sumsqr(b), eps2))
    b1_alt = ca.cross(b2_alt, b3)
    b1 = ca.if_else(na2 >= eps2, b1_main, b1_alt)
    return ca.horzcat(b1, ca.cross(b3, b1), b3)


def flat_rotation(a, psi):
    """Attitude ``R = [b1 b2 b3]`` of acceleration ``a`` and yaw ``psi``: :func:`heading_frame`
    of ``t = a + g n3`` (Bena et al. 2022, eq. (6) form).

    Parameters
    ----------
    a : (3,) casadi vector
        Inertial acceleration (m/s^2).
    psi : casadi.SX
        Yaw (rad).
    """
    return heading_frame(a + ca.vertcat(0, 0, GRAVITY), psi)


def _time_derivative(expr, z, dz):
    """``d expr / dt`` along ``z' = dz`` (symbolic chain rule): one forward directional
    derivative (``jtimes``), not the whole Jacobian times ``dz`` -- the same numbers (to
    2e-15 relative on random flat outputs, ``tests/plant/test_plant_flatness.py``) in a quarter of
    the instructions (omega and its derivative: 3815 -> 903; the Bee++ cascaded step with
    flatness feedforward 4696 -> about 1800), which is most of a flight's cost."""
    return ca.reshape(ca.jtimes(ca.vec(expr), z, dz), expr.shape[0], expr.shape[1])


def flat_outputs_to_state(flat, yaw, mass, J):
    """``(q, omega, domega, thrust, torque)`` of the flat outputs (module docstring).

    Parameters
    ----------
    flat : (15,) casadi vector
        ``[p, v, a, j, s]`` (inertial, SI).
    yaw : (3,) casadi vector
        ``[psi, psi', psi'']``.
    mass : float
        Mass (kg).
    J : (3, 3) array
        Inertia (kg m^2).
    """
    a, j, s = flat[6:9], flat[9:12], flat[12:15]
    psi, dpsi, ddpsi = yaw[0], yaw[1], yaw[2]
    R = flat_rotation(a, psi)
    Rdot = _time_derivative(R, ca.vertcat(a, psi), ca.vertcat(j, dpsi))
    omega = vee(R.T @ Rdot)
    domega = _time_derivative(omega, ca.vertcat(a, j, psi, dpsi), ca.vertcat(j, s, dpsi, ddpsi))
    thrust = mass * ca.norm_2(a + ca.vertcat(0, 0, GRAVITY))
    torque = J @ domega + ca.cross(omega, J @ omega)
    return quat_from_rotation_matrix(R), omega, domega, thrust, torque


@lru_cache(maxsize=32)
def _flat_function(mass: float, J: tuple) -> ca.Function:
    flat = ca.SX.sym("flat", FLAT_DIM)
    yaw = ca.SX.sym("yaw", YAW_DIM)
    Jm = ca.DM(np.array(J).reshape(3, 3))
    outs = flat_outputs_to_state(flat, yaw, mass, Jm)
    return ca.Function("flatness", [flat, yaw], list(outs), ["flat", "yaw"],
                       ["q", "omega", "domega", "thrust", "torque"])


def flat_function(robot) -> ca.Function:
    """``Function('flatness', [flat (15), yaw (3)], [q, omega, domega, thrust, torque])``.

    ``flat = [p, v, a, j, s]`` (inertial, SI), ``yaw = [psi, psi', psi'']``; ``omega`` and
    ``domega`` are body-frame, ``thrust`` in N along b3, ``torque`` body-frame N m.  Only mass and
    inertia of ``robot`` enter.

    Parameters
    ----------
    robot : plant.Robot
        Its mass and inertia enter (cached per value).
    """
    return _flat_function(float(robot.mass), tuple(np.asarray(robot.inertia, float).ravel()))


@dataclasses.dataclass(frozen=True)
class FlatInputs:
    """Flat-output feedforward along a reference, one row per sample (K, .).

    Attributes
    ----------
    quaternion : (K, 4) ndarray
        Attitude ``[w, x, y, z]``.
    angular_velocity, angular_acceleration : (K, 3) ndarray
        Body rates (rad/s) and their derivative (rad/s^2).
    thrust : (K,) ndarray
        Thrust along b3 (N).
    torque : (K, 3) ndarray
        Body torque (N m).
    """

    quaternion: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray

    @property
    def command(self) -> np.ndarray:
        """(K, 4) commands ``[f, tau]`` (``plant.signals`` layout)."""
        return np.column_stack([self.thrust, self.torque])


@lru_cache(maxsize=1)
def _ref_yaw_function() -> ca.Function:
    r = ca.SX.sym("r", REF_DIM)
    return ca.Function("ref_yaw", [r], [ca.vertcat(*resolve_yaw(r, r[REF_POS]))])


def flat_inputs(robot, ref_samples: np.ndarray) -> FlatInputs:
    """Evaluate :func:`flat_function` on reference samples (K, 22), vectorized.

    The yaw comes from :func:`plant.signals.resolve_yaw` at the reference position (for a
    pointing reference: eq. (20) with zero yaw derivatives).

    Parameters
    ----------
    robot : plant.Robot
        The robot (mass, inertia).
    ref_samples : (K, 22) ndarray
        Reference samples in the layout of :mod:`plant.signals`.
    """
    R = np.asarray(ref_samples, dtype=float)
    if R.ndim != 2 or R.shape[1] != REF_DIM or not np.all(np.isfinite(R)):
        raise InvalidInput(f"ref_samples must be a finite (K, {REF_DIM}) array, got {R.shape}")
    K = R.shape[0]
    yaw = np.array(_ref_yaw_function().map(K)(R.T))
    outs = flat_function(robot).map(K)(R[:, : REF_SNAP.stop].T, yaw)
    q, w, dw, f, tau = (np.array(o).T for o in outs)
    return FlatInputs(q, w, dw, f.ravel(), tau)
