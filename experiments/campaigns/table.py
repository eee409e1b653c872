"""The campaign table on disk: a Parquet dataset, one row per finished flight, never lost.

``DIR/flights/`` holds part files ``part-<n>-<pid>-<token>.parquet``; :class:`RowWriter` writes a
part every ``flush_rows`` rows or ``flush_seconds`` seconds, and on close (also after Ctrl-C or
an error).  Each part is written under a dot-name, fsync-ed, renamed into place and the
folder fsync-ed: a reader never sees a half-written file (pyarrow skips dot-files), and a
part that was renamed survives a power loss.  ``pandas.read_parquet("DIR/flights")`` reads the
whole table in one call; :func:`read_table` does the same, sorts by flight and repairs:

* a part that cannot be read (truncated, empty, garbled: a disk that failed, a copy cut short)
  is moved to ``DIR/flights/.corrupt/`` with one :class:`UnreadablePartWarning`; its flights are
  then missing, and ``--resume`` flies them again;
* a flight found twice (two writers at once, before campaigns locked their folder) counts once:
  the row of the part written first (by modification time) is kept.
"""

from __future__ import annotations

import contextlib
import os
import time
import uuid
import warnings
from pathlib import Path

import pandas as pd

from experiments.campaigns.spec import CampaignSpec
from experiments.pipeline.summary import FlightSummary
from microflight import MicroflightError

#: Folder of the part files under a campaign's output directory.
TABLE = "flights"
#: Where unreadable part files are moved (a dot-name: pyarrow and pandas skip it).
CORRUPT = ".corrupt"
#: The spec columns of every row (:meth:`experiments.pipeline.FlightSpec.columns`) before the
#: grid values and the factors: name -> pyarrow type name.
SPEC_COLUMNS = (("flight", "int64"), ("point", "int64"), ("sample", "int64"),
                ("robot", "string"), ("controller", "string"), ("path", "string"),
                ("level", "float64"), ("sensing", "string"), ("disturbances", "string"),
                ("seed", "int64"))
#: pyarrow type of each annotation of a :class:`~experiments.pipeline.FlightSummary` field.
FIELD_TYPES = {"float": "float64", "bool": "bool_", "str | None": "string"}


def schema(spec: CampaignSpec):
    """The pyarrow schema of a campaign's rows (the same for every part file): the spec
    columns (:data:`SPEC_COLUMNS`, the grid values, ``<name>_factor`` of each varied name), then
    one column per field of :class:`~experiments.pipeline.FlightSummary` after ``spec``, typed by
    its annotation (:data:`FIELD_TYPES`).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its grid and varied names are columns).

    Returns
    -------
    pyarrow.Schema
        Column names and types.
    """
    import dataclasses

    import pyarrow as pa

    cols = [(k, getattr(pa, t)()) for k, t in SPEC_COLUMNS]
    cols += [(k, pa.float64()) for k, _ in spec.grid]
    cols += [(f"{k}_factor", pa.float64()) for k, _ in spec.vary]
    cols += [(f.name, getattr(pa, FIELD_TYPES[f.type])())
             for f in dataclasses.fields(FlightSummary)[1:]]
    return pa.schema(cols)


def table_dir(out: str | Path) -> Path:
    """``out/flights``: the dataset folder of a campaign written to ``out``.

    Parameters
    ----------
    out : str or Path
        The campaign's output directory.

    Returns
    -------
    Path
        The dataset folder.
    """
    return Path(out) / TABLE


class UnreadablePartWarning(UserWarning):
    """A part file of a campaign table could not be read and was moved aside (module
    docstring)."""


class TableWriteError(MicroflightError):
    """A part file could not be written (disk full, folder read-only, ...); its rows are not in
    the table.

    Attributes
    ----------
    path : Path
        The file that could not be written.
    reason : str
        The operating system's reason.
    """

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"cannot write {path}: {reason}")
        self.path, self.reason = Path(path), reason


def read_table(out: str | Path) -> pd.DataFrame:
    """Every row written under ``out``, each flight once, sorted by flight (module docstring:
    unreadable parts are moved aside, duplicates dropped).

    Parameters
    ----------
    out : str or Path
        A campaign's output directory or its ``flights`` folder.

    Returns
    -------
    pandas.DataFrame
        The rows; an empty frame when there is none yet.
    """
    import pyarrow as pa

    d = Path(out)
    if (d / TABLE).is_dir():
        d = d / TABLE
    parts = sorted(d.glob("part-*.parquet")) if d.is_dir() else []
    tables = [t for t in (_read_part(p) for p in sorted(parts, key=_written_at))
              if t is not None]
    if not tables:
        return pd.DataFrame()
    df = pa.concat_tables(tables, promote_options="default").to_pandas()
    df = df.drop_duplicates("flight", keep="first")
    return df.sort_values("flight", kind="stable").reset_index(drop=True)


def _written_at(part: Path) -> tuple[int, str]:
    """Sort key of the parts in the order they were written (their modification time; the
    rename into place keeps it)."""
    try:
        return part.stat().st_mtime_ns, part.name
    except FileNotFoundError:
        return 0, part.name


def _read_part(part: Path):
    """The part's table, or None after moving an unreadable part to :data:`CORRUPT`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(part)
    except FileNotFoundError:  # moved aside by another reader meanwhile
        return None
    except (pa.ArrowException, OSError) as exc:
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        reason = reason.rsplit(": ", 1)[-1].split(". ")[0][:120]
    try:
        dest_dir = part.parent / CORRUPT
        dest_dir.mkdir(exist_ok=True)
        dest = dest_dir / part.name
        n = 0
        while dest.exists():
            n += 1
            dest = dest_dir / f"{part.name}.{n}"
        os.replace(part, dest)
        where = f"moved to {dest}"
    except FileNotFoundError:
        return None
    except OSError as exc:
        where = f"left in place ({exc.strerror or exc})"
    warnings.warn(f"{part}: unreadable part file ({reason}); {where}; its flights count as not "
                  "flown (--resume flies them again)", UnreadablePartWarning, stacklevel=3)
    return None


class RowWriter:
    """Appends rows to the dataset folder ``directory`` in part files (module docstring).

    Parameters
    ----------
    directory : Path
        The dataset folder (created).
    spec : CampaignSpec
        Gives the schema.
    flush_rows : int
        Rows per part file at most.
    flush_seconds : float
        A part is written at the latest this long after its first row arrived.
    """

    def __init__(self, directory: Path, spec: CampaignSpec, flush_rows: int = 32,
                 flush_seconds: float = 2.0) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.schema = schema(spec)
        self.flush_rows = flush_rows
        self.flush_seconds = flush_seconds
        self._rows: list[dict] = []
        self._since = 0.0
        self._parts = len(list(self.directory.glob("part-*.parquet")))
        self._token = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.written = 0

    def add(self, row: dict) -> None:
        """Queue one row; writes a part when enough rows or time have gathered.

        Parameters
        ----------
        row : dict
            Column -> value (missing columns are null).
        """
        if not self._rows:
            self._since = time.monotonic()
        self._rows.append(row)
        if (len(self._rows) >= self.flush_rows
                or time.monotonic() - self._since >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        """Write the queued rows as one part file, durably (module docstring).

        Raises
        ------
        TableWriteError
            When the part cannot be written (the queued rows are dropped: not saved).
        """
        if not self._rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = {f.name: [r.get(f.name) for r in self._rows] for f in self.schema}
        table = pa.table(cols, schema=self.schema)
        name = f"part-{self._parts:05d}-{self._token}.parquet"
        tmp = self.directory / f".{name}.tmp"
        n, self._rows = len(self._rows), []
        try:
            with open(tmp, "xb") as f:
                pq.write_table(table, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.directory / name)
            self._parts += 1
            self.written += n
            fsync_folder(self.directory)
        except (OSError, pa.ArrowException) as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            reason = getattr(exc, "strerror", None) or str(exc).strip().splitlines()[0]
            raise TableWriteError(self.directory / name, reason) from exc

    def close(self) -> None:
        """Write what is queued."""
        self.flush()

    def remove_temporaries(self) -> int:
        """Remove the dot-named part files a writer left when it died mid-write (call only
        while holding the campaign folder's lock: no other writer is at work).

        Returns
        -------
        int
            Files removed.
        """
        gone = 0
        for tmp in self.directory.glob(".part-*.parquet.tmp"):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                gone += 1
        return gone

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def fsync_folder(directory: Path) -> None:
    """``fsync`` a folder, so that a file renamed into it survives a power loss (a no-op where
    folders cannot be opened, e.g. Windows).

    Parameters
    ----------
    directory : Path
        The folder.
    """
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except (PermissionError, IsADirectoryError):  # pragma: no cover - not POSIX
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
