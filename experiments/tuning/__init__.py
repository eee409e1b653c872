"""Tuning every controller by the same rules: exact gradients through the whole flight, a
black-box baseline on the same budget, a stability gate, and held-out paths.

Modules: :mod:`~experiments.tuning.objective` (what is minimized),
:mod:`~experiments.tuning.space` (the gains as a box of log factors),
:mod:`~experiments.tuning.evaluate` (flying a candidate), :mod:`~experiments.tuning.gate` (the
stability gate), :mod:`~experiments.tuning.methods` (the two tuners),
:mod:`~experiments.tuning.result` (:class:`TuneResult`) and :mod:`~experiments.tuning.api`
(:func:`tune`).
"""

from experiments.tuning.api import resolve_paths, tune
from experiments.tuning.evaluate import TuneSetup
from experiments.tuning.gate import StabilityVerdict
from experiments.tuning.methods import METHODS, HistoryPoint
from experiments.tuning.objective import TuneObjective
from experiments.tuning.result import Scores, TuneResult

__all__ = [
    "METHODS",
    "HistoryPoint",
    "Scores",
    "StabilityVerdict",
    "TuneObjective",
    "TuneResult",
    "TuneSetup",
    "resolve_paths",
    "tune",
]
