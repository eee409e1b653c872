"""Every public function that takes ``**kwargs`` refuses a keyword it does not know.

A ``**kwargs`` parameter swallows a misspelt option (``simulate(..., sede=3)``) unless the
function, or the one it forwards to, checks the names; a silently ignored option is the worst
answer a toolkit can give.  As python-control's ``test_kwargs.py`` does, the public functions
with ``**kwargs`` are found by walking the packages, each is called with a keyword no function
takes, and the error must name it; a public function with ``**kwargs`` that this table does not
know fails the first test, so a new one cannot skip the check.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import typing
from collections.abc import Callable

import numpy as np
import pytest

import controllers
import controllers.mpc.weights
import plant
import trajgen
from controllers.stability import attitude, equilibria, lyapunov, region
from experiments import flights, registry

minimum_torque = importlib.import_module("trajgen.minimum_torque")  # the module, not the function

PACKAGES = ("microflight", "trajgen", "plant", "controllers", "experiments")
BAD = "no_such_option"

J = np.diag([1.4e-9, 1.4e-9, 0.5e-9])
KQ, KW = np.diag([2e-6, 2e-6, 1e-6]), np.diag([2e-7, 2e-7, 1e-7])
W = np.array([[0.0, 0.0, 0.1], [0.05, 0.0, 0.12], [0.1, 0.0, 0.1]])
T = np.array([0.0, 1.0, 2.0])


def _hover():
    return trajgen.references.hover((0.0, 0.0, 0.15))


def _bee_gains():
    return controllers.BeeCascaded(plant.bee_plus_plus()).gains


def _single_loop_gains():
    return controllers.SingleLoopAdaptive(plant.robobee()).gains


#: How to call each public function with ``**kwargs``, given the bad keyword as ``{BAD: 1}``.
CALLS: dict[str, Callable[[dict], object]] = {
    "controllers.cascaded.gains.BeeCascadedGains.replace": lambda kw: _bee_gains().replace(**kw),
    "controllers.mpc.weights.MPCWeights.replace":
        lambda kw: controllers.mpc.weights.default_weights(plant.bee_plus_plus()).replace(**kw),
    "controllers.single_loop.gains.SingleLoopGains.replace":
        lambda kw: _single_loop_gains().replace(**kw),
    "controllers.stability.attitude.attitude_error_dynamics":
        lambda kw: attitude.attitude_error_dynamics(J, KQ, KW, **kw),
    "controllers.stability.attitude.attitude_jacobian":
        lambda kw: attitude.attitude_jacobian(J, KQ, KW, **kw),
    "controllers.stability.attitude.attitude_vector_field":
        lambda kw: attitude.attitude_vector_field(J, KQ, KW, **kw),
    "controllers.stability.attitude.reference_dependence":
        lambda kw: attitude.reference_dependence(J, KQ, KW, rng=np.random.default_rng(0),
                                                 n_samples=2, **kw),
    "controllers.stability.equilibria.attitude_equilibria":
        lambda kw: equilibria.attitude_equilibria(J, KQ, KW, n_starts=1, **kw),
    "controllers.stability.lyapunov.lyapunov_check":
        lambda kw: lyapunov.lyapunov_check(J, KQ, KW, rng=np.random.default_rng(0),
                                           n_samples=2, n_trajectories=1, **kw),
    "controllers.stability.lyapunov.lyapunov_rate_function":
        lambda kw: lyapunov.lyapunov_rate_function(J, KQ, KW, **kw),
    "controllers.stability.region.region_of_attraction":
        lambda kw: region.region_of_attraction(J, KQ, KW, rng=np.random.default_rng(0),
                                               angles_deg=(10.0,), n_per_angle=1, **kw),
    "controllers.stability.region.simulate_attitude_error":
        lambda kw: region.simulate_attitude_error(J, KQ, KW, np.r_[1.0, 0, 0, 0, 0, 0, 0],
                                                  dt=1e-3, duration=1e-3, **kw),
    "experiments.flights.fly_seeds":
        lambda kw: flights.fly_seeds("bee++", "cascaded", _hover(), 0.01, [0], **kw),
    "experiments.flights.nominal_controller":
        lambda kw: flights.nominal_controller("bee++", "cascaded", **kw),
    "experiments.registry.entries.ControllerEntry.make":
        lambda kw: registry.controller("cascaded").make(plant.bee_plus_plus(), **kw),
    "experiments.registry.table.make_controller":
        lambda kw: registry.make_controller("cascaded", plant.bee_plus_plus(), **kw),
    "plant._flight_inputs.flight_memory":
        lambda kw: plant.flight_memory(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), 0.01, **kw),
    "plant._gradient.flight_gradient":
        lambda kw: plant.flight_gradient(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), _hover(), 0.01, lambda log: 0, **kw),
    "plant._simulator.closed_loop_layout":
        lambda kw: plant.closed_loop_layout(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), **kw),
    "plant._simulator.closed_loop_step":
        lambda kw: plant.closed_loop_step(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), **kw),
    "plant._simulator.simulate":
        lambda kw: plant.simulate(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), _hover(), 0.01, **kw),
    "plant._simulator.simulate_batch":
        lambda kw: plant.simulate_batch(plant.bee_plus_plus(), controllers.BeeCascaded(
            plant.bee_plus_plus()), _hover(), 0.01, seeds=[0], **kw),
    "plant.bee.bee_plus_plus": lambda kw: plant.bee_plus_plus(**kw),
    "plant.robobee.robobee": lambda kw: plant.robobee(**kw),
    "plant.tether.Tether.at_rest": lambda kw: plant.Tether.at_rest((0.0, 0.0, 0.1), **kw),
    "trajgen.minimum_derivative.min_jerk": lambda kw: trajgen.min_jerk(W, T, **kw),
    "trajgen.minimum_derivative.min_snap": lambda kw: trajgen.min_snap(W, T, **kw),
    "trajgen.minimum_torque.MinimumTorqueOptions.of":
        lambda kw: minimum_torque.MinimumTorqueOptions.of(**kw),
    "trajgen.minimum_torque.minimum_torque":
        lambda kw: minimum_torque.minimum_torque(W, T, plant.bee_plus_plus(), **kw),
    "trajgen.minimum_torque.minimum_torque_solve":
        lambda kw: minimum_torque.minimum_torque_solve(W, T, plant.bee_plus_plus(), **kw),
}


def _is_protocol(cls: type) -> bool:
    return bool(getattr(cls, "_is_protocol", False)) or typing.Protocol in cls.__mro__


def _public_modules(package: str):
    root = importlib.import_module(package)
    yield root
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        parts = info.name.split(".")[1:]
        if any(p.startswith("_") for p in parts) or "cli" in parts:
            continue
        yield importlib.import_module(info.name)


def _functions_with_kwargs() -> set[str]:
    """Qualified names of the public functions and methods that take ``**kwargs``, as their
    ``__module__.__qualname__`` (so a re-export counts once)."""
    found = set()
    for package in PACKAGES:
        for module in _public_modules(package):
            for name, obj in vars(module).items():
                if name.startswith("_") or not str(getattr(obj, "__module__", "")).startswith(
                        package):
                    continue
                members = [obj] if inspect.isfunction(obj) else []
                if inspect.isclass(obj) and not _is_protocol(obj):
                    for attr, value in vars(obj).items():
                        func = getattr(value, "__func__", value)
                        if inspect.isfunction(func) and (not attr.startswith("_")
                                                         or attr == "__init__"):
                            members.append(func)
                for func in members:
                    params = inspect.signature(func).parameters.values()
                    if any(p.kind is p.VAR_KEYWORD for p in params):
                        found.add(f"{func.__module__}.{func.__qualname__}")
    return found


def test_every_function_with_kwargs_is_checked():
    found = _functions_with_kwargs()
    assert found - set(CALLS) == set(), "add these to CALLS"
    assert set(CALLS) - found == set(), "these no longer take **kwargs: drop them from CALLS"


@pytest.mark.parametrize("name", sorted(CALLS))
def test_an_unknown_keyword_is_refused_by_name(name):
    with pytest.raises((TypeError, ValueError)) as info:
        CALLS[name]({BAD: 1})
    assert BAD in str(info.value), f"{name}: {type(info.value).__name__}: {info.value}"
