"""Registry of every paper experiment the simulator runs, by name.

``SCENARIOS[name](sensing=..., quick=...)`` runs one; :func:`run_scenarios` runs several and
:func:`reproduce_rows` flattens them into the rows ``microflight reproduce`` prints. ``quick=True``
flies shortened versions (for tests and previews): its numbers are not comparable to the papers'.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import partial

from experiments import bena, chirarattananon
from experiments.results import ScenarioResult


def _bena_hover(sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.hover(sensing=sensing, **({"duration": 3.0, "seeds": (0,)} if quick else {}))


def _bena_yaw_off(sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.yaw_off(sensing=sensing, **({"duration": 3.0} if quick else {}))


def _bena_yaw_steps(sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.yaw_steps(sensing=sensing, **({"hold": 1.0} if quick else {}))


def _bena_yaw_sine(sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.yaw_sine(sensing=sensing, **({"duration": 3.0} if quick else {}))


def _bena_yaw_pointing(sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.yaw_pointing(sensing=sensing, **({"duration": 4.0} if quick else {}))


def _bena_infinity(yaw: str, sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    return bena.infinity(yaw=yaw, sensing=sensing, **({"duration": 4.0} if quick else {}))


def _robobee_hover(flight: int, sensing: str = "realistic", quick: bool = False):
    kw = {"duration": 3.0, "settle": 1.0} if quick else {}
    return chirarattananon.hover(flight=flight, sensing=sensing, **kw)


def _robobee_trajectory(duration: float, sensing: str = "realistic", quick: bool = False):
    return chirarattananon.trajectory(duration, sensing=sensing)


#: Scenario name -> runner ``f(sensing="realistic", quick=False) -> ScenarioResult``.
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
}


def run_scenario(name: str, *, sensing: str = "realistic", quick: bool = False) -> ScenarioResult:
    """Run the scenario called ``name`` (a key of :data:`SCENARIOS`)."""
    if name not in SCENARIOS:
        raise ValueError(
            f"scenario: unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}"
        )
    return SCENARIOS[name](sensing=sensing, quick=quick)


def run_scenarios(
    names: Iterable[str] | None = None, *, sensing: str = "realistic", quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> list[ScenarioResult]:
    """Run several scenarios (all by default) in registry order."""
    names = list(SCENARIOS) if names is None else list(names)
    for n in names:
        if n not in SCENARIOS:
            raise ValueError(
                f"scenario: unknown scenario {n!r}; choose one of {', '.join(SCENARIOS)}"
            )
    out = []
    for n in names:
        if progress is not None:
            progress(n)
        out.append(run_scenario(n, sensing=sensing, quick=quick))
    return out


def reproduce_rows(results: Iterable[ScenarioResult]) -> list[dict]:
    """All rows ``{"scenario", "robot", "controller", "metric", "unit", "ours", "paper"}``."""
    return [row for r in results for row in r.rows()]
