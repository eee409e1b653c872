"""Benchmark of plant.simulate: build time, per-flight time, batch throughput, log memory.

Run:  .venv/bin/python benchmarks/plant_simulate.py [--quick] [--json FILE] [--flights 100]
      [--robobee] [--cache-dir D]   (--quick: 3-s flights, batches of 8)

A 20-s Bee++ flight at 2 kHz control (40 000 steps) with realistic sensing (500 Hz motion
capture, 6 ms latency, noise, filtered derivatives), flown by controllers.BeeCascaded when that
package is importable (else a plain PD hover controller defined here).  Prints wall-clock and CPU
seconds (the CPU figure is what one core spends; on a shared machine wall time is larger).
For the default path (``compile=None``: the compiled one-log-sample block from the on-disk cache)
it prints the first call with an empty cache (compile), with a warm cache after clearing every
in-memory cache, in a new Python process, and the built flight.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import casadi as ca
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import plant  # noqa: E402
from plant.quaternion import (  # noqa: E402
    quat_conjugate,
    quat_from_rotation_matrix,
    quat_multiply,
    rotation_matrix,
)
from plant.signals import GRAVITY, REF_DIM  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402


class Hover:
    """Duck-typed hover reference at 15 cm (Bena et al. 2022, Sec. IV-C)."""

    def reference_samples(self, t):
        r = np.zeros((np.size(t), REF_DIM))
        r[:, 2] = 0.15
        return r

    def initial_position(self):
        return np.array([0.0, 0.0, 0.15])

    def initial_yaw(self):
        return 0.0


class PDHover:
    """Fallback controller: position PD -> eq. (6) attitude -> quaternion PD torque."""

    name, n_state = "PDHover", 0

    def __init__(self, robot):
        self.rate = robot.controller_rate
        m, J = robot.mass, ca.DM(robot.inertia)
        xc, y, r = ca.SX.sym("xc", 0), ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM)
        q, w = y[9:13], y[13:16]
        fa = m * (25 * (r[0:3] - y[0:3]) + 8 * (r[3:6] - y[3:6]) + ca.vertcat(0, 0, GRAVITY))
        b3 = fa / ca.norm_2(fa)
        b1 = ca.cross(ca.vertcat(0, 1, 0), b3)
        b1 = b1 / ca.norm_2(b1)
        qe = quat_multiply(quat_conjugate(q),
                           quat_from_rotation_matrix(ca.horzcat(b1, ca.cross(b3, b1), b3)))
        ne = ca.if_else(qe[0] < 0, -qe[1:4], qe[1:4])
        tau = 3200 * (J @ ne) - 64 * (J @ w) + ca.cross(w, J @ w)
        f = ca.dot(fa, rotation_matrix(q)[:, 2])
        self._f = ca.Function("step", [xc, y, r], [xc, ca.vertcat(f, tau)])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(0)


def controller_for(robot):
    try:
        import controllers

        if isinstance(robot, plant.RoboBee):
            return controllers.SingleLoopAdaptive(robot)
        return controllers.BeeCascaded(robot)
    except Exception as exc:  # controllers package missing or broken: say so, use the fallback
        print(f"(controllers unavailable: {exc!r}; using PDHover)")
        return PDHover(robot)


def timed(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def log_bytes(log) -> int:
    return sum(getattr(log, k).nbytes for k in plant._flightlog._ARRAYS)


def clear_memory_caches() -> None:
    """What a new process starts with: no built or loaded function in memory."""
    import plant

    plant.clear_caches()


def new_process_flight(robot_flag: str, T: float) -> str:
    """One default flight in a fresh Python process (same cache directory): its first-call time
    and the number of C compilations it ran."""
    code = ("import sys, time; sys.path.insert(0, 'benchmarks'); import plant_simulate as b; "
            "from plant import _compiled as compiled; t = time.perf_counter(); "
            f"b.one_flight('{robot_flag}', {T!r}); "
            "print(f'{time.perf_counter() - t:.2f} s, {compiled.COMPILES[0]} compiles')")
    root = os.path.join(os.path.dirname(__file__), "..")
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True)
    return out.stdout.strip().splitlines()[-1] if out.returncode == 0 else out.stderr[-500:]


def one_flight(robot_flag: str, T: float):
    robot = plant.robobee() if robot_flag == "robobee" else plant.bee_plus_plus()
    return plant.simulate(robot, controller_for(robot), Hover(), T)


def bench_robot(robot, T: float, flights: int, batch: bool, record: Record) -> None:
    from plant import _compiled as compiled

    ctrl = controller_for(robot)
    ref = Hover()
    steps = int(T * ctrl.rate)
    print(f"\n{robot.name} / {ctrl.name}: {T:g} s at {ctrl.rate:g} Hz = {steps} steps, "
          "realistic sensing")

    def fly(seed=0, comp=None):
        return plant.simulate(robot, ctrl, ref, T, seed=seed, compile=comp)

    for comp in (False, None):
        label = "default" if comp is None else "interpreted"
        clear_memory_caches()
        n0 = compiled.COMPILES[0]
        log, wall, cpu = timed(lambda c=comp: fly(0, c))
        cold = f"empty cache, {compiled.COMPILES[0] - n0} compiles" if comp is None else "build"
        print(f"  {label:11s} first call ({cold} + flight): {wall:6.2f} s wall, {cpu:5.2f} s CPU")
        if comp is None:
            clear_memory_caches()
            n0 = compiled.COMPILES[0]
            log, wall, cpu = timed(lambda c=comp: fly(0, c))
            print(f"  {label:11s} first call (warm disk cache, {compiled.COMPILES[0] - n0} "
                  f"compiles, memory cleared): {wall:.2f} s wall, {cpu:.2f} s CPU")
            flag = "robobee" if isinstance(robot, plant.RoboBee) else "bee"
            print(f"  {label:11s} first call in a new process (warm disk cache): "
                  f"{new_process_flight(flag, T)}")
        runs = [timed(lambda c=comp, s=seed: fly(s, c)) for seed in range(1, 4)]
        log = runs[-1][0]
        wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
        rms = np.round(log.rms_position_error(2.0) * 100, 3)
        print(f"  {label:11s} built flight: {wall:.3f} s wall (best of 3), {cpu:.3f} s CPU = "
              f"{T / wall:.0f}x real time; crashed={log.crashed}, RMS xyz {rms} cm")
        record.figure(f"{robot.name}_{label}_flight_s", wall, "s",
                      baseline=None if comp is False else f"{robot.name}_interpreted_flight_s")
    print(f"  log: {log.t.size} samples at 1 kHz, {log_bytes(log) / 2**20:.1f} MiB in memory")
    if not batch:
        return
    seeds = list(range(flights))
    timed(lambda: plant.simulate_batch(robot, ctrl, ref, T, seeds=seeds[:2]))
    for par in ("serial", "thread"):
        logs, wall, cpu = timed(lambda p=par: plant.simulate_batch(
            robot, ctrl, ref, T, seeds=seeds, parallelization=p))
        print(f"  batch of {flights} ({par} map, built): {wall:.2f} s wall, {cpu:.2f} s CPU = "
              f"{flights / wall:.1f} flights/s; crashed {sum(g.crashed for g in logs)}")
        record.figure(f"{robot.name}_batch_{par}_per_flight_s", wall / flights, "s",
                      baseline=f"{robot.name}_default_flight_s")


def main() -> int:
    ap = parser(__doc__)
    ap.add_argument("--flights", type=int, default=None, help="batch size (100; --quick: 8)")
    ap.add_argument("--duration", type=float, default=None, help="flight time, s (20; --quick: 3)")
    ap.add_argument("--robobee", action="store_true", help="also time a RoboBee flight")
    ap.add_argument("--cache-dir", default=None,
                    help="compiled-block cache (default: a new empty temporary directory)")
    args = ap.parse_args()
    args.flights = args.flights or (8 if args.quick else 100)
    args.duration = args.duration or (3.0 if args.quick else 20.0)
    record = Record("plant_simulate", args)
    os.environ["MICROFLIGHT_CACHE_DIR"] = args.cache_dir or tempfile.mkdtemp(prefix="mf_bench_")
    print(f"cache directory {os.environ['MICROFLIGHT_CACHE_DIR']}")
    print(f"casadi {ca.__version__}, load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    bench_robot(plant.bee_plus_plus(), args.duration, args.flights, batch=True, record=record)
    if args.robobee:
        bench_robot(plant.robobee(), args.duration, args.flights, batch=False, record=record)
    record.write()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
