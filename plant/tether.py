"""The power tether: a bundle of thin copper wires between the robot and an anchor.

Both papers fly on such a bundle: five 52-gauge enamel-coated copper wires for the Bee++ (Bena et
al. 2022, Sec. IV-A), four 51-gauge copper wires for the RoboBee (Chirarattananon et al. 2014,
Sec. V-A).  Bena et al. (Sec. IV-C) blame it, with the airflow, for the yaw drift of Fig. 7;
Chirarattananon et al. say "simple calculations suggest its contribution should not affect the
flight dynamics significantly".  This module is that calculation, as a disturbance any robot can
carry (``plant.Disturbances(tether=plant.Tether(...))``; off by default).

Model (and why)
---------------
The bundle is clamped at the anchor ``A`` (inertial) with its axis ``a = +-n3`` (``from_above``:
the anchor above the robot, the wires hanging down to it; else the wires rise from below) and
clamped to the robot at the body point ``c``, leaving the robot along ``-a`` when the robot is
level.  Its elastic part is an *equivalent straight cantilever* of the free length ``L``: each
wire a round Euler-Bernoulli rod (``I = pi d^4 / 64``, ``J = pi d^4 / 32``), the ``n`` wires
bending and twisting independently (unbonded: the bundle's stiffness is ``n`` times one wire's,
the lower bound; enamel neglected -- a few um of polymer at 1/30 of copper's modulus adds < 10 %),
quasi-static and small-deflection (linear), axially slack (a hanging bundle is longer than the
distance it spans, so it takes no axial load).  The robot feels

* bending: tip displacement ``delta`` (the attachment point off its rest position ``A + L a``,
  perpendicular to ``a``) and tip slope ``s`` (the perpendicular part of the wire's tangent at the
  robot) give, through the clamped-clamped beam stiffness (:func:`cantilever_tip_wrench`), a
  force ``-EI/L^3 (12 delta - 6 L s)`` and a moment ``-a x EI/L^3 (4 L^2 s - 6 L delta)``;
* torsion: the twist ``phi`` accumulated since the start (``phi' = a . (R omega)``, a state of
  the closed loop, so several turns are counted) plus a pre-twist ``phi_0`` give a torque
  ``-GJ/L (phi + phi_0) a`` (:func:`torsion_torque`);
* weight: the robot carries the weight of ``hanging_length`` of the bundle, a downward force at
  the attachment point (``n rho pi d^2 / 4 g hanging_length``).

Why quasi-static: the torsional mode of ``L = 0.2 m`` of copper wire is at ``sqrt(G / rho) /
(4 L)`` ~ 3 kHz, far above the flight dynamics, so the twist is quasi-static.  The bending modes
of a wire this thin are below 1 Hz (``EI`` ~ 1e-9 N m^2 per wire): the bending part is the
static stiffness, an estimate of the elastic force's size rather than of its dynamics, and the
bundle's inertia (a few mg against the 95-mg robot) is neglected.  The infinity path of Bena et
al. (+-10 cm) leaves the small-deflection range for ``L`` < 0.5 m: the force stays the linear
estimate of its size (it is ~1e-7 N, 1e-4 of the weight, whatever the model).

Rest configuration (zero elastic wrench): the attachment point at ``A + L a``, the robot level
(any yaw: the bending part is symmetric about ``a``) and ``phi + phi_0 = 0``.  Only the hanging
weight acts there (a pure force through the attachment point).

Parameters come from the hardware (gauge and material: :func:`awg_diameter` and the ``COPPER_*``
constants); the papers give neither the free length nor where the anchor is, so they are stated
ranges (``FREE_LENGTH_RANGE``), never fitted.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant.quaternion import rotation_matrix
from plant.signals import GRAVITY

#: Size of :meth:`Tether.vector` (the tail of the disturbance vector ``delta``).
TETHER_PARAM_DIM = 14


def awg_diameter(gauge: int) -> float:
    """Diameter (m) of solid round wire of American Wire Gauge ``gauge``.

    ASTM B258 (Standard Specification for Standard Nominal Diameters and Cross-Sectional Areas
    of AWG Sizes of Solid Round Wires Used as Electrical Conductors) defines the sizes by
    ``d = 0.005 in x 92^((36 - n) / 39)``: 51 AWG is 0.0223 mm, 52 AWG 0.0199 mm.

    Parameters
    ----------
    gauge : int
        AWG number (larger is thinner).

    Returns
    -------
    float
        Diameter in metres.
    """
    if isinstance(gauge, bool) or not isinstance(gauge, int) or not -3 <= gauge <= 60:
        raise InvalidInput(f"gauge must be an AWG number (an integer from -3 to 60), got "
                           f"{gauge!r}")
    return 0.005 * 0.0254 * 92.0 ** ((36 - gauge) / 39)


#: Bee++ bundle: five 52-gauge enamel-coated copper wires [Bena22, Sec. IV-A].
BEE_TETHER_WIRES, BEE_TETHER_GAUGE = 5, 52
#: RoboBee bundle: four 51-gauge copper wires [Chir14, Sec. V-A].
ROBOBEE_TETHER_WIRES, ROBOBEE_TETHER_GAUGE = 4, 51
#: Copper (annealed, as magnet wire is): Young's modulus 110-128 GPa, shear modulus 44-48 GPa,
#: density 8960 kg/m^3 (e.g. the ASM Handbook's values for C10100-C11000 copper); the middle of
#: each range by default, the ends in :data:`COPPER_YOUNGS_MODULUS_RANGE` /
#: :data:`COPPER_SHEAR_MODULUS_RANGE`.
COPPER_YOUNGS_MODULUS = 117e9
COPPER_YOUNGS_MODULUS_RANGE = (110e9, 128e9)
COPPER_SHEAR_MODULUS = 46e9
COPPER_SHEAR_MODULUS_RANGE = (44e9, 48e9)
COPPER_DENSITY = 8960.0
#: Free length of the bundle: neither paper gives it.  The arenas are motion-capture volumes of
#: a few tens of cm (the Bee++ hovers 15 cm above the floor); we take 0.1-0.5 m, 0.2 m by default.
FREE_LENGTH_RANGE = (0.1, 0.5)
FREE_LENGTH = 0.2
#: Where the wires leave the robot: not in the papers; 5 mm from the centre of mass along b3 on
#: the anchor's side (the airframes are ~1-2 cm tall), range 0-10 mm.
ATTACHMENT_OFFSET = 5e-3


@dataclasses.dataclass(frozen=True, kw_only=True)
class Tether:
    """A bundle of ``wires`` copper wires from an anchor to the robot (module docstring).

    Parameters
    ----------
    wires : int
        Number of wires in the bundle.
    gauge : int
        AWG size of each wire (:func:`awg_diameter`); ignored when ``diameter`` is given.
    diameter : float or None
        Conductor diameter (m); default from ``gauge``.
    youngs_modulus, shear_modulus : float
        E and G of the conductor (Pa).
    density : float
        Conductor density (kg/m^3).
    free_length : float
        Free length L of the bundle between its two clamps (m).
    anchor : (3,) array_like
        The clamp point A off the robot (m, inertial).
    from_above : bool
        True: the anchor is above the robot (``a = -n3``); False: below (``a = +n3``).
    attachment : (3,) array_like or None
        Where the bundle is clamped to the robot (m, body frame, from the centre of mass);
        default ``plant.tether.ATTACHMENT_OFFSET`` (5 mm) along b3 on the anchor's side.
    hanging_length : float or None
        Length of bundle whose weight the robot carries (m), between 0 and ``free_length``;
        default half the free length.
    pretwist : float
        Twist the bundle holds at the start of the flight (rad).
    """

    wires: int = BEE_TETHER_WIRES
    gauge: int = BEE_TETHER_GAUGE
    diameter: float | None = None
    youngs_modulus: float = COPPER_YOUNGS_MODULUS
    shear_modulus: float = COPPER_SHEAR_MODULUS
    density: float = COPPER_DENSITY
    free_length: float = FREE_LENGTH
    anchor: tuple = (0.0, 0.0, 0.0)
    from_above: bool = False
    attachment: tuple | None = None
    hanging_length: float | None = None
    pretwist: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.wires, bool) or not isinstance(self.wires, int) or self.wires < 1:
            raise InvalidInput(f"Tether.wires must be a positive integer, got {self.wires!r}")
        d = awg_diameter(self.gauge) if self.diameter is None else self.diameter
        object.__setattr__(self, "diameter", _number("diameter", d, positive=True))
        for name in ("youngs_modulus", "shear_modulus", "density", "free_length"):
            object.__setattr__(self, name, _number(name, getattr(self, name), positive=False))
        if not self.free_length > 0:
            raise InvalidInput(f"Tether.free_length must be positive, got {self.free_length!r}")
        object.__setattr__(self, "anchor", _vec3("anchor", self.anchor))
        side = -1.0 if self.from_above else 1.0
        att = (0.0, 0.0, -side * ATTACHMENT_OFFSET) if self.attachment is None else \
            self.attachment
        object.__setattr__(self, "attachment", _vec3("attachment", att))
        hang = 0.5 * self.free_length if self.hanging_length is None else self.hanging_length
        hang = _number("hanging_length", hang, positive=False)
        if hang > self.free_length:
            raise InvalidInput(f"Tether.hanging_length ({hang}) must not exceed free_length "
                               f"({self.free_length})")
        object.__setattr__(self, "hanging_length", hang)
        object.__setattr__(self, "pretwist", _number("pretwist", self.pretwist, signed=True))
        object.__setattr__(self, "from_above", bool(self.from_above))

    @classmethod
    def at_rest(cls, position, **fields) -> Tether:
        """A tether whose rest configuration is the robot's centre of mass at ``position``.

        Parameters
        ----------
        position : (3,) array_like
            Centre of mass (m, inertial) at which the robot, level, feels no elastic wrench
            (e.g. the hover set point).
        **fields
            Any other :class:`Tether` field (``anchor`` is computed).

        Returns
        -------
        Tether
            With ``anchor = position + attachment - L a``.
        """
        probe = cls(**fields)
        a = probe.axis
        anchor = np.asarray(position, float) + np.asarray(probe.attachment) - \
            probe.free_length * a
        return dataclasses.replace(probe, anchor=tuple(anchor))

    @property
    def axis(self) -> np.ndarray:
        """Unit vector ``a`` from the anchor towards the robot (``+-n3``)."""
        return np.array([0.0, 0.0, -1.0 if self.from_above else 1.0])

    @property
    def bending_stiffness(self) -> float:
        """``n E I`` of the bundle (N m^2), ``I = pi d^4 / 64`` per wire."""
        return self.wires * self.youngs_modulus * math.pi * self.diameter**4 / 64

    @property
    def torsional_stiffness(self) -> float:
        """``n G J`` of the bundle (N m^2), ``J = pi d^4 / 32`` per wire."""
        return self.wires * self.shear_modulus * math.pi * self.diameter**4 / 32

    @property
    def hanging_weight(self) -> float:
        """Weight the robot carries (N): ``n rho (pi d^2 / 4) g hanging_length``."""
        area = math.pi * self.diameter**2 / 4
        return self.wires * self.density * area * GRAVITY * self.hanging_length

    @property
    def mass(self) -> float:
        """Mass of the free length of the bundle (kg)."""
        return self.wires * self.density * math.pi * self.diameter**2 / 4 * self.free_length

    def vector(self) -> np.ndarray:
        """``[nEI, nGJ, L, W, A (3), a (3), c (3), phi_0]`` (:data:`TETHER_PARAM_DIM`)."""
        return np.array([self.bending_stiffness, self.torsional_stiffness, self.free_length,
                         self.hanging_weight, *self.anchor, *self.axis, *self.attachment,
                         self.pretwist])


def _number(name: str, value, positive: bool = False, signed: bool = False) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not math.isfinite(v) or (positive and v <= 0) or (not signed and v < 0):
        kind = "a finite number" + ("" if signed else " > 0" if positive else " >= 0")
        raise InvalidInput(f"Tether.{name} must be {kind}, got {value!r}")
    return v


def _vec3(name: str, value) -> tuple[float, float, float]:
    try:
        v = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise InvalidInput(f"Tether.{name} must be 3 numbers, got {value!r}") from None
    if not np.all(np.isfinite(v)):
        raise InvalidInput(f"Tether.{name} must be finite, got {value!r}")
    return tuple(float(x) for x in v)


def cantilever_tip_wrench(EI, L, delta, slope):
    """Force and bending moment that hold a clamped rod's tip at ``delta`` with ``slope``.

    Euler-Bernoulli cantilever of length ``L`` (clamped at ``x = 0``): the tip load ``F`` and
    tip moment ``M`` (in one bending plane) give ``delta = F L^3/(3 EI) + M L^2/(2 EI)`` and
    ``slope = F L^2/(2 EI) + M L/EI``; inverted, ``F = EI/L^3 (12 delta - 6 L slope)`` and
    ``M = EI/L^3 (4 L^2 slope - 6 L delta)``.  Both planes at once: ``delta`` and ``slope`` are
    vectors perpendicular to the rod, as is the returned ``M`` (the moment's axis is
    ``a x M``, see :func:`tether_wrench`).

    Parameters
    ----------
    EI : float or casadi.SX
        Bending stiffness (N m^2).
    L : float or casadi.SX
        Length (m).
    delta, slope : (3,) casadi vector
        Tip displacement (m) and tip slope (rad) perpendicular to the rod.

    Returns
    -------
    force, moment : (3,) casadi vector
        What must be applied to the tip (N; N m, as a perpendicular vector).
    """
    k = EI / L**3
    return k * (12 * delta - 6 * L * slope), k * (4 * L**2 * slope - 6 * L * delta)


def torsion_torque(GJ, L, twist):
    """Torque ``GJ phi / L`` that holds a round rod of length ``L`` twisted by ``phi``.

    Parameters
    ----------
    GJ : float or casadi.SX
        Torsional stiffness (N m^2), ``J = pi d^4 / 32`` for a round wire.
    L : float or casadi.SX
        Length (m).
    twist : float or casadi.SX
        Twist angle (rad).
    """
    return GJ * twist / L


def tether_wrench(x_rb, twist, tp):
    """Inertial force and body torque of the tether on the robot (module docstring).

    Parameters
    ----------
    x_rb : (13,) casadi vector
        Rigid-body state ``[p, v, q, omega]``.
    twist : casadi.SX
        Twist accumulated since the start (rad, the closed loop's tether state).
    tp : (TETHER_PARAM_DIM,) casadi vector
        :meth:`Tether.vector`.

    Returns
    -------
    force : (3,) casadi vector
        Inertial force on the robot (N), elastic plus the hanging weight.
    torque : (3,) casadi vector
        Body torque about the centre of mass (N m).
    """
    EI, GJ, L, W = tp[0], tp[1], tp[2], tp[3]
    anchor, a, c, pre = tp[4:7], tp[7:10], tp[10:13], tp[13]
    R = rotation_matrix(x_rb[6:10])
    r_c = R @ c
    perp = ca.SX.eye(3) - a @ a.T
    delta = perp @ (x_rb[0:3] + r_c - anchor - L * a)
    slope = perp @ (R @ a)  # the wire's tangent at the robot: -R (exit direction) = R a
    f_tip, m_tip = cantilever_tip_wrench(EI, L, delta, slope)
    force = -f_tip + ca.vertcat(0, 0, -W)
    torque_n = ca.cross(r_c, force) - ca.cross(a, m_tip) - torsion_torque(GJ, L, twist + pre) * a
    return force, R.T @ torque_n


def tether_twist_rate(x_rb, tp):
    """The robot's angular velocity about the tether axis, ``phi' = a^T R omega`` (rad/s).

    Parameters
    ----------
    x_rb : (13,) casadi vector
        Rigid-body state.
    tp : (TETHER_PARAM_DIM,) casadi vector
        :meth:`Tether.vector`.
    """
    return ca.dot(tp[7:10], rotation_matrix(x_rb[6:10]) @ x_rb[10:13])


def tether_function() -> ca.Function:
    """``Function('tether', [x_rb, twist, tp], [force, torque, twist_rate])`` (numeric use and
    tests; the simulator inlines :func:`tether_wrench` and :func:`tether_twist_rate`)."""
    x = ca.SX.sym("x_rb", 13)
    phi = ca.SX.sym("twist")
    tp = ca.SX.sym("tp", TETHER_PARAM_DIM)
    force, torque = tether_wrench(x, phi, tp)
    return ca.Function("tether", [x, phi, tp], [force, torque, tether_twist_rate(x, tp)],
                       ["x_rb", "twist", "tp"], ["force", "torque", "twist_rate"])


__all__ = ["TETHER_PARAM_DIM", "Tether", "awg_diameter", "cantilever_tip_wrench",
           "tether_function", "tether_twist_rate", "tether_wrench", "torsion_torque"]
