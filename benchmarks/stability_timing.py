"""Time every stability check for both robots with the default gains.

Run: ``.venv/bin/python benchmarks/stability_timing.py [--quick] [--json FILE]`` (``--quick``:
200 Lyapunov samples and 2 region-of-attraction flights per angle; on a shared machine, also set
``OPENBLAS_NUM_THREADS=1``: the margin computation's small dense solves slow down many times
when OpenBLAS threads compete for busy cores).  Prints one line per robot and part (seconds).
"""

from __future__ import annotations

import os
import sys
import time

import plant
from controllers.stability.report import stability_report

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402


def main() -> None:
    args = parser(__doc__).parse_args()
    record = Record("stability_timing", args)
    sizes = {"n_samples": 200, "roa_per_angle": 2} if args.quick else {}
    for robot in (plant.bee_plus_plus(), plant.robobee()):
        t0 = time.perf_counter()
        rep = stability_report(robot, **sizes)
        total = time.perf_counter() - t0
        parts = ", ".join(f"{k} {v:.2f}" for k, v in rep.timings.items())
        print(f"{robot.name:8s} total {total:6.2f} s  ({parts})")
        record.figure(f"{robot.name}_total_s", total, "s")
        for part, seconds in rep.timings.items():
            record.figure(f"{robot.name}_{part}_s", seconds, "s", baseline=f"{robot.name}_total_s")
    record.write()


if __name__ == "__main__":
    main()
