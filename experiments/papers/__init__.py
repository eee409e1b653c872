"""The two papers' experiments: Bena et al. 2022 (Bee++) and Chirarattananon et al. 2014 (RoboBee).

:mod:`~experiments.papers.bena` and :mod:`~experiments.papers.chirarattananon` hold the scenarios,
:mod:`~experiments.papers.claim` tests the RoboBee paper's claim against its cascaded baseline,
:mod:`~experiments.papers.hypotheses` tests candidate causes of the Bee++ results we miss,
:mod:`~experiments.papers.paper_values` the papers' printed numbers (the only typed-in data), and
:mod:`~experiments.papers.scenarios` the table of every scenario by name.
"""

from experiments.papers import bena, chirarattananon, claim, hypotheses
from experiments.papers.paper_values import PAPER, PaperValue
from experiments.papers.scenarios import SCENARIOS, reproduce_rows, run_scenario, run_scenarios

__all__ = [
    "PAPER",
    "SCENARIOS",
    "PaperValue",
    "bena",
    "chirarattananon",
    "claim",
    "hypotheses",
    "reproduce_rows",
    "run_scenario",
    "run_scenarios",
]
