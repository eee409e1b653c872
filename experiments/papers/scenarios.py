"""Registry of every paper experiment the simulator runs, by name.

``SCENARIOS[name](quick=..., conditions=FlightConditions(...))`` runs one
(:class:`experiments.FlightConditions`: sensing and the robot's arena disturbances);
:func:`run_scenarios` runs several and
:func:`reproduce_rows` flattens them into the rows ``microflight reproduce`` prints. ``quick=True``
flies shortened versions (for tests and previews): its numbers are not comparable to the papers'.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable
from functools import partial

from experiments.conditions import FlightConditions
from experiments.papers import bena, chirarattananon, claim
from experiments.results import ScenarioResult
from microflight import InvalidInput


def _quick(quick: bool, **short):
    return short if quick else {}


def _bena_hover(quick: bool = False, **kw) -> ScenarioResult:
    return bena.hover(**kw, **_quick(quick, duration=3.0, seeds=(0,)))


def _bena_yaw_off(quick: bool = False, **kw) -> ScenarioResult:
    return bena.yaw_off(**kw, **_quick(quick, duration=3.0))


def _bena_yaw_steps(quick: bool = False, **kw) -> ScenarioResult:
    return bena.yaw_steps(**kw, **_quick(quick, hold=1.0))


def _bena_yaw_sine(quick: bool = False, **kw) -> ScenarioResult:
    return bena.yaw_sine(**kw, **_quick(quick, duration=3.0))


def _bena_yaw_pointing(quick: bool = False, **kw) -> ScenarioResult:
    return bena.yaw_pointing(**kw, **_quick(quick, duration=4.0))


def _bena_infinity(yaw: str, quick: bool = False, **kw) -> ScenarioResult:
    return bena.infinity(yaw=yaw, **kw, **_quick(quick, duration=4.0))


def _robobee_hover(flight: int, quick: bool = False, **kw) -> ScenarioResult:
    return chirarattananon.hover(flight=flight, **kw, **_quick(quick, duration=3.0, settle=1.0))


def _robobee_trajectory(duration: float, method: str = "min_snap", quick: bool = False,
                        **kw) -> ScenarioResult:
    return chirarattananon.trajectory(duration, method=method, **kw)


def _robobee_claim(quick: bool = False, **kw) -> ScenarioResult:
    return claim.claim(**kw, **_quick(quick, durations=(1.0, 0.4), seeds=(0,)))


#: Scenario name -> runner ``f(quick=False, conditions=...) -> ScenarioResult``.
SCENARIOS: dict[str, Callable[..., ScenarioResult]] = {
    "bena_hover": _bena_hover,
    "bena_yaw_off": _bena_yaw_off,
    "bena_yaw_steps": _bena_yaw_steps,
    "bena_yaw_sine": _bena_yaw_sine,
    "bena_yaw_pointing": _bena_yaw_pointing,
    "bena_infinity_yaw_off": partial(_bena_infinity, "off"),
    "bena_infinity_yaw_on": partial(_bena_infinity, "track"),
    "robobee_hover_1": partial(_robobee_hover, 1),
    "robobee_hover_2": partial(_robobee_hover, 2),
    "robobee_trajectory_2.0s": partial(_robobee_trajectory, 2.0),
    "robobee_trajectory_1.5s": partial(_robobee_trajectory, 1.5),
    "robobee_trajectory_1.0s": partial(_robobee_trajectory, 1.0),
    "robobee_trajectory_2.0s_min_torque": partial(_robobee_trajectory, 2.0, "min_torque"),
    "robobee_trajectory_1.5s_min_torque": partial(_robobee_trajectory, 1.5, "min_torque"),
    "robobee_trajectory_1.0s_min_torque": partial(_robobee_trajectory, 1.0, "min_torque"),
    "robobee_claim": _robobee_claim,
}


def run_scenario(
    name: str, *, conditions: FlightConditions = FlightConditions(), quick: bool = False
) -> ScenarioResult:
    """Run the scenario called ``name`` (a key of :data:`SCENARIOS`).

    Parameters
    ----------
    name : str
        Scenario name.
    conditions : FlightConditions
        Sensing and disturbances.
    quick : bool
        Shortened flights (numbers not comparable to the papers').

    Returns
    -------
    ScenarioResult
        Its flights and metrics.
    """
    if name not in SCENARIOS:
        raise InvalidInput(
            f"scenario: unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}"
        )
    return SCENARIOS[name](conditions=conditions, quick=quick)


def run_scenarios(
    names: Iterable[str] | None = None, *, conditions: FlightConditions = FlightConditions(),
    quick: bool = False, workers: int | None = 1, scheduler: str | None = None,
) -> list[ScenarioResult]:
    """Run several scenarios (all by default), returned in registry order.

    Parameters
    ----------
    names : iterable of str, optional
        Scenario names; default all of :data:`SCENARIOS`.
    conditions : FlightConditions
        Sensing and disturbances.
    quick : bool
        Shortened flights.
    workers : int or None
        Local worker processes of the Dask engine sharing the scenarios
        (:func:`experiments.engine.run_tasks`; ``None``: all local cores, ``1``: this process).
    scheduler : str, optional
        Address of an existing Dask scheduler to run on instead.

    Returns
    -------
    list of ScenarioResult
        In the order of ``names``.  A scenario that raises stops the job with its error.
    """
    from experiments.engine import run_tasks

    names = list(SCENARIOS) if names is None else list(names)
    for n in names:
        if n not in SCENARIOS:
            raise InvalidInput(
                f"scenario: unknown scenario {n!r}; choose one of {', '.join(SCENARIOS)}"
            )
    task = partial(run_scenario, conditions=conditions, quick=quick)
    done: dict[int, ScenarioResult] = {}
    for i, result, error in run_tasks(task, names, workers=workers, scheduler=scheduler,
                                      label="reproduce",
                                      key_prefix=f"scenario-{uuid.uuid4().hex}"):
        if error is not None:
            raise error
        done[i] = result
    return [done[i] for i in range(len(names))]


def reproduce_rows(results: Iterable[ScenarioResult]) -> list[dict]:
    """All rows ``{"scenario", "robot", "controller", "metric", "unit", "ours", "paper",
    "calibrated"}``.

    Parameters
    ----------
    results : iterable of ScenarioResult
        Results of :func:`run_scenarios`.
    """
    return [row for r in results for row in r.rows()]
