"""The one-step closed-loop map: sensing, controller and plant composed into one CasADi function.

One step advances the loop by one controller period ``h = 1 / controller.rate``:

1. motion capture: on a capture tick the true pose (plus noise) enters the delay line and the held
   measurement is updated (``plant._sensing``); with ideal sensing the measurement is the true
   state, its acceleration from the dynamics under the currently applied wrench;
2. the controller step ``(xc, y, r) -> (xc+, u)`` (``plant.protocol``);
3. the plant -- rigid body (``plant.rigid_body``) driven by the robot's actuator model and the
   disturbances -- integrated over ``h`` by ``substeps`` fixed RK4 steps with ``u`` held; the
   quaternion is renormalized after each RK4 step, and the floor (a unilateral constraint,
   :func:`floor_contact`) applied;
4. the random-torque and random-vertical-force states take one Gauss-Markov step.

State ``x`` (``ClosedLoopLayout.n_state``), in this order::

    [x_rb (13: p, v, q, omega), xa (robot.n_actuator_state), d (3: random torque),
     f_z (1: random vertical force), u_prev (4: the command applied during the previous step),
     s (sensor state: delay line 7 n_d then the held measurement 16; empty for ideal sensing),
     xc (controller.n_state), tether twist (1, only with a tether: ``plant.tether``)]

Inputs ``r`` (22, reference sample), ``tick`` (1: 1 on capture ticks), ``noise`` (10: standard
normal -- 6 for motion capture, 3 for the random torque, 1 for the vertical force), ``theta``
(rigid-body parameters 7 then the robot's actuator parameters) and ``delta``
(``plant._disturbances.param_dim``: ``PARAM_DIM``, then the tether's numbers with a tether).

Output ``log`` (``ClosedLoopLayout.n_log``)::

    [x_rb (13), xa, u (4), force (3, body actuator force), torque (3, body actuator torque),
     disturbance torque (3, with a tether's body torque), saturated (1),
     y (16, what the controller saw), xc+ (controller state after the step),
     reference yaw (1, ``resolve_yaw`` at the measured position)]

all at the start of the step (time ``k h``) except ``xc+``.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import _disturbances as dist
from plant import _sensing as sen
from plant import rigid_body as rb
from plant import tether as tth
from plant._crash import TOUCHDOWN_SPEED
from plant.signals import CMD_DIM, MEAS_DIM, REF_DIM, resolve_yaw

NOISE_DIM = sen.NOISE_DIM + 4


@dataclasses.dataclass(frozen=True)
class ClosedLoopLayout:
    """Sizes and offsets of the closed-loop state and log vectors (module docstring)."""

    n_actuator: int
    n_sensor: int
    n_controller: int
    n_theta: int
    n_tether: int = 0

    @property
    def n_state(self) -> int:
        return (rb.STATE_DIM + self.n_actuator + 4 + CMD_DIM + self.n_sensor + self.n_controller
                + self.n_tether)

    @property
    def n_delta(self) -> int:
        """Size of the disturbance vector ``delta`` (``plant._disturbances.param_dim``)."""
        return dist.param_dim(self.n_tether > 0)

    def state_slices(self) -> dict[str, slice]:
        sizes = [("rigid_body", rb.STATE_DIM), ("actuator", self.n_actuator),
                 ("random_torque", 3), ("random_force", 1), ("u_prev", CMD_DIM),
                 ("sensor", self.n_sensor),
                 ("controller", self.n_controller), ("tether", self.n_tether)]
        return _slices(sizes)

    def log_slices(self) -> dict[str, slice]:
        sizes = [("rigid_body", rb.STATE_DIM), ("actuator", self.n_actuator), ("command", CMD_DIM),
                 ("force", 3), ("torque", 3), ("disturbance_torque", 3), ("saturated", 1),
                 ("measurement", MEAS_DIM), ("controller", self.n_controller),
                 ("reference_yaw", 1)]
        return _slices(sizes)

    @property
    def n_log(self) -> int:
        return list(self.log_slices().values())[-1].stop


def _slices(sizes):
    out, k = {}, 0
    for name, n in sizes:
        out[name] = slice(k, k + n)
        k += n
    return out


#: Names of the inputs of every closed-loop function (step, block, flight).
INPUT_NAMES = ("x", "r", "tick", "noise", "theta", "delta")


def input_symbols(sym, layout: ClosedLoopLayout, steps: int,
                  names: tuple[str, ...] = INPUT_NAMES) -> tuple:
    """The six inputs ``(x, r, tick, noise, theta, delta)`` of a closed-loop function.

    Parameters
    ----------
    sym : type
        ``casadi.SX`` or ``casadi.MX``.
    layout : ClosedLoopLayout
        Sizes of the state and the parameters.
    steps : int
        Controller steps the function spans: the columns of ``r``, ``tick`` and ``noise``.
    names : tuple of str
        Symbol names.

    Returns
    -------
    tuple
        Symbols shaped ``(n_state,)``, ``(REF_DIM, steps)``, ``(1, steps)``,
        ``(NOISE_DIM, steps)``, ``(n_theta,)``, ``(n_delta,)``.
    """
    x, r, t, nz, th, de = names
    return (sym.sym(x, layout.n_state), sym.sym(r, REF_DIM, steps), sym.sym(t, 1, steps),
            sym.sym(nz, NOISE_DIM, steps), sym.sym(th, layout.n_theta),
            sym.sym(de, layout.n_delta))


def _sx_step(controller) -> ca.Function:
    f = controller.step_function()
    if not isinstance(f, ca.Function):
        raise InvalidInput("controller.step_function() must return a casadi.Function")
    if f.n_in() != 3 or f.n_out() != 2:
        raise InvalidInput("controller step must be Function(xc, y, r) -> (xc_next, u)")
    if f.size1_in(1) != MEAS_DIM or f.size1_in(2) != REF_DIM or f.size1_out(1) != CMD_DIM:
        raise InvalidInput(
            f"controller step sizes must be y ({MEAS_DIM}), r ({REF_DIM}) -> u ({CMD_DIM}); "
            f"got {f.size1_in(1)}, {f.size1_in(2)} -> {f.size1_out(1)}"
        )
    return f if f.is_a("SXFunction") else f.expand()


def floor_contact(z_old, z_rb, floor: float):
    """The floor as a unilateral constraint on one integration step (``z_old``: height at its
    start, ``z_rb``: rigid-body state at its end).

    A robot that ends the step below the floor at a vertical speed of at most
    ``plant._crash.TOUCHDOWN_SPEED``, having started it on or above the floor, is put back on the
    floor with its vertical velocity zeroed: it rests there while the net vertical force points
    down and takes off when the thrust exceeds its weight (frictionless, inelastic, no
    penetration).  A faster touchdown is not caught: the robot goes through the floor and the
    crash detection reports the ground contact with its speed.  Above the floor the state is
    unchanged, bit for bit (``if_else`` selects the untouched value).
    """
    z, vz = z_rb[2], z_rb[5]
    contact = ca.logic_and(ca.logic_and(z < floor, z_old >= floor), vz >= -TOUCHDOWN_SPEED)
    return ca.vertcat(z_rb[0:2], ca.if_else(contact, floor, z), z_rb[3:5],
                      ca.if_else(contact, 0, vz), z_rb[6:])


def _sx_parametric_step(controller) -> ca.Function:
    f = controller.parametric_step_function()
    if not isinstance(f, ca.Function) or f.n_in() != 4 or f.n_out() != 2:
        raise InvalidInput("controller.parametric_step_function() must return a "
                               "casadi.Function(xc, y, r, pc) -> (xc_next, u)")
    n_pc = np.asarray(controller.parameter_vector()).size
    if f.size1_in(3) != n_pc:
        raise InvalidInput(f"controller.parameter_vector() has {n_pc} entries but its "
                               f"parametric step takes pc of size {f.size1_in(3)}")
    return f if f.is_a("SXFunction") else f.expand()


def is_parametric(controller) -> bool:
    """True when ``controller`` offers a parametric step (``plant.protocol``): its numbers are
    then a runtime input of the closed loop (the tail of ``theta``)."""
    return all(hasattr(controller, a) for a in ("parametric_step_function", "parameter_vector",
                                                "structure_key"))


def build_closed_loop_step(robot, controller, sensing, parasitic: bool, substeps: int,
                           diagonal_inertia: bool = False, floor: float | None = None,
                           parametric: bool = False, tether: bool = False):
    """Build the step ``Function('closed_loop_step', [x, r, tick, noise, theta, delta],
    [x_next, log])`` and its :class:`ClosedLoopLayout` (module docstring).

    ``diagonal_inertia`` builds the cheaper model whose products of inertia are structurally zero
    (valid for robots with a diagonal inertia; ``theta``'s off-diagonal entries are then unused).
    ``floor`` (m): height of the floor the robot rests on and takes off from
    (:func:`floor_contact` after each RK4 step); None: no floor (free space, e.g. for the
    linearizations of the stability tools).
    ``parametric`` (for a controller with :func:`is_parametric`) calls its parametric step with
    ``theta``'s last ``controller.parameter_vector().size`` entries as its numbers, so one built
    step serves every gain set.
    ``tether`` builds the power tether in (``plant.tether``: one more state, the twist, and its
    numbers at the tail of ``delta``); without it the step is built exactly as before.
    """
    ctrl = _sx_parametric_step(controller) if parametric else _sx_step(controller)
    n_c = int(controller.n_state)
    if ctrl.size1_in(0) != n_c:
        raise InvalidInput(f"controller.n_state = {n_c} but its step takes xc of size "
                               f"{ctrl.size1_in(0)}")
    n_a = robot.n_actuator_state
    n_ta = robot.actuator_parameters().size
    n_pc = ctrl.size1_in(3) if parametric else 0
    layout = ClosedLoopLayout(n_a, sensing.state_dim, n_c, rb.PARAM_DIM + n_ta + n_pc,
                              int(tether))
    h = 1.0 / float(controller.rate)

    X, r, tick, noise, theta, delta = input_symbols(ca.SX, layout, 1)
    S = layout.state_slices()
    x_rb, xa, d, f_z, u_prev, s, xc, phi = (X[S[k]] for k in S)
    p_rb, th_a = theta[0:rb.PARAM_DIM], theta[rb.PARAM_DIM:rb.PARAM_DIM + n_ta]
    mass = p_rb[0]
    J_inv = rb.inverse_inertia(p_rb, diagonal_inertia)
    tau_d = dist.disturbance_torque(d, delta)
    # --- tether (plant.tether): only when built in; without it these add nothing ------------
    tp = delta[dist.PARAM_DIM:]

    def with_tether(w, z_rb, z_phi):
        if not tether:
            return w
        f_t, tau_t = tth.tether_wrench(z_rb, z_phi, tp)
        return ca.vertcat(w[0:3], w[3:6] + tau_t, w[6:9] + f_t)
    # -------------------------------------------------------------------------------------

    def wrench(u, z_rb, z_a, z_phi=phi):
        force, torque, dxa, sat = robot.actuator_wrench(u, z_a, th_a, mass, parasitic)
        w = ca.vertcat(force, torque + tau_d, dist.external_force(z_rb[rb.X_VEL], delta, f_z))
        return with_tether(w, z_rb, z_phi), dxa, force, torque, sat

    # 1. sensing
    if sensing.ideal:
        w_prev = wrench(u_prev, x_rb, xa)[0]
        acc = rb.rigid_body_rhs(x_rb, w_prev, p_rb, J_inv, diagonal_inertia)[rb.X_VEL]
        if floor is not None:  # resting on the floor, pressed down: no vertical acceleration
            pressed = ca.logic_and(ca.logic_and(x_rb[2] <= floor, x_rb[5] <= 0), acc[2] < 0)
            acc = ca.vertcat(acc[0:2], ca.if_else(pressed, 0, acc[2]))
        y = ca.vertcat(x_rb[rb.X_POS], x_rb[rb.X_VEL], acc, x_rb[rb.X_QUAT], x_rb[rb.X_OMEGA])
        s_next = s
    else:
        s_next = sen.sensor_update(sensing, s, x_rb[rb.X_POS], x_rb[rb.X_QUAT], tick,
                                   noise[0:sen.NOISE_DIM])
        y = sen.sensor_measurement(sensing, s_next)
    # 2. controller
    if parametric:
        xc_next, u = ctrl(xc, y, r, theta[rb.PARAM_DIM + n_ta:])
    else:
        xc_next, u = ctrl(xc, y, r)
    # 3. plant, command held
    _, _, force0, torque0, sat0 = wrench(u, x_rb, xa)

    def rhs(z):
        z_rb, z_a = z[0:rb.STATE_DIM], z[rb.STATE_DIM:rb.STATE_DIM + n_a]
        z_phi = z[rb.STATE_DIM + n_a:]
        if n_a == 0:  # no actuator dynamics: the held command gives a constant body wrench
            w = with_tether(ca.vertcat(force0, torque0 + tau_d,
                                       dist.external_force(z_rb[rb.X_VEL], delta, f_z)),
                            z_rb, z_phi)
            dxa = ca.SX(0, 1)
        else:
            w, dxa, *_ = wrench(u, z_rb, z_a, z_phi)
        dphi = tth.tether_twist_rate(z_rb, tp) if tether else ca.SX(0, 1)
        return ca.vertcat(rb.rigid_body_rhs(z_rb, w, p_rb, J_inv, diagonal_inertia), dxa, dphi)

    z = ca.vertcat(x_rb, xa, phi)
    for _ in range(substeps):
        z_old = z[2]
        z = rb.rk4(rhs, z, h / substeps)
        z_rb = rb.normalize_quaternion(z[0:rb.STATE_DIM])
        if floor is not None:
            z_rb = floor_contact(z_old, z_rb, float(floor))
        z = ca.vertcat(z_rb, z[rb.STATE_DIM:])
    # 4. random torque
    d_next = dist.random_torque_update(d, delta, noise[sen.NOISE_DIM:sen.NOISE_DIM + 3])
    f_z_next = dist.random_vertical_force_update(f_z, delta, noise[sen.NOISE_DIM + 3])
    n_z = rb.STATE_DIM + n_a
    X_next = ca.vertcat(z[0:n_z], d_next, f_z_next, u, s_next, xc_next, z[n_z:])
    tau_log = tau_d + tth.tether_wrench(x_rb, phi, tp)[1] if tether else tau_d
    log = ca.vertcat(x_rb, xa, u, force0, torque0, tau_log, sat0, y, xc_next,
                     resolve_yaw(r, y[0:3])[0])
    f = ca.Function("closed_loop_step", [X, r, tick, noise, theta, delta], [X_next, log],
                    list(INPUT_NAMES), ["x_next", "log"])
    return f, layout


#: Largest number of controller steps inlined into one SX block (bigger blocks build slower).
MAX_UNROLL = 20
#: Largest inlined chunk (SX instructions) of a compiled block: gcc -O1 takes ~0.3 ms per
#: instruction, so a compiled block inlines fewer steps and loops over them (a C loop) instead.
MAX_COMPILED_INSTRUCTIONS = 6_000


def _unrolled_block(step: ca.Function, layout: ClosedLoopLayout, m: int) -> ca.Function:
    """``m`` steps inlined into one SX function: ``(x, R, T, N, theta, delta) ->
    (x_end, log at the first step, number of saturated steps)``.

    Inlining removes the per-call overhead and the copy of every intermediate state and log,
    which dominate the cost of a mapaccum over single steps.
    """
    X, R, T, Nz, th, de = input_symbols(ca.SX, layout, m)
    sat_row = layout.log_slices()["saturated"].start
    x, first, nsat = X, None, 0
    for k in range(m):
        x, log = step(x, R[:, k], T[:, k], Nz[:, k], th, de)
        first = log if first is None else first
        nsat = nsat + log[sat_row]
    return ca.Function(f"steps{m}", [X, R, T, Nz, th, de], [x, first, nsat])


def build_block(step: ca.Function, layout: ClosedLoopLayout, n_inner: int,
                compile_block=None) -> ca.Function:
    """The duration-independent block that advances the loop by one log sample (``n_inner``
    steps): ``Function('block', [x, R (22, n_inner), ticks (1, n_inner), noise (9, n_inner),
    theta, delta], [x_end, log (n_log + 1)])``, the log being the step log at the block's first
    step plus the fraction of the block's steps that saturated.

    The steps are inlined SX (up to ``MAX_UNROLL`` of them; longer log periods loop over such
    chunks with a mapaccum).  ``compile_block`` (e.g. ``plant._compiled.cached_external``) turns
    the block into compiled code; its chunks then inline at most ``MAX_COMPILED_INSTRUCTIONS``
    (the C loop over chunks costs nothing measurable, the compile time grows with the chunk).
    """
    m = max(d for d in range(1, min(n_inner, MAX_UNROLL) + 1) if n_inner % d == 0)
    chunk = _unrolled_block(step, layout, m)
    if compile_block is not None:
        while m > 1 and chunk.n_instructions() > MAX_COMPILED_INSTRUCTIONS:
            m = max(d for d in range(1, m) if n_inner % d == 0)
            chunk = _unrolled_block(step, layout, m)
    if m == n_inner:
        X, R, T, Nz, th, de = chunk.sx_in()
        x_end, first, nsat = chunk(X, R, T, Nz, th, de)
        block = ca.Function("block", [X, R, T, Nz, th, de],
                            [x_end, ca.vertcat(first, nsat / n_inner)])
    else:
        X, R, T, Nz, th, de = input_symbols(ca.MX, layout, n_inner)
        xs, firsts, nsats = chunk.mapaccum("chunks", n_inner // m)(X, R, T, Nz, th, de)
        block = ca.Function("block", [X, R, T, Nz, th, de],
                            [xs[:, -1], ca.vertcat(firsts[:, 0], ca.sum2(nsats) / n_inner)])
    return block if compile_block is None else compile_block(block)


#: Log samples per outer ``mapaccum``: CasADi 3.8 builds ``mapaccum(N)`` in ~0.2 s for
#: N < 10 000 but in ~2-3 s from N = 10 000 on (measured, benchmarks/plant_simulate.py), so
#: longer flights chain pieces of this many samples in one MX graph.
OUTER_PIECE = 5000
_PIECES: dict[tuple[int, int], tuple[ca.Function, ca.Function]] = {}


def _piece(block: ca.Function, n: int) -> ca.Function:
    """``block.mapaccum`` over ``n`` samples; the full ``OUTER_PIECE`` is cached per block."""
    if n != OUTER_PIECE:
        return block.mapaccum("samples", n)
    key = (id(block), n)
    if key not in _PIECES:  # the entry keeps block alive, so its id stays unique
        _PIECES[key] = (block, block.mapaccum("samples", n))
    return _PIECES[key][1]


def build_flight(block: ca.Function, layout: ClosedLoopLayout, n_inner: int, n_log: int):
    """Whole flight as one function: CasADi's ``mapaccum`` of :func:`build_block` over the
    ``n_log`` log samples (pieces of at most ``OUTER_PIECE`` samples chained).

    ``Function('flight', [x0, R (22, N), ticks (1, N), noise (9, N), theta, delta],
    [logs (n_log + 1, n_log), x_end])``, ``N = n_inner n_log``.  Only this outer level depends on
    the duration; it costs ~1 us per log sample around a compiled block.
    """
    names = ("x0", "R", "ticks", "noise", "theta", "delta")
    X0, R, T, Nz, th, de = input_symbols(ca.MX, layout, n_inner * n_log, names)
    q, rest = divmod(n_log, OUTER_PIECE)
    x, logs, k = X0, [], 0
    for n in [OUTER_PIECE] * q + ([rest] if rest else []):
        cols = slice(k * n_inner, (k + n) * n_inner)
        xe, L = _piece(block, n)(x, R[:, cols], T[:, cols], Nz[:, cols], th, de)
        x, k = xe[:, n - 1], k + n
        logs.append(L)
    return ca.Function("flight", [X0, R, T, Nz, th, de], [ca.horzcat(*logs), x],
                       list(names), ["logs", "x_end"])
