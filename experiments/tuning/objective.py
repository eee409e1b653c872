"""The tuning objective: tracking error, effort, and smooth penalties before a crash.

One flight's cost (dimensionless; the error terms in centimetres and degrees so the default
weights read naturally) over its measuring window ``[t0, t1]``:

.. math::

    J = 100\\,e_p + w_\\psi\\,\\tfrac{180}{\\pi}\\,e_\\psi
        + w_u \\,\\overline{\\lVert \\tau / \\tau_{max} \\rVert^2}
        + w_\\theta\\,\\overline{\\mathrm{relu}(\\cos\\theta_s - \\cos\\theta)^2}
          / \\cos^2\\theta_s
        + w_a\\,\\overline{\\lVert \\mathrm{relu}(\\text{distance past the inner arena})
          \\rVert^2} / m^2
        + w_c\\,(1 - K_{flown} / K)

with :math:`e_p` the RMS of the 3-D position error (m), :math:`e_\\psi` the RMS yaw error
(rad, wrapped), :math:`\\tau` the body torque and :math:`\\tau_{max}` the robot's per-axis
limit at hover thrust, :math:`\\theta` the tilt of the thrust axis (its cosine is
:math:`R_{33} = 1 - 2(q_x^2 + q_y^2)`), :math:`\\theta_s` the tilt where the penalty starts, and
:math:`m` the margin inside the arena where the arena penalty starts.  The penalties are
:math:`C^1` and zero in normal flight, so a candidate that heads for a crash is expensive *and
differentiable up to it*; the last term charges a crashed flight for the part of the window it
did not fly (piecewise constant: it steers a black-box tuner and the line search, not the
gradient).  The mean over training paths and seeds (common random numbers) is the objective.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from microflight import InvalidInput

__all__ = ["FlightCost", "TuneObjective"]


@dataclass(frozen=True)
class TuneObjective:
    """Weights of the tuning objective (module docstring), with their defaults.

    Attributes
    ----------
    yaw : float or None
        Weight of the RMS yaw error per degree against 1 cm of RMS position error.  ``None``
        (default): 0.1 for a controller that tracks yaw (10° count like 1 cm), 0 for one that
        leaves yaw free by design.
    effort : float
        Weight of the mean squared torque relative to the robot's limit (0.5: a flight at a
        third of the limit on every axis costs about 0.17 cm).
    tilt : float
        Weight of the tilt penalty (100: reaching the crash bound costs 100 cm).
    tilt_start : float
        Tilt where the tilt penalty starts (deg, 45; a crash is past 90°).
    arena : float
        Weight of the arena penalty (100: one margin past it costs 100 cm).
    arena_margin : float
        Distance inside the arena's walls and ceiling where the arena penalty starts (m, 0.05).
    crash : float
        Charge of a crashed flight per unflown fraction of its window (100 cm for all of it).
    """

    yaw: float | None = None
    effort: float = 0.5
    tilt: float = 100.0
    tilt_start: float = 45.0
    arena: float = 100.0
    arena_margin: float = 0.05
    crash: float = 100.0

    def __post_init__(self) -> None:
        for name in ("effort", "tilt", "arena", "crash", "arena_margin", "tilt_start") + (
                () if self.yaw is None else ("yaw",)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v >= 0):
                raise InvalidInput(f"objective.{name}: must be a finite number >= 0, got {v!r}")
        if not (0 < self.tilt_start < 90):
            raise InvalidInput(f"objective.tilt_start: must lie in (0, 90) deg, got "
                               f"{self.tilt_start!r}")
        if not self.arena_margin > 0:
            raise InvalidInput("objective.arena_margin: must be positive (m)")

    def yaw_weight(self, tracks_yaw: bool) -> float:
        """The yaw weight in force: ``yaw``, or its default for the controller.

        Parameters
        ----------
        tracks_yaw : bool
            Whether the controller tracks yaw (the registry's ``tracks_yaw``).
        """
        if self.yaw is None:
            return 0.1 if tracks_yaw else 0.0
        return float(self.yaw)


def _relu2(x):
    """``max(x, 0)**2``: zero and flat below 0, C^1 everywhere."""
    return ca.fmax(x, 0) ** 2


@dataclass(frozen=True)
class FlightCost:
    """One flight's cost (module docstring) as the symbolic function
    :func:`plant.flight_gradient` differentiates; hashable, so the built gradient is cached.

    Attributes
    ----------
    yaw, effort, tilt, arena : float
        The weights in force (:class:`TuneObjective`).
    cos_tilt_start : float
        Cosine of the tilt where the tilt penalty starts.
    margin : float
        Arena margin (m).
    low, high : tuple of float
        The arena's box (m).
    max_torque : tuple of float
        The robot's per-axis torque limit (N m).
    k0, k1 : int
        First and one-past-last log sample of the measuring window.
    """

    yaw: float
    effort: float
    tilt: float
    arena: float
    cos_tilt_start: float
    margin: float
    low: tuple[float, float, float]
    high: tuple[float, float, float]
    max_torque: tuple[float, float, float]
    k0: int
    k1: int

    def __call__(self, signals: dict) -> ca.MX:
        """The cost of the samples of the window that were flown.

        Parameters
        ----------
        signals : dict
            Symbolic logged signals over the samples covered (:func:`plant.flight_gradient`).

        Returns
        -------
        casadi.MX
            (1, 1).
        """
        x = signals["rigid_body"]
        K = x.shape[1]
        k0, k1 = min(self.k0, K), min(self.k1, K)
        if k1 <= k0:
            return ca.MX(0)
        cols = list(range(k0, k1))
        n = float(k1 - k0)
        x, ref = x[:, cols], signals["reference"][:, cols]
        tau = signals["torque"][:, cols]
        e = x[0:3, :] - ref[0:3, :]
        J = 100 * ca.sqrt(ca.sum1(ca.sum2(e ** 2)) / n + 1e-16)
        q = x[6:10, :]
        if self.yaw > 0:
            psi = ca.atan2(2 * (q[0, :] * q[3, :] + q[1, :] * q[2, :]),
                           1 - 2 * (q[2, :] ** 2 + q[3, :] ** 2))
            d = psi - signals["reference_yaw"][:, cols]
            e_psi = ca.atan2(ca.sin(d), ca.cos(d))
            J += self.yaw * (180 / math.pi) * ca.sqrt(ca.sumsqr(e_psi) / n + 1e-16)
        scale = ca.DM(1.0 / np.asarray(self.max_torque))
        J += self.effort * ca.sumsqr(tau * ca.repmat(scale, 1, k1 - k0)) / n
        r33 = 1 - 2 * (q[1, :] ** 2 + q[2, :] ** 2)
        J += self.tilt * ca.sum2(_relu2(self.cos_tilt_start - r33)) / (
            n * self.cos_tilt_start ** 2)
        p = x[0:3, :]
        out = 0
        for i in range(3):
            if i < 2:  # the floor is the take-off surface: no penalty there
                out += ca.sum2(_relu2(self.low[i] + self.margin - p[i, :]))
            out += ca.sum2(_relu2(p[i, :] - (self.high[i] - self.margin)))
        J += self.arena * out / (n * self.margin ** 2)
        return J
