"""The functions the simulator builds, and the in-memory caches that keep them.

``_step_and_layout``: the one-step closed-loop map (``plant._closed_loop``), cached on (robot
class, controller step -- or a parametric controller's structure --, sensing, options).
``_block``: the one-log-sample block that iterates it, interpreted or compiled (the ``compile``
option, resolved by ``_use_compiled``; compiled blocks come from the on-disk cache of
``plant._compiled.cached_external``).  ``_piece_function``: the outer ``mapaccum`` over log
samples, mapped over the flights of a ``simulate_batch`` chunk.  :func:`clear_caches` forgets
them all.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import _closed_loop as cl
from plant._compiled import CompileError, cached_external, compiler_available, warn_interpreted
from plant._robot import Robot
from plant._sim_options import SimOptions, resolve_arena

_STEP_CACHE: dict = {}
_BLOCK_CACHE: dict = {}
_FLIGHT_CACHE: dict = {}
#: What each step flies (robot, controller, latency), by step key: the manifest of its compiled
#: blocks says it, for ``microflight cache info``.
_LABELS: dict = {}


def clear_caches() -> None:
    """Forget every simulation this process built or loaded (steps, blocks, flights, compiled
    libraries, flat maps); the next :func:`simulate` builds again and reads the on-disk cache of
    compiled blocks (it is not deleted).  For tests and for measuring cold-start costs.
    """
    from plant import _compiled, _robot, flatness

    _STEP_CACHE.clear()
    _LABELS.clear()
    _robot._PARAMETRIC_ACTUATOR.clear()
    _BLOCK_CACHE.clear()
    _FLIGHT_CACHE.clear()
    cl._PIECES.clear()
    _compiled.clear_loaded()
    flatness._flat_function.cache_clear()
    flatness._ref_yaw_function.cache_clear()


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
    tethered = opts.disturbances.tether is not None
    if tethered:  # a tether is built in (plant.tether); untethered keys are as before
        key = (*key, "tether")
    if key not in _STEP_CACHE:
        f, layout = cl.build_closed_loop_step(robot, controller, sensing,
                                              opts.disturbances.parasitic, opts.plant_substeps,
                                              diagonal, floor=floor, parametric=parametric,
                                              tether=tethered)
        _STEP_CACHE[key] = (f, layout, step_fn)  # keep step_fn alive so its id stays unique
        _LABELS[key] = _label(robot, controller, sensing)
    f, layout, _ = _STEP_CACHE[key]
    return key, f, layout


def _label(robot: Robot, controller, sensing) -> dict:
    """What a step flies, in words: robot, controller and sensing latency."""
    latency = "ideal sensing" if sensing.ideal else f"{sensing.latency * 1e3:g} ms"
    name = getattr(controller, "name", None) or type(controller).__name__
    return dict(robot=robot.short_name, controller=str(name), latency=latency)


def _use_compiled(compile_option) -> bool:
    """The ``compile`` option resolved: ``None`` means compiled when a C compiler is present
    (else interpreted, with a warning once per process)."""
    if compile_option is None:
        if not compiler_available():
            warn_interpreted("no C compiler (gcc or cc) is on the PATH")
            return False
        return True
    if compile_option and not compiler_available():
        raise InvalidInput("compile=True needs a C compiler (gcc or cc) on the PATH; "
                               "use compile=False or compile=None")
    return bool(compile_option)


def _block(key, step, layout, n_inner: int, use_c: bool, strict: bool,
           reverse: bool = False) -> ca.Function | None:
    """The one-log-sample block (``plant._closed_loop.build_block``), cached in memory; compiled
    blocks come from the on-disk cache of ``plant._compiled.cached_external`` (with
    ``reverse``: compiled with their reverse derivative, for gradients).  A compiled block
    that cannot be built (unwritable cache directory, compiler error or timeout) raises when
    ``strict``, else gives None with a warning (remembered: the caller falls back to the
    interpreted block; a later ``strict`` call tries again, so ``compile=True`` never flies
    interpreted because an earlier ``compile=None`` did)."""
    bkey = (key, n_inner, use_c) + (("reverse",) if reverse else ())
    if bkey not in _BLOCK_CACHE or (strict and _BLOCK_CACHE[bkey] is None):
        try:
            compile_block = functools.partial(cached_external, label=_LABELS.get(key),
                                              reverse=reverse)
            _BLOCK_CACHE[bkey] = cl.build_block(step, layout, n_inner,
                                                compile_block if use_c else None)
        except (CompileError, OSError, RuntimeError) as exc:
            if strict or not use_c:
                raise
            warn_interpreted(f"the compiled block could not be built: {exc}")
            _BLOCK_CACHE[bkey] = None
    return _BLOCK_CACHE[bkey]


def _piece_function(fkey, block: ca.Function, n: int, flights: int, parallelization: str):
    """The outer ``mapaccum`` of ``n`` log samples (``plant._closed_loop``), mapped over
    ``flights`` flights; cached in ``_FLIGHT_CACHE``."""
    pkey = (fkey[0], fkey[1], n, *fkey[3:])
    if pkey not in _FLIGHT_CACHE:
        _FLIGHT_CACHE[pkey] = cl._piece(block, n)
    if flights == 1:
        return _FLIGHT_CACHE[pkey]
    mkey = (pkey, "map", flights, parallelization)
    if mkey not in _FLIGHT_CACHE:
        _FLIGHT_CACHE[mkey] = _FLIGHT_CACHE[pkey].map(flights, parallelization)
    return _FLIGHT_CACHE[mkey]
