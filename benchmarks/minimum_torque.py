"""Minimum torque versus minimum snap: objective, peak torque, solve time and flight RMS.

Reproduce with::

    .venv/bin/python benchmarks/minimum_torque.py [--quick] [--json FILE] [--no-flight]

(``--quick``: the 1-s maneuver only, one seed, fastest_feasible without the split optimized.)

The three RoboBee waypoints and the flight protocol (1 s hover, the maneuver, hover; RMS over the
maneuver +- 0.5 s; adaptive controller trimmed by a 5-s hover; realistic sensing and the lab
disturbances) are those of :mod:`experiments.papers.chirarattananon` (Chirarattananon et al. 2014,
Sec. V-C, Table I).  Each reference is flown with the same seeds.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

import plant
import trajgen
from experiments.papers import chirarattananon as chir

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402

VARIANTS = {
    "min snap": None,
    "min torque": {},
    "min torque + thrust rate 1e-4": {"weights": {"thrust_rate": 1e-4}},
}


def references(robot, duration: float) -> dict:
    """Trajectories of every variant (with solve times) for one maneuver duration."""
    times = chir.PAD + duration * np.array([0.0, 0.5, 1.0])
    out = {}
    for name, kw in VARIANTS.items():
        tic = time.perf_counter()
        if kw is None:
            traj = trajgen.min_snap(
                chir.WAYPOINTS, times, degree=9, continuity=4, end_derivatives=4
            )
            out[name] = (traj, time.perf_counter() - tic, None)
        else:
            res = trajgen.minimum_torque_solve(chir.WAYPOINTS, times, robot, **kw)
            out[name] = (res.trajectory, res.solve_time, res)
    return out


def main() -> int:
    ap = parser(__doc__)
    ap.add_argument("--no-flight", action="store_true", help="skip the closed-loop flights")
    ap.add_argument("--seeds", type=int, default=None,
                    help="flights per reference (seeds 0..n-1; default 3, --quick: 1)")
    args = ap.parse_args()
    record = Record("minimum_torque", args)
    robots = {"RoboBee": plant.robobee(), "Bee++": plant.bee_plus_plus()}
    seeds = tuple(range(args.seeds or (1 if args.quick else 3)))
    for rname, robot in robots.items():
        print(f"\n== {rname}: three waypoints {chir.WAYPOINTS.tolist()} m")
        print(
            f"{'T (s)':>5} {'reference':<31} {'objective':>10} {'peak |tau| (nN m) x/y/z':>26} "
            f"{'thrust/mg':>11} {'margin':>7} {'solve (s)':>9} {'iters':>5}"
        )
        for duration in (1.0,) if args.quick else (1.0, 1.5, 2.0):
            refs = references(robot, duration)
            for name, (traj, solve, res) in refs.items():
                ff = trajgen.feedforward(traj, robot, samples_per_segment=1000)
                peak = " / ".join(f"{v * 1e9:6.1f}" for v in ff.peak_torque)
                th = (
                    f"{ff.thrust.min() / robot.hover_thrust:.2f}-"
                    f"{ff.thrust.max() / robot.hover_thrust:.2f}"
                )
                it = "-" if res is None else str(res.iterations)
                key = f"{rname}_{duration:g}s_{name.replace(' ', '_')}"
                record.figure(f"{key}_objective", ff.torque_objective, "N^2 m^2 s")
                record.figure(f"{key}_solve_s", solve, "s")
                print(
                    f"{duration:5.1f} {name:<31} {ff.torque_objective:10.3e} {peak:>26} "
                    f"{th:>11} {ff.min_margin:7.3f} {solve:9.3f} {it:>5}"
                )
            if rname == "RoboBee" and not args.no_flight:
                ctrl = chir.trimmed_controller()
                total = max(chir.FLIGHT_TIME, 2 * chir.PAD + duration)
                t0, t1 = chir.PAD - chir.MARGIN, chir.PAD + duration + chir.MARGIN
                for name, (traj, _, _) in refs.items():
                    tic = time.perf_counter()
                    logs = chir.fly_seeds("robobee", ctrl, traj, total, seeds)
                    rms = np.array([log.rms_position_error(t0, t1) for log in logs]) * 100
                    crashed = sum(log.crashed for log in logs)
                    print(
                        f"      flight {name:<24} RMS x/y/z (cm) "
                        f"{' / '.join(f'{v:.2f}' for v in rms.mean(axis=0))}  "
                        f"(mean of {len(logs)} seeds, {crashed} crashed, "
                        f"{time.perf_counter() - tic:.1f} s)"
                    )
    wp = chir.WAYPOINTS
    print("\n== fastest_feasible (split 1:1 as in the paper, then optimized)")
    for rname, robot in robots.items():
        for opt in (False,) if args.quick else (False, True):
            r = trajgen.fastest_feasible(
                wp, robot, times=np.array([0.0, 0.5, 1.0]), optimize_split=opt
            )
            split = (r.times[1] - r.times[0]) / r.duration
            record.figure(f"{rname}_fastest_{'optimized' if opt else 'split'}_s", r.duration, "s")
            print(
                f"{rname:8} optimize_split={opt!s:5} T* = {r.duration:.4f} s (infeasible at "
                f"{r.infeasible_duration:.4f} s), first segment {split:.3f} of T, binding "
                f"{r.binding_limit}, margin {r.margin:.2e}, {r.evaluations} phase-1 solves, "
                f"{r.solve_time:.1f} s"
            )
    record.write()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
