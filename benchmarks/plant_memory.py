"""Benchmark of the memory a long flight needs: streamed per-step inputs vs all at once.

Run:  .venv/bin/python benchmarks/plant_memory.py [--quick] [--json FILE] [--duration 60]

A RoboBee flight (SingleLoopAdaptive, 10-kHz control, realistic sensing, 1-kHz log) is flown
twice: as ``plant.simulate`` does it (the reference samples and capture ticks made one outer
piece of ``OUTER_PIECE`` log samples at a time, the noise drawn at once) and with one piece as long
as the flight (every per-step input in memory at once, as before the streaming).  Prints the
peak NumPy memory of each (``tracemalloc``) as a ratio to the size of the log, the estimate of
``plant.flight_memory``, and checks the two flights are equal bit for bit.
"""

from __future__ import annotations

import os
import sys
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import plant  # noqa: E402
from controllers.single_loop import SingleLoopAdaptive  # noqa: E402
from plant import _closed_loop as closed_loop  # noqa: E402
from trajgen import references  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402


def fly(robot, ctrl, duration: float):
    tracemalloc.start()
    log = plant.simulate(robot, ctrl, references.hover((0, 0, 0.15)), duration, seed=1)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return log, peak


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--duration", type=float, default=None,
                    help="flight time, s (default 60; --quick: 12)")
    args = ap.parse_args()
    if args.duration is None:
        args.duration = 12.0 if args.quick else 60.0
    record = Record("plant_memory", args)
    robot = plant.robobee()
    ctrl = SingleLoopAdaptive(robot)
    plant.simulate(robot, ctrl, references.hover((0, 0, 0.15)), 0.01)  # build, compile once
    streamed, peak_s = fly(robot, ctrl, args.duration)
    log_bytes = sum(np.asarray(getattr(streamed, f)).nbytes for f in (
        "t", "position", "velocity", "quaternion", "angular_velocity", "reference", "command",
        "force", "torque", "disturbance_torque", "measurement", "controller_state",
        "actuator_state", "saturation"))
    n_log = streamed.t.size
    est = plant.flight_memory(robot, ctrl, args.duration)
    closed_loop.OUTER_PIECE = n_log  # one piece: every per-step input at once
    whole, peak_w = fly(robot, ctrl, args.duration)
    same = all(np.array_equal(getattr(streamed, f), getattr(whole, f))
               for f in ("position", "command", "measurement", "controller_state"))
    steps = int(round(args.duration * ctrl.rate))
    print(f"RoboBee {args.duration:g} s: {steps} steps at {ctrl.rate:g} Hz, {n_log} log samples, "
          f"log {log_bytes / 1e6:.1f} MB")
    print(f"  streamed inputs (pieces of 5000 log samples): peak {peak_s / 1e6:7.1f} MB = "
          f"{peak_s / log_bytes:4.1f} x the log")
    print(f"  all inputs at once (one piece):              peak {peak_w / 1e6:7.1f} MB = "
          f"{peak_w / log_bytes:4.1f} x the log")
    print(f"  plant.flight_memory estimate (streamed):     {est / 1e6:7.1f} MB")
    print(f"  same flight bit for bit: {same}")
    record.figure("log_MB", log_bytes / 1e6, "MB")
    record.figure("streamed_peak_MB", peak_s / 1e6, "MB", baseline="log_MB")
    record.figure("whole_peak_MB", peak_w / 1e6, "MB", baseline="log_MB")
    record.figure("estimate_MB", est / 1e6, "MB", baseline="streamed_peak_MB")
    record.figure("bit_for_bit", float(same), "bool")
    record.write()


if __name__ == "__main__":
    main()
