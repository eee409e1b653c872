"""Who may use a campaign's cluster, and what a lost cluster or Ctrl-C does to a run.

Real ``dask scheduler``/``dask worker`` processes and local clusters on 127.0.0.1 only, each
bounded in time and stopped in a teardown: the local cluster refuses every client but its own
(mutual TLS with a throw-away certificate) and serves no HTTP route on port 8787; a ``tls://``
scheduler is reached with ``--security FILE``; a killed scheduler stops a sweep with one line and
a non-zero exit, and ``--resume`` flies the lost flights; Ctrl-C on a local cluster is one line,
exit 130; the workers of one host share the memory guard's limit.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
import warnings
from pathlib import Path

import pytest
from _processes import _env, _free_port, _stop

from experiments.campaigns import read_table
from experiments.cluster import client_for
from experiments.engine import run_tasks

MICROFLIGHT = [sys.executable, "-c", "import sys; from experiments.cli import main; "
               "sys.exit(main())"]
#: Seconds any one cluster process or command of these tests may take.
BOUND = 240


def _dask(*args: str, cwd: Path | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], env=_env(), cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _refused(address: str, **kwargs) -> bool:
    """Whether a client at ``address`` (with ``kwargs``) is refused within a few seconds."""
    import distributed

    try:
        client = distributed.Client(address, timeout="5s", **kwargs)
    except (OSError, TimeoutError):
        return True
    client.close()
    return False


def _memory_of_worker(_item):
    """A worker's memory-guard limit, the host's available memory read with it, and the share
    it was told."""
    from plant._sim_options import available_memory, memory_limit

    before = available_memory()
    limit = memory_limit()
    return limit, (before + available_memory()) / 2, os.environ.get("MICROFLIGHT_MEMORY_SHARE")


@pytest.fixture(scope="module")
def local_cluster():
    """The engine's own local cluster of 2 workers, started while port 8787 is taken (as by a
    first campaign, or anyone; freed once it is up); yields ``(client, warnings while it
    started)``."""
    # the workers start with the default memory limit (not one a user set for this run)
    user = {k: os.environ.pop(k) for k in ("MICROFLIGHT_MEMORY_LIMIT", "MICROFLIGHT_MEMORY_SHARE")
            if k in os.environ}
    with contextlib.ExitStack() as stack:
        stack.callback(os.environ.update, user)
        with socket.socket() as taken, warnings.catch_warnings(record=True) as caught:
            try:
                taken.bind(("127.0.0.1", 8787))
                taken.listen()
            except OSError:  # someone else holds it: the same situation
                pass
            warnings.simplefilter("always")
            client = stack.enter_context(client_for(2, None))
            client.wait_for_workers(2, timeout=60)
        yield client, [str(w.message) for w in caught]


#: Another user's attempt on a scheduler: a plain client (no certificate) at the address as given
#: and as plain TCP; prints what it could run there.
STRANGER = """
import os, sys
import distributed
for address in (sys.argv[1], sys.argv[1].replace("tls://", "tcp://")):
    try:
        client = distributed.Client(address, timeout="5s")
    except Exception as exc:
        print("refused", type(exc).__name__)
        continue
    print("ran as uid", client.run_on_scheduler(os.getuid), client.run(os.getuid))
    client.close()
"""


@functools.cache
def _as_another_user() -> tuple[str, ...]:
    """The command prefix that runs this Python as another, unprivileged user (``nobody``)
    where this runs as root, has ``setpriv`` and that user can import Dask (the checkout may be
    in a folder only root enters); else none: the same user, whom a client without the
    certificate must not get past either."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        return ()
    prefix = ("setpriv", "--reuid=65534", "--regid=65534", "--clear-groups")
    try:
        probe = subprocess.run([*prefix, sys.executable, "-c", "import distributed"], cwd="/",
                               env=_env(), capture_output=True, timeout=BOUND)
    except (OSError, subprocess.TimeoutExpired):
        return ()
    return prefix if probe.returncode == 0 else ()


def test_the_local_cluster_accepts_no_other_client(local_cluster):
    client, _ = local_cluster
    address = client.scheduler.address
    stranger = subprocess.run([*_as_another_user(), sys.executable, "-c", STRANGER, address],
                              capture_output=True, text=True, timeout=BOUND, env=_env(), cwd="/")
    attempts = stranger.stdout.splitlines()
    assert len(attempts) == 2 and all(a.startswith("refused") for a in attempts), (
        stranger.stdout, stranger.stderr)
    from distributed.security import Security

    assert _refused(address, security=Security.temporary())  # TLS with another certificate
    host = address.split("://")[1].rsplit(":", 1)[0]
    assert address.startswith("tls://") and host == "127.0.0.1"
    assert client.run_on_scheduler(lambda: 1) == 1  # ours works


def test_the_local_cluster_serves_no_http_route_and_leaves_8787_alone(local_cluster):
    client, caught = local_cluster
    assert not [m for m in caught if "8787" in m], caught
    port = client.cluster.scheduler.http_server.port
    assert port != 8787
    for route in ("/json/identity.json", "/info/main/workers.html", "/health"):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{port}{route}", timeout=5)
        assert err.value.code == 404


def _listening(pid: int) -> set[tuple[str, int]]:
    """The (address, port) of every listening socket of process ``pid`` and its children."""
    import psutil

    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.Error:  # gone meanwhile
        return set()
    found = set()
    for proc in procs:
        try:
            conns = proc.net_connections(kind="inet")
        except psutil.Error:  # gone meanwhile
            continue
        found |= {(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN}
    return found


def _wait_for_rows(proc: subprocess.Popen, out: Path) -> None:
    """Wait until the campaign ``proc`` has saved a part of its table in ``out``: its workers
    are up and flying."""
    deadline = time.monotonic() + BOUND
    while not list((out / "flights").glob("part-*.parquet")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.05)


def _one_line_exit_130(proc: subprocess.Popen) -> None:
    """Ctrl-C to ``proc``'s process group, as a terminal sends it; then one line and exit 130."""
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert proc.returncode == 130, stderr
    assert len(lines) == 1 and "interrupted" in lines[0], stderr  # no worker's traceback
    assert "Traceback" not in stderr and "8787" not in stderr


def test_two_campaigns_at_once_leave_port_8787_alone_and_ctrl_c_is_one_line(tmp_path):
    """While a campaign flies (far from done), it listens on 127.0.0.1 only and not on 8787,
    and a second one runs with no word about the port; Ctrl-C then stops the first with one
    line (its workers, which were flying, ignore it)."""
    sweep = [*MICROFLIGHT, "sweep", "--workers", "2", "--duration", "1"]
    first = subprocess.Popen(["nice", "-n", "19", *sweep, "--samples", "3000", "--out",
                              str(tmp_path / "a")],  # niced: the second gets the cores
                             env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        _wait_for_rows(first, tmp_path / "a")
        sockets = _listening(first.pid)
        assert sockets and {ip for ip, _ in sockets} == {"127.0.0.1"}, sockets
        assert 8787 not in {port for _, port in sockets}, sockets
        second = subprocess.run([*sweep, "--samples", "2", "--out", str(tmp_path / "b")],
                                env=_env(), capture_output=True, text=True, timeout=BOUND)
        assert second.returncode == 0, second.stderr
        assert "8787" not in second.stderr and "already in use" not in second.stderr
        assert sorted(read_table(tmp_path / "b")["flight"]) == [0, 1]
        assert first.poll() is None
        _one_line_exit_130(first)
    finally:
        _stop(first)
    saved = read_table(tmp_path / "a")
    assert 0 < len(saved) < 3000 and saved["flight"].is_unique


def test_the_workers_of_a_host_share_the_memory_limit(local_cluster):
    from plant._sim_options import MEMORY_FRACTION

    client, _ = local_cluster
    results = list(run_tasks(_memory_of_worker, range(4), client=client))
    assert len(results) == 4 and all(e is None for _, _, e in results)
    for _, ((limit, source), available, share), _ in results:
        assert share == "2" and "shared by 2 worker processes" in source
        # half of what one process alone may take: MEMORY_FRACTION of the available memory
        # (which other processes move a little between two reads)
        assert limit == pytest.approx(MEMORY_FRACTION * available / 2, rel=0.1)


def _kills_its_worker_at_1(item):
    if item == 1:
        os._exit(1)  # as a segfault or the OOM killer would
    return 10 * item


def test_a_task_whose_workers_keep_dying_is_lost_not_a_row(local_cluster):
    """KilledWorker (the task's workers died more often than the cluster allows) is no result
    of the task: the others come back, then the job raises ClusterLost naming what was lost."""
    from microflight import ClusterLost

    client, _ = local_cluster
    scheduler = client.cluster.scheduler
    allowed, scheduler.allowed_failures = scheduler.allowed_failures, 0  # the first death
    got = {}
    try:
        with pytest.raises(ClusterLost) as lost:
            for i, result, error in run_tasks(_kills_its_worker_at_1, range(4), client=client,
                                              retries=0):
                assert error is None
                got[i] = result
    finally:
        scheduler.allowed_failures = allowed
        client.wait_for_workers(2, timeout=BOUND)  # the nanny restarts the worker
    assert 1 in lost.value.lost and "KilledWorker" in lost.value.reason
    assert set(got) | set(lost.value.lost) == {0, 1, 2, 3} and not set(got) & {1}
    assert all(got[i] == 10 * i for i in got)  # a worker that died with a task took only it


def test_two_jobs_on_one_client_never_share_a_key(local_cluster):
    """A job started while another with the same key prefix still runs gets its own results
    (Dask hands a same key the existing task's result: flights counted for other flights)."""
    client, _ = local_cluster
    first = run_tasks(str, [1, 2, 3], client=client, key_prefix="same")
    got = [next(first)]  # its tasks are on the cluster
    second = sorted((i, r) for i, r, _ in run_tasks(repr, ["a", "b", "c"], client=client,
                                                    key_prefix="same"))
    got += list(first)
    assert second == [(0, "'a'"), (1, "'b'"), (2, "'c'")]
    assert sorted((i, r) for i, r, _ in got) == [(0, "1"), (1, "2"), (2, "3")]


def test_the_memory_share_divides_the_default_limit_only(monkeypatch):
    from plant._sim_options import memory_limit

    monkeypatch.delenv("MICROFLIGHT_MEMORY_LIMIT", raising=False)
    monkeypatch.setenv("MICROFLIGHT_MEMORY_SHARE", "4")
    quarter, source = memory_limit()
    monkeypatch.delenv("MICROFLIGHT_MEMORY_SHARE")
    whole, _ = memory_limit()
    assert "shared by 4" in source and 0.15 < quarter / whole < 0.35
    monkeypatch.setenv("MICROFLIGHT_MEMORY_SHARE", "4")
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", "1G")
    assert memory_limit()[0] == 1e9  # a limit the user set is the user's, per flight


# -- a tls:// scheduler -------------------------------------------------------------------------

def _certificates(folder: Path) -> dict[str, Path]:
    """A self-signed CA certificate and its key (Dask's own temporary scheme: one certificate
    for every role), written with the key readable by its owner only."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "microflight-test")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(hours=1))
            .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
            .sign(key, hashes.SHA256()))
    files = {"cert": folder / "cert.pem", "key": folder / "key.pem"}
    files["cert"].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    fd = os.open(files["key"], os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(key.private_bytes(serialization.Encoding.PEM,
                                   serialization.PrivateFormat.PKCS8,
                                   serialization.NoEncryption()))
    return files


README = Path(__file__).resolve().parents[2] / "README.md"


def _readme_cluster_set_up() -> tuple[str, dict[str, str]]:
    """The README's secure cluster set-up ('Where it runs'): its certificate command, and the
    command lines of its block by their first words (continuation lines joined, comments
    dropped)."""
    text = README.read_text()
    part = text[text.index("Where it runs:"):]
    cert = re.search(r"`(openssl req [^`]+)`", part)
    start = part.index("```\n") + 4
    block = part[start:part.index("```", start)].replace("\\\n", " ")
    commands = {}
    for line in block.splitlines():
        line = re.sub(r"\s+#\s.*$", "", line).strip()
        if line:
            words = line.split()
            commands[" ".join(words[:2]) if words[0] == "dask" else words[0]] = line
    return (" ".join(cert.group(1).split()) if cert else ""), commands


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    """The README's secure set-up run as it is written, in one folder, with HOST 127.0.0.1, a
    free port for 8786 and the scheduler and worker bound to 127.0.0.1: its certificate (Python's
    where there is no openssl), ``dask scheduler``, ``dask worker`` and security file; yields
    ``(address, folder, the README's microflight command)``."""
    cert, commands = _readme_cluster_set_up()
    assert {"dask scheduler", "dask worker", "printf", "microflight"} <= set(commands), commands
    folder = tmp_path_factory.mktemp("tls")
    if cert and shutil.which("openssl"):
        subprocess.run(["bash", "-c", cert], cwd=folder, check=True, capture_output=True,
                       timeout=60)
    else:
        files = _certificates(folder)
        shutil.copy(files["cert"], folder / "ca.pem")
    subprocess.run(["bash", "-c", commands["printf"]], cwd=folder, check=True, timeout=60)
    port = _free_port()
    address = f"tls://127.0.0.1:{port}"

    def local(line: str) -> list[str]:
        words = [w.replace("HOST:8786", f"127.0.0.1:{port}").replace("127.0.0.1:8787",
                                                                     "127.0.0.1:0")
                 for w in shlex.split(line)]
        return [str(port) if w == "8786" else w for w in words]

    loopback = ["--host", "127.0.0.1", "--no-dashboard"]
    procs = [_dask("distributed.cli.dask_scheduler",
                   *local(commands["dask scheduler"])[2:], *loopback, cwd=folder)]
    try:
        procs.append(_dask("distributed.cli.dask_worker", *local(commands["dask worker"])[2:],
                           *loopback, cwd=folder))
        import dask
        import distributed

        from experiments.cluster import read_security_file

        with dask.config.set(read_security_file(folder / "security.yaml")), \
                distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=60)
        yield address, folder, local(commands["microflight"])
    finally:
        for p in reversed(procs):
            _stop(p)


def test_the_readme_cluster_refuses_others_and_runs_its_sweep(tls_cluster, tmp_path):
    address, folder, readme_sweep = tls_cluster
    stranger = subprocess.run([*_as_another_user(), sys.executable, "-c", STRANGER, address],
                              capture_output=True, text=True, timeout=BOUND, env=_env(), cwd="/")
    attempts = stranger.stdout.splitlines()
    assert len(attempts) == 2 and all(a.startswith("refused") for a in attempts), (
        stranger.stdout, stranger.stderr)
    from distributed.security import Security

    assert _refused(address, security=Security.temporary())  # mutual: a stranger's certificate
    argv = []
    for word in readme_sweep[1:]:
        argv += (["--samples", "2", "--duration", "0.3"] if word == "..."
                 else [str(tmp_path / "c")] if word == "out/big" else [word])
    proc = subprocess.run([*MICROFLIGHT, *argv], env=_env(), cwd=folder, capture_output=True,
                          text=True, timeout=BOUND)
    assert proc.returncode == 0, proc.stderr
    assert sorted(read_table(tmp_path / "c")["flight"]) == [0, 1]


def test_a_tls_scheduler_without_or_with_unsafe_certificates_is_one_line(tls_cluster, tmp_path,
                                                                          capsys):
    from experiments.cli import main

    address, folder, _ = tls_cluster
    base = ["sweep", "--scheduler", address, "--samples", "2", "--duration", "0.3"]
    assert main(base) == 2
    assert "no certificates are configured" in capsys.readouterr().err
    loose = tmp_path / "loose.key"
    loose.write_bytes((folder / "key.pem").read_bytes())
    loose.chmod(0o644)
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text(f'{{"ca-file": "{folder / "cert.pem"}", "cert": "{folder / "cert.pem"}", '
                      f'"key": "{loose}"}}')  # JSON
    assert main([*base, "--security", str(unsafe)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "chmod 600" in err, err


# -- a lost scheduler ---------------------------------------------------------------------------

def test_a_killed_scheduler_stops_the_sweep_and_resume_flies_the_lost_flights(tmp_path):
    import distributed

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _dask("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                      str(port), "--no-dashboard")
    workers = []
    # 10-s flights (~0.1 s each): a part is saved at 32 rows or 2 s, so at least 28 are still
    # to fly when the scheduler is killed
    out, n = tmp_path / "c", 60
    cmd = [*MICROFLIGHT, "sweep", "--samples", str(n), "--duration", "10", "--vary",
           "mass=0.1", "--out", str(out)]
    try:
        workers = [_dask("distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                         "--nthreads", "1", "--no-nanny", "--no-dashboard")]
        with distributed.Client(address, timeout="60s") as c:
            c.wait_for_workers(1, timeout=60)
        sweep = subprocess.Popen([*cmd, "--scheduler", address], env=_env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _wait_for_rows(sweep, out)
            scheduler.kill()
            stdout, stderr = sweep.communicate(timeout=BOUND)
        finally:
            _stop(sweep)
    finally:
        for p in [*workers, scheduler]:
            _stop(p)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert sweep.returncode == 2, stderr
    assert len(lines) == 1 and "scheduler lost:" in lines[0] and "--resume" in lines[0], stderr
    saved = read_table(out)
    assert 0 < len(saved) < n and saved["error"].isna().all()
    assert f"{len(saved)} of {n} flights saved" in lines[0]
    again = subprocess.run([*cmd, "--workers", "1", "--resume"], env=_env(),
                           capture_output=True, text=True, timeout=BOUND)
    assert again.returncode == 0, again.stderr
    table = read_table(out)
    assert sorted(table["flight"]) == list(range(n)) and table["error"].isna().all()
    import pandas as pd

    raw = pd.read_parquet(out / "flights")  # every part as written: nothing flown twice
    assert len(raw) == n
    before = saved.set_index("flight").sort_index()
    kept = table.set_index("flight").loc[before.index]
    pd.testing.assert_frame_equal(kept, before, check_like=True)  # the saved rows untouched


# -- Ctrl-C -------------------------------------------------------------------------------------

def _flying(pid: int) -> bool:
    """Whether a child process of ``pid`` (a local worker) has a compiled flight's library
    loaded: it flies (a worker that did not ignore Ctrl-C printed tracebacks then)."""
    import psutil

    try:
        kids = psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return False
    for kid in kids:
        try:
            with open(f"/proc/{kid.pid}/maps") as maps:
                if any("microflight_" in line for line in maps):
                    return True
        except OSError:  # gone meanwhile
            continue
    return False


@pytest.mark.parametrize("args", [
    # 40 flights: still flying a second after the first compiled flight (--quick's 2 had ended)
    ["compare", "--workers", "2", "--seeds", "8", "--robots", "bee++", "--controllers",
     "cascaded", "--families", "infinity", "--no-figure"],
    ["reproduce", "--workers", "2", "--quick", "--only", "bena_hover", "robobee_hover_1"],
], ids=["compare", "reproduce"])
def test_ctrl_c_on_the_local_cluster_is_one_line_and_exit_130(args, tmp_path):
    """Ctrl-C while the workers fly (sweep: the two-campaigns test above)."""
    from plant._compiled import compiler_available

    if not compiler_available():
        pytest.skip("a compiled flight's library shows when the workers fly; no C compiler")
    out = ["--out", str(tmp_path / "o")] if args[0] == "compare" else []
    proc = subprocess.Popen([*MICROFLIGHT, *args, *out], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + BOUND
        while not _flying(proc.pid):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        time.sleep(1.0)  # well into the flights (one takes seconds)
        assert proc.poll() is None
        _one_line_exit_130(proc)
    finally:
        _stop(proc)


def test_ctrl_c_while_the_cluster_starts_is_held_not_lost():
    """A SIGINT that lands while the cluster starts (its worker processes inherit the ignored
    signal) still stops the job once the cluster is up."""
    script = ("import sys, time\nfrom experiments.engine import run_tasks\n"
              "print('starting', flush=True)\n"
              "try:\n    list(run_tasks(time.sleep, [30.0] * 4, workers=2))\n"
              "    print('finished')\nexcept KeyboardInterrupt:\n    print('interrupted')\n")
    proc = subprocess.Popen([sys.executable, "-c", script], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "starting"
        time.sleep(0.3)  # inside the cluster's start (seconds)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=40)  # the job itself would take 60 s
    finally:
        _stop(proc)
    assert stdout.strip() == "interrupted", (stdout, stderr)
    assert "Traceback" not in stderr, stderr
