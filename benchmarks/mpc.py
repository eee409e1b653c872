"""Benchmark of the model-predictive controller: the compiled C step against the control period,
the same QP with CasADi Opti + IPOPT as the baseline, and a 20-s flight against a cascaded one.

Run:  .venv/bin/python benchmarks/mpc.py [--quick] [--json FILE] [--calls 10000] [--ipopt 300]
      [--seconds 5]   (--quick: 1000 calls, 20 IPOPT solves, 1-s recorded and 2-s timed flights)

For each robot (Bee++, RoboBee), ``controllers.ModelPredictive`` (defaults: horizon 10, QP at the
500-Hz capture rate, DAQP) flies two flights in the compiled simulator with every controller step
logged: a hover and the most aggressive level of the comparison's infinity family it flies
without crashing.  Their solve-step inputs ``(xc, y, r)`` (the steps that call the QP, one in
``rate / mpc_rate``) are replayed by a C harness compiled here with ``gcc -O2`` against the step
of ``controllers.mpc.export.export_step_c`` (DAQP linked from the CasADi wheel): ``--calls``
calls in whole passes over the recorded inputs, each timed with ``clock_gettime``; median and
p99 over every call, and over each input's fastest pass (this machine is shared: a call that the
scheduler preempts costs a 10-ms time slice, and which calls it hits changes from pass to pass).
The hold steps in between (no QP) are timed the same way.  Budgets: the controller period
(500 us Bee++, 100 us RoboBee) and the MPC period (2 ms: the QP is solved once per capture).

Baseline, same run, same problems: the QPs of ``--ipopt`` of those solve steps
(``ModelPredictive.step_qp_function``) solved by CasADi ``Opti`` with IPOPT (the usual first
attempt), timed per ``opti.solve()`` and per call of the ``opti.to_function`` IPOPT function
(no Python set-up per solve); the largest difference of the first move from the DAQP one is
printed too.  Flight: wall time of a ``--flight``-s (20 s) flight of the MPC and of the
cascaded controller (``controllers.BeeCascaded``) on the same path, both compiled and warm.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import plant  # noqa: E402
from controllers import BeeCascaded, ModelPredictive  # noqa: E402
from controllers.mpc.export import export_step_c  # noqa: E402
from experiments.pipeline import FlightSpec  # noqa: E402
from experiments.pipeline.path import flight_path_of  # noqa: E402
from plant import _compiled  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402

BUDGET_US = {"Bee++": 500.0, "RoboBee": 100.0}
#: Most aggressive infinity level each MPC flies (experiments/paths.py; the comparison: the
#: RoboBee's MPC crashes at omega = 8).
AGGRESSIVE = {"Bee++": 8.0, "RoboBee": 6.0}

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"

static double now(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
  long rows = atol(argv[1]), calls = atol(argv[2]), k;
  int nx = atoi(argv[3]), ny = atoi(argv[4]), nr = atoi(argv[5]);
  FILE *f = fopen(argv[6], "rb");
  double *in = malloc(sizeof(double) * rows * (nx + ny + nr));
  if (fread(in, sizeof(double), rows * (nx + ny + nr), f) != (size_t)(rows * (nx + ny + nr)))
    return 2;
  fclose(f);
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  NAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real **arg = malloc(sizeof(void *) * (sz_arg > 3 ? sz_arg : 3));
  casadi_real **res = malloc(sizeof(void *) * (sz_res > 2 ? sz_res : 2));
  casadi_int *iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real *w = malloc(sizeof(casadi_real) * (sz_w + 1));
  double *xn = malloc(sizeof(double) * nx), u[4], *times = malloc(sizeof(double) * calls);
  double sink = 0;
  NAME_incref();
  int mem = NAME_checkout();
  for (k = 0; k < calls; ++k) {
    double *row = in + (k % rows) * (nx + ny + nr);
    arg[0] = row; arg[1] = row + nx; arg[2] = row + nx + ny;
    res[0] = xn; res[1] = u;
    double t0 = now();
    int flag = NAME(arg, res, iw, w, mem);
    times[k] = now() - t0;
    if (flag) return 3;
    sink += u[0];
  }
  NAME_release(mem);
  NAME_decref();
  f = fopen(argv[7], "wb");
  fwrite(times, sizeof(double), calls, f);
  fclose(f);
  printf("%g\n", sink);
  return 0;
}
"""


def _flight_inputs(robot, ctrl, reference, seconds: float, seed: int = 0):
    """``(xc, y, r)`` before every controller step of a flight, checked against the log."""
    spec = FlightSpec(robot.name, "mpc", "infinity", 1.0)
    opts = spec.conditions.simulate_options(robot)
    log = plant.simulate(robot, ctrl, reference, seconds, seed=seed, log_rate=ctrl.rate, **opts)
    if log.crashed:
        raise RuntimeError(f"{robot.name}: the MPC crashed ({log.crash_reason})")
    y, r = log.measurement, log.reference
    xc = np.vstack([ctrl.initial_state(y[0], r[0]), log.controller_state[:-1]])
    step = ctrl.step_function()
    for k in (0, 1, 7, y.shape[0] // 2):  # the recorded inputs are what the step saw
        xn = np.array(step(xc[k], y[k], r[k])[0].full()).ravel()
        assert np.allclose(xn, log.controller_state[k], rtol=1e-9, atol=1e-12), k
    solve = xc[:, ctrl._slices()["count"].start] < 0.5
    return xc, y, r, solve


def _time_c(exe: Path, xc, y, r, calls: int, work: Path) -> tuple[np.ndarray, np.ndarray]:
    """Seconds of each of at least ``calls`` calls (whole passes over the inputs), and per
    input the fastest of its passes (the shared machine's preemptions left out)."""
    data = np.ascontiguousarray(np.hstack([xc, y, r]), dtype=float)
    data.tofile(work / "inputs.bin")
    rows = data.shape[0]
    passes = max(2, -(-calls // rows))
    subprocess.run([str(exe), str(rows), str(passes * rows), str(xc.shape[1]),
                    str(y.shape[1]), str(r.shape[1]), str(work / "inputs.bin"),
                    str(work / "times.bin")], check=True, capture_output=True)
    t = np.fromfile(work / "times.bin").reshape(passes, rows)
    return t.ravel(), t.min(axis=0)


def _ipopt(ctrl, qps, n: int):
    """Seconds per ``opti.solve()`` and per call of its ``to_function``; first-move gap."""
    st = ctrl.structure
    A = ca.DM(st.A_qp)
    opti = ca.Opti()
    v = opti.variable(st.n_v)
    H, g = opti.parameter(st.n_v, st.n_v), opti.parameter(st.n_v)
    lba, uba = opti.parameter(A.shape[0]), opti.parameter(A.shape[0])
    lbx, ubx = opti.parameter(st.n_v), opti.parameter(st.n_v)
    opti.minimize(0.5 * ca.bilin(H, v, v) + ca.dot(g, v))
    h0, g0, la0, ua0, lx0, ux0 = (np.array(m.full()).ravel() if m.shape[1] == 1
                                  else np.array(m.full()) for m in qps[0][:6])
    # the rows' and bounds' finiteness is structural: constrain the finite sides only
    fa_lo, fa_hi = np.flatnonzero(np.isfinite(la0)), np.flatnonzero(np.isfinite(ua0))
    fx_lo, fx_hi = np.flatnonzero(np.isfinite(lx0)), np.flatnonzero(np.isfinite(ux0))
    Av = ca.mtimes(A, v)
    opti.subject_to(Av[fa_lo.tolist()] >= lba[fa_lo.tolist()])
    opti.subject_to(Av[fa_hi.tolist()] <= uba[fa_hi.tolist()])
    opti.subject_to(v[fx_lo.tolist()] >= lbx[fx_lo.tolist()])
    opti.subject_to(v[fx_hi.tolist()] <= ubx[fx_hi.tolist()])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-9,
                                                 "sb": "yes"})
    fun = opti.to_function("ipopt_qp", [H, g, lba, uba, lbx, ubx], [v])
    t_solve, t_fun, gap = [], [], 0.0
    for q in qps[:n]:
        h, gg, la, ua, lx, ux = (np.array(m.full()) for m in q[:6])
        la, ua = np.where(np.isfinite(la), la, 0.0), np.where(np.isfinite(ua), ua, 0.0)
        lx, ux = np.where(np.isfinite(lx), lx, 0.0), np.where(np.isfinite(ux), ux, 0.0)
        for par, val in ((H, h), (g, gg), (lba, la), (uba, ua), (lbx, lx), (ubx, ux)):
            opti.set_value(par, val)
        t0 = time.perf_counter()
        sol = opti.solve()
        t_solve.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        vf = np.array(fun(h, gg, la, ua, lx, ux).full()).ravel()
        t_fun.append(time.perf_counter() - t0)
        ref = np.array(q[7].full()).ravel()  # the DAQP solution of the same QP
        gap = max(gap, float(np.max(np.abs(sol.value(v)[:4] - ref[:4]))),
                  float(np.max(np.abs(vf[:4] - ref[:4]))))
    return np.array(t_solve), np.array(t_fun), gap


def _flight_time(robot, ctrl, reference, seconds: float) -> float:
    plant.simulate(robot, ctrl, reference, seconds, seed=0)  # compile / load: not timed
    t0 = time.perf_counter()
    plant.simulate(robot, ctrl, reference, seconds, seed=1)
    return time.perf_counter() - t0


def _us(t: np.ndarray) -> str:
    return f"median {1e6 * np.median(t):8.1f} us  p99 {1e6 * np.percentile(t, 99):8.1f} us"


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--calls", type=int, default=None,
                    help="timed C calls per case (10 000; --quick: 1000)")
    ap.add_argument("--ipopt", type=int, default=None,
                    help="QPs solved by Opti + IPOPT (300; --quick: 20)")
    ap.add_argument("--seconds", type=float, default=None,
                    help="recorded flight length, s (5; --quick: 1)")
    ap.add_argument("--flight", type=float, default=None,
                    help="timed flight length, s (20; --quick: 2)")
    args = ap.parse_args()
    sizes = {"calls": 1000, "ipopt": 20, "seconds": 1.0, "flight": 2.0} if args.quick else {
        "calls": 10_000, "ipopt": 300, "seconds": 5.0, "flight": 20.0}
    for key, value in sizes.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    record = Record("mpc", args)
    if not _compiled.compiler_available():
        sys.exit("benchmarks/mpc.py needs a C compiler")
    from trajgen import references

    for make in (plant.bee_plus_plus, plant.robobee):
        robot = make()
        ctrl = ModelPredictive(robot)
        budget = BUDGET_US[robot.name]
        print(f"\n{robot.name}: {ctrl!r}, controller period {budget:g} us, MPC period "
              f"{1e6 / ctrl.mpc_rate:g} us")
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            export_step_c(ctrl, work, name="mpc_step")
            (work / "harness.c").write_text(HARNESS.replace("NAME", "mpc_step"))
            exe = work / "harness"
            src = (work / "mpc_step.c").read_text()
            subprocess.run(["gcc", "-O2", "-o", str(exe), str(work / "harness.c"),
                            str(work / "mpc_step.c"), f"-I{work}",
                            *_compiled.solver_flags(src), "-lm"], check=True)
            level = AGGRESSIVE[robot.name]
            cases = {"hover": references.hover([0.0, 0.0, 0.15]),
                     f"infinity omega={level:g}": flight_path_of("infinity", level).reference}
            qps_all = []
            c_solve_med = None
            for label, ref in cases.items():
                xc, y, r, solve = _flight_inputs(robot, ctrl, ref, args.seconds)
                ts, ts_min = _time_c(exe, xc[solve], y[solve], r[solve], args.calls, work)
                th, _ = _time_c(exe, xc[~solve], y[~solve], r[~solve], args.calls, work)
                print(f"  C step, {label}: {int(solve.sum())} recorded solve steps, "
                      f"{ts.size} calls")
                for what, t in (("solve, every call", ts), ("solve, best pass", ts_min)):
                    med, p99 = np.median(t), np.percentile(t, 99)
                    print(f"    {what:18s} {_us(t)}  = {100 * med * 1e6 / budget:5.1f} % / "
                          f"{100 * p99 * 1e6 / budget:6.1f} % of the controller period, "
                          f"{100 * med * ctrl.mpc_rate:4.1f} % / {100 * p99 * ctrl.mpc_rate:5.1f} "
                          f"% of the MPC period")
                print(f"    {'hold (no QP)':18s} {_us(th)}")
                if c_solve_med is None or label != "hover":
                    c_solve_med = float(np.median(ts))
                f = ctrl.step_qp_function()
                idx = np.flatnonzero(solve)
                step = ctrl.step_function()
                sel = idx[:: max(1, idx.size // max(1, args.ipopt // 2))][: args.ipopt // 2]
                for k in sel:
                    q = f(xc[k], y[k], r[k])
                    xn = step(xc[k], y[k], r[k])[0]
                    plan = xn[ctrl._slices()["plan"]]
                    qps_all.append((*q, plan))
            t_solve, t_fun, gap = _ipopt(ctrl, qps_all, args.ipopt)
            print(f"  Opti + IPOPT, {len(t_solve)} of those QPs: opti.solve() {_us(t_solve)}; "
                  f"to_function {_us(t_fun)}; first-move gap to DAQP {gap:.2e}")
            record.figure(f"{robot.name}_ipopt_solve_median_s", float(np.median(t_solve)), "s")
            record.figure(f"{robot.name}_c_solve_median_s", c_solve_med, "s",
                          baseline=f"{robot.name}_ipopt_solve_median_s")
            print(f"  speed-up of the C step (aggressive) over IPOPT: "
                  f"{np.median(t_solve) / c_solve_med:7.0f}x (opti.solve), "
                  f"{np.median(t_fun) / c_solve_med:7.0f}x (to_function)")
        path = flight_path_of("infinity", 1.0).reference
        t_mpc = _flight_time(robot, ctrl, path, args.flight)
        t_cas = _flight_time(robot, BeeCascaded(robot), path, args.flight)
        print(f"  {args.flight:g}-s flight (infinity omega=1), compiled: MPC {t_mpc:.2f} s, "
              f"cascaded {t_cas:.2f} s, ratio {t_mpc / t_cas:.1f}x")
        record.figure(f"{robot.name}_cascaded_flight_s", t_cas, "s")
        record.figure(f"{robot.name}_mpc_flight_s", t_mpc, "s",
                      baseline=f"{robot.name}_cascaded_flight_s")
    record.write()


if __name__ == "__main__":
    main()
