"""The one engine for every multi-flight job: Dask distributed.

:func:`run_tasks` applies a picklable function to picklable items and yields ``(index,
result, error)`` as each task completes:

* ``workers=1`` (and no ``scheduler``): in the calling process, one item after the other, no
  cluster (debugging, tiny jobs);
* otherwise a :class:`distributed.LocalCluster` of ``workers`` processes with one thread each
  (``None``: every local core), started for the job and stopped after it;
* ``scheduler="tcp://host:8786"``: an existing cluster (``dask scheduler`` and ``dask worker``
  on any number of machines, or dask-jobqueue on SLURM/PBS); only the client is ours.

Failures of the infrastructure never end a job: a worker that dies has its tasks rescheduled by
Dask (``retries``), a task still lost after that comes back as an ``error`` (the exception), and a
task that runs longer than ``timeout`` seconds on a worker is cancelled and comes back as a
:class:`FlightTimeout` error (its worker is restarted where the cluster has a nanny, which both
``LocalCluster`` and ``dask worker`` have).  The timeout needs a cluster: in-process tasks cannot
be stopped.  ``KeyboardInterrupt`` cancels every pending task, stops the local cluster and is
re-raised, so the caller keeps what it already received.

A worker tunes its C allocator before its first task (:func:`tune_allocator`: Dask's
``MALLOC_TRIM_THRESHOLD_`` made every flight array a fresh ``mmap``), never the calling
process.

Progress is a tqdm bar on stderr, shown only when stderr is a terminal.  Dask's own
logging is lowered to errors in this process, and silenced in the local workers (their shutdown
races -- a heartbeat to a scheduler that has just closed -- logged tracebacks at the end of long
campaigns; a flight's own failure comes back through its future, as a row): a library never
talks on stdout.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from microflight import FlightTimeout, InvalidInput, MicroflightError

#: Seconds between two looks at the running tasks (completion, timeouts, Ctrl-C).
POLL = 0.05
#: Event topic on which a worker announces that it starts a task (for the per-task timeout).
START_TOPIC = "microflight-task-start"




def silence_dask() -> None:
    """Lower Dask's loggers to errors (it logs cluster start-up and shutdown at INFO/WARNING)."""
    for name in ("distributed", "dask", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.ERROR)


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
    """Worker side: tune the allocator (once per process), tell the client this task starts
    when the job has a timeout, then run it."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except ValueError:  # not on a worker
        return func(item)
    tune_allocator()
    if announce:
        worker.log_event(START_TOPIC, index)
    return func(item)


@contextlib.contextmanager
def client_for(workers: int, scheduler: str | None):
    """A :class:`distributed.Client` of the scheduler at ``scheduler``, or of a new local
    cluster of ``workers`` processes (one thread each), closed on exit.

    Parameters
    ----------
    workers : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str or None
        Address of an existing scheduler.

    Yields
    ------
    distributed.Client
        The client.
    """
    silence_dask()
    import distributed

    if scheduler is not None:
        if not isinstance(scheduler, str) or "://" not in scheduler:
            raise InvalidInput(f"scheduler: expected an address like tcp://host:8786, got "
                                   f"{scheduler!r}")
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise MicroflightError(f"scheduler: cannot reach {scheduler} ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = None
    try:
        with _workers_ignore_ctrl_c():
            # no dashboard; the scheduler's HTTP routes (health) on a free port, not on 8787,
            # where another cluster's dashboard would make it warn on the user's terminal
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                               processes=True, dashboard_address=None,
                                               scheduler_kwargs={"dashboard_address": ":0"},
                                               silence_logs=logging.CRITICAL, host="127.0.0.1")
        client = distributed.Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Start processes with SIGINT blocked (the mask is inherited through fork and exec by the
    nannies and worker processes): Ctrl-C in a terminal reaches the whole process group, and only
    this process should act on it (cancel, keep the rows, stop the cluster) -- not every worker
    with a traceback of its own.  Blocked rather than ignored, so that a Ctrl-C typed while the
    cluster starts stays pending in this process and is raised as soon as the block ends
    (ignoring it lost it, and the job ran on)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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
        Address of an existing Dask scheduler, e.g. ``"tcp://127.0.0.1:8786"``.
    retries : int
        How often Dask reruns a task whose worker died.
    timeout : float, optional
        Seconds a task may run on a worker before it is cancelled (a :class:`FlightTimeout`).
    label : str
        Progress-bar label.
    client : distributed.Client, optional
        An existing client to use (not closed here).
    key_prefix : str
        Prefix of the Dask task keys (unique per job).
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
    keys = [f"{key_prefix}-{i}" for i in range(len(items))]
    futures = client.map(_announce_and_call, [func] * len(items), items, range(len(items)),
                         announce=timeout is not None, key=keys, retries=retries, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    pending = {f.key: f for f in futures}
    ac = distributed.as_completed(futures)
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
                        yield i, fut.result(), None
                    else:
                        yield i, None, _future_error(fut)
                if timeout is not None:
                    yield from _expire(client, pending, index, starts, timeout, bar)
    finally:
        if pending:
            client.cancel(list(pending.values()), force=True)
        if timeout is not None:
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(START_TOPIC)


def _future_error(fut) -> BaseException:
    try:
        exc = fut.exception()
    except Exception as err:  # cancelled futures raise instead of returning
        exc = err
    return exc if isinstance(exc, BaseException) else MicroflightError(f"task {fut.status}")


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
