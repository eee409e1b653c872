"""Tuning by exact gradients against a black-box tuner, every figure from one run.

    .venv/bin/python benchmarks/tuning.py            # all three parts
    .venv/bin/python benchmarks/tuning.py --quick    # fewer repeats and a smaller budget
    .venv/bin/python benchmarks/tuning.py --json FILE   # also the figures as JSON

Prints

1. the cost of one objective gradient (reverse mode through the whole flight, every tuned gain)
   against one objective evaluation (the same flight, value only), best of ``--repeats``, for
   the Bee++ cascade and the RoboBee adaptive controllers (target <= 3x, flat in the number of
   gains: shown with 2 gain fields and with all of them);
2. the headline: from a detuned start (kp, ki, kd x 0.4) of the Bee++ cascade in its as-flown
   configuration (``feedforward="yaw"``, realistic sensing, still air), the training RMS error
   after at most 10 gradient iterations, its ratio to the start's (target >= 3.5x), and the
   held-out error before and after; with the robust gate and with the "stable" gate;
3. the gradient method against Optuna's TPE at equal budget counted in flights: the best
   training objective after every evaluation of each (the curves), and their final values.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import Record, parser  # noqa: E402

TRAIN = [("waypoints", 1.0), ("waypoints", 0.5)]
HELD_OUT = [("waypoints", 0.7), ("infinity", 2.0)]


def gradient_cost(robot: str, controller: str, fields, repeats: int) -> tuple[float, float, int]:
    """``(evaluation s, gradient s, tuned elements)``: best of ``repeats`` each."""
    from experiments.conditions import FlightConditions
    from experiments.tuning import TuneSetup, resolve_paths
    from experiments.tuning.evaluate import fly_trial
    from experiments.tuning.space import gain_space

    setup = TuneSetup(robot, controller, conditions=FlightConditions(disturbances="none"))
    space = gain_space(setup.with_gains({}), setup.with_gains, fields)
    path = resolve_paths([("waypoints", 1.0)], "paths", True)[0]
    gains = space.gains(np.zeros(space.dim))

    def best(gradient: bool) -> float:
        fly_trial(setup, gains, path, 0, gradient)  # build, compile, warm
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            res = fly_trial(setup, gains, path, 0, gradient)
            if gradient:
                space.gradient(np.zeros(space.dim), res.gradient)
            times.append(time.perf_counter() - t)
        return float(min(times))

    return best(False), best(True), space.dim


def headline(budget_iterations: int, gate: str) -> None:
    from experiments.conditions import FlightConditions
    from experiments.tuning import TuneSetup, tune

    g0 = TuneSetup("bee++", "cascaded", (("feedforward", "yaw"),)).make().gains
    start = {k: (0.4 * np.asarray(getattr(g0, k))).tolist() for k in ("kp", "ki", "kd")}
    seeds = (0, 1)
    res = tune("bee++", "cascaded", TRAIN, held_out=HELD_OUT, seeds=seeds, start=start,
               parameters=["kp", "ki", "kd", "kq", "kw"], gate=gate,
               budget=budget_iterations * len(TRAIN) * len(seeds) * 3,
               iterations=budget_iterations,
               controller_options={"feedforward": "yaw"},
               conditions=FlightConditions(disturbances="none"))
    flown = [p for p in res.history if p.accepted]
    print(f"2. [{gate} gate] training RMS {100 * res.train.start_rms:.3f} -> "
          f"{100 * res.train.rms:.3f} cm = {res.train.improvement:.2f}x (target >= 3.5x); "
          f"held-out {100 * res.held_out.start_rms:.3f} -> {100 * res.held_out.rms:.3f} cm = "
          f"{res.held_out.improvement:.2f}x; {len(flown)} evaluations, "
          f"{res.rejected} rejected by the gate, {res.flights} flights, {res.seconds:.1f} s; "
          f"{res.verdict.describe()}")


def equal_budget(budget: int) -> None:
    from experiments.conditions import FlightConditions
    from experiments.tuning import TuneSetup, tune

    g0 = TuneSetup("bee++", "cascaded", (("feedforward", "yaw"),)).make().gains
    start = {k: (0.4 * np.asarray(getattr(g0, k))).tolist() for k in ("kp", "ki", "kd")}
    out = {}
    for method in ("gradient", "bayes"):
        res = tune("bee++", "cascaded", TRAIN, seeds=(0, 1), start=start, method=method,
                   parameters=["kp", "ki", "kd", "kq", "kw"], budget=budget, gate="stable",
                   controller_options={"feedforward": "yaw"},
                   conditions=FlightConditions(disturbances="none"), workers=2)
        out[method] = res
        curve = ", ".join(f"{f}:{v:.3f}" for f, v in res.curve())
        print(f"3. {method}: best training objective vs flights flown: {curve}")
    g, b = out["gradient"], out["bayes"]
    print(f"3. at {budget} flights: gradient {g.train.value:.4f} (RMS {100 * g.train.rms:.3f} "
          f"cm, {g.seconds:.0f} s), bayes {b.train.value:.4f} (RMS {100 * b.train.rms:.3f} cm, "
          f"{b.seconds:.0f} s): gradient/bayes objective = {g.train.value / b.train.value:.3f} "
          "(target <= 1)")


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--budget", type=int, default=None, help="flights of part 3")
    ap.add_argument("--parts", default="1,2,3")
    args = ap.parse_args()
    repeats = args.repeats or (3 if args.quick else 7)
    budget = args.budget or (24 if args.quick else 80)
    parts = {int(p) for p in args.parts.split(",")}
    record = Record("tuning", args)
    import os

    print(f"# tuning benchmark; {os.cpu_count()} CPUs")
    if 1 in parts:
        for robot, controller, few in (("bee++", "cascaded", ["kp", "kq"]),
                                       ("robobee", "adaptive", ["lam", "k_tau"]),
                                       ("robobee", "cascaded-adaptive", ["lam", "k_tau"])):
            for fields in (few, None):
                ev, gr, n = gradient_cost(robot, controller, fields, repeats)
                key = f"{robot}_{controller}_{n}_gains"
                record.figure(f"{key}_evaluation_s", ev, "s")
                record.figure(f"{key}_gradient_s", gr, "s", baseline=f"{key}_evaluation_s")
                print(f"1. {robot} / {controller}: {n} gain elements: evaluation {1e3 * ev:.1f} "
                      f"ms, gradient {1e3 * gr:.1f} ms = {gr / ev:.2f}x (target <= 3)")
    if 2 in parts:
        for gate in ("robust", "stable"):
            headline(10, gate)
    if 3 in parts:
        equal_budget(budget)
    record.write()


if __name__ == "__main__":
    main()
