"""One flight, one pipeline: every multi-flight tool describes a flight by a frozen spec and
flies it to a summary.

``compare``, ``sweep`` and campaigns describe each flight by a :class:`FlightSpec` and fly it
with :func:`fly`, which returns a :class:`FlightSummary`::

    spec = FlightSpec("bee++", "cascaded", "infinity", level=1.0, seed=3,
                      perturbation=(("mass", 1.05),))
    summary = fly(spec)            # in this process; a campaign sends specs to Dask workers

Modules: :mod:`~experiments.pipeline.spec` (the spec and the parameter names),
:mod:`~experiments.pipeline.setup` (robot, controller and options of a spec;
:func:`apply_parameters`), :mod:`~experiments.pipeline.path` (its path),
:mod:`~experiments.pipeline.summary` (the numbers) and :mod:`~experiments.pipeline.fly`.
"""

from experiments.pipeline.fly import fly
from experiments.pipeline.setup import apply_parameters, flight_setup
from experiments.pipeline.spec import FlightSpec, frozen_gains
from experiments.pipeline.summary import CRASH_METRICS, METRICS, FlightSummary, summarize

__all__ = ["CRASH_METRICS", "METRICS", "FlightSpec", "FlightSummary", "apply_parameters",
           "flight_setup", "fly", "frozen_gains", "summarize"]
