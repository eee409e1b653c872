"""Yaw references of Bena et al. 2022 (Sec. IV): steps, sine (eq. 19), pointing (eq. 20).

Re-exported by :mod:`trajgen.references` (import them from there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import signals
from trajgen._validate import as_finite, as_sample_times, as_times, as_vector3


class YawReference(Protocol):
    """What a yaw reference offers."""

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        """Desired yaw (rad) and its first two derivatives at times ``t``: (K, 3).

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        """
        ...

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        """Pointing flag (0 or 1) and look-at point (m) of eq. 20 at times ``t``: (K, 4).

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        """
        ...

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        """Yaw (rad) at ``t0`` for a robot at ``position`` (the simulator's default start).

        Parameters
        ----------
        position : (3,) array
            Robot position (m) at the start.
        t0 : float
            Start time (s).
        """
        ...


# ---------------------------------------------------------------------- yaw references
@dataclass(frozen=True)
class YawConstant:
    """Constant yaw ``angle`` (rad).

    Attributes
    ----------
    angle : float
        Yaw (rad).
    """

    angle: float = 0.0

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.yaw_samples`."""
        tt = as_sample_times(t)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.angle
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.pointing_samples`."""
        return np.zeros((as_sample_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        """As :meth:`~trajgen.yaw_references.YawReference.initial_yaw`."""
        return float(self.angle)


@dataclass(frozen=True)
class YawSteps:
    """Piecewise-constant yaw: ``angles[i]`` from ``times[i]`` on (``angles[0]`` before).

    Attributes
    ----------
    times : (N,) array
        Times the set points start (s), increasing.
    angles : (N,) array
        Set points (rad).
    """

    times: np.ndarray
    angles: np.ndarray

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.yaw_samples`."""
        tt = as_sample_times(t)
        i = np.clip(np.searchsorted(self.times, tt, side="right") - 1, 0, self.times.size - 1)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.angles[i]
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.pointing_samples`."""
        return np.zeros((as_sample_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        """As :meth:`~trajgen.yaw_references.YawReference.initial_yaw`."""
        return float(self.yaw_samples(np.array([t0]))[0, 0])


@dataclass(frozen=True)
class YawSine:
    """``psi_d(t) = A sin(omega t)`` (Bena et al. 2022, eq. 19, with A = pi/4, omega = 4 rad/s).

    Attributes
    ----------
    amplitude : float
        A (rad).
    omega : float
        Angular frequency (rad/s).
    """

    amplitude: float = np.pi / 4
    omega: float = 4.0

    def yaw_derivatives(self, t: np.ndarray, count: int = 5) -> np.ndarray:
        """Exact derivatives 0..count-1 of eq. 19 (:func:`plant.signals.sine_yaw_derivatives`).

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        count : int
            Number of derivatives.

        Returns
        -------
        numpy.ndarray
            (K, count).
        """
        from plant.signals import sine_yaw_derivatives

        return sine_yaw_derivatives(as_sample_times(t), self.amplitude, self.omega, count)

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.yaw_samples`."""
        return self.yaw_derivatives(t, 3)

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.pointing_samples`."""
        return np.zeros((as_sample_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        """As :meth:`~trajgen.yaw_references.YawReference.initial_yaw`."""
        return float(self.yaw_samples(np.array([t0]))[0, 0])


@dataclass(frozen=True)
class YawPointing:
    """Point b1 at ``point`` from ``t_on`` on (Bena et al. 2022, eq. 20).

    The yaw itself is computed by the controller from the *measured* position with
    :func:`plant.signals.pointing_yaw` (via ``resolve_yaw``); this reference sets the pointing
    flag (1.0 from ``t_on``, 0.0 before) and carries the point.  Its yaw channel holds
    ``yaw_before`` with zero derivatives (used before ``t_on``).

    Attributes
    ----------
    point : (3,) array
        Look-at point (m).
    t_on : float
        Time pointing starts (s).
    yaw_before : float
        Yaw held before ``t_on`` (rad).
    """

    point: np.ndarray
    t_on: float = 0.0
    yaw_before: float = 0.0

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.yaw_samples`."""
        tt = as_sample_times(t)
        out = np.zeros((tt.size, 3))
        out[:, 0] = self.yaw_before
        return out

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`~trajgen.yaw_references.YawReference.pointing_samples`."""
        tt = as_sample_times(t)
        out = np.zeros((tt.size, 4))
        out[:, 0] = (tt >= self.t_on).astype(float)
        out[:, 1:] = self.point
        return out

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        """As :meth:`~trajgen.yaw_references.YawReference.initial_yaw`; directly above the
        point, where eq. 20 is undefined, ``yaw_before``."""
        if t0 < self.t_on:
            return float(self.yaw_before)
        p = np.asarray(position, dtype=float)
        if np.allclose(p[:2], self.point[:2]):
            return float(self.yaw_before)  # eq. 20 undefined above the point: keep yaw_before
        return float(signals.pointing_yaw(ca.DM(p), ca.DM(self.point)))


def yaw_steps(times: np.ndarray, angles: np.ndarray) -> YawSteps:
    """Piecewise-constant yaw reference: ``angles[i]`` (rad) from ``times[i]`` (s) on.

    Parameters
    ----------
    times : (M,) array_like
        Strictly increasing switching times (s); ``angles[0]`` also holds before ``times[0]``.
    angles : (M,) array_like
        Yaw (rad) from each switching time on (yaw derivatives are zero).

    Returns
    -------
    YawSteps
        A yaw reference for :func:`hover` or :func:`infinity`.
    """
    t = as_times(times, "times", min_size=1)  # one entry: a constant yaw
    try:
        a = np.array(angles, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"angles: must be numbers, got {angles!r}") from None
    if a.shape != t.shape:
        raise InvalidInput(f"angles: has shape {a.shape} but times has shape {t.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInput("angles: contains non-finite values")
    t.setflags(write=False)
    a.setflags(write=False)
    return YawSteps(t, a)


def yaw_sine(amplitude: float = np.pi / 4, omega: float = 4.0) -> YawSine:
    """``psi_d = amplitude * sin(omega t)`` (Bena et al. 2022, eq. 19).

    Parameters
    ----------
    amplitude : float
        Yaw amplitude (rad); pi/4 in the paper.
    omega : float
        Angular frequency (rad/s); 4 in the paper.

    Returns
    -------
    YawSine
        A yaw reference with its exact derivatives.
    """
    return YawSine(as_finite(amplitude, "amplitude"), as_finite(omega, "omega"))


def yaw_pointing(point: np.ndarray, t_on: float = 0.0, yaw_before: float = 0.0) -> YawPointing:
    """Yaw pointing at ``point`` (m) from ``t_on`` (s) on (Bena et al. 2022, eq. 20).

    Parameters
    ----------
    point : (3,) array_like
        Look-at point (m); the yaw is computed by the controller from the measured position.
    t_on : float
        Time (s) from which pointing is on.
    yaw_before : float
        Yaw (rad) held before ``t_on`` (and directly above the point, where eq. 20 is undefined).

    Returns
    -------
    YawPointing
    """
    p = as_vector3(point, "point")
    p.setflags(write=False)
    return YawPointing(p, as_finite(t_on, "t_on"), as_finite(yaw_before, "yaw_before"))


@dataclass(frozen=True)
class _DuckYaw:
    """Adapter for an object with only ``yaw_samples(t)``: no pointing, yaw at t0 first."""

    inner: object

    def yaw_samples(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.inner.yaw_samples(as_sample_times(t)), dtype=float).reshape(-1, 3)

    def pointing_samples(self, t: np.ndarray) -> np.ndarray:
        if hasattr(self.inner, "pointing_samples"):
            return np.asarray(self.inner.pointing_samples(as_sample_times(t)), float).reshape(-1, 4)
        return np.zeros((as_sample_times(t).size, 4))

    def initial_yaw(self, position: np.ndarray, t0: float = 0.0) -> float:
        return float(self.yaw_samples(np.array([t0]))[0, 0])


def as_yaw_reference(yaw: object) -> YawReference:
    """A number (rad) becomes :class:`YawConstant`; a yaw reference passes through.

    Parameters
    ----------
    yaw : float or yaw reference
        A constant yaw (rad) or an object with ``yaw_samples``/``pointing_samples``/``initial_yaw``.
    """
    if hasattr(yaw, "yaw_samples"):
        if hasattr(yaw, "pointing_samples") and hasattr(yaw, "initial_yaw"):
            return yaw  # type: ignore[return-value]
        return _DuckYaw(yaw)
    if isinstance(yaw, bool):
        raise InvalidInput(f"yaw: must be a number (rad) or a yaw reference, got {yaw!r}")
    try:
        return YawConstant(as_finite(yaw, "yaw"))
    except ValueError:
        raise InvalidInput(
            f"yaw: must be a number (rad) or a yaw reference, got {yaw!r}"
        ) from None
