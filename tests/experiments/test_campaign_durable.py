"""Durable campaigns: one writer per folder, parts that survive damage, a record that knows the
trajectory file, write failures as one line; crashed rows without errors mixed in; a hover
family; sweep tables in display units with counted crash reasons (issues 21 D2-D5, 27 M4/M5/L7).

CLI rows run ``microflight`` in a subprocess and check the exit status, the line and that no
traceback shows.  Flights are short (0.6-1.5 s) and in-process (``--workers 1``).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from _processes import _env

from experiments import FlightConditions
from experiments.campaigns import campaign, read_table

MICROFLIGHT = [sys.executable, "-c", "import sys; from experiments.cli import main; "
               "sys.exit(main())"]
RUN_COLUMNS = ("wall_time", "worker")
#: Three 0.6-s flights (metrics measured from 0.5 s on).
SMALL = dict(duration=0.6, samples=3, seed=3, workers=1, figure=False)
SMALL_CLI = ["sweep", "--workers", "1", "--duration", "0.6", "--samples", "3", "--seed", "3"]


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*MICROFLIGHT, *args], env=_env(), capture_output=True, text=True,
                          timeout=timeout)


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _results(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=list(RUN_COLUMNS)).reset_index(drop=True)


class OneRowParts:
    """A RowWriter that writes every row as its own part file (many parts from few flights)."""

    def __new__(cls, directory, spec):
        from experiments.campaigns.table import RowWriter

        return RowWriter(directory, spec, flush_rows=1)


def _spec():
    from experiments.campaigns.spec import CampaignSpec

    return CampaignSpec("bee++", "cascaded", "infinity", 1.0, 0.6, (), (), 4, 0, "realistic",
                        "lab")


# --- D3: one writer per folder, a record created once, duplicates counted once -------------

@pytest.mark.integration
def test_a_second_campaign_on_a_busy_folder_stops_with_the_writers_pid(tmp_path):
    from experiments.campaigns.run import FolderLock

    out = tmp_path / "c"
    held = FolderLock(out)  # this process writes out, as a running campaign would
    try:
        proc = _cli(*SMALL_CLI, "--out", str(out), "--resume")
    finally:
        held.release()
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert _lines(proc.stderr) == [f"microflight sweep: error: out: another campaign is writing "
                                   f"{out} (pid {os.getpid()}); wait for it to finish, or choose "
                                   "another directory"]
    assert not list((out / "flights").glob("part-*")) and not (out / "campaign.json").exists()
    # released: the same campaign now flies
    assert list(campaign("infinity", out=out, resume=True, **SMALL)["flight"]) == [0, 1, 2]


@pytest.mark.integration
def test_two_campaigns_at_once_write_each_flight_once(tmp_path):
    """Two ``sweep --out D --resume`` started together: one flies, the other stops at the
    lock (before the fix: 88 rows for 60 flights)."""
    out = tmp_path / "c"
    cmd = [*MICROFLIGHT, *SMALL_CLI, "--out", str(out), "--resume"]
    procs = [subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    table = pd.read_parquet(out / "flights")
    assert sorted(table["flight"]) == [0, 1, 2]  # every flight once
    if codes == [0, 2]:  # they overlapped (the usual case): the second named the first
        err = next(e for p, (_, e) in zip(procs, results, strict=True) if p.returncode == 2)
        assert "another campaign is writing" in err and "Traceback" not in err
    else:  # one finished before the other started: the second flew nothing
        assert codes == [0, 0], results


def test_duplicate_rows_count_once_keeping_the_first(tmp_path):
    from experiments.campaigns.table import RowWriter

    spec = _spec()
    d = tmp_path / "flights"
    first, second = RowWriter(d, spec), RowWriter(d, spec)  # two writers, as before the lock
    for i in (0, 1):
        first.add({"flight": i, "wall_time": 1.0, "error": None})
    first.close()
    for i in (1, 2):
        second.add({"flight": i, "wall_time": 2.0, "error": None})
    second.close()
    assert len(pd.read_parquet(d)) == 4
    frame = read_table(d)
    assert list(frame["flight"]) == [0, 1, 2]
    assert list(frame["wall_time"]) == [1.0, 1.0, 2.0]


def test_campaign_json_is_created_whole_and_only_once(tmp_path):
    from experiments.campaigns.run import _create_record

    f = tmp_path / "campaign.json"
    _create_record(f, {"a": 1})
    assert json.loads(f.read_text()) == {"a": 1}
    with pytest.raises(FileExistsError):
        _create_record(f, {"a": 2})
    assert json.loads(f.read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.json"]  # no temporaries


# --- D2: durable parts; an unreadable part is moved aside and flown again ------------------

@pytest.mark.integration
def test_unreadable_parts_are_moved_aside_and_resume_flies_their_flights(tmp_path,
                                                                          monkeypatch):
    from experiments.campaigns import run

    out = tmp_path / "c"
    monkeypatch.setattr(run, "RowWriter", OneRowParts)
    whole = campaign("infinity", out=out, **SMALL)
    parts = sorted((out / "flights").glob("part-*.parquet"))
    assert len(parts) == 3 and whole["error"].isna().all()
    assert not list((out / "flights").glob(".*.tmp"))  # written aside, renamed into place
    rng = np.random.default_rng(0)
    size = parts[0].stat().st_size
    parts[0].write_bytes(parts[0].read_bytes()[: size // 2])  # truncated
    parts[1].write_bytes(b"")  # empty (a power loss before the data reached the disk)
    parts[2].write_bytes(rng.integers(0, 256, size, dtype=np.uint8).tobytes())  # garbled
    with pytest.raises(Exception):  # noqa: B017 - what pandas alone does with such a folder
        pd.read_parquet(out / "flights")

    proc = _cli(*SMALL_CLI, "--family", "infinity", "--out", str(out), "--resume")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    warned = [ln for ln in _lines(proc.stderr) if "warning" in ln]
    assert len(warned) == 3, proc.stderr
    for part, line in zip(parts, warned, strict=True):
        assert line.startswith(f"microflight sweep: warning: {part}: unreadable part file")
        assert f"moved to {out / 'flights' / '.corrupt' / part.name}" in line
        assert "--resume" in line
    assert sorted(p.name for p in (out / "flights" / ".corrupt").iterdir()) == [
        p.name for p in parts]
    table = pd.read_parquet(out / "flights")  # pandas skips .corrupt and dot-files
    assert sorted(table["flight"]) == [0, 1, 2]
    pd.testing.assert_frame_equal(_results(read_table(out)), _results(whole))


def test_parts_are_fsynced_before_and_after_the_rename(tmp_path, monkeypatch):
    from experiments.campaigns.table import RowWriter

    calls: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        calls.append("dir" if os.path.isdir(f"/proc/self/fd/{fd}") else "file")
        real_fsync(fd)

    def replace(a, b):
        calls.append("rename")
        real_replace(a, b)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    w = RowWriter(tmp_path / "flights", _spec())
    w.add({"flight": 0})
    w.close()
    assert calls == ["file", "rename", "dir"]


# --- D4: the record knows the trajectory file and the version -------------------------------

@pytest.mark.integration
def test_resume_refuses_a_changed_trajectory_and_names_a_bad_record(tmp_path):
    import microflight
    from experiments.papers.chirarattananon import min_snap_trajectory

    traj, out = tmp_path / "path.json", tmp_path / "c"
    min_snap_trajectory(1.5).save(traj)
    args = ["sweep", "--workers", "1", "--duration", "0.6", "--samples", "1", "--trajectory",
            str(traj), "--out", str(out)]
    campaign(traj, duration=0.6, samples=1, workers=1, out=out)  # what `sweep` flies
    record = json.loads((out / "campaign.json").read_text())
    assert record["trajectory_sha256"] == hashlib.sha256(traj.read_bytes()).hexdigest()
    assert record["microflight"] == microflight.__version__

    min_snap_trajectory(1.0).save(traj)  # another path under the same name
    proc = _cli(*args, "--resume")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = _lines(proc.stderr)
    assert line.startswith(f"microflight sweep: error: resume: the trajectory file "
                           f"{traj.resolve()} changed since {out} was started"), line

    (out / "campaign.json").write_text('{"robot": "bee++", ')  # garbled
    proc = _cli(*args, "--resume")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = _lines(proc.stderr)
    assert f"resume: {out / 'campaign.json'} is unreadable" in line, line
    (out / "campaign.json").unlink()  # missing, rows still there
    proc = _cli(*args, "--resume")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = _lines(proc.stderr)
    assert f"resume: {out / 'campaign.json'} is missing" in line, line


# --- D5: disk full, read-only folder --------------------------------------------------------

@pytest.mark.integration
def test_a_failed_write_stops_with_the_rows_saved_and_resume_finishes(tmp_path,
                                                                       monkeypatch):
    import pyarrow.parquet as pq

    from experiments.campaigns import run
    from microflight import MicroflightError

    out = tmp_path / "c"
    monkeypatch.setattr(run, "RowWriter", OneRowParts)
    real = pq.write_table
    calls = []

    def full_after_one(table, where, **kw):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full_after_one)
    with pytest.raises(MicroflightError) as info:
        campaign("infinity", out=out, **SMALL)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"cannot write {out / 'flights'}")
    assert "No space left on device" in message and "1 of 3 flights saved" in message
    assert "--resume" in message
    assert len(read_table(out)) == 1 and not list((out / "flights").glob(".*"))
    monkeypatch.setattr(pq, "write_table", real)  # room again
    frame = campaign("infinity", out=out, resume=True, **SMALL)
    assert list(frame["flight"]) == [0, 1, 2]


def _in_mount_namespace(script: str) -> subprocess.CompletedProcess:
    """Run ``script`` (sh) in a private mount namespace (root only), or skip."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("mounting a small filesystem needs root and unshare")
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs none /mnt"],
                           capture_output=True, text=True, timeout=30)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount in a private namespace here: {probe.stderr.strip()}")
    return subprocess.run(["unshare", "-m", "sh", "-c", script], env=_env(),
                          capture_output=True, text=True, timeout=300)


def _shell(args: list[str]) -> str:
    import shlex

    return " ".join(shlex.quote(a) for a in [*MICROFLIGHT, *args])


@pytest.mark.integration
def test_disk_full_is_one_line_with_the_rows_saved(tmp_path):
    out = tmp_path / "disk" / "c"
    script = (f"set -e; mkdir -p {tmp_path / 'disk'}; "
              f"mount -t tmpfs -o size=64k tmpfs {tmp_path / 'disk'}; "
              # leave a few pages: campaign.json and the lock fit, no part does
              f"dd if=/dev/zero of={tmp_path / 'disk' / 'filler'} bs=4k count=14 2>/dev/null; "
              f"{_shell([*SMALL_CLI, '--out', str(out)])}")
    proc = _in_mount_namespace(script)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    (line,) = _lines(proc.stderr)
    assert line.startswith(f"microflight sweep: error: cannot write {out / 'flights'}"), line
    assert "No space left on device" in line and "0 of 3 flights saved" in line
    assert "--resume" in line


@pytest.mark.integration
def test_a_read_only_table_folder_is_refused_up_front(tmp_path):
    out = tmp_path / "c"
    campaign("infinity", out=out, **SMALL)
    for p in (out / "flights").glob("part-*"):  # rows still to fly on --resume
        p.unlink()
    cmd = _shell([*SMALL_CLI, "--out", str(out), "--resume"])
    if os.geteuid() != 0:
        (out / "flights").chmod(0o555)
        try:
            proc = subprocess.run(["sh", "-c", cmd], env=_env(), capture_output=True,
                                  text=True, timeout=300)
        finally:
            (out / "flights").chmod(0o755)
    else:  # root writes through any mode: a read-only bind mount in a private namespace
        proc = _in_mount_namespace(f"set -e; mount --bind {out / 'flights'} {out / 'flights'}; "
                                   f"mount -o remount,bind,ro {out / 'flights'}; {cmd}")
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    (line,) = _lines(proc.stderr)
    assert line.startswith(f"microflight sweep: error: --out: cannot write {out / 'flights'}: ")
    assert "Read-only file system" in line or "Permission denied" in line


# --- M4: a crashed flight's errors are not mixed into the table's means ----------------------

@pytest.mark.integration
def test_a_crashed_rows_errors_are_nan_and_kept_until_the_crash(tmp_path):
    import plant
    from experiments import metrics
    from experiments.campaigns.spec import make_spec
    from experiments.pipeline.path import flight_path
    from experiments.pipeline.setup import flight_setup

    frame = campaign("hover", duration=1.5, grid={"gain.kq": [0.01, 1.0]}, samples=1, seed=0,
                     workers=1, figure=False)
    crashed, flew = frame.iloc[0], frame.iloc[1]
    assert bool(crashed["crashed"]) and not bool(flew["crashed"])
    assert crashed["flight_time"] > 0.5  # it crashed inside the measuring window
    for k in ("rms_position", "max_position", "rms_yaw", "max_yaw", "saturation", "effort"):
        assert np.isnan(crashed[k]) and np.isfinite(crashed[f"{k}_until_crash"])
        assert np.isfinite(flew[k]) and np.isnan(flew[f"{k}_until_crash"])
    # the README's pattern now averages only flights that flew the whole window
    assert frame.groupby("gain.kq")["rms_position"].mean().isna().tolist() == [True, False]
    # the value kept is the crashed flight's error up to its crash, flown again here
    plan = make_spec(robot="bee++", controller="cascaded", path="hover", level=None,
                     duration=1.5, grid={"gain.kq": [0.01, 1.0]}, vary=None, samples=1,
                     seed=0).flights()[0]
    robot, ctrl, options = flight_setup(plan)
    reference, duration, t0, _ = flight_path(plan)
    log = plant.simulate(robot, ctrl, reference, duration, seed=plan.seed, **options)
    assert log.crashed
    assert crashed["rms_position_until_crash"] == pytest.approx(
        metrics.rms_position_norm(log, t0, float(log.t[-1])), rel=1e-12)


# --- M5: a hover family -------------------------------------------------------------------

@pytest.mark.integration
def test_sweep_family_hover_flies_hovers(tmp_path):
    import plant
    from experiments import metrics
    from experiments.papers.chirarattananon import HOVER_POSITION
    from trajgen import references

    proc = _cli("sweep", "--family", "hover", "--workers", "1", "--duration", "0.8",
                "--samples", "2", "--disturbances", "none", "--out", str(tmp_path / "h"))
    assert proc.returncode == 0, proc.stderr
    assert "on hover" in proc.stdout and "crash rate" in proc.stdout
    frame = read_table(tmp_path / "h")
    assert list(frame["path"]) == ["hover", "hover"] and frame["error"].isna().all()
    # independent truth: the same hover flown directly
    import controllers

    bee = plant.bee_plus_plus()
    row = frame.iloc[1]
    log = plant.simulate(bee, controllers.BeeCascaded(bee), references.hover(HOVER_POSITION),
                         0.8, seed=int(row["seed"]), disturbances=plant.Disturbances())
    assert row["rms_position"] == pytest.approx(metrics.rms_position_norm(log, 0.5, 0.8),
                                                rel=1e-9)


@pytest.mark.integration
def test_campaign_hover_library_and_its_levels():
    from experiments.paths import CAMPAIGN_FAMILIES, FAMILIES
    from microflight import InvalidInput

    hover = CAMPAIGN_FAMILIES["hover"]
    path = hover.build(10.0)
    assert (path.duration, path.t0, path.t1) == (10.0, 0.5, 10.0)
    assert hover.aggressiveness(10.0) == 0.0
    assert "hover" not in FAMILIES  # not a family of the comparison: nothing gets harder
    with pytest.raises(InvalidInput, match="longer than"):
        hover.build(0.4)
    frame = campaign("hover", duration=0.6, samples=1, workers=1,
                     conditions=FlightConditions(sensing="ideal", disturbances="none"))
    assert frame["level"].iloc[0] == hover.default_levels[0]
    assert np.isfinite(frame["rms_position"].iloc[0])


# --- L7: units and counted reasons ---------------------------------------------------------

def test_crash_reasons_are_counted_kinds():
    from experiments.sweep import counted_reasons, crash_kind

    assert crash_kind("attitude past 90 deg at t = 1.2345 s") == "attitude past 90°"
    assert crash_kind("ground contact at t = 0.8000 s (touched down at 0.41 m/s, above 0.3 "
                      "m/s)") == "ground contact"
    assert crash_kind("InvalidInput: mass: must be positive (flight.py:12)") == (
        "raised InvalidInput")
    reasons = ([f"attitude past 90 deg at t = {t:.4f} s" for t in np.linspace(1, 2, 10)]
               + ["left the arena at t = 1.0000 s"] * 2)
    assert counted_reasons(reasons) == [("attitude past 90°", 10), ("left the arena", 2)]


@pytest.mark.integration
def test_sweep_grid_shows_units_and_counted_reasons():
    proc = _cli("sweep", "--family", "hover", "--workers", "1", "--duration", "1.5",
                "--samples", "1", "--seed", "0", "--grid", "gain.kq=0.01,1",
                "--grid", "mass=90e-6,100e-6")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    head = next(ln for ln in out if "flights" in ln and "crash %" in ln)
    assert "gain.kq (×)" in head and "mass (mg)" in head
    rows = [ln.split() for ln in out[out.index(head) + 1:]]
    assert [r[:2] for r in rows] == [["0.01", "90"], ["0.01", "100"], ["1", "90"], ["1", "100"]]
    assert "7e-05" not in proc.stdout and "9e-05" not in proc.stdout
    (reasons,) = [ln for ln in out if ln.strip().startswith("crash reasons:")]
    assert " × " in reasons and " at t = " not in reasons
    counts = [int(part.rsplit("×", 1)[1]) for part in reasons.split(":", 1)[1].split(",")]
    crashed = round(float(next(ln for ln in out if "crash rate" in ln).split()[2]) * 4 / 100)
    assert sum(counts) == crashed > 0
    assert max(len(ln) for ln in out) < 160
