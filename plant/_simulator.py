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

The parts: ``plant._builds`` (the built step, blocks and pieces and their caches,
:func:`clear_caches`), ``plant._flight_inputs`` (checks, rates, initial state, noise, memory
guard: everything a flight needs before it flies); here the flying and the entry points.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import _closed_loop as cl
from plant import _sensing as sen
from plant._builds import _piece_function, _step_and_layout, clear_caches
from plant._compiled import evaluate
from plant._crash import detect_crash
from plant._disturbances import Disturbances
from plant._flight_inputs import (
    _check_controller,
    _prepare,
    _reference_samples,
    closed_loop_parameters,
    flight_memory,
    initial_closed_loop_state,
)
from plant._flightlog import FlightLog
from plant._robot import Robot
from plant._sim_options import SimOptions, make_options, resolve_arena
from plant.signals import REF_DIM

#: CasADi's map modes accepted by :func:`simulate_batch`.
PARALLELIZATIONS = ("serial", "thread", "openmp")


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
        # the per-sample copies of theta and delta built sample-major, so that evaluate's
        # column-major view of them is this memory (no transposing copy: with an MPC's
        # 3486 numbers that copy cost a quarter of a flight)
        xe, L = evaluate(f, [x, np.hstack([r.T for r in R]), ticks, noise,
                             np.repeat(theta.T, n, axis=0).T, np.repeat(delta.T, n, axis=0).T])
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
            raise InvalidInput(f"{name} has {len(value)} entries, expected 1 or {n}")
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
        raise InvalidInput(f"parallelization must be one of {', '.join(PARALLELIZATIONS)}, "
                               f"got {parallelization!r}")
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise InvalidInput(f"chunk must be an integer >= 1, got {chunk!r}")
    lists = {"robot": robot, "reference": reference, "seeds": seeds,
             "disturbances": options.get("disturbances")}
    for name, v in lists.items():
        if isinstance(v, list | tuple) and len(v) == 0:
            raise InvalidInput(f"simulate_batch: {name} is an empty list (give at least one "
                                   f"{'seed' if name == 'seeds' else name}, or None)")
    B = max([len(v) for v in lists.values() if isinstance(v, list | tuple)] or [1])
    robots = _as_list(robot, B, "robot")
    refs = _as_list(reference, B, "reference")
    seed_list = _as_list(list(range(B)) if seeds is None else seeds, B, "seeds")
    dists = _as_list(options.pop("disturbances", Disturbances()), B, "disturbances")
    if len({type(r) for r in robots}) != 1:
        raise InvalidInput("simulate_batch needs robots of one class")
    if len({d.parasitic for d in dists}) != 1:
        raise InvalidInput("simulate_batch needs one value of Disturbances.parasitic")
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
            raise InvalidInput(
                "simulate_batch flights must share controller, sensing, duration"
            )
        Ls = _fly(preps, parallelization)
        logs += [_to_log(L, p[2]) for L, p in zip(Ls, preps, strict=True)]
    return logs


__all__ = ["SimOptions", "clear_caches", "closed_loop_layout", "closed_loop_parameters",
           "closed_loop_step", "flight_memory", "initial_closed_loop_state", "simulate",
           "simulate_batch"]
