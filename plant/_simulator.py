"""``plant.simulate``: a whole closed-loop flight as one CasADi call.

Multi-rate: the controller runs at ``controller.rate`` (2 kHz Bee++, 10 kHz RoboBee) with its
command held over each period; motion capture samples at ``sensing.rate`` (500 Hz) with
sample-and-hold and a delay line; the plant is integrated by fixed-step RK4 at the controller period
(``plant_substeps`` = 1 by default).  That step is justified by the fastest plant time constants:
the RoboBee thrust lag (gamma h = 0.01 at 10 kHz) and closed-loop attitude modes of at most a few
hundred rad/s (lambda h < 0.1 at 2 kHz), where RK4's local error ~ (lambda h)^5 / 120 is below
1e-7 -- far under the motion-capture noise; the test suite checks that 4 substeps change a flight by
less than 1e-6 m.

The per-step inputs (reference samples, capture ticks, noise) are arrays; the flight is the
duration-independent one-log-sample block (``plant._closed_loop.build_block``) iterated by an
outer ``mapaccum`` over pieces of ``OUTER_PIECE`` log samples, each piece evaluated with its slice
of the inputs made for it (the noise is drawn at once, so a seed gives the same flight however it
is cut), so memory grows with the log.  Before anything is allocated the memory a flight needs is
estimated (:func:`flight_memory`) and checked against the ``memory_limit`` option.  With a C
compiler the block is compiled code from an on-disk cache shared by all processes
(``plant._compiled.cached_external``; the ``compile`` option).  Built functions are cached on
(robot class, controller step, sensing, options), so a second flight with the same robot type and
controller -- of any duration -- starts at once.  Robot and disturbance parameters are inputs of
the built function: other parameter values reuse it; so are a controller's gains when it offers a
parametric step (``plant.protocol``): a controller of the same structure with other gains reuses
the built (and compiled) flight.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from microflight import MicroflightError
from plant import _closed_loop as cl
from plant import _sensing as sen
from plant._compiled import (
    CompileError,
    cached_external,
    compiler_available,
    evaluate,
    warn_interpreted,
)
from plant._crash import detect_crash
from plant._disturbances import PARAM_DIM, Disturbances
from plant._flightlog import FlightLog
from plant._robot import Robot
from plant._sim_options import (
    SimOptions,
    check_duration,
    check_memory,
    make_options,
    option_vector,
    resolve_arena,
    seeded_generator,
)
from plant.quaternion import quat_from_euler_zyx
from plant.rigid_body import state_vector
from plant.signals import CMD_DIM, REF_DIM

#: CasADi's map modes accepted by :func:`simulate_batch`.
PARALLELIZATIONS = ("serial", "thread", "openmp")
_STEP_CACHE: dict = {}
_BLOCK_CACHE: dict = {}
_FLIGHT_CACHE: dict = {}


def clear_caches() -> None:
    """Forget every simulation this process built or loaded (steps, blocks, flights, compiled
    libraries, flat maps); the next :func:`simulate` builds again and reads the on-disk cache of
    compiled blocks (it is not deleted).  For tests and for measuring cold-start costs.
    """
    from plant import _compiled, _robot, flatness

    _STEP_CACHE.clear()
    _robot._PARAMETRIC_ACTUATOR.clear()
    _BLOCK_CACHE.clear()
    _FLIGHT_CACHE.clear()
    cl._PIECES.clear()
    _compiled.clear_loaded()
    flatness._flat_function.cache_clear()
    flatness._ref_yaw_function.cache_clear()


def _check_controller(controller) -> None:
    for attr in ("step_function", "initial_state", "rate", "n_state"):
        if not hasattr(controller, attr):
            raise MicroflightError(f"controller lacks '{attr}' (see plant.protocol.Controller)")
    try:
        rate = float(controller.rate)
    except (TypeError, ValueError):
        rate = math.nan
    if not (rate > 0 and math.isfinite(rate)):
        raise MicroflightError(f"controller.rate must be a positive, finite number of Hz, got "
                               f"{controller.rate!r}")


def _step_and_layout(robot: Robot, controller, sensing, opts: SimOptions,
                     parametric: bool = False):
    """The built closed-loop step (cached): with ``parametric`` (the simulator's own flights,
    for a controller with a parametric step) the controller's numbers are the tail of
    ``theta``; the public :func:`closed_loop_step` is the step with them baked in."""
    parametric = parametric and cl.is_parametric(controller)
    # A parametric controller is keyed by its structure (its numbers are inputs); any other by
    # its step function object.
    step_fn = None if parametric else controller.step_function()
    ident = ("parametric", type(controller), controller.structure_key()) if parametric \
        else id(step_fn)
    J = np.asarray(robot.inertia)
    diagonal = bool(np.all(J == np.diag(np.diag(J))))
    floor = float(resolve_arena(opts.arena).low[2])
    key = (type(robot), ident, float(controller.rate), int(controller.n_state), sensing,
           opts.disturbances.parasitic, opts.plant_substeps, diagonal, floor)
    if key not in _STEP_CACHE:
        f, layout = cl.build_closed_loop_step(robot, controller, sensing,
                                              opts.disturbances.parasitic, opts.plant_substeps,
                                              diagonal, floor=floor, parametric=parametric)
        _STEP_CACHE[key] = (f, layout, step_fn)  # keep step_fn alive so its id stays unique
    f, layout, _ = _STEP_CACHE[key]
    return key, f, layout


def closed_loop_step(robot: Robot, controller, options: SimOptions | None = None,
                     **kw) -> ca.Function:
    """The one-step closed-loop map that :func:`simulate` iterates (``plant._closed_loop``).

    ``Function('closed_loop_step', [x, r, tick, noise, theta, delta], [x_next, log])``; see
    :func:`closed_loop_layout` for the slices and :func:`initial_closed_loop_state` for a state.
    """
    opts = options if options is not None else make_options(kw)
    _check_controller(controller)
    sensing = sen.resolve_sensing(opts.sensing, robot.sensing)
    return _step_and_layout(robot, controller, sensing, opts)[1]


def closed_loop_layout(robot: Robot, controller, options: SimOptions | None = None,
                       **kw) -> cl.ClosedLoopLayout:
    """The :class:`plant._closed_loop.ClosedLoopLayout` of :func:`closed_loop_step`."""
    opts = options if options is not None else make_options(kw)
    sensing = sen.resolve_sensing(opts.sensing, robot.sensing)
    return _step_and_layout(robot, controller, sensing, opts)[2]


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
        raise MicroflightError(f"controller rate {rate} Hz is not a multiple of the capture rate "
                               f"{sensing.rate} Hz")
    n_inner = rate / opts.log_rate
    if abs(n_inner - round(n_inner)) > 1e-9:
        raise MicroflightError(
            f"log_rate {opts.log_rate} Hz must divide the controller rate {rate} Hz"
        )
    n_inner = int(round(n_inner))
    if not (duration > 0 and math.isfinite(duration)):
        raise MicroflightError(f"duration must be positive and finite, got {duration}")
    if duration * opts.log_rate < 1 - 1e-9:
        raise MicroflightError(
            f"log_rate {opts.log_rate:g} Hz logs no sample in a {duration:g}-s flight "
            f"(log_rate x duration must be >= 1): raise log_rate to at least "
            f"{1 / duration:g} Hz or fly longer")
    n_log = max(1, int(math.ceil(duration * opts.log_rate - 1e-9)))
    return rate, max(1, int(round(ratio))), n_inner, n_log


def _reference_samples(reference, t: np.ndarray) -> np.ndarray:
    for attr in ("reference_samples", "initial_position", "initial_yaw"):
        if not hasattr(reference, attr):
            raise MicroflightError(f"reference lacks '{attr}()' (needs reference_samples(t), "
                                   "initial_position(), initial_yaw())")
    R = np.asarray(reference.reference_samples(t), dtype=float)
    if R.shape != (t.size, REF_DIM):
        raise MicroflightError(f"reference.reference_samples(t) must be ({t.size}, {REF_DIM}), "
                               f"got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise MicroflightError("reference.reference_samples(t) returned non-finite values")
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
        raise MicroflightError(f"initial_attitude must be (3,) Euler angles or a (4,) quaternion, "
                               f"got shape {np.shape(att)}")
    att = option_vector("initial_attitude", att, size)
    if size == 3:
        q0 = np.array(ca.evalf(quat_from_euler_zyx(*att))).ravel()
    else:
        if abs(np.linalg.norm(att) - 1.0) > 1e-6:
            raise MicroflightError(f"initial_attitude: a quaternion must have unit norm, got norm "
                                   f"{np.linalg.norm(att):.6g}")
        q0 = att
    return state_vector(p0, v0, q0, w0)


def initial_closed_loop_state(robot: Robot, controller, x_rb: np.ndarray, r0: np.ndarray,
                              sensing, rng: np.random.Generator | None = None,
                              disturbances: Disturbances | None = None) -> np.ndarray:
    """Closed-loop state at t = 0: actuator at hover, hover command, sensor filled with the
    initial pose, controller from ``controller.initial_state(y0, r0)``; the random torque is
    drawn from its stationary distribution when ``rng`` is given."""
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
        raise MicroflightError(f"controller.initial_state returned {xc0.size} values, n_state is "
                               f"{controller.n_state}")
    return np.concatenate([x_rb, robot.hover_actuator_state(), d0, [0.0], u0, s0, xc0])


def _use_compiled(compile_option) -> bool:
    """The ``compile`` option resolved: ``None`` means compiled when a C compiler is present
    (else interpreted, with a warning once per process)."""
    if compile_option is None:
        if not compiler_available():
            warn_interpreted("no C compiler (gcc or cc) is on the PATH")
            return False
        return True
    if compile_option and not compiler_available():
        raise MicroflightError("compile=True needs a C compiler (gcc or cc) on the PATH; "
                               "use compile=False or compile=None")
    return bool(compile_option)


def _block(key, step, layout, n_inner: int, use_c: bool, strict: bool) -> ca.Function | None:
    """The one-log-sample block (``plant._closed_loop.build_block``), cached in memory; compiled
    blocks come from the on-disk cache of ``plant._compiled.cached_external``.  A compiled block
    that cannot be built (unwritable cache directory, compiler error or timeout) raises when
    ``strict``, else gives None with a warning (remembered: the caller falls back to the
    interpreted block)."""
    bkey = (key, n_inner, use_c)
    if bkey not in _BLOCK_CACHE:
        try:
            _BLOCK_CACHE[bkey] = cl.build_block(step, layout, n_inner,
                                                cached_external if use_c else None)
        except (CompileError, OSError, RuntimeError) as exc:
            if strict or not use_c:
                raise
            warn_interpreted(f"the compiled block could not be built: {exc}")
            _BLOCK_CACHE[bkey] = None
    return _BLOCK_CACHE[bkey]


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


def _prepare(robot, controller, reference, duration, seed, opts: SimOptions, flights: int = 1):
    if not isinstance(robot, Robot):
        raise MicroflightError(f"robot must be a plant.Robot, got {type(robot).__name__}")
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
    block = _block(key, step, layout, n_inner, use_c, strict=opts.compile is not None)
    if block is None:  # compile=None and the compiled block failed: interpreted
        use_c = False
        block = _block(key, step, layout, n_inner, False, strict=True)
    fkey = (key, n_inner, n_log, use_c)
    args = dict(x0=x0, noise=noise, theta=theta, delta=delta, reference=reference,
                block=block, ratio=ratio, n_inner=n_inner, n_log=n_log)
    meta = dict(t=np.arange(0, N, n_inner) / rate, layout=layout, sensing=sensing, opts=opts,
                robot=robot, controller=controller, rate=rate, duration=float(duration))
    return fkey, args, meta


def _piece_function(fkey, block: ca.Function, n: int, flights: int, parallelization: str):
    """The outer ``mapaccum`` of ``n`` log samples (``plant._closed_loop``), mapped over
    ``flights`` flights; cached in ``_FLIGHT_CACHE``."""
    pkey = (fkey[0], fkey[1], n, fkey[3])
    if pkey not in _FLIGHT_CACHE:
        _FLIGHT_CACHE[pkey] = cl._piece(block, n)
    if flights == 1:
        return _FLIGHT_CACHE[pkey]
    mkey = (pkey, "map", flights, parallelization)
    if mkey not in _FLIGHT_CACHE:
        _FLIGHT_CACHE[mkey] = _FLIGHT_CACHE[pkey].map(flights, parallelization)
    return _FLIGHT_CACHE[mkey]


def _fly(preps, parallelization: str = "serial") -> list[np.ndarray]:
    """Evaluate prepared flights that share one block, outer piece by outer piece
    (``plant._closed_loop.OUTER_PIECE`` log samples): each piece gets its slice of the per-step
    inputs (reference samples and capture ticks made for it, noise sliced), so the inputs in
    memory at once are one piece's, not the whole flight's.  The chained pieces are exactly the
    one ``mapaccum`` of ``build_flight``.  Sets ``meta["R"]`` (reference at the log samples);
    returns each flight's logs (n_log + 1, n_log)."""
    fkey, first, _ = preps[0]
    n_inner, n_log, ratio = first["n_inner"], first["n_log"], first["ratio"]
    rate = preps[0][2]["rate"]
    B = len(preps)
    x = np.stack([a["x0"] for _, a, _ in preps], axis=1)
    theta = np.stack([a["theta"] for _, a, _ in preps], axis=1)
    delta = np.stack([a["delta"] for _, a, _ in preps], axis=1)
    logs = [np.empty((preps[0][2]["layout"].n_log + 1, n_log)) for _ in preps]
    refs = [np.empty((n_log, REF_DIM)) for _ in preps]
    k = 0
    while k < n_log:
        n = min(cl.OUTER_PIECE, n_log - k)
        f = _piece_function(fkey, first["block"], n, B, parallelization)
        steps = np.arange(k * n_inner, (k + n) * n_inner)
        t = steps / rate
        ticks = np.tile((steps % ratio == 0).astype(float)[None, :], (1, B))
        R = [_reference_samples(a["reference"], t) for _, a, _ in preps]
        for b in range(B):
            refs[b][k:k + n] = R[b][::n_inner]
        noise = np.hstack([a["noise"][:, steps[0]:steps[-1] + 1] for _, a, _ in preps])
        xe, L = evaluate(f, [x, np.hstack([r.T for r in R]), ticks, noise,
                             np.repeat(theta, n, axis=1), np.repeat(delta, n, axis=1)])
        del R, noise
        x = xe[:, n - 1::n]
        for b in range(B):
            logs[b][:, k:k + n] = L[:, b * n:(b + 1) * n]
        k += n
    for (_, _, meta), R in zip(preps, refs, strict=True):
        meta["R"] = R
    return logs


def _to_log(L: np.ndarray, meta: dict) -> FlightLog:
    layout = meta["layout"]
    S = layout.log_slices()
    L = np.asarray(L).T  # (K, n_log + 1)
    cols = {name: L[:, s] for name, s in S.items()}
    sat_frac = L[:, layout.n_log]
    t = meta["t"]
    opts = meta["opts"]
    arena = resolve_arena(opts.arena)
    x = cols["rigid_body"]
    k_end, reason = detect_crash(t, x, arena, command=cols["command"],
                                 controller_state=cols["controller"])
    k = slice(0, k_end)
    return FlightLog(
        t=t[k], position=x[k, 0:3], velocity=x[k, 3:6], quaternion=x[k, 6:10],
        angular_velocity=x[k, 10:13], reference=meta["R"][k],
        reference_yaw=cols["reference_yaw"][k, 0], command=cols["command"][k],
        force=cols["force"][k], torque=cols["torque"][k],
        disturbance_torque=cols["disturbance_torque"][k], saturated=cols["saturated"][k, 0] > 0,
        saturation=sat_frac[k], measurement=cols["measurement"][k],
        controller_state=cols["controller"][k], actuator_state=cols["actuator"][k],
        crashed=reason is not None, crash_reason=reason,
        robot_name=meta["robot"].name, controller_name=str(getattr(meta["controller"], "name",
                                                                   "controller")),
        info=dict(duration=meta["duration"], controller_rate=meta["rate"],
                  sensing=repr(meta["sensing"]), disturbances=repr(opts.disturbances),
                  log_rate=opts.log_rate,
                  wing_positions=tuple(map(tuple, meta["robot"].wing_positions.tolist()))),
    )


def simulate(robot: Robot, controller, reference, duration: float, *, seed: int = 0,
             **options) -> FlightLog:
    """Fly ``controller`` on ``robot`` along ``reference`` for ``duration`` seconds.

    Parameters
    ----------
    robot : Robot
        ``plant.bee_plus_plus()``, ``plant.robobee()`` or a variant.
    controller : plant.protocol.Controller
        A CasADi step at ``controller.rate``.
    reference
        Any object with ``reference_samples(t) -> (K, 22)``, ``initial_position()`` and
        ``initial_yaw()``.
    duration : float
        Flight time (s), rounded up to whole log samples.
    seed : int
        Seed of the ``numpy.random.Generator`` that draws every noise input: same seed, same log.
    **options
        See :class:`SimOptions`.

    Returns
    -------
    FlightLog
        Stopped at the first crash sample, with ``crashed`` and ``crash_reason`` set.
    """
    opts = make_options(options)
    prep = _prepare(robot, controller, reference, duration, seed, opts)
    return _to_log(_fly([prep])[0], prep[2])


def _as_list(value, n: int, name: str) -> list:
    if isinstance(value, list | tuple):
        if len(value) not in (1, n):
            raise MicroflightError(f"{name} has {len(value)} entries, expected 1 or {n}")
        return list(value) * (n if len(value) == 1 else 1)
    return [value] * n


def simulate_batch(robot, controller, reference, duration: float, *, seeds=None,
                   parallelization: str = "serial", chunk: int = 16,
                   **options) -> list[FlightLog]:
    """Many flights at once: ``map`` over the built flight function.

    ``robot``, ``reference``, ``seeds`` and the ``disturbances`` option may each be a list (all
    lists of one length B, or length 1); every robot must be of one class and the other options
    are shared.  Flights go ``chunk`` at a time through one mapped call (the per-step inputs
    of a 20-s Bee++ flight take ~10 MB, so 100 at once would need a GB).

    Parameters
    ----------
    robot : Robot or list of Robot
        One robot class for all flights (parameter values may differ).
    controller : plant.protocol.Controller
        Shared by all flights.
    reference : reference or list of references
        As for :func:`simulate`.
    duration : float
        Flight time (s), shared.
    seeds : list of int, optional
        One seed per flight; default ``0..B-1``.  An empty list is an error.
    parallelization : str
        ``"serial"``: one flight at a time through the built flight (the cost of
        :func:`simulate` per flight); ``"thread"`` or ``"openmp"``: CasADi's ``map`` in that
        mode over ``chunk`` flights at a time (else an error).  Many flights on many cores:
        :func:`experiments.campaign`.
    chunk : int
        Flights per mapped call (``"thread"``/``"openmp"``); the memory guard (``memory_limit``
        option) applies to one chunk, so a smaller chunk is the way out of a refused batch.
    **options
        As for :func:`simulate` (``disturbances`` may be a list).

    Returns
    -------
    list of FlightLog
        B logs, each identical to the one :func:`simulate` gives for that flight.
    """
    if parallelization not in PARALLELIZATIONS:
        raise MicroflightError(f"parallelization must be one of {', '.join(PARALLELIZATIONS)}, "
                               f"got {parallelization!r}")
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise MicroflightError(f"chunk must be an integer >= 1, got {chunk!r}")
    lists = {"robot": robot, "reference": reference, "seeds": seeds,
             "disturbances": options.get("disturbances")}
    for name, v in lists.items():
        if isinstance(v, list | tuple) and len(v) == 0:
            raise MicroflightError(f"simulate_batch: {name} is an empty list (give at least one "
                                   f"{'seed' if name == 'seeds' else name}, or None)")
    B = max([len(v) for v in lists.values() if isinstance(v, list | tuple)] or [1])
    robots = _as_list(robot, B, "robot")
    refs = _as_list(reference, B, "reference")
    seed_list = _as_list(list(range(B)) if seeds is None else seeds, B, "seeds")
    dists = _as_list(options.pop("disturbances", Disturbances()), B, "disturbances")
    if len({type(r) for r in robots}) != 1:
        raise MicroflightError("simulate_batch needs robots of one class")
    if len({d.parasitic for d in dists}) != 1:
        raise MicroflightError("simulate_batch needs one value of Disturbances.parasitic")
    jobs = list(zip(robots, refs, seed_list, dists, strict=True))
    logs: list[FlightLog] = []
    if parallelization == "serial":
        # One call of the built flight per flight: a serial ``map`` computes the same thing but
        # stacks every flight's per-step inputs (~10 MB for 20 s of Bee++) into one copy and
        # allocates the mapped work vectors, which made it cost more per flight than this.
        for r, ref, s, d in jobs:
            prep = _prepare(r, controller, ref, duration, s,
                            make_options({**options, "disturbances": d}))
            logs.append(_to_log(_fly([prep])[0], prep[2]))
        return logs
    for start in range(0, B, chunk):
        part = jobs[start:start + chunk]
        preps = [_prepare(r, controller, ref, duration, s,
                          make_options({**options, "disturbances": d}), flights=len(part))
                 for r, ref, s, d in part]
        fkey = preps[0][0]
        if any(p[0] != fkey for p in preps):
            raise MicroflightError(
                "simulate_batch flights must share controller, sensing, duration"
            )
        Ls = _fly(preps, parallelization)
        logs += [_to_log(L, p[2]) for L, p in zip(Ls, preps, strict=True)]
    return logs


__all__ = ["SimOptions", "closed_loop_layout", "closed_loop_parameters", "closed_loop_step",
           "flight_memory", "initial_closed_loop_state", "simulate", "simulate_batch"]
