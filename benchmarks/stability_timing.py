"""Time every stability check for both robots with the default gains.

Run: ``.venv/bin/python benchmarks/stability_timing.py`` (on a shared machine, also set
``OPENBLAS_NUM_THREADS=1``: the margin computation's small dense solves slow down many times
when OpenBLAS threads compete for busy cores).  Prints one line per robot and part (seconds).
"""

from __future__ import annotations

import time

import plant
from controllers.stability.report import stability_report


def main() -> None:
    for robot in (plant.bee_plus_plus(), plant.robobee()):
        t0 = time.perf_counter()
        rep = stability_report(robot)
        total = time.perf_counter() - t0
        parts = ", ".join(f"{k} {v:.2f}" for k, v in rep.timings.items())
        print(f"{robot.name:8s} total {total:6.2f} s  ({parts})")


if __name__ == "__main__":
    main()
