"""``experiments.campaign``: thousands of flights on Dask, every finished one a row on disk.

A campaign folder ``D`` has one writer: the campaign holds an exclusive lock on ``D/.lock`` (an
``flock``, released by the kernel however the process ends) from its first look at ``D`` to its
last row and figure; a second campaign on ``D`` stops at once with "another campaign is writing
D (pid N)".  ``D/campaign.json`` records the arguments, the SHA-256 of a trajectory file and the
toolkit version; it is created once, whole or not at all (written aside, then linked into place,
which fails if the name exists), and ``--resume`` checks the arguments and the file against it.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.campaigns.spec import CampaignSpec, make_spec
from experiments.campaigns.table import (
    RowWriter,
    TableWriteError,
    fsync_folder,
    read_table,
    table_dir,
)
from experiments.conditions import FlightConditions
from experiments.engine import run_tasks
from experiments.pipeline import FlightSummary, fly
from microflight import ClusterLost, InvalidInput, MicroflightError

#: The campaign's arguments, written next to its table (``--resume`` checks them).
SPEC_FILE = "campaign.json"
#: The campaign folder's lock file (module docstring).
LOCK_FILE = ".lock"
#: The campaign figure (:func:`experiments.campaigns.figure.campaign_figure`).
FIGURE_FILE = "campaign.png"


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign: pending flights were cancelled, finished rows are on disk.

    Attributes
    ----------
    saved, total : int
        Rows in the table now, flights in the campaign.
    out : Path or None
        The output directory (None: nothing was written).
    """

    def __init__(self, saved: int, total: int, out: Path | None) -> None:
        super().__init__(f"interrupted: {saved} of {total} flights saved")
        self.saved, self.total, self.out = saved, total, out


class CampaignWarning(UserWarning):
    """Something about a campaign folder worth one line (resumed with another toolkit version,
    a record without a trajectory checksum)."""


class FolderLock:
    """The exclusive lock of a campaign folder (module docstring), taken on construction.

    Parameters
    ----------
    out : Path
        The campaign folder (created).

    Raises
    ------
    MicroflightError
        When another process holds it.
    """

    def __init__(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / LOCK_FILE
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC
                                       | getattr(os, "O_NOFOLLOW", 0), 0o600)
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "unknown"
            self.release()
            raise MicroflightError(f"out: another campaign is writing {out} (pid {pid}); wait "
                                   "for it to finish, or choose another directory") from None
        except BaseException:
            self.release()
            raise
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        """Let the next campaign in (closing the file releases the lock)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def file_sha256(path: str | Path) -> str:
    """The SHA-256 (hex) of a file's bytes.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def campaign_record(spec: CampaignSpec) -> dict:
    """What ``campaign.json`` holds: the spec's arguments, ``trajectory_sha256`` (a trajectory
    file's SHA-256; absent for a family) and ``microflight`` (the toolkit version).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    dict
        JSON-friendly.
    """
    import microflight

    record = json.loads(json.dumps(spec.to_json()))
    if spec.level is None:  # a trajectory file
        record["trajectory_sha256"] = file_sha256(spec.path)
    record["microflight"] = microflight.__version__
    return record


_META = ("trajectory_sha256", "microflight")


def _check_record(spec_file: Path, record: dict, out: Path) -> None:
    """Refuse to resume unless ``spec_file`` records this campaign (module docstring)."""
    again = ("; give the same arguments, or choose another directory")
    if not spec_file.exists():
        raise InvalidInput(f"resume: {spec_file} is missing, so the rows in {out} cannot be "
                           "checked against these arguments; choose another directory")
    try:
        old = json.loads(spec_file.read_text())
        if not isinstance(old, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InvalidInput(f"resume: {spec_file} is unreadable ({reason}), so {out} cannot be "
                           "checked against these arguments; choose another directory") from None
    if {k: v for k, v in old.items() if k not in _META} != {
            k: v for k, v in record.items() if k not in _META}:
        raise InvalidInput(f"resume: {out} holds a different campaign ({spec_file}){again}")
    if "trajectory_sha256" in record:
        was = old.get("trajectory_sha256")
        if was is None:
            warnings.warn(f"{spec_file} has no checksum of {record['path']} (written by an older "
                          "microflight): the file cannot be checked", CampaignWarning,
                          stacklevel=4)
        elif was != record["trajectory_sha256"]:
            raise InvalidInput(
                f"resume: the trajectory file {record['path']} changed since {out} was started "
                f"(SHA-256 {was[:12]}... then, {record['trajectory_sha256'][:12]}... now): its "
                "rows would mix two paths; restore the file, or fly it into another directory")
    if old.get("microflight") != record["microflight"]:
        warnings.warn(f"{out} was started with microflight {old.get('microflight', '(older)')}, "
                      f"this is {record['microflight']}: its rows may differ from the new ones",
                      CampaignWarning, stacklevel=4)


def _create_record(spec_file: Path, record: dict) -> None:
    """Create ``spec_file`` whole or not at all; FileExistsError if it exists."""
    text = json.dumps(record, indent=1)
    tmp = spec_file.with_name(f".{spec_file.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")
    with open(tmp, "x") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    try:
        os.link(tmp, spec_file)  # fails if it exists: exclusive, and never half-written
    except FileExistsError:
        raise
    except OSError:  # no hard links here: an exclusive create instead
        with open(spec_file, "x") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
    fsync_folder(spec_file.parent)


def _prepare_out(out: Path, spec: CampaignSpec, resume: bool) -> set[int]:
    """Check ``out`` against ``spec`` (the caller holds its lock); the flight numbers already
    there (with ``resume``)."""
    spec_file = out / SPEC_FILE
    done = read_table(out)
    record = campaign_record(spec)
    if spec_file.exists() or len(done):
        if not resume:
            raise InvalidInput(f"out: {out} already holds a campaign; pass resume=True "
                                   "(--resume) to finish it, or choose another directory")
        _check_record(spec_file, record, out)
    else:
        out.mkdir(parents=True, exist_ok=True)
        _create_record(spec_file, record)
    return set(int(i) for i in done["flight"]) if len(done) else set()


def _write_failed(exc: TableWriteError, saved: int, total: int, out: Path) -> MicroflightError:
    """The one line of a campaign whose rows could not be written (disk full, read-only)."""
    return MicroflightError(f"{exc}: {saved} of {total} flights saved in {table_dir(out)}; "
                            "make room (or make it writable), then --resume to fly the rest")


def campaign(
    path: str | Path = "infinity",
    *,
    robot: str = "bee++",
    controller: str = "cascaded",
    level: float | None = None,
    duration: float | None = None,
    grid: Mapping[str, Sequence[float]] | None = None,
    vary: Mapping[str, float] | None = None,
    samples: int = 1,
    seed: int = 0,
    conditions: FlightConditions = FlightConditions(),
    gains: Mapping[str, Any] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    retries: int = 2,
    timeout: float | None = None,
    figure: bool = True,
) -> pd.DataFrame:
    """Fly a grid of parameters crossed with random perturbations and seeds; one row a flight.

    Parameters
    ----------
    path : str or Path
        A path family (``"infinity"``, ``"waypoints"``, ``"yaw_sine"``, ``"hover"``:
        :data:`experiments.paths.CAMPAIGN_FAMILIES`) or a trajectory file written by
        ``microflight trajectory --out`` (its SHA-256 is recorded: ``resume`` refuses a changed
        file).
    robot, controller : str
        Registry names (:mod:`experiments.registry`); the controller is designed for the
        nominal robot.
    level : float, optional
        The family level; default its gentlest.
    duration : float, optional
        Flight time (s); default the path's.
    grid : mapping, optional
        Parameter name -> values (:mod:`experiments.campaigns.spec` lists the names); the
        campaign flies the product of the axes.
    vary : mapping, optional
        Parameter name -> relative spread in [0, 1): each sample multiplies it by ``1 + spread
        u``, ``u ~ U[-1, 1]``.
    samples : int
        Flights per grid point (seeds and perturbations).
    seed : int
        Base seed: the same arguments give the same rows, bit for bit, wherever they run.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    gains : mapping, optional
        Gain fields set on the controller before any ``gain.<field>`` factor (``{field:
        value}`` in the field's own units, e.g. the object of a ``microflight tune --out``
        file); default the designed gains.
    workers : int or None
        Local worker processes (``None``: the local cores; ``1``: in this process).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    out : str or Path, optional
        Output directory: the table ``out/flights`` (Parquet, written as flights finish), the
        arguments ``out/campaign.json`` and the figure ``out/campaign.png``.
    resume : bool
        Fly only the flights not yet in ``out``'s table.
    retries : int
        Dask reruns of a flight whose worker died.
    timeout : float, optional
        Seconds after which a running flight is cancelled and recorded as an error (cluster
        only).
    figure : bool
        Write the campaign figure when ``out`` is given and there is a grid.

    Returns
    -------
    pandas.DataFrame
        One row per flight, sorted by ``flight``: the spec (grid values, ``<name>_factor``
        perturbations, seed), the metrics (SI; NaN for a flight that crashed or raised: a mean
        over a column is a mean over the flights that flew the whole window), the same metrics
        up to the crash in ``<metric>_until_crash`` (NaN unless the flight crashed),
        ``crashed``/``crash_reason``, ``error`` (None unless the flight raised or was lost),
        ``flight_time`` and ``wall_time`` (s) and ``worker``.

    Raises
    ------
    CampaignInterrupted
        On Ctrl-C, after cancelling the pending flights; the finished rows are in ``out``.
    microflight.ClusterLost
        When flights were lost to the cluster (scheduler gone, cancelled, ``KilledWorker``),
        after the others finished: no row is written for them, so ``resume`` flies them.
    MicroflightError
        When another campaign is writing ``out``; when a part file cannot be written (disk
        full, read-only folder: the message says how many rows are saved); ``InvalidInput``
        for a bad argument (a family scored by its yaw error with a controller that leaves the
        yaw free, :func:`experiments.campaigns.spec.check_yaw_family`), and when ``resume``
        finds another campaign, a changed trajectory file, or no readable ``campaign.json``.
    """
    spec = make_spec(robot=robot, controller=controller, path=path, level=level,
                     duration=duration, grid=grid, vary=vary, samples=samples, seed=seed,
                     conditions=conditions, gains=gains)
    plans = spec.flights()
    out_dir = None if out is None else Path(out)
    done: set[int] = set()
    lock = None
    if out_dir is not None:
        lock = FolderLock(out_dir)  # held to the end of the run (released in the finally)
        try:
            done = _prepare_out(out_dir, spec, resume)
        except BaseException:
            lock.release()
            raise
    todo = [p for p in plans if p.index not in done]
    rows: list[dict] = []
    writer = RowWriter(table_dir(out_dir), spec) if out_dir is not None else None
    if writer is not None:
        writer.remove_temporaries()
    try:
        for i, summary, error in run_tasks(
                functools.partial(fly, catch=True), todo, workers=workers, scheduler=scheduler,
                retries=retries, timeout=timeout, label="campaign",
                key_prefix=f"flight-{spec.digest()}-{uuid.uuid4().hex[:8]}"):
            if error is not None:  # lost (its worker died, a timeout): a row with the reason
                summary = FlightSummary(todo[i], error=f"{type(error).__name__}: {error}")
            row = summary.row()
            rows.append(row)
            if writer is not None:
                writer.add(row)
        if writer is not None:
            writer.close()
        frame = _frame(rows, spec, out_dir)
        if out_dir is not None and figure and spec.grid:
            from experiments.campaigns.figure import campaign_figure

            campaign_figure(frame, out_dir / FIGURE_FILE)
    except KeyboardInterrupt:
        saved = _close_and_count(writer, len(done), len(rows), len(plans), out_dir)
        raise CampaignInterrupted(saved, len(plans), out_dir) from None
    except ClusterLost as lost:  # lost flights are no rows: --resume flies them
        saved = _close_and_count(writer, len(done), len(rows), len(plans), out_dir)
        flights = tuple(todo[i].index for i in lost.lost)
        raise _campaign_lost(lost, flights, saved, len(plans), out_dir) from None
    except TableWriteError as exc:
        raise _write_failed(exc, len(done) + writer.written, len(plans), out_dir) from None
    finally:
        if writer is not None:
            with contextlib.suppress(TableWriteError):  # reported above
                writer.close()
        if lock is not None:
            lock.release()
    return frame


def _close_and_count(writer: RowWriter | None, done: int, rows: int, total: int,
                     out: Path | None) -> int:
    """Flush ``writer`` after a stopped run and return the flights saved (``done`` before it,
    plus the rows it wrote; ``rows`` without a writer); a failed flush is its one line."""
    if writer is None:
        return done + rows
    try:
        writer.close()
    except TableWriteError as exc:
        raise _write_failed(exc, done + writer.written, total, out) from None
    return done + writer.written


def _campaign_lost(lost: ClusterLost, flights: tuple[int, ...], saved: int, total: int,
                   out: Path | None) -> ClusterLost:
    """The engine's :class:`ClusterLost` told as the campaign's: the rows saved and the way on
    (``lost``: the lost flights' numbers)."""
    where = ("; --resume to finish" if out is not None
             else " (no --out: nothing saved); run it again")
    return ClusterLost(f"{lost.reason}: {saved} of {total} flights saved{where}", lost.reason,
                       flights)


def _frame(rows: list[dict], spec: CampaignSpec, out_dir: Path | None) -> pd.DataFrame:
    """The whole campaign as a frame with the table's column types, sorted by flight."""
    if out_dir is not None:
        frame = read_table(out_dir)
    else:  # the same conversion as reading the table back
        import pyarrow as pa

        from experiments.campaigns.table import schema

        s = schema(spec)
        frame = pa.table({f.name: [r.get(f.name) for r in rows] for f in s}, schema=s).to_pandas()
        frame = frame.sort_values("flight", kind="stable").reset_index(drop=True)
    frame.attrs["campaign"] = spec.to_json()
    return frame
