"""Analytic flight references of Bena et al. 2022 (Sec. IV) in the layout of plant.signals.

Position references (:func:`hover`, :func:`infinity`) carry the desired position with its
derivatives up to snap; yaw references (:func:`yaw_steps`, :func:`yaw_sine`,
:func:`yaw_pointing`) carry the desired yaw with two derivatives (and, for pointing, the flag
and the point of eq. 20).  Every position reference, and every ``PiecewisePolynomial`` of
dimension 3 or 4, offers

* ``reference_samples(t) -> (K, 22)`` (``plant.signals.REF_DIM``),
* ``initial_position() -> (3,)`` and ``initial_yaw() -> float``,

which is all the simulator needs (duck typing: the simulator never imports trajgen).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import casadi as ca
import numpy as np

from plant import signals
from trajgen._validate import as_times

#: Number of position derivatives carried (position .. snap).
POSITION_DERIVATIVES = 5


class YawReference(Protocol):
    """What a yaw reference offers."""

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:  # (K, 3): psi, dpsi, ddpsi
        ...

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:  # (K, 4): flag, r_p
        ...

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float: ...


def _times(t: np.ndarray | float) -> np.ndarray:
    tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    if not np.all(np.isfinite(tt)):
        raise ValueError("t: contains non-finite values")
    return tt


def _vector3(value: object, name: str) -> np.ndarray:
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a 3-vector of numbers, got {value!r}") from None
    if v.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: contains non-finite values")
    return v


def _finite(value: object, name: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return v


# ---------------------------------------------------------------------- yaw references
@dataclass(frozen=True)
class YawConstant:
    """Constant yaw ``angle`` (rad)."""

    angle: float = 0.0

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.angle
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        return float(self.angle)


@dataclass(frozen=True)
class YawSteps:
    """Piecewise-constant yaw: ``angles[i]`` from ``times[i]`` on (``angles[0]`` before)."""

    times: np.ndarray
    angles: np.ndarray

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        i = np.clip(np.searchsorted(self.times, tt, side="right") - 1, 0, self.times.size - 1)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.angles[i]
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        return float(self.yaw_samples(np.array([t0]))[0, 0])


@dataclass(frozen=True)
class YawSine:
    """``psi_d(t) = A sin(omega t)`` (Bena et al. 2022, eq. 19, with A = pi/4, omega = 4 rad/s)."""

    amplitude: float = np.pi / 4
    omega: float = 4.0

    def yaw_derivatives(self, t: np.ndarray, count: int = 5) -> np.ndarray:
        """Exact derivatives 0..count-1 of eq. 19, shape (K, count)."""
        tt = _times(t)
        k = np.arange(count)
        return self.amplitude * self.omega**k * np.sin(self.omega * tt[:, None] + k * np.pi / 2)

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        return self.yaw_derivatives(t, 3)

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        return float(self.yaw_samples(np.array([t0]))[0, 0])


@dataclass(frozen=True)
class YawPointing:
    """Point b1 at ``point`` from ``t_on`` on (Bena et al. 2022, eq. 20).

    The yaw itself is computed by the controller from the *measured* position with
    :func:`plant.signals.pointing_yaw` (via ``resolve_yaw``); this reference sets the pointing
    flag (1.0 from ``t_on``, 0.0 before) and carries the point.  Its yaw channel holds
    ``yaw_before`` with zero derivatives (used before ``t_on``).
    """

    point: np.ndarray
    t_on: float = 0.0
    yaw_before: float = 0.0

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.yaw_before
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        out = np.zeros((tt.size, 4))
        out[:, 0] = (tt >= self.t_on).astype(float)
        out[:, 1:] = self.point
        return out

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        if t0 < self.t_on:
            return float(self.yaw_before)
        p = np.asarray(position, dtype=float)
        if np.allclose(p[:2], self.point[:2]):
            return float(self.yaw_before)  # eq. 20 undefined above the point: keep yaw_before
        return float(signals.pointing_yaw(ca.DM(p), ca.DM(self.point)))


def yaw_steps(times: np.ndarray, angles: np.ndarray) -> YawSteps:
    """Piecewise-constant yaw reference: ``angles[i]`` (rad) from ``times[i]`` (s) on."""
    t = as_times(times, "times")
    try:
        a = np.array(angles, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"angles: must be numbers, got {angles!r}") from None
    if a.shape != t.shape:
        raise ValueError(f"angles: has shape {a.shape} but times has shape {t.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("angles: contains non-finite values")
    t.setflags(write=False)
    a.setflags(write=False)
    return YawSteps(t, a)


def yaw_sine(amplitude: float = np.pi / 4, omega: float = 4.0) -> YawSine:
    """``psi_d = amplitude * sin(omega t)`` (Bena et al. 2022, eq. 19)."""
    return YawSine(_finite(amplitude, "amplitude"), _finite(omega, "omega"))


def yaw_pointing(point: np.ndarray, t_on: float = 0.0, yaw_before: float = 0.0) -> YawPointing:
    """Yaw pointing at ``point`` (m) from ``t_on`` (s) on (Bena et al. 2022, eq. 20)."""
    p = _vector3(point, "point")
    p.setflags(write=False)
    return YawPointing(p, _finite(t_on, "t_on"), _finite(yaw_before, "yaw_before"))


@dataclass(frozen=True)
class _DuckYaw:
    """Adapter for an object with only ``yaw_samples(t)``: no pointing, yaw at t0 first."""

    inner: object

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.inner.yaw_samples(_times(t)), dtype=float).reshape(-1, 3)

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        if hasattr(self.inner, "pointing_samples"):
            return np.asarray(self.inner.pointing_samples(_times(t)), float).reshape(-1, 4)
        return np.zeros((_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        return float(self.yaw_samples(np.array([t0]))[0, 0])


def as_yaw_reference(yaw: object) -> YawReference:
    """A number (rad) becomes :class:`YawConstant`; a yaw reference passes through."""
    if hasattr(yaw, "yaw_samples"):
        if hasattr(yaw, "pointing_samples") and hasattr(yaw, "initial_yaw"):
            return yaw  # type: ignore[return-value]
        return _DuckYaw(yaw)
    if isinstance(yaw, bool):
        raise ValueError(f"yaw: must be a number (rad) or a yaw reference, got {yaw!r}")
    try:
        return YawConstant(_finite(yaw, "yaw"))
    except ValueError:
        raise ValueError(f"yaw: must be a number (rad) or a yaw reference, got {yaw!r}") from None


# ---------------------------------------------------------------------- assembly
def assemble(t: np.ndarray, position: np.ndarray, yaw: YawReference) -> np.ndarray:
    """Reference samples (K, 22) from position derivatives (5, K, 3) and a yaw reference."""
    tt = _times(t)
    out = np.zeros((tt.size, signals.REF_DIM))
    for k, sl in enumerate(
        (signals.REF_POS, signals.REF_VEL, signals.REF_ACC, signals.REF_JERK, signals.REF_SNAP)
    ):
        out[:, sl] = position[k]
    out[:, signals.REF_YAW : signals.REF_YAW_ACC + 1] = yaw.yaw_samples(tt)
    ps = yaw.pointing_samples(tt)
    out[:, signals.REF_POINTING] = ps[:, 0]
    out[:, signals.REF_POINT] = ps[:, 1:]
    return out


@dataclass(frozen=True)
class _PositionReference:
    yaw: YawReference = field(default_factory=YawConstant)

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:  # (5, K, 3)
        raise NotImplementedError

    def reference_samples(self, t: np.ndarray) -> np.ndarray:
        """Samples (K, 22) in the layout of :mod:`plant.signals`."""
        tt = _times(t)
        return assemble(tt, self.position_derivatives(tt), self.yaw)

    def initial_position(self) -> np.ndarray:
        return self.position_derivatives(np.zeros(1))[0, 0].copy()

    def initial_yaw(self) -> float:
        return float(self.yaw.initial_yaw(self.initial_position(), 0.0))


@dataclass(frozen=True)
class Hover(_PositionReference):
    """Hold ``position`` (m) with the given yaw reference."""

    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.15]))

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        out = np.zeros((POSITION_DERIVATIVES, tt.size, 3))
        out[0] = self.position
        return out


@dataclass(frozen=True)
class Infinity(_PositionReference):
    """The infinity path ``[0, a_y sin(w t), a_z sin(2 w t) + z0]`` (Bena et al. 2022, eq. 21:
    a_y = 0.1 m, a_z = 0.05 m, z0 = 0.15 m, w = 1 rad/s), with exact derivatives to snap."""

    omega: float = 1.0
    center: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.15]))
    amplitudes: tuple[float, float] = (0.1, 0.05)

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:
        tt = _times(t)
        k = np.arange(POSITION_DERIVATIVES)[:, None]
        w = self.omega
        out = np.zeros((POSITION_DERIVATIVES, tt.size, 3))
        out[:, :, 1] = self.amplitudes[0] * w**k * np.sin(w * tt[None, :] + k * np.pi / 2)
        out[:, :, 2] = (
            self.amplitudes[1] * (2 * w) ** k * np.sin(2 * w * tt[None, :] + k * np.pi / 2)
        )
        out[0] += self.center
        return out


def hover(position: np.ndarray = (0.0, 0.0, 0.15), yaw: object = 0.0) -> Hover:
    """Hover at ``position`` (m; Bena et al. hover at [0, 0, 15] cm) with ``yaw`` (rad or a yaw
    reference)."""
    p = _vector3(position, "position")
    p.setflags(write=False)
    return Hover(yaw=as_yaw_reference(yaw), position=p)


def infinity(
    yaw: object = 0.0,
    omega: float = 1.0,
    *,
    center: np.ndarray = (0.0, 0.0, 0.15),
    amplitudes: tuple[float, float] = (0.1, 0.05),
) -> Infinity:
    """Infinity path of Bena et al. 2022, eq. 21, ``r_d = [0, 0.1 sin(wt), 0.05 sin(2wt)+0.15]``
    m; ``omega`` (rad/s, 1 in the paper) makes it more aggressive."""
    w = _finite(omega, "omega")
    if w <= 0:
        raise ValueError(f"omega: must be positive, got {omega!r}")
    c = _vector3(center, "center")
    c.setflags(write=False)
    a = tuple(_finite(v, "amplitudes") for v in amplitudes)
    if len(a) != 2:
        raise ValueError(f"amplitudes: expected (a_y, a_z), got {amplitudes!r}")
    return Infinity(yaw=as_yaw_reference(yaw), omega=w, center=c, amplitudes=a)  # type: ignore


def reference_from_polynomial(traj, t: np.ndarray) -> np.ndarray:
    """Reference samples (K, 22) of a PiecewisePolynomial of dimension 3 or 4 (held at rest
    outside its time span)."""
    traj._check_reference_dim()
    tt = _times(t)
    der = traj.derivative_samples(tt, POSITION_DERIVATIVES)  # (5, K, D)
    out = assemble(tt, der[:, :, :3], YawConstant(0.0))
    if traj.dim == 4:
        out[:, signals.REF_YAW : signals.REF_YAW_ACC + 1] = der[:3, :, 3].T
    return out
