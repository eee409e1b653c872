"""Registry of every paper experiment the simulator runs, by name.

``SCENARIOS[name](quick=..., conditions=FlightConditions(...))`` runs one
(:class:`experiments.FlightConditions`: sensing and the robot's arena disturbances);
:func:`run_scenarios` runs several and
:func:`reproduce_rows` flattens them into the rows ``microflight reproduce`` prints. ``quick=True``
flies shortened versions (for tests and previews): its numbers are not comparable to the papers'.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial

from experiments.conditions import FlightConditions, accepts_conditions
from experiments.papers import bena, chirarattananon, claim
from experiments.results import ScenarioResult
from microflight import MicroflightError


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


@accepts_conditions
def run_scenario(
    name: str, *, conditions: FlightConditions = FlightConditions(), quick: bool = False
) -> ScenarioResult:
    """Run the scenario called ``name`` (a key of :data:`SCENARIOS`).

    Parameters
    ----------
    name : str
        Scenario name.
    conditions : FlightConditions
        Sensing and disturbances (``sensing=``/``disturbances=`` strings are accepted too).
    quick : bool
        Shortened flights (numbers not comparable to the papers').

    Returns
    -------
    ScenarioResult
        Its flights and metrics.
    """
    if name not in SCENARIOS:
        raise MicroflightError(
            f"scenario: unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}"
        )
    return SCENARIOS[name](conditions=conditions, quick=quick)


@accepts_conditions
def run_scenarios(
    names: Iterable[str] | None = None, *, conditions: FlightConditions = FlightConditions(),
    quick: bool = False, progress: Callable[[str], None] | None = None,
    workers: int | None = 1,
) -> list[ScenarioResult]:
    """Run several scenarios (all by default), returned in registry order.

    Parameters
    ----------
    names : iterable of str, optional
        Scenario names; default all of :data:`SCENARIOS`.
    conditions : FlightConditions
        Sensing and disturbances (``sensing=``/``disturbances=`` strings are accepted too).
    quick : bool
        Shortened flights.
    progress : callable, optional
        ``progress(name)``, called as each scenario starts (``workers == 1``) or finishes.
    workers : int or None
        Processes sharing the scenarios (``None``: all local cores).

    Returns
    -------
    list of ScenarioResult
        In the order of ``names``.
    """
    names = list(SCENARIOS) if names is None else list(names)
    for n in names:
        if n not in SCENARIOS:
            raise MicroflightError(
                f"scenario: unknown scenario {n!r}; choose one of {', '.join(SCENARIOS)}"
            )
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise MicroflightError(f"workers: must be at least 1, got {workers}")
    kw = {"conditions": conditions, "quick": quick}
    if workers == 1 or len(names) <= 1:
        out = []
        for n in names:
            if progress is not None:
                progress(n)
            out.append(run_scenario(n, **kw))
        return out
    # The RoboBee scenarios share one trimming flight per process: give them to one worker by
    # submitting them last, after the Bee++ ones (the pool hands out work in order).
    order = sorted(range(len(names)), key=lambda i: names[i].startswith("robobee"))
    done: dict[int, ScenarioResult] = {}
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {pool.submit(partial(run_scenario, names[i], **kw)): i for i in order}
        for fut in as_completed(futures):
            done[futures[fut]] = fut.result()
            if progress is not None:
                progress(names[futures[fut]])
    except BaseException:  # Ctrl-C or a failed scenario: stop now, not after the running ones
        from experiments.batch import stop_pool

        stop_pool(pool)
        raise
    pool.shutdown()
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
