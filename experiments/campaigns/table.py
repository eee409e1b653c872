"""The campaign table on disk: a Parquet dataset, one row per finished flight, never lost.

``DIR/flights/`` holds part files ``part-<start>-<n>.parquet``; :class:`RowWriter` writes a part
every ``flush_rows`` rows or ``flush_seconds`` seconds, and on close (also after Ctrl-C or an
error).  Each part is written under a dot-name and renamed into place, so a reader never sees a
half-written file (pyarrow skips dot-files).  ``pandas.read_parquet("DIR/flights")`` reads the
whole table in one call; :func:`read_table` does the same and sorts by flight.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pandas as pd

from experiments.campaigns.flight import METRICS
from experiments.campaigns.spec import CampaignSpec

#: Folder of the part files under a campaign's output directory.
TABLE = "flights"
_INT = ("flight", "point", "sample", "seed")
_STR = ("robot", "controller", "path", "sensing", "disturbances", "crash_reason", "error",
        "worker")


def schema(spec: CampaignSpec):
    """The pyarrow schema of a campaign's rows (the same for every part file).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its grid and varied names are columns).

    Returns
    -------
    pyarrow.Schema
        Column names and types.
    """
    import pyarrow as pa

    cols = [("flight", pa.int64()), ("point", pa.int64()), ("sample", pa.int64()),
            ("robot", pa.string()), ("controller", pa.string()), ("path", pa.string()),
            ("level", pa.float64()), ("sensing", pa.string()), ("disturbances", pa.string()),
            ("seed", pa.int64())]
    cols += [(k, pa.float64()) for k, _ in spec.grid]
    cols += [(f"{k}_factor", pa.float64()) for k, _ in spec.vary]
    cols += [(k, pa.float64()) for k in METRICS]
    cols += [("crashed", pa.bool_()), ("crash_reason", pa.string()), ("error", pa.string()),
             ("flight_time", pa.float64()), ("wall_time", pa.float64()),
             ("worker", pa.string())]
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


def read_table(out: str | Path) -> pd.DataFrame:
    """Every row written under ``out``, sorted by flight.

    Parameters
    ----------
    out : str or Path
        A campaign's output directory or its ``flights`` folder.

    Returns
    -------
    pandas.DataFrame
        The rows; an empty frame when there is none yet.
    """
    d = Path(out)
    if (d / TABLE).is_dir():
        d = d / TABLE
    if not d.is_dir() or not any(d.glob("part-*.parquet")):
        return pd.DataFrame()
    df = pd.read_parquet(d)
    return df.sort_values("flight", kind="stable").reset_index(drop=True)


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
        """Write the queued rows as one part file (atomically)."""
        if not self._rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = {f.name: [r.get(f.name) for r in self._rows] for f in self.schema}
        table = pa.table(cols, schema=self.schema)
        name = f"part-{self._parts:05d}-{os.getpid()}.parquet"
        tmp = self.directory / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.directory / name)
        self._parts += 1
        self.written += len(self._rows)
        self._rows = []

    def close(self) -> None:
        """Write what is queued."""
        self.flush()

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
