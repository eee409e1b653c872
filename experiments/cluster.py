"""The Dask clusters the engine runs on, and who may talk to them.

Dask's plain ``tcp://`` has no authentication: whoever reaches a scheduler's port can run code in
the scheduler, on every worker and, through results, in the client (``Client.run_on_scheduler``,
``Client.run``).  So:

* the local cluster (:func:`client_for` without ``scheduler``) speaks TLS with mutual
  authentication on 127.0.0.1, with a throw-away key and certificate made for it
  (``distributed.security.Security.temporary()``): they exist in this process's memory and are
  handed to its own worker processes through their start-up pipes, so no other process -- and
  no other user -- can join, submit or run anything.  Its HTTP servers (Dask's dashboard, the
  ``/json/identity.json`` and proxy routes) are given no routes and a random 127.0.0.1 port:
  nothing there names the scheduler's address, and a second campaign does not fight the first
  for port 8787;
* an existing cluster (``scheduler="tls://host:port"``) is reached with the certificates of
  Dask's configuration (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``:
  ``~/.config/dask/*.yaml``, ``DASK_DISTRIBUTED__COMM__TLS__...`` variables, or
  ``microflight ... --security FILE``, :func:`read_security_file`); a ``tls://`` address
  without them is refused with a line saying so.  A ``tcp://`` address still works, for a
  scheduler only its user can reach; a cluster a job runs on can run code as that user, so
  point ``scheduler`` only at a cluster you trust with your account.

The local workers ignore Ctrl-C (SIGINT): a terminal sends it to the whole process group, and
only the client should act on it (cancel the pending tasks, keep what finished, stop the
cluster), not every worker with a traceback of its own.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import stat
import threading
from pathlib import Path
from typing import Any

from microflight import InvalidInput, MicroflightError

#: Dask configuration of the local cluster: its HTTP servers serve nothing.
QUIET_HTTP = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
#: Keys of a ``--security`` file (``_`` and ``-`` alike) and the Dask settings they fill.
SECURITY_KEYS = {"ca-file": "distributed.comm.tls.ca-file",
                 "cert": "distributed.comm.tls.client.cert",
                 "key": "distributed.comm.tls.client.key"}


def silence_dask() -> None:
    """Lower Dask's loggers in this process to critical errors only.

    Dask logs cluster start-up and shutdown at INFO/WARNING, and a lost scheduler as an ERROR
    traceback of its reconnection attempts; what matters of these comes back through the futures
    (a lost task, a lost scheduler: :class:`microflight.ClusterLost`).
    """
    import distributed  # noqa: F401  (its import sets the levels of its configuration)

    prefixes = ("distributed", "dask", "bokeh", "tornado")
    # Dask's configuration gives some children levels of their own (distributed.client: warning)
    names = [n for n in list(logging.root.manager.loggerDict)
             if n.split(".")[0] in prefixes]
    for name in {*prefixes, *names}:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def read_security_file(path: str | Path) -> dict[str, str]:
    """The Dask TLS settings of a ``--security`` file: the CA, certificate and key of a client.

    The file is JSON or YAML with three paths (relative ones from the file's folder)::

        ca-file: /home/me/.dask/ca.pem     # the cluster's certificate authority
        cert: /home/me/.dask/client.pem    # this client's certificate, signed by it
        key: /home/me/.dask/client.key     # its private key: readable by you alone

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    dict
        Dask configuration keys (``distributed.comm.tls.*``) to their paths, for
        ``dask.config.set``.
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InvalidInput(f"--security: cannot read {path}: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if not isinstance(data, dict):
        raise InvalidInput(f"--security: {path} is not a JSON/YAML mapping of ca-file, cert and "
                           "key")
    given = {str(k).replace("_", "-"): v for k, v in data.items()}
    if set(given) != set(SECURITY_KEYS):
        raise InvalidInput(f"--security: {path} must give exactly ca-file, cert and key, got "
                           f"{', '.join(sorted(given)) or 'nothing'}")
    out = {}
    for name, key in SECURITY_KEYS.items():
        if not isinstance(given[name], str) or not given[name]:
            raise InvalidInput(f"--security: {name} in {path} must be a file path")
        file = (path.parent / given[name]).expanduser()
        try:
            mode = file.stat().st_mode
        except OSError as exc:
            raise InvalidInput(f"--security: {name} {file}: {exc.strerror or exc}") from None
        if not stat.S_ISREG(mode):
            raise InvalidInput(f"--security: {name} {file} is not a file")
        if name == "key" and mode & 0o077:
            raise InvalidInput(f"--security: the key {file} can be read by others; "
                               f"chmod 600 {file}")
        out[key] = str(file)
    out["distributed.comm.require-encryption"] = True
    return out


def remote_security(address: str) -> Any:
    """The ``distributed.Security`` to reach ``address`` with (Dask's configuration), or a
    refusal naming the way when a ``tls://`` address has no certificates configured.

    Parameters
    ----------
    address : str
        The scheduler's address.

    Returns
    -------
    distributed.Security
        From Dask's configuration.
    """
    from distributed import Security

    security = Security()
    if address.startswith("tls://") and not (security.tls_ca_file and security.tls_client_cert):
        raise InvalidInput(f"scheduler: {address} speaks TLS and no certificates are configured; "
                           "give --security FILE (ca-file, cert, key) or set Dask's "
                           "distributed.comm.tls.ca-file/client.cert/client.key (README: Where "
                           "it runs)")
    return security


def dask_setup(worker: Any = None) -> None:
    """Dask preload of the local workers: ignore Ctrl-C (SIGINT) in this worker process.

    Workers started with the cluster inherit the ignored signal (:func:`_start_ignoring_ctrl_c`);
    this covers a worker its nanny restarts later (after a lost flight or a timeout).

    Parameters
    ----------
    worker : distributed.Worker, optional
        The worker (unused).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def client_for(workers: int, scheduler: str | None):
    """A :class:`distributed.Client` of the scheduler at ``scheduler``, or of a new local
    cluster of ``workers`` processes (one thread each, TLS with a throw-away certificate),
    closed on exit.

    Parameters
    ----------
    workers : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str or None
        Address of an existing scheduler (``tcp://`` or ``tls://``).

    Yields
    ------
    distributed.Client
        The client.
    """
    silence_dask()
    import distributed

    if scheduler is not None:
        if not isinstance(scheduler, str) or "://" not in scheduler:
            raise InvalidInput(f"scheduler: expected an address like tls://host:8786, got "
                               f"{scheduler!r}")
        security = remote_security(scheduler)
        try:
            client = distributed.Client(scheduler, timeout="20s", security=security)
        except (OSError, TimeoutError) as exc:
            reason = str(exc).split("\n")[0]
            raise MicroflightError(f"scheduler: cannot reach {scheduler} ({reason})") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask
    from distributed.security import Security

    cluster = None
    try:
        security = Security.temporary()
        with _start_ignoring_ctrl_c(), dask.config.set(QUIET_HTTP):
            cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                security=security, dashboard_address=None, preload=[__name__],
                scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.CRITICAL)
        client = distributed.Client(cluster, security=security)
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def _start_ignoring_ctrl_c():
    """Start processes with SIGINT ignored, which they inherit through fork and exec (and a
    Python started so leaves it ignored), while a Ctrl-C typed meanwhile stays pending in this
    process and is raised as soon as this ends: SIGINT is blocked in this thread first (Linux
    keeps a blocked signal pending even while it is ignored).  multiprocessing's resource
    tracker, started by the first spawned process, unblocks SIGINT behind it: started here
    first, before the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    with contextlib.suppress(Exception):
        resource_tracker.ensure_running()
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


def workers_on_this_host(worker: Any) -> int:
    """How many workers share this host's memory, from Dask's split of it: a worker's
    ``memory_limit`` is the host's memory over the worker processes (``LocalCluster``, ``dask
    worker --nworkers N``); 1 where the worker has none.

    Parameters
    ----------
    worker : distributed.Worker
        The worker.

    Returns
    -------
    int
        At least 1.
    """
    from distributed.system import MEMORY_LIMIT

    limit = getattr(getattr(worker, "memory_manager", None), "memory_limit", None)
    if not limit:
        return 1
    return max(1, round(MEMORY_LIMIT / limit))


def share_memory(worker: Any) -> None:
    """Tell the memory guard of this worker process that it shares the host with the other
    workers (``MICROFLIGHT_MEMORY_SHARE``, read by the flights' memory guard) unless the user
    set it.

    Parameters
    ----------
    worker : distributed.Worker
        The worker.
    """
    os.environ.setdefault("MICROFLIGHT_MEMORY_SHARE", str(workers_on_this_host(worker)))
