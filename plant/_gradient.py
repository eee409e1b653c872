"""A flight's cost and its exact gradient with respect to the controller's numbers.

A whole closed-loop flight is one CasADi expression: the block of ``plant._closed_loop``
(controller step, robot, sensing delay line, noise as an input) accumulated over the log samples
with ``mapaccum``.  For a controller with a parametric step (its gains are the tail of the
block's input ``theta``), a scalar cost of the logged signals therefore has an exact gradient
with respect to every gain, computed by one reverse-mode sweep through the accumulated flight:
its cost is a small multiple of one flight, whatever the number of gains.  The compiled block is
built with its reverse derivative (``plant._compiled.cached_external(..., reverse=True)``, a
cache entry of its own), so the sweep runs compiled code like the flight itself.

The noise is an input of the flight, drawn from the seed: with the same seed (common random
numbers) the cost is a deterministic, piecewise smooth function of the gains.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import _closed_loop as cl
from plant._compiled import evaluate
from plant._flight_inputs import _prepare, _reference_samples
from plant._flightlog import FlightLog
from plant._sim_options import make_options

__all__ = ["FlightGradient", "flight_gradient"]

#: Built cost-and-gradient functions, keyed by (flight key, samples covered, cost).
_GRADIENTS: dict = {}


@dataclass(frozen=True)
class FlightGradient:
    """A flight's cost, its gradient and the flight itself.

    Attributes
    ----------
    value : float
        The cost of the log samples covered.
    gradient : numpy.ndarray
        ``d value / d controller.parameter_vector()``, exact (reverse mode).
    log : FlightLog
        The flight, stopped at its first crash sample like :func:`plant.simulate`'s.
    samples : int
        Log samples the cost covers: all of them, or those before the crash (the states after
        a crash are not a flight any more; a cost over them would not be differentiable).
    """

    value: float
    gradient: np.ndarray
    log: FlightLog
    samples: int


def _cost_function(fkey, block: ca.Function, layout, n_inner: int, samples: int,
                   cost: Callable, n_controller: int, gradient: bool) -> ca.Function:
    """``Function('cost_gradient', [x0, R, ticks, noise, theta, delta], [J, dJ/dpc, logs])``
    over ``samples`` log samples (cached); without ``gradient``, ``dJ/dpc`` is zeros."""
    key = (fkey, samples, cost, gradient)
    if key not in _GRADIENTS:
        names = ("x0", "R", "ticks", "noise", "theta", "delta")
        X0, R, T, Nz, th, de = cl.input_symbols(ca.MX, layout, n_inner * samples, names)
        logs, _ = cl.build_flight(block, layout, n_inner, samples)(X0, R, T, Nz, th, de)
        signals = {name: logs[s, :] for name, s in layout.log_slices().items()}
        signals["reference"] = R[:, list(range(0, n_inner * samples, n_inner))]
        J = cost(signals)
        if not (isinstance(J, ca.MX) and J.shape == (1, 1)):
            raise InvalidInput(f"cost: must return a scalar CasADi MX expression, got "
                               f"{type(J).__name__} {getattr(J, 'shape', '')}")
        grad = ca.gradient(J, th)[layout.n_theta - n_controller:] if gradient else \
            ca.MX.zeros(n_controller, 1)
        _GRADIENTS[key] = ca.Function("cost_gradient", [X0, R, T, Nz, th, de],
                                      [J, grad, logs], list(names), ["J", "gradient", "logs"])
    return _GRADIENTS[key]


def flight_gradient(robot, controller, reference, duration: float,
                    cost: Callable[[dict], ca.MX], *, seed: int = 0, gradient: bool = True,
                    **options) -> FlightGradient:
    """Fly like :func:`plant.simulate` and return ``cost`` of the flight with its exact gradient
    with respect to ``controller.parameter_vector()``.

    Parameters
    ----------
    robot : Robot
        The robot.
    controller
        A controller with a parametric step (``parameter_vector``,
        ``parametric_step_function``, ``structure_key``): every built-in controller.
    reference
        As for :func:`plant.simulate`.
    duration : float
        Flight time (s).
    cost : callable
        ``cost(signals) -> casadi.MX`` (1, 1): ``signals`` maps the log's names
        (``plant.closed_loop_layout(...).log_slices()``: ``"rigid_body"`` (13, K),
        ``"command"``, ``"force"``, ``"torque"``, ``"controller"``, ...) and ``"reference"``
        (the (22, K) reference at the log samples) to symbolic (rows, K) matrices over the K
        samples covered.  It must be hashable (a frozen dataclass, a module-level function):
        the built function is cached on it.
    seed : int
        Seed of the noise, as for :func:`plant.simulate`: the same seed gives the same flight,
        whatever the gains (common random numbers).
    gradient : bool
        ``False``: the cost only (the gradient is zeros), flown by the ordinary compiled block
        -- what a black-box tuner pays for a trial.
    **options
        :class:`plant.SimOptions`.

    Returns
    -------
    FlightGradient
        The cost over the samples before a crash (all samples when none), its gradient and the
        log.
    """
    from plant._simulator import _to_log

    if not cl.is_parametric(controller):
        raise InvalidInput(f"controller: {type(controller).__name__} has no parametric step "
                           "(parameter_vector, parametric_step_function, structure_key): its "
                           "gains are not inputs of the flight, so there is no gradient")
    try:
        hash(cost)
    except TypeError:
        raise InvalidInput("cost: must be hashable (a frozen dataclass or a module-level "
                           "function); the built gradient is cached on it") from None
    opts = make_options(options)
    fkey, args, meta = _prepare(robot, controller, reference, duration, seed, opts,
                                reverse=bool(gradient))
    n_inner, n_log, ratio = args["n_inner"], args["n_log"], args["ratio"]
    layout = meta["layout"]
    n_c = int(np.asarray(controller.parameter_vector()).size)
    steps = np.arange(n_inner * n_log)
    R = _reference_samples(reference, steps / meta["rate"])
    ticks = (steps % ratio == 0).astype(float)[None, :]
    meta["R"] = R[::n_inner]
    samples, log = n_log, None
    while True:
        n = n_inner * samples
        f = _cost_function(fkey, args["block"], layout, n_inner, samples, cost, n_c,
                           bool(gradient))
        J, grad, logs = evaluate(f, [args["x0"], R[:n].T, ticks[:, :n], args["noise"][:, :n],
                                     args["theta"], args["delta"]])
        if log is None:
            log = _to_log(logs, meta)
        covered = log.t.size
        if covered >= samples or covered == 0:
            break
        samples = covered  # crashed: the cost of the flight before the crash
    if covered == 0:
        J, grad = np.zeros((1, 1)), np.zeros((n_c, 1))
    return FlightGradient(value=float(J[0, 0]), gradient=np.asarray(grad).ravel(), log=log,
                          samples=min(covered, samples))
