"""Gains of the cascaded adaptive controller: the single-loop gains, factored into two loops.

For a fair comparison the cascade is given *the same gains* as the single-loop controller
(:func:`controllers.single_loop.gains.default_gains`: same bandwidths, same attitude, altitude and
adaptation gains, designed by the same LQR), and its loops are arranged so that, on the sliding
surface ``S = 0``, every lateral axis has the *same* error polynomial
``s^3 + lambda_1 s^2 + lambda_2 s + lambda_3`` (third-order Butterworth at ``w_lat``):

* the attitude loop turns the thrust direction toward its set-point at ``Lambda_R = lambda_1``
  (the "first order lowpass" the lateral controller of ref. [10] assumes, Sec. II-C),
* the lateral PD ``a_cmd = r''_d - k_d e' - k_p e`` has ``k_d = lambda_2 / lambda_1``,
  ``k_p = lambda_3 / lambda_1``,

since ``e''' = Lambda_R (a_cmd - r'') - r_d^(3)`` then gives ``e''' + lambda_1 e'' + lambda_2 e'
+ lambda_3 e = -r_d^(3)``.  The one difference from the single-loop controller is the right-hand
side: the cascade has no ``r_d^(3)`` (angular-velocity) feedforward, and its inner loop treats
the set-point as constant.  That is exactly what the RoboBee paper says distinguishes them.

Latency margin: :func:`lateral_axis_loop` linearizes one lateral axis of either controller
(states ``[e, e', e'', e''']``, input ``e''''`` = ``Gamma`` times the angular acceleration) and
:func:`latency_margins` runs :func:`controllers.design.delayed_loop_check` on both with the
robot's effective sensing delay (latency + angular-velocity filter lag + half a capture period),
so the two designs are checked by the same criterion.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controllers.design import DelayedLoopCheck, delayed_loop_check
from controllers.single_loop.gains import SingleLoopGains
from controllers.single_loop.gains import default_gains as single_loop_default_gains
from microflight import InvalidInput

__all__ = ["CascadeFactors", "cascade_factors", "default_gains", "effective_delay",
           "lateral_axis_loop", "latency_margins"]

STRUCTURES = ("cascaded", "single-loop")


@dataclasses.dataclass(frozen=True)
class CascadeFactors:
    """The two loops of the cascade, from a :class:`SingleLoopGains` (module docstring).

    Attributes
    ----------
    tilt_rate : float
        ``Lambda_R`` (1/s): rate at which the attitude loop turns the thrust toward its set-point.
    k_d : float
        Lateral velocity gain (1/s).
    k_p : float
        Lateral position gain (1/s^2).
    """

    tilt_rate: float
    k_d: float
    k_p: float


def cascade_factors(gains: SingleLoopGains) -> CascadeFactors:
    """``Lambda_R = lambda_1``, ``k_d = lambda_2 / lambda_1``, ``k_p = lambda_3 / lambda_1``.

    Parameters
    ----------
    gains : SingleLoopGains
        Gains whose lateral polynomial the cascade reproduces.
    """
    if not isinstance(gains, SingleLoopGains):
        raise InvalidInput(f"gains must be a SingleLoopGains, got {type(gains).__name__}")
    l1, l2, l3 = (float(x) for x in gains.lam)
    return CascadeFactors(tilt_rate=l1, k_d=l2 / l1, k_p=l3 / l1)


def default_gains(robot) -> SingleLoopGains:
    """The single-loop controller's default gains for ``robot`` (same design, module docstring).

    Parameters
    ----------
    robot : plant.Robot
        RoboBee or Bee++.
    """
    g = single_loop_default_gains(robot)
    f = cascade_factors(g)
    return g.replace(method=g.method + f"; cascade: Lambda_R = lambda_1 = {f.tilt_rate:g} 1/s, "
                     f"k_d = {f.k_d:g} 1/s, k_p = {f.k_p:g} 1/s^2")


def lateral_axis_loop(gains: SingleLoopGains, attitude_bandwidth: float,
                      structure: str = "cascaded") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, K)`` of one linearized lateral axis about hover, ``u = -K x``.

    Parameters
    ----------
    gains : SingleLoopGains
        Lateral gains ``lambda``.
    attitude_bandwidth : float
        ``w = K_tau / J`` of the axis (rad/s).
    structure : str
        ``"cascaded"``: ``u = -Lambda_R e''' - w (e''' - rho)``, ``rho = -lambda . [e'', e', e]``
        (gives ``K = [w l3, w l2, w l1, w + l1]``); ``"single-loop"``: eqs. (8), (12), (18) give
        ``K = [w l3, w l2 + l3, w l1 + l2, w + l1]`` (characteristic polynomial
        ``(s + w)(s^3 + l1 s^2 + l2 s + l3)``).
    """
    if structure not in STRUCTURES:
        raise InvalidInput(f"structure must be one of {STRUCTURES}, got {structure!r}")
    w = float(attitude_bandwidth)
    if not (math.isfinite(w) and w > 0):
        raise InvalidInput(f"attitude_bandwidth must be positive, got {attitude_bandwidth!r}")
    l1, l2, l3 = (float(x) for x in gains.lam)
    A = np.diag(np.ones(3), 1)
    B = np.array([[0.0], [0.0], [0.0], [1.0]])
    if structure == "cascaded":
        K = np.array([[w * l3, w * l2, w * l1, w + l1]])
    else:
        K = np.array([[w * l3, w * l2 + l3, w * l1 + l2, w + l1]])
    return A, B, K


def effective_delay(robot) -> float:
    """Delay (s) the attitude loop sees: latency + angular-velocity filter lag + half a period.

    Parameters
    ----------
    robot : plant.Robot
        Its ``sensing`` (``plant.Sensing``) gives the three terms.
    """
    s = robot.sensing
    return float(s.latency + 1.0 / (2 * math.pi * s.angular_velocity_cutoff) + 0.5 / s.rate)


def latency_margins(robot, gains: SingleLoopGains | None = None, *, dt: float = 5e-4,
                    ) -> dict[str, DelayedLoopCheck]:
    """:func:`controllers.design.delayed_loop_check` of a lateral axis of both structures.

    Parameters
    ----------
    robot : plant.Robot
        Gives the inertia (``w = K_tau,x / J_x``) and the effective delay
        (:func:`effective_delay`).
    gains : SingleLoopGains, optional
        Default :func:`default_gains`.
    dt : float
        Sample time of the check (s).

    Returns
    -------
    dict
        ``{"cascaded": DelayedLoopCheck, "single-loop": DelayedLoopCheck}``.
    """
    gains = default_gains(robot) if gains is None else gains
    w = float(gains.k_tau[0] / np.asarray(robot.inertia, dtype=float)[0, 0])
    delay = effective_delay(robot)
    return {s: delayed_loop_check(*lateral_axis_loop(gains, w, s), dt, delay)
            for s in STRUCTURES}
