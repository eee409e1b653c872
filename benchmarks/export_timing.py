"""Benchmark of the exported C controllers: time per step, object size, float vs double flight.

Run:  .venv/bin/python benchmarks/export_timing.py [--quick] [--json FILE] [--calls 200000]
      [--no-flights]   (--quick: 20 000 calls, no flights)

For each controller (BeeCascaded, SingleLoopAdaptive) on each robot (Bee++, RoboBee) the
controller is exported with ``controllers.export_c`` and timed by a C harness compiled here with
``gcc -O2``: ``NAME_step`` (and, for the Bee++, ``NAME_actuator_map``) called ``--calls`` times
in a C loop on inputs cycling through 64 perturbed hover/trajectory samples, timed with
``clock_gettime`` (the best of 5 repeats).  The baseline, measured in the same run, is the same
CasADi step evaluated by CasADi's SX virtual machine (``step.map(K)``, per step), i.e. what the
simulator runs when it does not compile.  Budgets: the papers' control periods, 500 us (Bee++,
2 kHz, Bena et al. 2022) and 100 us (RoboBee, 10 kHz, Chirarattananon et al. 2014).  Object
size: ``size`` of ``NAME.o`` (text, data, bss) for ``-O2`` and ``-Os``.  Flights: RMS position
difference of a 20-s flight (Bee++: infinity, eq. 21; RoboBee: the 1.5-s min-snap path, then
hover) with the ``float`` export in the loop, from the flight with the ``double`` export.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import plant  # noqa: E402
from controllers import BeeCascaded, SingleLoopAdaptive, export_c  # noqa: E402
from controllers.export import fly_exported, load_external  # noqa: E402
from controllers.export._in_loop import compile_shared  # noqa: E402
from experiments.papers.chirarattananon import min_snap_trajectory  # noqa: E402
from plant import signals as sg  # noqa: E402
from trajgen import references as R  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402

N_INPUTS = 64
BUDGET_US = {"Bee++": 500.0, "RoboBee": 100.0}

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "NAME.h"
#include "inputs.h"

static double now(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
  long calls = argc > 1 ? atol(argv[1]) : 100000, k;
  double xc[NAME_N_STATE > 0 ? NAME_N_STATE : 1], u[NAME_CMD_DIM], sink = 0, best = 1e30, t0;
  int rep, bad = 0;
  for (rep = 0; rep < 5; ++rep) {
    t0 = now();
    for (k = 0; k < calls; ++k) {
      int i = (int)(k % N_INPUTS);
      bad |= NAME_step(XC[i], Y[i], RR[i], xc, u);
      sink += u[0] + xc[0];
    }
    t0 = now() - t0;
    if (t0 < best) best = t0;
  }
  printf("step_us %.6f\n", 1e6 * best / calls);
#ifdef NAME_WING_DIM
  best = 1e30;
  for (rep = 0; rep < 5; ++rep) {
    double wing[NAME_WING_DIM];
    t0 = now();
    for (k = 0; k < calls; ++k) {
      NAME_actuator_map(U[k % N_INPUTS], wing);
      sink += wing[0];
    }
    t0 = now() - t0;
    if (t0 < best) best = t0;
  }
  printf("map_us %.6f\n", 1e6 * best / calls);
#endif
  printf("check %d %g\n", bad, sink);
  return bad;
}
"""


def _inputs(robot, ctrl, rng):
    """N_INPUTS (xc, y, r, u) samples around hover and along the infinity path."""
    t = rng.uniform(0, 2 * np.pi, N_INPUTS)
    r = np.vstack([R.hover((0, 0, 0.15)).reference_samples(t[: N_INPUTS // 2]),
                   R.infinity().reference_samples(t[N_INPUTS // 2:])])
    y = np.zeros((N_INPUTS, sg.MEAS_DIM))
    y[:, sg.MEAS_POS] = r[:, sg.REF_POS] + 0.01 * rng.standard_normal((N_INPUTS, 3))
    y[:, sg.MEAS_VEL] = r[:, sg.REF_VEL] + 0.1 * rng.standard_normal((N_INPUTS, 3))
    y[:, sg.MEAS_QUAT] = [1.0, 0.0, 0.0, 0.0]
    y[:, sg.MEAS_QUAT.start + 1:sg.MEAS_QUAT.stop] = 0.05 * rng.standard_normal((N_INPUTS, 3))
    y[:, sg.MEAS_OMEGA] = rng.standard_normal((N_INPUTS, 3))
    xc = np.array([ctrl.initial_state(y[k], r[k]) for k in range(N_INPUTS)])
    f = ctrl.step_function().map(N_INPUTS)
    u = np.asarray(f(xc.T, y.T, r.T)[1]).T
    return xc, y, r, u


def _c_array(name: str, a: np.ndarray) -> str:
    rows = ",\n".join("{" + ", ".join(repr(float(v)) for v in row) + "}" for row in a)
    return f"static const double {name}[{a.shape[0]}][{max(a.shape[1], 1)}] = {{\n{rows}}};\n"


def _size(obj: Path) -> tuple[int, int, int]:
    out = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout
    text, data, bss = out.splitlines()[1].split()[:3]
    return int(text), int(data), int(bss)


def _time_c(exported, inputs, calls: int, work: Path) -> dict:
    xc, y, r, u = inputs
    name = exported.name
    (work / "inputs.h").write_text(f"#define N_INPUTS {N_INPUTS}\n#include <stdlib.h>\n"
                                   + _c_array("XC", xc if xc.size else np.zeros((N_INPUTS, 1)))
                                   + _c_array("Y", y) + _c_array("RR", r) + _c_array("U", u))
    (work / "bench.c").write_text(HARNESS.replace("NAME", name))
    sizes = {}
    for opt in ("-O2", "-Os"):
        obj = work / f"{name}{opt}.o"
        subprocess.run(["gcc", "-std=c99", opt, "-c", str(exported.source), "-o", str(obj)],
                       check=True)
        sizes[opt] = _size(obj)
    exe = work / "bench"
    subprocess.run(["gcc", "-std=c99", "-O2", f"-I{exported.directory}", f"-I{work}",
                    str(work / "bench.c"), str(work / f"{name}-O2.o"), "-o", str(exe), "-lm"],
                   check=True)
    out = subprocess.run([str(exe), str(calls)], capture_output=True, text=True, check=True)
    vals = dict(line.split()[:2] for line in out.stdout.splitlines())
    return {"step_us": float(vals["step_us"]), "map_us": float(vals.get("map_us", "nan")),
            "sizes": sizes}


def _time_vm(ctrl, inputs, repeats: int = 20) -> float:
    """us per step of the CasADi SX virtual machine (the interpreted simulator's path)."""
    xc, y, r, _ = inputs
    f = ctrl.step_function().map(N_INPUTS)
    args = (xc.T, y.T, r.T)
    f(*args)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            f(*args)
        best = min(best, (time.perf_counter() - t0) / (repeats * N_INPUTS))
    return 1e6 * best


def _float_rms(robot, ctrl, tmp: Path) -> float:
    ref = R.infinity() if isinstance(robot, plant.BeePlusPlus) else min_snap_trajectory(1.5)
    pos = {}
    for prec in ("double", "float"):
        e = export_c(ctrl, tmp / f"fl_{prec}", name="mf_fl", precision=prec)
        lib = compile_shared(e, tmp / f"fl_{prec}_build")
        f = fly_exported(robot, ctrl, ref, 20.0, step=load_external(e, library=lib),
                         initial_state=load_external(e, "initial_state", library=lib), seed=0)
        pos[prec] = f.position
    return float(np.sqrt(np.mean(np.sum((pos["float"] - pos["double"]) ** 2, axis=1))))


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--calls", type=int, default=None,
                    help="calls per timing repeat (default 200 000; --quick: 20 000)")
    ap.add_argument("--no-flights", action="store_true", help="skip the float-vs-double flights")
    args = ap.parse_args()
    args.calls = args.calls or (20_000 if args.quick else 200_000)
    args.no_flights = args.no_flights or args.quick
    record = Record("export_timing", args)
    rng = np.random.default_rng(0)
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout
    print(f"gcc: {gcc.splitlines()[0]}; {os.cpu_count()} CPUs; calls per repeat {args.calls}")
    print(f"{'robot':8s} {'controller':19s} {'step us':>8s} {'VM us':>8s} {'VM/C':>6s} "
          f"{'budget':>7s} {'% used':>7s} {'map us':>7s} {'.o -O2 text':>11s} "
          f"{'.o -Os text':>11s} {'data+bss':>8s} {'float RMS m':>12s}")
    with tempfile.TemporaryDirectory(prefix="mf-export-bench-") as tmp_s:
        tmp = Path(tmp_s)
        for robot in (plant.bee_plus_plus(), plant.robobee()):
            for cls in (BeeCascaded, SingleLoopAdaptive):
                ctrl = cls(robot)
                work = tmp / f"{cls.__name__}_{type(robot).__name__}"
                e = export_c(ctrl, work / "pkg", name="mf_bench")
                inputs = _inputs(robot, ctrl, rng)
                c = _time_c(e, inputs, args.calls, work)
                vm = _time_vm(ctrl, inputs)
                budget = BUDGET_US[robot.name]
                rms = np.nan if args.no_flights else _float_rms(robot, ctrl, work)
                t2, d2, b2 = c["sizes"]["-O2"]
                ts = c["sizes"]["-Os"][0]
                print(f"{robot.name:8s} {ctrl.name:19s} {c['step_us']:8.3f} {vm:8.2f} "
                      f"{vm / c['step_us']:6.1f} {budget:7.0f} "
                      f"{100 * c['step_us'] / budget:7.3f} {c['map_us']:7.3f} {t2:11d} "
                      f"{ts:11d} {d2 + b2:8d} {rms:12.3g}", flush=True)
                key = f"{robot.name}_{ctrl.name}"
                record.figure(f"{key}_vm_step_us", vm, "us")
                record.figure(f"{key}_c_step_us", c["step_us"], "us", baseline=f"{key}_vm_step_us")
                record.figure(f"{key}_text_O2_bytes", t2, "bytes")
    record.write()


if __name__ == "__main__":
    main()
