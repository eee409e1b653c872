"""The one engine for every multi-flight job: Dask distributed.

:func:`run_tasks` applies a picklable function to picklable items and yields ``(index,
result, error)`` as each task completes:

* ``workers=1`` (and no ``scheduler``): in the calling process, one item after the other, no
  cluster (debugging, tiny jobs);
* otherwise a :class:`distributed.LocalCluster` of ``workers`` processes with one thread each
  (``None``: every local core), started for the job and stopped after it, authenticated with a
  throw-away TLS certificate (:mod:`experiments.cluster`);
* ``scheduler="tls://host:8786"``: an existing cluster (``dask scheduler`` and ``dask worker``
  on any number of machines, or dask-jobqueue on SLURM/PBS); only the client is ours.

A task's own exception is a result (its ``error``); a failure of the infrastructure is not: a
worker that dies has its tasks rescheduled by Dask (``retries``), and a task lost all the same --
the scheduler gone, the task cancelled by the cluster, its workers dead after the retries
(``KilledWorker``) -- gets no result: the other tasks finish, then the job raises
:class:`microflight.ClusterLost` with the lost indices, so the caller can run them again.  A task
that runs longer than ``timeout`` seconds on a worker is cancelled and comes back as a
:class:`FlightTimeout` error (its worker is restarted where the cluster has a nanny, which both
``LocalCluster`` and ``dask worker`` have): the limit is the caller's, so its expiry is a result.
The timeout needs a cluster: in-process tasks cannot be stopped.  ``KeyboardInterrupt`` cancels
every pending task, stops the local cluster and is re-raised, so the caller keeps what it already
received; the local workers ignore it.

A worker tunes its C allocator before its first task (:func:`tune_allocator`: Dask's
``MALLOC_TRIM_THRESHOLD_`` made every flight array a fresh ``mmap``), never the calling
process, and shares the memory guard's default limit with the other workers of its host
(:func:`experiments.cluster.share_memory`).

Progress is a tqdm bar on stderr, shown only when stderr is a terminal.  Dask's own
logging is lowered to critical errors in this process, and silenced in the local workers (their
shutdown races -- a heartbeat to a scheduler that has just closed -- logged tracebacks at the end
of long campaigns; a flight's own failure comes back through its future, as a row): a library
never talks on stdout.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from experiments.cluster import client_for, share_memory, silence_dask
from microflight import ClusterLost, FlightTimeout, InvalidInput

__all__ = ["ClusterLost", "check_workers", "client_for", "run_tasks", "silence_dask",
           "tune_allocator"]

#: Seconds between two looks at the running tasks (completion, timeouts, Ctrl-C).
POLL = 0.05
#: Event topic on which a worker announces that it starts a task (for the per-task timeout).
START_TOPIC = "microflight-task-start"


def check_workers(workers: int | None) -> int:
    """``workers`` as a whole number >= 1 (``None``: the local cores).

    Parameters
    ----------
    workers : int or None
        The requested number.

    Returns
    -------
    int
        The number of workers.
    """
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidInput(f"workers: must be a whole number >= 1, got {workers!r}")
    return n


def progress_bar(total: int, label: str):
    """A tqdm bar on stderr, disabled unless stderr is a terminal.

    Parameters
    ----------
    total : int
        Number of tasks.
    label : str
        Text before the bar.

    Returns
    -------
    tqdm.tqdm
        The bar (a context manager).
    """
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=label, file=sys.stderr, unit="flight",
                disable=not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty()),
                dynamic_ncols=True, leave=False)


#: glibc ``mallopt`` parameters (``malloc.h``) and the values :func:`tune_allocator` sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 32 * 2**20
TRIM_THRESHOLD = 64 * 2**20


@functools.cache
def tune_allocator() -> bool:
    """Let this (worker) process keep its freed flight buffers, as a plain Python process does.

    Dask starts its worker processes with ``MALLOC_TRIM_THRESHOLD_=65536``
    (``distributed.nanny.pre-spawn-environ``), which also freezes glibc's mmap threshold at
    128 kB: then every array of a flight (noise, reference samples, logs: 0.1-10 MB each) is a
    fresh ``mmap`` whose pages fault in one by one, and a 20-s Bee++ flight ran 25-40 % slower
    in a worker than in the calling process (``benchmarks/campaign.py``).  This sets the
    thresholds glibc's own adaptive rule ends at for such a program (mmap above 32 MB, trim
    above 64 MB), through ``mallopt``; memory held by a worker grows by at most that.  Once
    per process; a no-op (False) where the C library is not glibc.

    Returns
    -------
    bool
        True when the thresholds were set.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others: nothing to tune
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


def _announce_and_call(func: Callable, item: Any, index: int, announce: bool = True) -> Any:
    """Worker side: tune the allocator (once per process), share the memory guard's limit with
    the host's other workers, tell the client this task starts when the job has a timeout, then
    run it."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except ValueError:  # not on a worker
        return func(item)
    tune_allocator()
    share_memory(worker)
    if announce:
        worker.log_event(START_TOPIC, index)
    return func(item)


def run_tasks(
    func: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = 2,
    timeout: float | None = None,
    label: str = "flights",
    client: Any = None,
    key_prefix: str = "microflight",
) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Run ``func(item)`` for every item; yield ``(index, result, error)`` as each completes.

    Parameters
    ----------
    func : callable
        A module-level (picklable) function of one item.  Exceptions it raises come back as
        ``error`` (``result`` None); a job never stops on them.
    items : sequence
        Picklable arguments.
    workers : int or None
        Local worker processes (``None``: the local cores); ``1`` (or a single item) runs in
        this process.  Ignored when ``scheduler`` or ``client`` is given.
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. ``"tls://host:8786"`` (certificates from
        Dask's configuration, :mod:`experiments.cluster`).
    retries : int
        How often Dask reruns a task whose worker died.
    timeout : float, optional
        Seconds a task may run on a worker before it is cancelled (a :class:`FlightTimeout`).
    label : str
        Progress-bar label.
    client : distributed.Client, optional
        An existing client to use (not closed here).
    key_prefix : str
        Prefix of the Dask task keys (a job's own token follows it: two jobs on one cluster,
        or one after the other on one client, never share a key, and so never a result).

    Raises
    ------
    microflight.ClusterLost
        After the other tasks, when some were lost to the cluster (scheduler gone, cancelled,
        ``KilledWorker``); its ``lost`` are their indices.
    """
    items = list(items)
    if timeout is not None and not (timeout > 0):
        raise InvalidInput(f"timeout: must be positive seconds, got {timeout!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise InvalidInput(f"retries: must be a whole number >= 0, got {retries!r}")
    n = check_workers(workers) if scheduler is None and client is None else None
    if not items:
        return
    if n == 1 or (n is not None and len(items) == 1):  # one task: no cluster to start
        yield from _in_process(func, items, label)
        return
    if client is not None:
        yield from _on_client(client, func, items, retries, timeout, label, key_prefix)
        return
    with client_for(n or 1, scheduler) as c:
        yield from _on_client(c, func, items, retries, timeout, label, key_prefix)


def _in_process(func, items, label) -> Iterator[tuple[int, Any, BaseException | None]]:
    with progress_bar(len(items), label) as bar:
        for i, item in enumerate(items):
            try:
                result, error = func(item), None
            except Exception as exc:  # a task's failure is a result, not the end of the job
                result, error = None, exc
            bar.update(1)
            yield i, result, error


def _on_client(client, func, items, retries, timeout, label, key_prefix):
    import distributed

    starts: dict[int, float] = {}

    def started(event) -> None:
        starts[int(event[1])] = time.monotonic()  # a rerun after a lost worker restarts it

    if timeout is not None:
        client.subscribe_topic(START_TOPIC, started)
    job = uuid.uuid4().hex[:12]  # a same key would be handed the other job's result
    keys = [f"{key_prefix}-{job}-{i}" for i in range(len(items))]
    futures = client.map(_announce_and_call, [func] * len(items), items, range(len(items)),
                         announce=timeout is not None, key=keys, retries=retries, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    pending = {f.key: f for f in futures}
    ac = distributed.as_completed(futures)
    lost: dict[int, str] = {}
    try:
        with progress_bar(len(items), label) as bar:
            while pending:
                batch = ac.next_batch(block=False)
                if not batch:
                    time.sleep(POLL)
                for fut in batch:
                    if fut.key not in pending:
                        continue
                    if fut.status not in ("finished", "error", "cancelled"):
                        ac.add(fut)  # lost with its worker and being recomputed: wait again
                        continue
                    del pending[fut.key]
                    i = index[fut.key]
                    bar.update(1)
                    if fut.status == "finished":
                        try:
                            result = fut.result()
                        except Exception as exc:  # it ran; its result is gone with the cluster
                            lost[i] = lost_to_cluster(exc) or f"result lost ({exc!r:.60})"
                            continue
                        yield i, result, None
                        continue
                    error = _future_error(fut)
                    reason = lost_to_cluster(error)
                    if reason is None:
                        yield i, None, error
                    else:
                        lost[i] = reason
                if timeout is not None:
                    yield from _expire(client, pending, index, starts, timeout, bar)
            if lost:
                reason = _main_reason(client, lost)
                raise ClusterLost(f"{reason}: {len(lost)} of {len(items)} tasks got no result",
                                  reason, tuple(sorted(lost)))
    finally:
        if pending:
            client.cancel(list(pending.values()), force=True)
        if timeout is not None:
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(START_TOPIC)


def _main_reason(client, lost: dict[int, str]) -> str:
    """The one reason of a job's lost tasks: ``"scheduler lost"`` when the client lost its
    scheduler (every other loss then follows from it: a result being fetched is cancelled with
    no reason), else the first of their reasons."""
    reasons = set(lost.values())
    if "scheduler lost" in reasons or client.status != "running":
        return "scheduler lost"
    return sorted(reasons)[0]


def _future_error(fut) -> BaseException:
    try:
        exc = fut.exception()
    except Exception as err:  # cancelled futures raise instead of returning
        exc = err
    if isinstance(exc, BaseException):
        return exc
    import concurrent.futures

    return concurrent.futures.CancelledError(f"task {fut.status}")


def lost_to_cluster(error: BaseException) -> str | None:
    """Why a task that ended with ``error`` was lost to the cluster, or None when ``error`` is
    the task's own exception (a result).

    Parameters
    ----------
    error : BaseException
        What the task's future holds.

    Returns
    -------
    str or None
        ``"scheduler lost"``, ``"cancelled by the cluster (REASON)"``, ``"workers lost
        (KilledWorker)"`` or ``"connection to the cluster lost"``; None for the task's own.
    """
    import asyncio
    import concurrent.futures

    from distributed.comm import CommClosedError
    from distributed.scheduler import KilledWorker

    if isinstance(error, (asyncio.CancelledError, concurrent.futures.CancelledError)):
        reason = getattr(error, "reason", None)
        if reason == "scheduler-connection-lost":
            return "scheduler lost"
        return f"cancelled by the cluster ({reason or 'no reason given'})"
    if isinstance(error, KilledWorker):
        return "workers lost (KilledWorker: the task's workers died after every retry)"
    if isinstance(error, CommClosedError):
        return "connection to the cluster lost"
    return None


def _expire(client, pending, index, starts, timeout, bar):
    """Cancel the pending tasks that started more than ``timeout`` s ago; yield their errors."""
    now = time.monotonic()
    for key, fut in list(pending.items()):
        i = index[key]
        if i in starts and now - starts[i] > timeout:
            pending.pop(key)
            processing = [w for w, keys in client.processing().items() if key in keys]
            fut.cancel(force=True)
            _restart_with_nanny(client, processing)
            bar.update(1)
            yield i, None, FlightTimeout(f"timeout: the flight ran longer than {timeout:g} s "
                                         "and was cancelled")


def _restart_with_nanny(client, workers: list[str]) -> None:
    """Restart the workers (stuck in a cancelled flight) that have a nanny to bring them back;
    a worker without one is left alone (Dask would only shut it down)."""
    with contextlib.suppress(Exception):
        info = client.scheduler_info().get("workers", {})
        nannied = [w for w in workers if info.get(w, {}).get("nanny")]
        if nannied:
            client.restart_workers(nannied, raise_for_error=False)
