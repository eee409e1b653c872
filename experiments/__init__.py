"""experiments: the papers' scenarios, controller comparisons, sweeps, figures and the CLI.

Public API::

    run_scenario, run_scenarios, reproduce_rows, SCENARIOS   # every paper experiment by name
    bena, chirarattananon                                    # the scenarios as functions
    ScenarioResult, Metric, PAPER, PaperValue                # results; the papers' numbers
    compare, CompareResult, FAMILIES, PathFamily             # controllers on aggressive paths
    sweep, SweepResult                                       # Monte Carlo over seeds/parameters
    campaign, read_table                                     # grids x perturbations on Dask
    FlightConditions                                         # sensing and disturbances of flights
    registry, register_robot, register_controller            # robots/controllers by name
    lab, metrics, figures                                    # arena model, metrics, figures

``figures`` (matplotlib) and ``campaign``/``read_table`` (pandas, Dask) are imported on first
use.
"""

from __future__ import annotations

import importlib
from typing import Any

from experiments import lab, metrics, registry
from experiments.compare import CompareResult, compare
from experiments.conditions import FlightConditions
from experiments.papers import bena, chirarattananon
from experiments.papers.paper_values import PAPER, PaperValue
from experiments.papers.scenarios import SCENARIOS, reproduce_rows, run_scenario, run_scenarios
from experiments.paths import FAMILIES, PathFamily
from experiments.registry import register_controller, register_robot
from experiments.results import Metric, ScenarioResult
from experiments.sweep import SweepResult, sweep

__all__ = [
    "FAMILIES",
    "PAPER",
    "SCENARIOS",
    "CompareResult",
    "FlightConditions",
    "Metric",
    "PaperValue",
    "PathFamily",
    "ScenarioResult",
    "SweepResult",
    "TuneResult",
    "bena",
    "campaign",
    "chirarattananon",
    "compare",
    "figures",
    "lab",
    "metrics",
    "read_table",
    "register_controller",
    "register_robot",
    "registry",
    "reproduce_rows",
    "run_scenario",
    "run_scenarios",
    "sweep",
    "tune",
]


def __getattr__(name: str) -> Any:
    if name == "figures":
        return importlib.import_module("experiments.figures")
    if name in ("campaign", "read_table"):
        return getattr(importlib.import_module("experiments.campaigns"), name)
    if name in ("tune", "TuneResult"):
        return getattr(importlib.import_module("experiments.tuning"), name)
    raise AttributeError(f"module 'experiments' has no attribute {name!r}")
