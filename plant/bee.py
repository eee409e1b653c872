"""The Bee++: four wings on inclined stroke planes (Bena et al. 2022, Sec. II and III-C).

Wings are numbered as in the paper (Fig. 2 and eq. (10)): right pair {1, 2}, left pair {3, 4},
front {2, 4}, back {1, 3}; with b1 forward, b2 left, b3 up the force centres are at
``(x, y) = (-d2, -d1), (+d2, -d1), (-d2, +d1), (+d2, +d1)`` for wings 1..4.  Each wing's
cycle-averaged force of magnitude ``F_i`` is normal to its stroke plane, inclined inwards by beta
(symmetric about the b2-b3 plane, Sec. II-A): the front wings' force leans back, the back wings'
forward, so each wing has a b3 part ``F_i cos(beta)`` and a b1 part ``+-F_i sin(beta)``.

Actuator variables: eq. (9) ``f_i = k_f gamma_i`` with ``f_i = F_i cos(beta)`` the b3 part (the
"thrust" of each wing), so eq. (10) is exact for this plant; we scale ``k_f`` so that the drive
level ``gamma_i`` is 1 at the largest stroke (per-wing force limit).

Trim offsets (off by default, :func:`trimmed_wrench`): a body torque offset ``tau_o`` and a
misalignment ``(eps_x, eps_y)`` of the thrust from b3, the unknowns Chirarattananon et al. 2014
(Sec. III-C) identify on the RoboBee, carried here the same way (``plant.robobee``): the body
force ``[f_x + eps_x f_z, f_y - eps_y f_z, f_z]`` and torque ``tau + tau_o``.  Bena et al. give
no values for the Bee++; :data:`plant.parameters.BEE_TORQUE_OFFSET_RANGE` and
:data:`plant.parameters.BEE_MISALIGNMENT_RANGE` size them from the assembly tolerances.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import parameters as P
from plant._disturbances import Disturbances
from plant._robot import ActuatorSignals, Robot
from plant._sensing import Sensing

#: Sign patterns of eq. (10): roll, pitch and yaw rows (wings 1..4).
ROLL_SIGNS = (-1.0, -1.0, 1.0, 1.0)
PITCH_SIGNS = (1.0, -1.0, 1.0, -1.0)
YAW_SIGNS = (1.0, -1.0, -1.0, 1.0)
#: b1 direction of each wing's in-plane force part (back wings forward, front wings back).
ISP_SIGNS = (1.0, -1.0, 1.0, -1.0)


def quasi_steady_force(coefficient, frequency, amplitude):
    """Cycle-averaged wing force ``f = C(alpha) nu^2 a^2 S_w`` (Bena et al. 2022, eq. (1)).

    ``coefficient`` is the lumped ``C(alpha) S_w`` (N s^2 / rad^2).

    Parameters
    ----------
    coefficient : float or casadi.SX
        Lumped ``C(alpha) S_w`` (N s^2 / rad^2).
    frequency : float or casadi.SX
        Flapping frequency nu (Hz).
    amplitude : float or casadi.SX
        Flapping amplitude a (rad).
    """
    return coefficient * frequency**2 * amplitude**2


def inclined_stroke_wrench(F, beta, d1, d2, d3, parasitic=True):
    """Body force and torque of four wing-force magnitudes ``F`` (Bena et al. 2022, eq. (2)).

    Yaw: ``tau_3 = (F1 - F2 - F3 + F4) d3 sin(beta)`` (eq. (2)); roll and pitch from the b3 parts
    ``F_i cos(beta)`` with the lever arms and signs of eq. (10); force ``sum F_i cos(beta)`` along
    b3 plus the parasitic b1 force ``sin(beta) (F1 - F2 + F3 - F4)`` of Sec. II-B (dropped when
    ``parasitic`` is False).  ``F`` is a (4,) SX/MX/DM vector.

    Parameters
    ----------
    F : (4,) casadi vector
        Wing-force magnitudes (N), wings 1..4.
    beta : float or casadi.SX
        Inclined-stroke-plane angle (rad).
    d1 : float or casadi.SX
        Roll lever arm (m).
    d2 : float or casadi.SX
        Pitch lever arm (m).
    d3 : float or casadi.SX
        Yaw lever arm (m).
    parasitic : bool
        Keep the parasitic b1 force of the inclined stroke planes.
    """
    cb, sb = ca.cos(beta), ca.sin(beta)

    def signed_sum(signs):
        return sum(s * F[i] for i, s in enumerate(signs))

    fx = sb * signed_sum(ISP_SIGNS) if parasitic else 0 * F[0]
    force = ca.vertcat(fx, 0 * F[0], cb * (F[0] + F[1] + F[2] + F[3]))
    torque = ca.vertcat(d1 * cb * signed_sum(ROLL_SIGNS), d2 * cb * signed_sum(PITCH_SIGNS),
                        d3 * sb * signed_sum(YAW_SIGNS))
    return force, torque


def inverse_actuator_mapping(gamma, k_f, beta, d1, d2, d3):
    """``[f, tau] = M gamma`` (Bena et al. 2022, eq. (10)), with ``k_s = k_f tan(beta)``.

    Parameters
    ----------
    gamma : (4,) casadi vector
        Drive levels of wings 1..4.
    k_f : float or casadi.SX
        Eq. (9) gain (N per unit drive level).
    beta : float or casadi.SX
        Inclined-stroke-plane angle (rad).
    d1 : float or casadi.SX
        Roll lever arm (m).
    d2 : float or casadi.SX
        Pitch lever arm (m).
    d3 : float or casadi.SX
        Yaw lever arm (m).
    """
    k_s = k_f * ca.tan(beta)

    def signed_sum(signs):  # the sign rows of eq. (10), shared with eq. (2)
        return sum(s * gamma[i] for i, s in enumerate(signs))

    return ca.vertcat(
        k_f * signed_sum((1.0, 1.0, 1.0, 1.0)),
        k_f * d1 * signed_sum(ROLL_SIGNS),
        k_f * d2 * signed_sum(PITCH_SIGNS),
        k_s * d3 * signed_sum(YAW_SIGNS),
    )


def direct_actuator_mapping(u, k_f, beta, d1, d2, d3):
    """``gamma = M^-1 [f, tau]`` (Bena et al. 2022, eq. (11)), as printed.

    Parameters
    ----------
    u : (4,) casadi vector
        Command ``[f, tau_1, tau_2, tau_3]``.
    k_f : float or casadi.SX
        Eq. (9) gain: b3 force per unit drive level (N).
    beta : float or casadi.SX
        Inclined-stroke-plane angle (rad).
    d1 : float or casadi.SX
        Roll lever arm (m).
    d2 : float or casadi.SX
        Pitch lever arm (m).
    d3 : float or casadi.SX
        Yaw lever arm (m).
    """
    k_s = k_f * ca.tan(beta)
    f, t1, t2, t3 = u[0], u[1], u[2], u[3]
    a, r, p, y = f / (4 * k_f), t1 / (4 * k_f * d1), t2 / (4 * k_f * d2), t3 / (4 * k_s * d3)
    return ca.vertcat(a - r + p + y, a - r - p - y, a + r + p - y, a + r - p + y)


def trimmed_wrench(force, torque, tau_o, eps_x, eps_y):
    """Body wrench with the trim offsets: ``[f_x + eps_x f_z, f_y - eps_y f_z, f_z]``,
    ``tau + tau_o`` (Chirarattananon et al. 2014, eq. (13) and Sec. III-C.3, for the Bee++).

    Parameters
    ----------
    force, torque : (3,) casadi vector
        The wings' body force (N) and torque (N m).
    tau_o : (3,) casadi vector
        Torque offset (N m).
    eps_x, eps_y : casadi.SX
        Thrust misalignment (rad), the signs of eq. (13).

    Returns
    -------
    force, torque : (3,) casadi vector
        With the offsets; zero offsets give the inputs back exactly.
    """
    fz = force[2]
    return ca.vertcat(force[0] + eps_x * fz, force[1] - eps_y * fz, fz), torque + tau_o


def clipped_allocation(u, k_f, beta, d1, d2, d3, gamma_max=1.0):
    """Drive levels of eq. (11) clipped wing by wing to ``[0, gamma_max]``, and the flag.

    The allocation without priorities: each wing's amplitude limit clips its own drive level,
    so a yaw demand that saturates a wing also changes the thrust, roll and pitch it produces
    (the alternative to :func:`prioritized_allocation` that ``BeePlusPlus(allocation="clipped")``
    flies, for the saturation hypothesis of Bena et al. 2022, Sec. V).

    Parameters
    ----------
    u : (4,) casadi vector
        Command ``[f, tau_1, tau_2, tau_3]``.
    k_f, beta, d1, d2, d3 : float or casadi.SX
        As in :func:`prioritized_allocation`.
    gamma_max : float
        Largest drive level.
    """
    full = direct_actuator_mapping(u, k_f, beta, d1, d2, d3)
    gamma = ca.fmin(ca.fmax(full, 0), gamma_max)
    return gamma, ca.logic_or(ca.mmin(full) < 0, ca.mmax(full) > gamma_max)


def _largest_feasible_step(base, direction, upper):
    """Largest ``s`` in [0, 1] with ``0 <= base + s direction <= upper`` element-wise."""
    s = 1
    for i in range(4):
        d = direction[i]
        safe = ca.if_else(ca.fabs(d) > 1e-300, d, 1)
        room = ca.if_else(d > 0, (upper - base[i]) / safe, base[i] / -safe)
        s = ca.fmin(s, ca.if_else(ca.fabs(d) > 1e-300, room, 1))
    return ca.fmax(s, 0)


def prioritized_allocation(u, k_f, beta, d1, d2, d3, gamma_max=1.0):
    """Drive levels ``gamma`` (4,) for command ``u`` within ``[0, gamma_max]``, and a flag.

    A command whose eq. (11) drive levels all lie in ``[0, gamma_max]`` is produced exactly.
    Otherwise the priority is thrust first, then the roll/pitch pair, then yaw -- the way an
    amplitude limit clips a command.  The thrust is clipped to ``[0, 4 k_f gamma_max]`` and
    split equally; the roll/pitch part of eq. (11) is then scaled (keeping its direction) by
    the largest factor in [0, 1] that keeps every wing feasible; the yaw part likewise with the
    room left.  Yaw goes last because Bena et al. (Sec. IV-D) report that authority must be
    kept for position, roll and pitch stability first.  ``saturated`` is 1 when the command
    was not produced exactly.

    Parameters
    ----------
    u : (4,) casadi vector
        Command ``[f, tau_1, tau_2, tau_3]``.
    k_f : float or casadi.SX
        Eq. (9) gain (N per unit drive level).
    beta : float or casadi.SX
        Inclined-stroke-plane angle (rad).
    d1 : float or casadi.SX
        Roll lever arm (m).
    d2 : float or casadi.SX
        Pitch lever arm (m).
    d3 : float or casadi.SX
        Yaw lever arm (m).
    gamma_max : float
        Largest drive level (1: the per-wing force limit).
    """
    f = u[0]
    f_c = ca.fmin(ca.fmax(f, 0), 4 * k_f * gamma_max)
    base = ca.repmat(f_c / (4 * k_f), 4, 1)
    zero = 0 * f
    rp = direct_actuator_mapping(ca.vertcat(zero, u[1], u[2], zero), k_f, beta, d1, d2, d3)
    yw = direct_actuator_mapping(ca.vertcat(zero, zero, zero, u[3]), k_f, beta, d1, d2, d3)
    full = base + rp + yw
    feasible = ca.logic_and(ca.mmin(full) >= 0, ca.mmax(full) <= gamma_max)
    s1 = _largest_feasible_step(base, rp, gamma_max)
    mid = base + s1 * rp
    s2 = _largest_feasible_step(mid, yw, gamma_max)
    prioritized = mid + s2 * yw
    gamma = ca.fmin(ca.fmax(ca.if_else(feasible, full, prioritized), 0), gamma_max)
    thrust_clipped = ca.fabs(f_c - f) > 1e-12 * (ca.fabs(f) + 1e-30)
    saturated = ca.logic_or(thrust_clipped, ca.logic_not(feasible))
    return gamma, saturated


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class BeePlusPlus(Robot):
    """Bee++ parameters (Bena et al. 2022); every default is cited in ``plant.parameters``.

    ``max_thrust`` is ``4 F_max cos(beta)``; ``max_torque`` (base class) is the torque each axis
    reaches alone at hover thrust with the prioritized allocation.

    Attributes
    ----------
    beta : float
        Inclined-stroke-plane angle (rad), 5 deg [Bena22, Sec. II-B].
    d1, d2, d3 : float
        Roll, pitch and yaw lever arms of the wing force centres (m).
    wing_force_max : float
        Per-wing force limit at the largest stroke (N).
    flap_frequency : float
        Flapping frequency nu (Hz).
    stroke_max : float
        Largest wingstroke angle, peak to peak (rad).
    torque_offset : tuple
        Body torque offset tau_o (N m); zero by default (module docstring).
    misalignment : tuple
        Thrust misalignment (eps_x, eps_y) (rad); zero by default.
    allocation : {"prioritized", "clipped"}
        How a command beyond the wings' limits is produced: :func:`prioritized_allocation`
        (default) or :func:`clipped_allocation` (a runtime parameter, not a rebuild).
    """

    beta: float = P.BEE_BETA
    d1: float = P.BEE_D1
    d2: float = P.BEE_D2
    d3: float = P.BEE_D3
    wing_force_max: float = P.BEE_WING_FORCE_MAX
    flap_frequency: float = P.BEE_FLAP_FREQUENCY
    stroke_max: float = P.BEE_STROKE_MAX
    torque_offset: tuple = (0.0, 0.0, 0.0)
    misalignment: tuple = (0.0, 0.0)
    allocation: str = "prioritized"

    n_actuator_state = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name, n in (("torque_offset", 3), ("misalignment", 2)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise InvalidInput(f"{name} must be a finite sequence of {n} numbers")
            object.__setattr__(self, name, tuple(float(a) for a in v))
        if self.allocation not in ("prioritized", "clipped"):
            raise InvalidInput(f"allocation must be 'prioritized' or 'clipped', got "
                               f"{self.allocation!r}")
        for name in ("d1", "d2", "d3", "wing_force_max", "flap_frequency", "stroke_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInput(f"{name} must be a positive finite number, got {v!r}")
        if not (isinstance(self.beta, int | float) and 0 < self.beta < math.pi / 2):
            raise InvalidInput(f"beta must be an angle in (0, pi/2) rad, got {self.beta!r}")

    @property
    def k_f(self) -> float:
        """Eq. (9) gain: b3 force per unit drive level (gamma = 1 at the per-wing limit)."""
        return self.wing_force_max * math.cos(self.beta)

    @property
    def max_thrust(self) -> float:
        """Largest thrust along b3 (N): all four wings at the force limit."""
        return 4 * self.k_f

    @property
    def force_coefficient(self) -> float:
        """Lumped ``C(alpha) S_w`` of eq. (1) fitted so the largest stroke gives ``F_max``."""
        return self.wing_force_max / (self.flap_frequency**2 * (self.stroke_max / 2) ** 2)

    def wing_amplitudes(self, wing_forces) -> np.ndarray:
        """Flapping amplitudes (rad, half the wingstroke angle) giving these forces, eq. (1).

        Parameters
        ----------
        wing_forces : (4,) array_like
            Cycle-averaged force magnitudes (N), non-negative.
        """
        F = np.asarray(wing_forces, dtype=float)
        if np.any(F < 0):
            raise InvalidInput("wing_forces must be non-negative")
        return np.sqrt(F / (self.force_coefficient * self.flap_frequency**2))

    def wing_wrench(self, wing_forces) -> tuple[np.ndarray, np.ndarray]:
        """Body force and torque of four wing-force magnitudes (Bena et al. 2022, eq. (2)).

        Parameters
        ----------
        wing_forces : (4,) array_like
            Cycle-averaged force magnitudes (N) of wings 1..4, each normal to its stroke plane
            inclined by ``beta``; non-negative.

        Returns
        -------
        force, torque : (3,) ndarray
            Body-frame force (N, with the parasitic b1 part) and torque (N m).
        """
        F = np.asarray(wing_forces, dtype=float)
        if F.shape != (4,) or not np.all(np.isfinite(F)):
            raise InvalidInput(f"wing_forces must be a finite (4,) array, got {wing_forces!r}")
        if np.any(F < 0):
            raise InvalidInput(
                f"wing_forces are magnitudes and must be >= 0, got {wing_forces!r}"
            )
        force, torque = inclined_stroke_wrench(ca.DM(F), self.beta, self.d1, self.d2, self.d3)
        return np.array(ca.evalf(force)).ravel(), np.array(ca.evalf(torque)).ravel()

    def wing_forces(self, command) -> tuple[np.ndarray, bool]:
        """Per-wing force magnitudes (N) the actuator produces for ``[f, tau]``, and the flag.

        Parameters
        ----------
        command : (4,) array_like
            Command ``[f, tau_1, tau_2, tau_3]`` (N, N m).
        """
        u = np.asarray(command, dtype=float)
        if u.shape != (4,):
            raise InvalidInput(f"command must be (4,), got {u.shape}")
        gamma, sat = self._allocation(ca.DM(u), self.k_f, self.beta, self.d1, self.d2,
                                      self.d3)
        F = np.array(ca.evalf(gamma)).ravel() * self.k_f / math.cos(self.beta)
        return F, bool(float(ca.evalf(sat)))

    def drive_level_function(self) -> ca.Function:
        """``Function('actuator_map', [u], [gamma, saturated])``: the drive levels ``gamma``
        (4,) in ``[0, 1]`` that the actuator model produces for command ``u = [f, tau]``.

        Bena et al. 2022, eqs. (9)-(11) with the prioritized saturation of
        :func:`prioritized_allocation` (or :func:`clipped_allocation`, per :attr:`allocation`),
        with this robot's parameters: the same allocation the simulator's
        :meth:`actuator_wrench` applies (``F_i = gamma_i F_max``).  This is the
        on-board map from command to wing drive levels that ``controllers.export_c`` exports.
        """
        u = ca.SX.sym("u", 4)
        gamma, saturated = self._allocation(u, self.k_f, self.beta, self.d1, self.d2, self.d3)
        return ca.Function("actuator_map", [u], [gamma, saturated], ["u"],
                           ["gamma", "saturated"])

    @property
    def _allocation(self):
        return prioritized_allocation if self.allocation == "prioritized" else clipped_allocation

    @property
    def wing_positions(self) -> np.ndarray:
        """(4, 3) force centres of wings 1..4, ``(+-d2, +-d1, 0)`` (m, body frame; module doc)."""
        s = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
        return np.column_stack([s[:, 0] * self.d2, s[:, 1] * self.d1, np.zeros(4)])

    def actuator_parameters(self) -> np.ndarray:
        """``theta = [beta, d1, d2, d3, F_max, tau_o (3), eps_x, eps_y, prioritized]``."""
        return np.array([self.beta, self.d1, self.d2, self.d3, self.wing_force_max,
                         *self.torque_offset, *self.misalignment,
                         float(self.allocation == "prioritized")])

    def actuator_limit_signals(self, thrust: ca.SX, torque: ca.SX) -> ActuatorSignals:
        """Thrust and torque limits (base class) and the force of each wing in ``[0, F_max]``.

        The per-wing forces come from the direct actuator mapping (Bena et al. 2022, eqs.
        (9)-(11), :func:`direct_actuator_mapping`): the drive levels ``gamma_i`` of eq. (11),
        scaled so that ``gamma_i = 1`` is the per-wing force limit, give the wing-force
        magnitudes ``gamma_i * wing_force_max``.  No saturation: an optimizer must see the
        unsaturated demand.

        Parameters
        ----------
        thrust : casadi.SX
            Scalar symbol of the thrust along b3 (N).
        torque : casadi.SX
            (3,) symbol of the body torque (N m).

        Returns
        -------
        ActuatorSignals
            ``thrust``, ``torque_roll/pitch/yaw``, ``wing_force_1..4``.
        """
        gamma = direct_actuator_mapping(ca.vertcat(thrust, torque), self.k_f, self.beta, self.d1,
                                        self.d2, self.d3)
        fmax = float(self.wing_force_max)
        return super().actuator_limit_signals(thrust, torque).extend(
            gamma * fmax, np.zeros(4), np.full(4, fmax),
            [f"wing_force_{i + 1}" for i in range(4)])

    def actuator_wrench(self, u, xa, theta, mass, parasitic: bool = True):
        """Command -> eq. (11) with prioritized saturation -> wing forces -> eq. (2) wrench,
        then the trim offsets (:func:`trimmed_wrench`).

        Parameters
        ----------
        u, xa, theta, mass, parasitic
            See :meth:`plant.Robot.actuator_wrench`; ``theta`` is
            :meth:`actuator_parameters`'s ``[beta, d1, d2, d3, F_max, tau_o, eps_x, eps_y,
            prioritized]``.
        """
        beta, d1, d2, d3, fmax = (theta[i] for i in range(5))
        k_f = fmax * ca.cos(beta)
        gamma, saturated = prioritized_allocation(u, k_f, beta, d1, d2, d3)
        gamma_c, saturated_c = clipped_allocation(u, k_f, beta, d1, d2, d3)
        prioritized = theta[10] > 0.5
        gamma = ca.if_else(prioritized, gamma, gamma_c)
        saturated = ca.if_else(prioritized, saturated, saturated_c)
        F = gamma * fmax
        force, torque = inclined_stroke_wrench(F, beta, d1, d2, d3, parasitic)
        force, torque = trimmed_wrench(force, torque, theta[5:8], theta[8], theta[9])
        return force, torque, ca.SX(0, 1), saturated


def bee_plus_plus(**overrides) -> BeePlusPlus:
    """The Bee++ of Bena et al. 2022 (95 mg, four ISP wings); keyword overrides any field.

    Parameters
    ----------
    **overrides
        Any :class:`BeePlusPlus` field (SI units), e.g. ``mass``, ``inertia``, ``beta``.

    Returns
    -------
    BeePlusPlus
        Defaults cited in :mod:`plant.parameters`.
    """
    fields = dict(
        name="Bee++",
        mass=P.BEE_MASS,
        inertia=np.diag([P.BEE_JXX, P.BEE_JYY, P.BEE_JZZ]),
        controller_rate=P.BEE_CONTROLLER_RATE,
        sensing=Sensing(latency=P.BEE_LATENCY),
        arena=Disturbances(random_torque_std=P.BEE_ARENA_TORQUE_STD,
                           random_vertical_force_std=P.BEE_ARENA_VERTICAL_FORCE_STD),
    )
    fields.update(overrides)
    return BeePlusPlus(**fields)
