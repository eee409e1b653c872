"""``experiments.campaign``: thousands of flights on Dask, every finished one a row on disk."""

from __future__ import annotations

import json
import math
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from experiments.campaigns.flight import METRICS, fly_plan, plan_columns
from experiments.campaigns.spec import CampaignSpec, make_spec
from experiments.campaigns.table import RowWriter, read_table, table_dir
from experiments.conditions import FlightConditions, accepts_conditions
from experiments.engine import run_tasks
from microflight import ClusterLost, InvalidInput

#: The campaign's arguments, written next to its table (``--resume`` checks them).
SPEC_FILE = "campaign.json"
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


def _error_row(plan, error: BaseException) -> dict:
    row = plan_columns(plan)
    row.update({k: math.nan for k in METRICS})
    row.update(crashed=False, crash_reason=None, flight_time=math.nan, wall_time=math.nan,
               worker=None, error=f"{type(error).__name__}: {error}")
    return row


def _prepare_out(out: Path, spec: CampaignSpec, resume: bool) -> set[int]:
    """Check ``out`` against ``spec``; the flight numbers already there (with ``resume``)."""
    spec_file = out / SPEC_FILE
    done = read_table(out)
    if spec_file.exists() or len(done):
        if not resume:
            raise InvalidInput(f"out: {out} already holds a campaign; pass resume=True "
                                   "(--resume) to finish it, or choose another directory")
        try:
            old = json.loads(spec_file.read_text())
        except (OSError, ValueError):
            old = None
        if old != json.loads(json.dumps(spec.to_json())):
            raise InvalidInput(f"resume: {out} holds a different campaign ({spec_file}); "
                                   "give the same arguments, or another directory")
    out.mkdir(parents=True, exist_ok=True)
    spec_file.write_text(json.dumps(spec.to_json(), indent=1))
    return set(int(i) for i in done["flight"]) if len(done) else set()


@accepts_conditions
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
        A path family (``"infinity"``, ``"waypoints"``, ``"yaw_sine"``) or a trajectory file
        written by ``microflight trajectory --out``.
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
        Sensing and the robot's arena disturbances (``sensing=``/``disturbances=`` strings are
        accepted too).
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
        perturbations, seed), the metrics (SI), ``crashed``/``crash_reason``, ``error`` (None
        unless the flight raised or was lost), ``wall_time`` (s) and ``worker``.

    Raises
    ------
    CampaignInterrupted
        On Ctrl-C, after cancelling the pending flights; the finished rows are in ``out``.
    microflight.ClusterLost
        When flights were lost to the cluster (scheduler gone, cancelled, ``KilledWorker``),
        after the others finished: no row is written for them, so ``resume`` flies them.
    """
    spec = make_spec(robot=robot, controller=controller, path=path, level=level,
                     duration=duration, grid=grid, vary=vary, samples=samples, seed=seed,
                     sensing=conditions.sensing, disturbances=conditions.disturbances)
    plans = spec.flights()
    out_dir = None if out is None else Path(out)
    done: set[int] = set()
    if out_dir is not None:
        done = _prepare_out(out_dir, spec, resume)
    todo = [p for p in plans if p.index not in done]
    rows: list[dict] = []
    writer = RowWriter(table_dir(out_dir), spec) if out_dir is not None else None
    try:
        for i, row, error in run_tasks(fly_plan, todo, workers=workers, scheduler=scheduler,
                                       retries=retries, timeout=timeout, label="campaign",
                                       key_prefix=f"flight-{spec.digest()}-{uuid.uuid4().hex[:8]}"):
            row = _error_row(todo[i], error) if error is not None else row
            rows.append(row)
            if writer is not None:
                writer.add(row)
    except KeyboardInterrupt:
        if writer is not None:
            writer.close()
        saved = len(done) + len(rows)
        raise CampaignInterrupted(saved, len(plans), out_dir) from None
    except ClusterLost as lost:  # lost flights are no rows: --resume flies them
        flights = tuple(todo[i].index for i in lost.lost)
        raise _campaign_lost(lost, flights, len(done) + len(rows), len(plans), out_dir) from None
    finally:
        if writer is not None:
            writer.close()
    frame = _frame(rows, spec, out_dir)
    if out_dir is not None and figure and spec.grid:
        from experiments.campaigns.figure import campaign_figure

        campaign_figure(frame, out_dir / FIGURE_FILE)
    return frame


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
