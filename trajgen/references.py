"""Analytic flight references of Bena et al. 2022 (Sec. IV) in the layout of plant.signals.

Position references (:func:`hover`, :func:`infinity`) carry the desired position with its
derivatives up to snap; yaw references (:func:`yaw_steps`, :func:`yaw_sine`,
:func:`yaw_pointing`) carry the desired yaw with two derivatives (and, for pointing, the flag
and the point of eq. 20).  Every position reference, and every ``PiecewisePolynomial`` of
dimension 3 or 4, offers

* ``reference_samples(t) -> (K, 22)`` (``plant.signals.REF_DIM``),
* ``initial_position() -> (3,)`` and ``initial_yaw() -> float``,

which is all the simulator needs (duck typing: the simulator never imports trajgen).
The yaw references live in :mod:`trajgen.yaw_references` and are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from microflight import InvalidInput
from plant import signals
from trajgen._validate import as_finite, as_sample_times, as_vector3
from trajgen.yaw_references import (  # noqa: F401  (re-exported: the public yaw references)
    YawConstant,
    YawPointing,
    YawReference,
    YawSine,
    YawSteps,
    as_yaw_reference,
    yaw_pointing,
    yaw_sine,
    yaw_steps,
)

#: Number of position derivatives carried (position .. snap).
POSITION_DERIVATIVES = 5


# ---------------------------------------------------------------------- assembly
def assemble(t: np.ndarray, position: np.ndarray, yaw: YawReference) -> np.ndarray:
    """Reference samples (K, 22) from position derivatives (5, K, 3) and a yaw reference.

    Parameters
    ----------
    t : (K,) array
        Times (s).
    position : (5, K, 3) array
        Position and its derivatives up to snap.
    yaw : YawReference
        The yaw reference.
    """
    tt = as_sample_times(t)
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

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:
        """Desired position and its derivatives up to snap at times ``t``: (5, K, 3).

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        """
        raise NotImplementedError

    def reference_samples(self, t: np.ndarray) -> np.ndarray:
        """Samples (K, 22) in the layout of :mod:`plant.signals`."""
        tt = as_sample_times(t)
        return assemble(tt, self.position_derivatives(tt), self.yaw)

    def initial_position(self) -> np.ndarray:
        """Desired position (3,) at t = 0 (the simulator's default start)."""
        return self.position_derivatives(np.zeros(1))[0, 0].copy()

    def initial_yaw(self) -> float:
        """Desired yaw (rad) at t = 0 at the initial position (the simulator's default start)."""
        return float(self.yaw.initial_yaw(self.initial_position(), 0.0))


@dataclass(frozen=True)
class Hover(_PositionReference):
    """Hold ``position`` (m) with the given yaw reference.

    Attributes
    ----------
    yaw : YawReference
        Yaw reference (constant 0 by default).
    position : (3,) array
        Held position (m).
    """

    position: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.15]))

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:
        tt = as_sample_times(t)
        out = np.zeros((POSITION_DERIVATIVES, tt.size, 3))
        out[0] = self.position
        return out


@dataclass(frozen=True)
class Infinity(_PositionReference):
    """The infinity path ``[0, a_y sin(w t), a_z sin(2 w t) + z0]`` (Bena et al. 2022, eq. 21:
    a_y = 0.1 m, a_z = 0.05 m, z0 = 0.15 m, w = 1 rad/s), with exact derivatives to snap.

    Attributes
    ----------
    yaw : YawReference
        Yaw reference.
    omega : float
        Angular frequency w (rad/s).
    center : (3,) array
        Centre of the path (m); z0 is its altitude.
    amplitudes : (float, float)
        ``a_y`` and ``a_z`` (m).
    """

    omega: float = 1.0
    center: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.15]))
    amplitudes: tuple[float, float] = (0.1, 0.05)

    def position_derivatives(self, t: np.ndarray) -> np.ndarray:
        tt = as_sample_times(t)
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
    """Hover at ``position`` (m; Bena et al. hover at [0, 0, 15] cm) with ``yaw``.

    Parameters
    ----------
    position : (3,) array_like
        Hover point (m).
    yaw : float or yaw reference
        A constant yaw (rad) or :func:`yaw_steps`, :func:`yaw_sine`, :func:`yaw_pointing` (or
        any object with ``yaw_samples(t)``).

    Returns
    -------
    Hover
        A reference for ``plant.simulate``.
    """
    p = as_vector3(position, "position")
    p.setflags(write=False)
    return Hover(yaw=as_yaw_reference(yaw), position=p)


def infinity(
    yaw: object = 0.0,
    omega: float = 1.0,
    *,
    center: np.ndarray = (0.0, 0.0, 0.15),
    amplitudes: tuple[float, float] = (0.1, 0.05),
) -> Infinity:
    """Infinity path of Bena et al. 2022, eq. 21, ``r_d = [0, 0.1 sin(wt), 0.05 sin(2wt)+0.15]`` m.

    Parameters
    ----------
    yaw : float or yaw reference
        As for :func:`hover`.
    omega : float
        Angular frequency (rad/s, 1 in the paper); larger makes the path more aggressive.
    center : (3,) array_like
        Centre of the figure (m).
    amplitudes : (a_y, a_z)
        Lateral and vertical amplitudes (m).

    Returns
    -------
    Infinity
        A reference for ``plant.simulate`` with exact derivatives up to snap.
    """
    w = as_finite(omega, "omega")
    if w <= 0:
        raise InvalidInput(f"omega: must be positive, got {omega!r}")
    c = as_vector3(center, "center")
    c.setflags(write=False)
    a = tuple(as_finite(v, "amplitudes") for v in amplitudes)
    if len(a) != 2:
        raise InvalidInput(f"amplitudes: expected (a_y, a_z), got {amplitudes!r}")
    return Infinity(yaw=as_yaw_reference(yaw), omega=w, center=c, amplitudes=a)  # type: ignore


def reference_from_polynomial(traj, t: np.ndarray) -> np.ndarray:
    """Reference samples (K, 22) of a PiecewisePolynomial of dimension 3 or 4 (held at rest
    outside its time span).

    Parameters
    ----------
    traj : PiecewisePolynomial
        Dimension 3 (x, y, z) or 4 (with yaw).
    t : (K,) array
        Times (s).
    """
    traj._check_reference_dim()
    tt = as_sample_times(t)
    der = traj.derivative_samples(tt, POSITION_DERIVATIVES)  # (5, K, D)
    out = assemble(tt, der[:, :, :3], YawConstant(0.0))
    if traj.dim == 4:
        out[:, signals.REF_YAW : signals.REF_YAW_ACC + 1] = der[:3, :, 3].T
    return out
