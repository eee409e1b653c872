"""Input checking and scaling shared by the stability tools (not public)."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant.quaternion import quat_from_axis_angle

#: Most RK4 steps one simulated trajectory may take (the default horizons need about 1 000): a
#: loop whose slowest time constant is this far from its fastest is too slow to analyse by
#: simulation, and is refused in one line instead of exhausting the memory.
MAX_STEPS = 20_000


class TooSlowToAnalyse(InvalidInput):
    """A loop whose time scales are too far apart to be simulated in bounded time and memory."""


def check_steps(what: str, n_steps: int, max_steps: int, why: str) -> None:
    """Refuse ``n_steps`` RK4 steps above ``max_steps``, saying what and why in one line."""
    if n_steps > max_steps:
        raise TooSlowToAnalyse(
            f"{what} would need {n_steps:.3g} RK4 steps (limit {max_steps}): {why}; the loop "
            "is too slow to analyse by simulation (check the gains, e.g. a tiny kw leaves the "
            "attitude loop almost undamped)"
        )


def as_matrix(name: str, value: object) -> np.ndarray:
    """A (3, 3) float matrix from a (3, 3) array or a (3,) diagonal; ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a (3, 3) array or a (3,) diagonal of numbers, "
                               f"got {value!r}") from None
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise InvalidInput(
            f"{name} must be a (3, 3) array or a (3,) diagonal, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{name} contains non-finite entries")
    return arr


def check_inertia(J: np.ndarray) -> None:
    """An inertia must be symmetric positive definite (a physical rigid body)."""
    if not np.allclose(J, J.T, rtol=1e-9, atol=1e-12 * np.abs(J).max()):
        raise InvalidInput("J must be symmetric (an inertia matrix)")
    if np.linalg.eigvalsh(J).min() <= 0:
        raise InvalidInput("J must be positive definite (an inertia matrix)")


def check_invertible(name: str, K: np.ndarray) -> None:
    """``K`` must be invertible (eq. 15 uses K_q^-1)."""
    if np.linalg.cond(K) > 1e12:
        raise InvalidInput(
            f"{name} must be invertible (condition number {np.linalg.cond(K):.3g})"
        )


def rate_scale(J: np.ndarray, Kq: np.ndarray, Kw: np.ndarray) -> float:
    """Characteristic angular rate (rad/s) of the attitude loop, used to nondimensionalize.

    The larger of sqrt(|eig(J^-1 K_q)|) and |eig(J^-1 K_w)|: the natural frequency of the
    proportional loop and the bandwidth of the rate loop.  Inertias ~1e-9 kg m^2 and torques
    ~1e-7 N m give rates of 1e1..1e3 rad/s; residuals are divided by this so that solver
    tolerances mean the same thing for every robot.
    """
    Jinv = np.linalg.inv(J)
    a = np.sqrt(np.abs(np.linalg.eigvals(Jinv @ Kq)).max())
    b = np.abs(np.linalg.eigvals(Jinv @ Kw)).max()
    s = float(max(a, b))
    return s if s > 0 and np.isfinite(s) else 1.0


@lru_cache(maxsize=1)
def _axis_angle_function() -> ca.Function:
    axis, angle = ca.SX.sym("axis", 3), ca.SX.sym("angle")
    return ca.Function("axis_angle", [axis, angle], [quat_from_axis_angle(axis, angle)])


def axis_angle_quaternions(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions (K, 4) of rotations by ``angle`` (K,) about unit ``axis`` (K, 3), by
    :func:`plant.quaternion.quat_from_axis_angle` mapped over the samples (one CasADi call)."""
    axis = np.asarray(axis, float).reshape(-1, 3)
    angle = np.asarray(angle, float).reshape(1, -1)
    return np.array(_axis_angle_function().map(axis.shape[0])(axis.T, angle).full()).T
