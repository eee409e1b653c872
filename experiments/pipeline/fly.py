"""One flight, anywhere: ``fly(spec) -> FlightSummary``, the step every multi-flight tool
(``compare``, ``sweep`` and campaigns) runs on its workers."""

from __future__ import annotations

import dataclasses
import os
import socket
import sys
import time
import traceback

from experiments.pipeline.path import flight_path
from experiments.pipeline.setup import flight_setup
from experiments.pipeline.spec import FlightSpec
from experiments.pipeline.summary import FlightSummary, summarize


def worker_name() -> str:
    """The Dask worker's address, else ``host:pid`` of this process."""
    if "distributed" in sys.modules:  # a Dask worker has it imported; never import it here
        try:
            return str(sys.modules["distributed"].get_worker().address)
        except ValueError:
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def error_text(exc: BaseException) -> str:
    """``"Kind: message (file:line)"`` of an exception: the ``error`` of its flight.

    Parameters
    ----------
    exc : BaseException
        The exception the flight raised.
    """
    last = traceback.extract_tb(exc.__traceback__)[-1:]
    where = f" ({last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno})" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


def fly(spec: FlightSpec, *, catch: bool = False) -> FlightSummary:
    """Fly one spec in this process and summarize it over its path's scored window.

    The robot, controller and options are :func:`~experiments.pipeline.setup.flight_setup`'s,
    the path :func:`~experiments.pipeline.path.flight_path`'s.

    Parameters
    ----------
    spec : FlightSpec
        The flight.
    catch : bool
        A flight that raises is a summary with its ``error`` (and NaN metrics) instead of the
        exception: one bad flight of a campaign is a row, not the end of it.

    Returns
    -------
    FlightSummary
        Its numbers, ``wall_time`` (setting up, flying and summarizing) and ``worker``.
    """
    import plant

    start = time.perf_counter()
    try:
        robot, ctrl, options = flight_setup(spec)
        reference, duration, t0, t1 = flight_path(spec)
        log = plant.simulate(robot, ctrl, reference, duration, seed=spec.seed, **options)
        summary = summarize(log, spec, robot, t0, t1, ctrl)
    except Exception as exc:
        if not catch:
            raise
        summary = FlightSummary(spec, error=error_text(exc))
    return dataclasses.replace(summary, wall_time=time.perf_counter() - start,
                               worker=worker_name())
