"""Many flights on the Dask engine (:mod:`experiments.engine`): each described by a picklable
:class:`~experiments.pipeline.FlightSpec`, flown by :func:`experiments.pipeline.fly` on a
worker, and summarized by a :class:`~experiments.pipeline.FlightSummary` (numbers only, no
logs) collected back in order.  Used by the comparison.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable

from experiments.pipeline import FlightSpec, FlightSummary, fly


def run_specs(
    specs: Iterable[FlightSpec],
    *,
    workers: int | None = 1,
    scheduler: str | None = None,
    label: str = "flights",
) -> list[FlightSummary]:
    """Fly every spec on the Dask engine and return the summaries in the order of ``specs``.

    Parameters
    ----------
    specs : iterable of FlightSpec
        The flights.
    workers : int or None
        Local worker processes (:func:`experiments.engine.run_tasks`: ``None`` all local cores,
        ``1`` this process).
    scheduler : str, optional
        Address of an existing Dask scheduler instead.
    label : str
        Progress-bar label (shown on a terminal only).

    Returns
    -------
    list of FlightSummary
        One per spec.  A flight that raises stops the job with its error (the other flights
        are cancelled).
    """
    from experiments.engine import run_tasks

    specs = list(specs)
    out: list[FlightSummary | None] = [None] * len(specs)
    for i, summary, error in run_tasks(fly, specs, workers=workers, scheduler=scheduler,
                                       label=label, key_prefix=f"spec-{uuid.uuid4().hex}"):
        if error is not None:
            raise error
        out[i] = summary
    return out  # type: ignore[return-value]
