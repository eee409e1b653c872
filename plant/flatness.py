"""Differential flatness of the rigid body: from position and yaw to attitude, rates and inputs.

For the rigid body of Bena et al. 2022, eq. (3) (thrust along b3), the flat outputs are the
position ``p`` and the yaw ``psi``.  Given ``p`` with derivatives up to snap and ``psi`` with two
derivatives:

- ``t = a + g n3``, thrust ``f = m |t|``, ``b3 = t / |t|``;
- ``b1 = (y_c x b3) / |y_c x b3|`` with ``y_c = [-sin psi, cos psi, 0]``, ``b2 = b3 x b1``
  (the same construction as the desired attitude of Bena et al. 2022, eq. (6), which makes ``psi``
  exactly the Z-Y-X yaw of the attitude);
- ``omega = vee(R^T R')`` and its derivative, where the time derivatives are taken
  symbolically by CasADi along the jet ``(a, psi) -> (j, psi')`` and
  ``(a, j, psi, psi') -> (j, s, psi', psi'')`` -- no hand-derived rate formula;
- torque ``tau = J omega' + omega x J omega`` (Euler's equation, eq. (3) line 4, solved for tau).

The map is singular only in free fall (``t = 0``) or when b3 is horizontal along y_c.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import casadi as ca
import numpy as np

from plant.quaternion import quat_from_rotation_matrix, vee
from plant.signals import GRAVITY, REF_DIM, REF_POS, REF_SNAP, resolve_yaw

FLAT_DIM = 15
YAW_DIM = 3


def flat_rotation(a, psi):
    """Attitude ``R = [b1 b2 b3]`` of acceleration ``a`` and yaw ``psi`` (Bena eq. (6) form)."""
    t = a + ca.vertcat(0, 0, GRAVITY)
    b3 = t / ca.sqrt(ca.sumsqr(t) + 1e-300)
    yc = ca.vertcat(-ca.sin(psi), ca.cos(psi), 0)
    b1 = ca.cross(yc, b3)
    b1 = b1 / ca.sqrt(ca.sumsqr(b1) + 1e-300)
    b2 = ca.cross(b3, b1)
    return ca.horzcat(b1, b2, b3)


def _time_derivative(expr, z, dz):
    """``d expr / dt`` along ``z' = dz`` (symbolic chain rule)."""
    return ca.reshape(ca.jacobian(ca.vec(expr), z) @ dz, expr.shape[0], expr.shape[1])


def flat_outputs_to_state(flat, yaw, mass, J):
    """``(q, omega, domega, thrust, torque)`` of the flat outputs (module docstring)."""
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
    """
    return _flat_function(float(robot.mass), tuple(np.asarray(robot.inertia, float).ravel()))


@dataclasses.dataclass(frozen=True)
class FlatInputs:
    """Flat-output feedforward along a reference, one row per sample (K, .)."""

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
    """
    R = np.asarray(ref_samples, dtype=float)
    if R.ndim != 2 or R.shape[1] != REF_DIM or not np.all(np.isfinite(R)):
        raise ValueError(f"ref_samples must be a finite (K, {REF_DIM}) array, got {R.shape}")
    K = R.shape[0]
    yaw = np.array(_ref_yaw_function().map(K)(R.T))
    outs = flat_function(robot).map(K)(R[:, : REF_SNAP.stop].T, yaw)
    q, w, dw, f, tau = (np.array(o).T for o in outs)
    return FlatInputs(q, w, dw, f.ravel(), tau)
