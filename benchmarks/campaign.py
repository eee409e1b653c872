"""Campaign throughput on Dask, every figure against a baseline measured in the same run.

    .venv/bin/python benchmarks/campaign.py            # the full benchmark (1000 flights)
    .venv/bin/python benchmarks/campaign.py --quick    # a check: 2-s flights, a few of each
    .venv/bin/python benchmarks/campaign.py --json FILE   # also the figures as JSON

Prints, for 20-s Bee++ flights with realistic sensing and perturbed mass and inertia:

1. per-flight wall time inside a campaign (in-process, ``workers=1``: the median row's own
   time, target <= 1.15, and the campaign's wall time per flight, target <= 1.2) / one built
   ``plant.simulate`` flight; then (1b) the same ratios in this process's CPU time, which other
   load on a shared machine hardly changes;
2. flights per second on 2 local worker processes / on 1 (both warm LocalClusters; target
   >= 1.8: needs two idle cores);
3. the number of C compilations of a gain grid of ``--grid-points`` points (target: 1), with a
   fresh compiled-function cache, for the Bee++ cascaded and the RoboBee adaptive controller;
4. the wall time of ``--flights`` flights on 2 local workers, cluster start-up included (goal
   <= 60 s for 1000).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import Record, parser  # noqa: E402

VARY = {"mass": 0.1, "inertia": 0.1}


def single_flight_time(duration: float, repeats: int,
                       clock=time.perf_counter) -> float:
    """Fastest time (s; wall, or ``clock``'s) of one warm built flight of the nominal Bee++
    with lab disturbances (the minimum: robust to other load on a shared machine)."""
    import numpy as np

    import plant
    from experiments.paths import family
    from experiments.pipeline.setup import flight_controller

    robot = plant.bee_plus_plus()
    ctrl = flight_controller("bee++", "cascaded")
    path = family("infinity").build(1.0)
    dist = robot.arena_disturbances()
    plant.simulate(robot, ctrl, path.reference, duration, seed=0, disturbances=dist)
    times = []
    for s in range(repeats):
        t = clock()
        plant.simulate(robot, ctrl, path.reference, duration, seed=s + 1, disturbances=dist)
        times.append(clock() - t)
    return float(np.min(times))


def row_cpu_times(n: int, duration: float) -> tuple[list[float], float]:
    """CPU time (s, this process) of each of ``n`` campaign flights flown one by one with
    :func:`experiments.pipeline.fly` (what a campaign runs for a row), and of the whole
    in-process campaign of the same flights: unlike wall times, hardly changed by other
    processes on a shared machine."""
    from experiments.campaigns.spec import make_spec
    from experiments.pipeline import fly

    specs = make_spec(robot="bee++", controller="cascaded", path="infinity", level=None,
                      duration=duration, grid=None, vary=VARY, samples=n, seed=1).flights()
    rows = []
    for spec in specs:
        t = time.process_time()
        fly(spec)
        rows.append(time.process_time() - t)
    t = time.process_time()
    timed_campaign(n, duration, 1, workers=1)
    return rows, time.process_time() - t


def timed_campaign(n: int, duration: float, seed: int, **kw) -> tuple[float, object]:
    from experiments.campaigns import campaign

    t = time.perf_counter()
    frame = campaign("infinity", duration=duration, samples=n, vary=VARY, seed=seed, **kw)
    wall = time.perf_counter() - t
    bad = frame["error"].notna().sum()
    if bad:
        raise SystemExit(f"{bad} flights raised, e.g. {frame['error'].dropna().iloc[0]}")
    return wall, frame


def _plan(duration: float):
    from experiments.campaigns.spec import make_spec

    return make_spec(robot="bee++", controller="cascaded", path="infinity", level=None,
                     duration=duration, grid=None, vary=VARY, samples=1, seed=98).flights()[0]


def throughput(workers: int, n: int, duration: float) -> float:
    """Flights per second of a warm LocalCluster of ``workers`` processes."""
    import distributed

    from experiments.engine import silence_dask
    from experiments.pipeline import fly

    silence_dask()
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1",
                                  scheduler_kwargs={"dashboard_address": ":0"},
                                  silence_logs=40) as cluster:
        address = cluster.scheduler_address
        with distributed.Client(address) as client:  # every worker builds its flight first
            client.run(fly, _plan(duration))
        wall, _ = timed_campaign(n, duration, 1, scheduler=address)
    return n / wall


#: The gain grids of figure 3: robot, controller and the two gain fields crossed.
GRIDS = (("bee++", "cascaded", ("kq", "kp")), ("robobee", "adaptive", ("k_tau", "lam")))


def gain_grid_compiles(points: int, duration: float, robot: str, controller: str,
                       fields: tuple[str, str]) -> tuple[int, int, float]:
    """``(compilations, flights, wall s)`` of a gain grid of about ``points`` points (factors
    0.5-1.5 on two gain fields), flown in this process with a fresh compiled-function cache."""
    import plant
    from experiments.campaigns import campaign
    from plant import _compiled

    side = max(1, round(math.sqrt(points)))
    grid = {f"gain.{fields[0]}": [0.5 + i / side for i in range(side)],
            f"gain.{fields[1]}": [0.5 + i / side for i in range(math.ceil(points / side))]}
    with tempfile.TemporaryDirectory() as cache:
        old = os.environ.get("MICROFLIGHT_CACHE_DIR")
        os.environ["MICROFLIGHT_CACHE_DIR"] = cache
        plant.clear_caches()
        try:
            before = _compiled.COMPILES[0]
            t = time.perf_counter()
            frame = campaign("infinity", robot=robot, controller=controller, duration=duration,
                             grid=grid, samples=1, workers=1)
            wall = time.perf_counter() - t
        finally:
            if old is None:
                os.environ.pop("MICROFLIGHT_CACHE_DIR", None)
            else:
                os.environ["MICROFLIGHT_CACHE_DIR"] = old
            plant.clear_caches()
    return _compiled.COMPILES[0] - before, len(frame), wall


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--flights", type=int, default=None,
                    help="flights of the 2-worker run (1000; --quick: 8)")
    ap.add_argument("--ratio-flights", type=int, default=None,
                    help="flights of each run of figures 1 and 2 (40; --quick: 4)")
    ap.add_argument("--duration", type=float, default=None,
                    help="flight time, s (20; --quick: 2)")
    ap.add_argument("--grid-points", type=int, default=None,
                    help="gain grid points (100; --quick: 4)")
    ap.add_argument("--grid-duration", type=float, default=0.5,
                    help="flight time of the gain grid, s (default 0.5)")
    args = ap.parse_args(argv)
    quick = {"flights": 8, "ratio_flights": 4, "duration": 2.0, "grid_points": 4}
    full = {"flights": 1000, "ratio_flights": 40, "duration": 20.0, "grid_points": 100}
    for key, value in (quick if args.quick else full).items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    record = Record("campaign", args)
    n, d = args.ratio_flights, args.duration
    print(f"# campaign benchmark: Bee++ / cascaded, infinity, {d:g}-s flights, realistic "
          f"sensing, lab disturbances, vary {VARY}; {os.cpu_count()} CPUs")

    single = single_flight_time(d, max(3, min(n, 10)))
    wall1, frame = timed_campaign(n, d, 1, workers=1)
    row = float(frame["wall_time"].min())
    print(f"1. one built flight {single:.3f} s (fastest of several); inside a campaign "
          f"(in-process, {n} flights): fastest row {row:.3f} s = {row / single:.2f}x, "
          f"median row {frame['wall_time'].median() / single:.2f}x (target <= 1.15), campaign "
          f"wall/flight {wall1 / n:.3f} s = {wall1 / n / single:.2f}x  (target <= 1.2)")
    record.figure("single_flight_s", single, "s")
    record.figure("fastest_row_s", row, "s", baseline="single_flight_s")
    record.figure("median_row_s", float(frame["wall_time"].median()), "s",
                  baseline="single_flight_s")
    record.figure("campaign_wall_per_flight_s", wall1 / n, "s", baseline="single_flight_s")

    import numpy as np

    cpu_single = single_flight_time(d, max(3, min(n, 10)), clock=time.process_time)
    cpu_rows, cpu_campaign = row_cpu_times(n, d)
    print(f"1b. the same in CPU time of this process (other load hardly counts): one flight "
          f"{cpu_single:.3f} s; median row {np.median(cpu_rows) / cpu_single:.2f}x "
          f"(target <= 1.15), campaign CPU/flight {cpu_campaign / n / cpu_single:.2f}x "
          f"(target <= 1.2)")
    record.figure("single_flight_cpu_s", cpu_single, "s")
    record.figure("median_row_cpu_s", float(np.median(cpu_rows)), "s",
                  baseline="single_flight_cpu_s")
    record.figure("campaign_cpu_per_flight_s", cpu_campaign / n, "s",
                  baseline="single_flight_cpu_s")

    f1 = throughput(1, n, d)
    f2 = throughput(2, n, d)
    print(f"2. flights/s: 1 worker {f1:.2f}, 2 workers {f2:.2f}: {f2 / f1:.2f}x  "
          f"(target >= 1.8)")
    record.figure("flights_per_s_1_worker", f1, "1/s")
    record.figure("flights_per_s_2_workers", f2, "1/s", baseline="flights_per_s_1_worker")

    for robot, controller, fields in GRIDS:
        compiles, flights, gwall = gain_grid_compiles(args.grid_points, args.grid_duration,
                                                      robot, controller, fields)
        print(f"3. {robot} / {controller}: gain grid of {flights} points ({' x '.join(fields)}, "
              f"fresh cache): {compiles} compilation(s), {gwall:.1f} s  (target: 1)")
        record.figure(f"{robot}_{controller}_grid_compilations", compiles, "compilations")

    wall, _ = timed_campaign(args.flights, d, 2, workers=2)
    print(f"4. {args.flights} flights on 2 local workers: {wall:.1f} s wall (cluster start "
          f"included), {args.flights / wall:.1f} flights/s  (goal <= 60 s for 1000)")
    record.figure("two_worker_run_wall_s", wall, "s")
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
