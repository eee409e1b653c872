"""Campaigns on Dask: the same rows in-process, on a LocalCluster and on a real scheduler with
worker processes; rows survive a killed worker and Ctrl-C; a gain grid compiles one block.

Every process a test starts listens on 127.0.0.1 only and is stopped in a fixture teardown.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest
from _processes import _env, _free_port, _stop

from experiments import FlightConditions
from experiments.campaigns import campaign, read_table

#: The ``microflight`` command in this interpreter.
MICROFLIGHT = [sys.executable, "-c", "import sys; from experiments.cli import main; "
               "sys.exit(main())"]
#: Columns that legitimately differ between runs (who flew it, how long it took).
RUN_COLUMNS = ("wall_time", "worker")
SMALL = dict(duration=1.0, grid={"mass": [0.09e-3, 0.1e-3]}, vary={"inertia": 0.2, "mass": 0.1},
             samples=2, seed=7)


def _spec_and_results(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=list(RUN_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def in_process() -> pd.DataFrame:
    """The small campaign flown in this process: the reference of the distributed runs."""
    return campaign("infinity", workers=1, **SMALL)


@pytest.fixture(scope="module")
def cluster():
    """A real ``dask scheduler`` and two ``dask worker`` processes (no nanny, one thread each)
    on 127.0.0.1; yields ``(address, [worker processes])``."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
                 "127.0.0.1", "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import distributed

        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            _stop(p)


@pytest.mark.integration
def test_local_cluster_table_equals_in_process_bit_for_bit(in_process):
    on_cluster = campaign("infinity", workers=2, **SMALL)
    assert len(in_process) == 2 * 2 and in_process["error"].isna().all()
    assert on_cluster["worker"].str.startswith("tls://127.0.0.1:").all()  # authenticated
    pd.testing.assert_frame_equal(_spec_and_results(on_cluster), _spec_and_results(in_process))
    # common random numbers: sample j has one seed and one perturbation at every grid point
    by_sample = in_process.groupby("sample")
    assert (by_sample["seed"].nunique() == 1).all()
    assert (by_sample["mass_factor"].nunique() == 1).all()
    assert in_process["seed"].nunique() == 2
    # the grid value is the mass, then perturbed; the flights really differ
    assert sorted(in_process["mass"].unique()) == [0.09e-3, 0.1e-3]
    assert in_process["rms_position"].nunique() == 4


@pytest.mark.integration
def test_sweep_cli_on_a_real_scheduler_writes_every_row(cluster, in_process, tmp_path):
    address, _ = cluster
    out = tmp_path / "campaign"
    cmd = [*MICROFLIGHT, "sweep", "--scheduler", address,
           "--family", "infinity", "--duration", "1", "--grid", "mass=9e-5,1e-4",
           "--vary", "inertia=0.2", "--vary", "mass=0.1", "--samples", "2", "--seed", "7",
           "--out", str(out)]
    proc = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "crash rate" in proc.stdout
    table = pd.read_parquet(out / "flights")  # the one documented call
    assert sorted(table["flight"]) == [0, 1, 2, 3]
    assert table["error"].isna().all()
    assert table["worker"].str.startswith("tcp://127.0.0.1:").all()
    pd.testing.assert_frame_equal(_spec_and_results(read_table(out)),
                                  _spec_and_results(in_process))
    assert (out / "campaign.png").stat().st_size > 0


@pytest.mark.integration
def test_a_flight_past_the_timeout_is_an_error_row(cluster):
    address, _ = cluster
    start = time.monotonic()
    frame = campaign("infinity", duration=20.0, samples=2, scheduler=address, timeout=0.02)
    assert time.monotonic() - start < 60
    assert len(frame) == 2
    assert frame["error"].str.contains("FlightTimeout: timeout").all()
    assert frame["rms_position"].isna().all()


@pytest.mark.integration
def test_a_worker_killed_mid_campaign_loses_no_flight(cluster, tmp_path):
    address, workers = cluster
    import distributed

    n = 24
    killed: dict = {}

    def kill_one_after_some_flights() -> None:
        with distributed.Client(address, timeout="30s") as c:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                done = c.run_on_scheduler(lambda dask_scheduler: sum(
                    ts.state == "memory" for k, ts in dask_scheduler.tasks.items()
                    if str(k).startswith("flight-")))
                if done >= 2:
                    killed["done_at_kill"] = done
                    workers[0].send_signal(signal.SIGKILL)
                    workers[0].wait(timeout=10)
                    return
                time.sleep(0.02)

    killer = threading.Thread(target=kill_one_after_some_flights, daemon=True)
    killer.start()
    frame = campaign("infinity", duration=2.0, samples=n, vary={"mass": 0.1}, seed=1,
                     scheduler=address, out=tmp_path / "c")
    killer.join(timeout=30)
    assert workers[0].poll() is not None, "the worker was not killed"
    assert killed["done_at_kill"] < n  # it died mid-campaign
    assert sorted(frame["flight"]) == list(range(n))
    assert frame["error"].isna().all()
    assert len(read_table(tmp_path / "c")) == n


@pytest.mark.integration
def test_sigint_keeps_finished_rows_and_resume_flies_only_the_rest(tmp_path):
    out = tmp_path / "c"
    # Enough flying left after the first part file (32 rows) for the signal to land mid-way:
    # 120 flights of 0.5 s (the first version) all finished before it on a fast machine.
    n = 400
    cmd = [*MICROFLIGHT, "sweep", "--workers", "1", "--samples",
           str(n), "--duration", "2", "--vary", "mass=0.1", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "flights").glob("part-*.parquet")):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        _stop(proc)
    assert proc.returncode == 130
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0] and "--resume" in lines[0], stderr
    saved = read_table(out)
    assert 0 < len(saved) < n
    assert saved["flight"].is_unique and saved["error"].isna().all()
    first_worker = set(saved["worker"])

    again = subprocess.run(cmd + ["--resume"], env=_env(), capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    table = read_table(out)
    assert sorted(table["flight"]) == list(range(n))
    resumed = table[~table["worker"].isin(first_worker)]
    assert len(resumed) == n - len(saved)  # the resumed run flew only the rest
    pd.testing.assert_frame_equal(table[table["worker"].isin(first_worker)]
                                  .reset_index(drop=True), saved)


@pytest.mark.integration
def test_gain_and_noise_grid_compiles_exactly_one_block(monkeypatch, tmp_path, baked):
    import controllers
    import plant
    from plant import _compiled
    from trajgen import references

    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "cache"))
    plant.clear_caches()  # nothing built or loaded: the next flight builds (and compiles) again
    before = _compiled.COMPILES[0]
    grid = {"gain.kq": [0.5, 1.0, 2.0], "gain.kp": [0.8, 1.25], "position_noise": [1e-4, 4e-4]}
    try:
        frame = campaign("infinity", duration=1.0, grid=grid, samples=1, workers=1,
                         conditions=FlightConditions(disturbances="none"))
    finally:
        plant.clear_caches()  # forget the libraries of the temporary cache
    assert _compiled.COMPILES[0] - before == 1
    assert len(frame) == 12 and frame["error"].isna().all()
    assert frame["rms_position"].nunique() == 12

    # Independent check of one grid point: the same gains baked into an interpreted step.
    robot = plant.bee_plus_plus()
    nominal = controllers.BeeCascaded(robot)
    noisy = dataclasses.replace(robot, sensing=dataclasses.replace(robot.sensing,
                                                                   position_noise=4e-4))
    row = frame[(frame["gain.kq"] == 2.0) & (frame["gain.kp"] == 0.8)
                & (frame["position_noise"] == 4e-4)].iloc[0]
    gains = nominal.gains.replace(kq=np.asarray(nominal.gains.kq) * 2.0,
                                  kp=np.asarray(nominal.gains.kp) * 0.8)

    log = plant.simulate(noisy, baked(controllers.BeeCascaded(robot, gains=gains)),
                         references.infinity(yaw=0.0, omega=1.0), 1.0,
                         seed=int(row["seed"]), disturbances=plant.Disturbances(),
                         compile=False)
    from experiments import metrics

    ours = metrics.rms_position_norm(log, 0.5, float(log.t[-1]))
    assert ours == pytest.approx(row["rms_position"], rel=1e-9)



@pytest.mark.integration
def test_a_flight_that_raises_is_a_row_and_resume_checks_the_arguments(tmp_path):
    from microflight import MicroflightError

    out = tmp_path / "c"
    frame = campaign("infinity", duration=0.3, grid={"mass": [0.1e-3, -1.0]}, workers=1,
                     out=out, figure=False)
    assert list(frame["flight"]) == [0, 1]
    assert frame["error"].iloc[0] is None or pd.isna(frame["error"].iloc[0])
    assert "mass" in frame["error"].iloc[1] and np.isnan(frame["rms_position"].iloc[1])
    assert len(pd.read_parquet(out / "flights")) == 2
    with pytest.raises(MicroflightError, match="already holds a campaign"):
        campaign("infinity", duration=0.3, grid={"mass": [0.1e-3, -1.0]}, workers=1, out=out)
    with pytest.raises(MicroflightError, match="different campaign"):
        campaign("infinity", duration=0.3, grid={"mass": [0.1e-3]}, workers=1, out=out,
                 resume=True)
    again = campaign("infinity", duration=0.3, grid={"mass": [0.1e-3, -1.0]}, workers=1,
                     out=out, resume=True, figure=False)  # nothing left to fly
    pd.testing.assert_frame_equal(again, frame)


def test_parametric_step_at_the_controllers_numbers_is_its_step():
    """The cascaded controller's parametric step (gains as an input) evaluated at its own
    numbers is, bit for bit, the step the stability tools and the C export use; other numbers
    give other commands."""
    from experiments.registry import make_controller, make_robot
    from plant import signals

    c = make_controller("cascaded", make_robot("bee++"))
    rng = np.random.default_rng(0)
    y = np.zeros(signals.MEAS_DIM)
    y[signals.MEAS_QUAT] = [1.0, 0.0, 0.0, 0.0]
    y[signals.MEAS_POS] = rng.normal(0, 0.01, 3)
    y[signals.MEAS_OMEGA] = rng.normal(0, 0.5, 3)
    r = np.zeros(signals.REF_DIM)
    xc = c.initial_state(y, r) + rng.normal(0, 1e-3, c.n_state)
    pc = c.parameter_vector()
    baked = [np.asarray(v).ravel() for v in c.step_function()(xc, y, r)]
    param = [np.asarray(v).ravel() for v in c.parametric_step_function()(xc, y, r, pc)]
    for a, b in zip(baked, param, strict=True):
        np.testing.assert_array_equal(b, a)
    other = np.asarray(c.parametric_step_function()(xc, y, r, pc * 1.1)[1]).ravel()
    assert not np.allclose(other, baked[1])


def test_sampled_reference_returns_the_references_own_samples():
    """A campaign's path keeps its samples per time grid: a hit is exactly the wrapped
    reference's samples, read-only; other grids are sampled anew; the rest is delegated."""
    from experiments.paths import FAMILIES
    from experiments.pipeline.path import SampledReference, flight_path_of

    ref = FAMILIES["infinity"].build(1.0).reference
    cached = SampledReference(ref, keep=2)
    t = np.arange(0, 4000) / 2000.0
    first = cached.reference_samples(t)
    assert np.array_equal(first, ref.reference_samples(t))
    assert cached.reference_samples(t.copy()) is first  # the same grid: kept
    with pytest.raises(ValueError):
        first[0, 0] = 1.0
    shifted = t + 0.5 / 2000.0  # another grid of the same size: not confused with the first
    assert np.array_equal(cached.reference_samples(shifted), ref.reference_samples(shifted))
    cached.reference_samples(t[:10])
    assert len(cached._samples) == 2  # least recently used dropped
    assert np.array_equal(cached.initial_position(), ref.initial_position())
    assert cached.initial_yaw() == ref.initial_yaw()
    assert isinstance(flight_path_of("infinity", 1.0).reference, SampledReference)


@pytest.mark.integration
def test_workers_tune_the_allocator_and_the_calling_process_is_left_alone(cluster):
    """Dask starts workers with MALLOC_TRIM_THRESHOLD_=65536, which made every flight array a
    fresh mmap (flights 25-40 % slower in a worker than in the calling process): every task
    on a worker runs after ``tune_allocator``; a job run in this process leaves it alone."""
    from experiments import engine

    address, _ = cluster
    if not (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"):
        pytest.skip("mallopt is glibc's")
    # On a worker: was the allocator tuned before the task ran?  A lambda travels by value
    # (the workers cannot import this test module).
    state = lambda _item: (__import__("experiments.engine").engine.tune_allocator  # noqa: E731
                           .cache_info().currsize, __import__("os").getpid())
    results = list(engine.run_tasks(state, range(4), scheduler=address))
    assert [err for _, _, err in results] == [None] * 4
    assert {tuned for _, (tuned, _), _ in results} == {1}
    assert all(pid != os.getpid() for _, (_, pid), _ in results)
    before = engine.tune_allocator.cache_info().currsize
    local = list(engine.run_tasks(state, range(2), workers=1))
    assert {tuned for _, (tuned, _), _ in local} == {before} and before == 0
    ok = subprocess.run([sys.executable, "-c", "from experiments.engine import tune_allocator; "
                         "print(tune_allocator())"], env=_env(), capture_output=True, text=True,
                        timeout=120)
    assert ok.stdout.strip() == "True", ok.stderr


def test_a_local_cluster_beside_another_dashboard_warns_nothing(recwarn):
    """With port 8787 taken (another Dask cluster's dashboard, a shared machine), starting the
    local workers printed distributed's 'Port 8787 is already in use' UserWarning on the user's
    terminal (and broke ``reproduce``'s one-line Ctrl-C); the scheduler now takes a free port."""
    from experiments.engine import run_tasks

    taken = socket.socket()
    try:
        taken.bind(("127.0.0.1", 8787))
        taken.listen()
    except OSError:
        pass  # already taken by someone else: the same situation
    try:
        results = sorted((i, r) for i, r, e in run_tasks(abs, [-1, -2], workers=2))
    finally:
        taken.close()
    assert results == [(0, 1), (1, 2)]
    assert not [w for w in recwarn if "already in use" in str(w.message)]
