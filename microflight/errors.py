"""The toolkit's error kinds.

Every error the toolkit raises on purpose derives from :class:`MicroflightError`; the
``microflight`` command turns exactly these into one line on stderr (exit status 2) and lets any
other exception show as the bug it is. The kinds say what went wrong, so that a caller can catch
one without the others: an ``except ValueError`` catches bad arguments (:class:`InvalidInput`),
never a failed compile or a timed-out flight.
"""

from __future__ import annotations

__all__ = ["ClusterLost", "CompileError", "FlightTimeout", "InfeasibleError", "InvalidInput",
           "MicroflightError"]


class MicroflightError(Exception):
    """Base of every error the toolkit raises on purpose."""


class InvalidInput(MicroflightError, ValueError):
    """A bad argument: the message names the argument and what is wrong with it."""


class InfeasibleError(MicroflightError):
    """An optimization problem has no solution (infeasible bounds or a solver failure); the
    message names the solver and its status."""


class CompileError(MicroflightError, RuntimeError):
    """A compiled block could not be built or loaded (compiler missing, failing or hanging,
    cache directory unusable)."""


class FlightTimeout(MicroflightError, TimeoutError):
    """A task ran longer than its job's per-task ``timeout`` and was cancelled."""


class ClusterLost(MicroflightError):
    """Tasks of a job were lost to its cluster, not to their own failure: the scheduler went
    away, the cluster cancelled them, or their workers kept dying (Dask's ``KilledWorker``
    after the retries).  The job stopped; every result it yielded before is sound, and the lost
    tasks are to be run again (a campaign's ``--resume`` flies them).

    Parameters
    ----------
    message : str
        The whole line.
    reason : str
        What was lost, e.g. ``"scheduler lost"`` (default: ``message``).
    lost : tuple of int
        Indices of the tasks (a campaign's: flight numbers) that got no result.
    """

    def __init__(self, message: str, reason: str = "", lost: tuple[int, ...] = ()) -> None:
        super().__init__(message)
        self.reason, self.lost = reason or message, tuple(lost)
