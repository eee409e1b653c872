"""What a flight needs before it flies: its checked arguments, rates and inputs.

``_prepare`` checks the robot, controller, reference and duration; derives the rates (controller,
capture, log samples); refuses a flight that would not fit in memory (:func:`flight_memory`,
the ``memory_limit`` option); builds the initial state (:func:`initial_closed_loop_state`) and
draws the noise of the whole flight from the seed; gathers the constant inputs
(:func:`closed_loop_parameters`, and a parametric controller's numbers); and gets the built
block (``plant._builds``).  ``plant._simulator`` flies what it returns.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import _closed_loop as cl
from plant import _sensing as sen
from plant._builds import _block, _step_and_layout, _use_compiled
from plant._disturbances import PARAM_DIM, Disturbances
from plant._robot import Robot
from plant._sim_options import (
    SimOptions,
    check_duration,
    check_memory,
    make_options,
    option_vector,
    seeded_generator,
)
from plant.quaternion import quat_from_euler_zyx
from plant.rigid_body import state_vector
from plant.signals import CMD_DIM, REF_DIM


def _check_controller(controller) -> None:
    for attr in ("step_function", "initial_state", "rate", "n_state"):
        if not hasattr(controller, attr):
            raise InvalidInput(f"controller lacks '{attr}' (see plant.protocol.Controller)")
    try:
        rate = float(controller.rate)
    except (TypeError, ValueError):
        rate = math.nan
    if not (rate > 0 and math.isfinite(rate)):
        raise InvalidInput(f"controller.rate must be a positive, finite number of Hz, got "
                               f"{controller.rate!r}")


def closed_loop_parameters(robot: Robot, controller,
                           disturbances: Disturbances | None = None) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """The constant inputs ``(theta, delta)`` of :func:`closed_loop_step` for this robot and
    disturbance set (default: none but the ISP force)."""
    d = Disturbances() if disturbances is None else disturbances
    theta = np.concatenate([robot.rigid_body_parameters(), robot.actuator_parameters()])
    return theta, d.vector(1.0 / float(controller.rate))


def _rates(controller, sensing, opts: SimOptions, duration: float):
    rate = float(controller.rate)
    ratio = rate / sensing.rate
    if not sensing.ideal and abs(ratio - round(ratio)) > 1e-9:
        raise InvalidInput(f"controller rate {rate} Hz is not a multiple of the capture rate "
                               f"{sensing.rate} Hz")
    n_inner = rate / opts.log_rate
    if abs(n_inner - round(n_inner)) > 1e-9:
        raise InvalidInput(
            f"log_rate {opts.log_rate} Hz must divide the controller rate {rate} Hz"
        )
    n_inner = int(round(n_inner))
    if not (duration > 0 and math.isfinite(duration)):
        raise InvalidInput(f"duration must be positive and finite, got {duration}")
    if duration * opts.log_rate < 1 - 1e-9:
        raise InvalidInput(
            f"log_rate {opts.log_rate:g} Hz logs no sample in a {duration:g}-s flight "
            f"(log_rate x duration must be >= 1): raise log_rate to at least "
            f"{1 / duration:g} Hz or fly longer")
    n_log = max(1, int(math.ceil(duration * opts.log_rate - 1e-9)))
    return rate, max(1, int(round(ratio))), n_inner, n_log


def _reference_samples(reference, t: np.ndarray) -> np.ndarray:
    for attr in ("reference_samples", "initial_position", "initial_yaw"):
        if not hasattr(reference, attr):
            raise InvalidInput(f"reference lacks '{attr}()' (needs reference_samples(t), "
                                   "initial_position(), initial_yaw())")
    R = np.asarray(reference.reference_samples(t), dtype=float)
    if R.shape != (t.size, REF_DIM):
        raise InvalidInput(f"reference.reference_samples(t) must be ({t.size}, {REF_DIM}), "
                               f"got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise InvalidInput("reference.reference_samples(t) returned non-finite values")
    return R


def _initial_rigid_body(reference, opts: SimOptions) -> np.ndarray:
    p0 = np.asarray(reference.initial_position(), float).reshape(3)
    p0 = p0 + option_vector("position_offset", opts.position_offset, 3)
    v0 = option_vector("initial_velocity", opts.initial_velocity, 3)
    w0 = option_vector("initial_angular_velocity", opts.initial_angular_velocity, 3)
    att = opts.initial_attitude
    if att is None:
        att = (0.0, 0.0, float(reference.initial_yaw()))
    size = np.size(att) if np.ndim(att) == 1 else 0
    if size not in (3, 4):
        raise InvalidInput(f"initial_attitude must be (3,) Euler angles or a (4,) quaternion, "
                               f"got shape {np.shape(att)}")
    att = option_vector("initial_attitude", att, size)
    if size == 3:
        q0 = np.array(ca.evalf(quat_from_euler_zyx(*att))).ravel()
    else:
        if abs(np.linalg.norm(att) - 1.0) > 1e-6:
            raise InvalidInput(f"initial_attitude: a quaternion must have unit norm, got norm "
                                   f"{np.linalg.norm(att):.6g}")
        q0 = att
    return state_vector(p0, v0, q0, w0)


def initial_closed_loop_state(robot: Robot, controller, x_rb: np.ndarray, r0: np.ndarray,
                              sensing, rng: np.random.Generator | None = None,
                              disturbances: Disturbances | None = None) -> np.ndarray:
    """Closed-loop state at t = 0: actuator at hover, hover command, sensor filled with the
    initial pose, controller from ``controller.initial_state(y0, r0)``; the random torque is
    drawn from its stationary distribution when ``rng`` is given; a tether's twist (last,
    ``disturbances.tether``) starts at zero."""
    d0 = np.zeros(3)
    if rng is not None and disturbances is not None:
        d0 = np.asarray(disturbances.random_torque_std) * rng.standard_normal(3)
    u0 = np.zeros(CMD_DIM)
    u0[0] = robot.hover_thrust
    p, v, q, w = x_rb[0:3], x_rb[3:6], x_rb[6:10], x_rb[10:13]
    if sensing.ideal:
        s0 = np.zeros(0)
        y0 = np.concatenate([p, v, np.zeros(3), q, w])
    else:
        s0 = sen.initial_sensor_state(sensing, p, q)
        y0 = s0[sen.POSE_DIM * sensing.delay_samples:]
    xc0 = np.asarray(controller.initial_state(y0, r0), float).reshape(-1)
    if xc0.size != int(controller.n_state):
        raise InvalidInput(f"controller.initial_state returned {xc0.size} values, n_state is "
                               f"{controller.n_state}")
    twist = np.zeros(0 if disturbances is None or disturbances.tether is None else 1)
    return np.concatenate([x_rb, robot.hover_actuator_state(), d0, [0.0], u0, s0, xc0, twist])


def _layout_of(robot: Robot, controller, sensing) -> cl.ClosedLoopLayout:
    """The closed-loop layout without building anything (sizes for the memory estimate)."""
    return cl.ClosedLoopLayout(robot.n_actuator_state, sensing.state_dim,
                               int(controller.n_state),
                               len(robot.rigid_body_parameters()) +
                               robot.actuator_parameters().size +
                               (np.asarray(controller.parameter_vector()).size
                                if cl.is_parametric(controller) else 0))


def flight_memory(robot: Robot, controller, duration: float, flights: int = 1,
                  **options) -> int:
    """Bytes a call of :func:`simulate` (``flights`` = 1) or one mapped chunk of
    :func:`simulate_batch` needs: the noise inputs drawn at once (10 per step), the other per-step
    inputs of one outer piece (``plant._closed_loop.OUTER_PIECE`` log samples, streamed), the
    states of that piece, and the log (twice: result and FlightLog)."""
    opts = make_options(options)
    _check_controller(controller)
    sensing = sen.resolve_sensing(opts.sensing, robot.sensing)
    _, _, n_inner, n_log = _rates(controller, sensing, opts, check_duration(duration))
    return _memory_parts(_layout_of(robot, controller, sensing), n_inner, n_log, flights)[0]


def _memory_parts(layout, n_inner: int, n_log: int, flights: int) -> tuple[int, int, int]:
    """``(total, per-step inputs, log)`` bytes of :func:`flight_memory`."""
    piece = min(n_log, cl.OUTER_PIECE)
    # noise of the whole flight; per piece: reference samples (made, stacked, handed to CasADi),
    # noise slice and ticks (stacked, handed), step counters; states, parameters, piece log
    per_step = 3 * REF_DIM + 2 * cl.NOISE_DIM + 5
    per_sample = 2 * layout.n_state + 2 * (layout.n_theta + PARAM_DIM) + layout.n_log + 1
    inputs = 8 * (cl.NOISE_DIM * n_inner * n_log + per_step * n_inner * piece
                  + per_sample * piece)
    log = 8 * n_log * (2 * (layout.n_log + 1) + REF_DIM + 1)
    return flights * (inputs + log), flights * inputs, flights * log


def _guard_memory(layout, n_inner: int, n_log: int, flights: int, opts: SimOptions,
                  rate: float) -> None:
    total, inputs, log = _memory_parts(layout, n_inner, n_log, flights)
    what = ("this flight" if flights == 1 else
            f"one chunk of {flights} flights (simulate_batch's chunk)")
    ways = "fly a shorter flight, lower log_rate"
    if flights > 1:
        ways += ", pass a smaller chunk"
    check_memory(total, f"{what} needs about {total / 1e9:.3g} GB (per-step inputs "
                        f"{inputs / 1e9:.3g} GB at {rate:g} Hz, log {log / 1e9:.3g} GB at "
                        f"log_rate {opts.log_rate:g} Hz)", ways, opts.memory_limit)


def _prepare(robot, controller, reference, duration, seed, opts: SimOptions, flights: int = 1,
             reverse: bool = False):
    if not isinstance(robot, Robot):
        raise InvalidInput(f"robot must be a plant.Robot, got {type(robot).__name__}")
    _check_controller(controller)
    sensing = sen.resolve_sensing(opts.sensing, robot.sensing)
    duration = check_duration(duration)
    rate, ratio, n_inner, n_log = _rates(controller, sensing, opts, duration)
    _guard_memory(_layout_of(robot, controller, sensing), n_inner, n_log, flights, opts, rate)
    # Built with unit noise, the noise levels scale the noise inputs instead: one built flight
    # for every noise level (a noise grid compiles once), the same numbers bit for bit.
    unit = sensing if sensing.ideal else dataclasses.replace(sensing, position_noise=1.0,
                                                               attitude_noise=1.0)
    key, step, layout = _step_and_layout(robot, controller, unit, opts, parametric=True)
    N = n_inner * n_log
    r0 = _reference_samples(reference, np.zeros(1))[0]
    rng = seeded_generator(seed)
    x0 = initial_closed_loop_state(robot, controller, _initial_rigid_body(reference, opts), r0,
                                   sensing, rng, opts.disturbances)
    # The vertical-force row last, drawn after the others: every other stream is unchanged.
    noise = np.vstack([rng.standard_normal((cl.NOISE_DIM - 1, N)), rng.standard_normal((1, N))])
    if not sensing.ideal:
        noise[0:3] *= sensing.position_noise
        noise[3:sen.NOISE_DIM] *= sensing.attitude_noise
    theta, delta = closed_loop_parameters(robot, controller, opts.disturbances)
    if cl.is_parametric(controller):  # the parametric step's numbers: gains are inputs too
        theta = np.concatenate([theta, np.asarray(controller.parameter_vector(),
                                                  dtype=float).ravel()])
    use_c = _use_compiled(opts.compile)
    block = _block(key, step, layout, n_inner, use_c, strict=opts.compile is not None,
                   reverse=reverse)
    if block is None:  # compile=None and the compiled block failed: interpreted
        use_c = False
        block = _block(key, step, layout, n_inner, False, strict=True)
    fkey = (key, n_inner, n_log, use_c, reverse)
    args = dict(x0=x0, noise=noise, theta=theta, delta=delta, reference=reference,
                block=block, ratio=ratio, n_inner=n_inner, n_log=n_log)
    meta = dict(t=np.arange(0, N, n_inner) / rate, layout=layout, sensing=sensing, opts=opts,
                robot=robot, controller=controller, rate=rate, duration=float(duration))
    return fkey, args, meta
