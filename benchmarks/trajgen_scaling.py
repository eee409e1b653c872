"""How the trajgen solvers scale with the number of pieces.

Run:  .venv/bin/python benchmarks/trajgen_scaling.py [--quick] [--json FILE] [--max-pieces 1000000]
      [--competitor-python /tmp/msvenv/bin/python]

* closed form (banded Hermite solve), minimum snap in 3-D, 10 -> 1,000,000 pieces: wall and CPU
  time, time per piece, interpolation residual, the largest relative jump of derivatives 1..6 at
  the knots (the optimum is C^6), and, up to 10^4 pieces, the relative cost difference to the
  independent sparse-KKT path;
* sparse-KKT path (degree 9, any continuity), 1000 -> 100,000 pieces, against the degree-7
  optimum (equal by the natural-spline property);
* QP path (OSQP) with speed and acceleration bounds enforced on whole segments, 10 -> 1000
  pieces: time, exact peak / bound (root finding), cost relative to the unbounded optimum;
* minsnap-trajectories 0.3.0 (Bry & Roy closed form) on the same problems, side by side, when
  that package is importable here or a Python that has it is given (never a dependency:
  install it in a throw-away venv, e.g. ``python -m venv /tmp/msvenv &&
  /tmp/msvenv/bin/pip install minsnap-trajectories==0.3.0``).

* the C++ banded solver of large_scale_traj_optimizer (ZJU-FAST-Lab, ``min_snap::SnapOpt``,
  reset + generate + getTraj) on the same problems at 1e3 and 1e6 pieces, timed in the same
  run, interleaved with ours, best of several repeats: give ``--cpp-include DIR`` (a throw-away
  checkout's ``include/`` folder; Eigen from ``/usr/include/eigen3``); the small driver below
  is compiled with ``g++ -O3 -march=native`` into a temporary folder (never a dependency).

Run it in a plain Python: no BLAS variable needs setting (the library limits BLAS to one
thread inside its calls, see ``trajgen._threads``); compare a run with
``OPENBLAS_NUM_THREADS=1`` to see that the setting makes no difference.  Wall and CPU times
are printed: on a shared machine the CPU time is the stable figure, and only ratios measured
in the same run mean anything.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import trajgen
from trajgen._validate import problem_spec
from trajgen.closed_form import solve_kkt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import Record  # noqa: E402
from _harness import parser as harness_parser  # noqa: E402

CPP_DRIVER = r"""
// times min_snap::SnapOpt (reset + generate + getTraj) on a problem read from a file
#include "traj_min_snap.hpp"
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
int main(int argc, char **argv) {
  std::ifstream f(argv[1], std::ios::binary);
  int repeats = std::atoi(argv[2]);
  long n; f.read((char *)&n, sizeof(long));
  Eigen::Matrix3Xd w(3, n + 1); Eigen::VectorXd ts(n);
  f.read((char *)w.data(), sizeof(double) * 3 * (n + 1));
  f.read((char *)ts.data(), sizeof(double) * n);
  Eigen::Matrix<double, 3, 4> iS = Eigen::Matrix<double, 3, 4>::Zero(), fS = iS;
  iS.col(0) = w.col(0); fS.col(0) = w.col(n);
  min_snap::SnapOpt opt; min_snap::Trajectory traj;
  double best = 1e300, cbest = 1e300;
  for (int k = 0; k < repeats; k++) {
    std::clock_t c0 = std::clock();
    auto t0 = std::chrono::high_resolution_clock::now();
    opt.reset(iS, fS, (int)n);
    opt.generate(w.block(0, 1, 3, n - 1), ts);
    opt.getTraj(traj);
    auto t1 = std::chrono::high_resolution_clock::now();
    best = std::min(best, std::chrono::duration<double>(t1 - t0).count());
    cbest = std::min(cbest, double(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  double tm = 0; for (long i = 0; i < n / 2; i++) tm += ts(i);
  tm += 0.5 * ts(n / 2);
  Eigen::Vector3d p = traj.getPos(tm);
  std::printf("{\"time\": %.9g, \"cpu\": %.9g, \"t\": %.17g, "
              "\"pos\": [%.17g, %.17g, %.17g]}\n", best, cbest, tm, p(0), p(1), p(2));
  return 0;
}
"""

COMPETITOR = r"""
import json, sys, time
import numpy as np
import minsnap_trajectories as ms
data = np.load(sys.argv[1])
w, t, ts = data["w"], data["t"], data["ts"]
z = np.zeros(w.shape[1])
refs = [ms.Waypoint(time=float(t[0]), position=w[0], velocity=z, acceleration=z, jerk=z)]
refs += [ms.Waypoint(time=float(ti), position=wi) for ti, wi in zip(t[1:-1], w[1:-1])]
refs += [ms.Waypoint(time=float(t[-1]), position=w[-1], velocity=z, acceleration=z, jerk=z)]
best = float("inf")
for _ in range(int(sys.argv[2])):
    t0 = time.perf_counter()
    polys = ms.generate_trajectory(refs, degree=7, idx_minimized_orders=4,
                                   num_continuous_orders=4, algorithm="closed-form")
    best = min(best, time.perf_counter() - t0)
pos = ms.compute_trajectory_derivatives(polys, ts, 1)[0]
print(json.dumps({"time": best, "pos": pos.tolist()}))
"""


def problem(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A random walk of n pieces in 3-D with durations in [0.5, 2] s."""
    rng = np.random.default_rng(seed)
    w = np.cumsum(rng.normal(size=(n + 1, 3)) * 0.3, axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 2.0, n))])
    return w, t


def timed(fn, repeats: int):
    best_wall, best_cpu, out = np.inf, np.inf, None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        best_wall = min(best_wall, time.perf_counter() - w0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return out, best_wall, best_cpu


def knot_jump(traj: trajgen.PiecewisePolynomial, max_r: int = 6) -> float:
    """Largest |left - right| / (|value| scale) of derivatives 1..max_r over interior knots."""
    c, h = traj.coefficients, traj.durations
    worst = 0.0
    from trajgen._basis import boundary_rows

    b0 = boundary_rows(traj.degree, max_r + 1, 0.0)
    b1 = boundary_rows(traj.degree, max_r + 1, 1.0)
    for r in range(1, max_r + 1):
        left = np.einsum("k,nkd->nd", b1[r], c[:-1]) / h[:-1, None] ** r
        right = np.einsum("k,nkd->nd", b0[r], c[1:]) / h[1:, None] ** r
        scale = np.abs(left).max() + np.abs(right).max() + 1e-300
        worst = max(worst, float(np.abs(left - right).max() / scale))
    return worst


def closed_form_rows(max_pieces: int) -> list[dict]:
    rows = []
    n = 10
    while n <= max_pieces:
        w, t = problem(n)
        repeats = 5 if n <= 10_000 else 2
        traj, wall, cpu = timed(lambda w=w, t=t: trajgen.min_snap(w, t), repeats)
        row = {
            "pieces": n,
            "wall_s": wall,
            "cpu_s": cpu,
            "us_per_piece": 1e6 * wall / n,
            "interp_residual": float(np.abs(traj(t) - w).max()),
            "knot_jump_rel": knot_jump(traj),
        }
        if n <= 10_000:
            ck, _ = solve_kkt(problem_spec(w, t, 4))
            other = trajgen.PiecewisePolynomial(t, ck).cost(4)
            row["cost_vs_kkt_rel"] = abs(traj.cost(4) - other) / other
        rows.append(row)
        print(
            f"closed form  N={n:>8d}  wall {wall:9.4f} s  cpu {cpu:9.4f} s  "
            f"{row['us_per_piece']:7.2f} us/piece  interp {row['interp_residual']:.1e}  "
            f"jump {row['knot_jump_rel']:.1e}"
            + (f"  cost vs KKT {row['cost_vs_kkt_rel']:.1e}" if "cost_vs_kkt_rel" in row else ""),
            flush=True,
        )
        n *= 10
    return rows


def general_rows(max_pieces: int = 100_000) -> list[dict]:
    """Sparse-KKT path (degree 9): its optimum must equal the degree-7 spline's (the natural
    spline is optimal among all C^3 functions), an independent check of both paths."""
    rows = []
    n = 1000
    while n <= max_pieces:
        w, t = problem(n)
        traj, wall, cpu = timed(lambda w=w, t=t: trajgen.min_snap(w, t, degree=9), 1)
        ref = trajgen.min_snap(w, t)
        rel = abs(traj.cost(4) / ref.cost(4) - 1.0)
        rows.append({"pieces": n, "wall_s": wall, "cpu_s": cpu, "cost_vs_degree7_rel": rel})
        print(
            f"sparse KKT   N={n:>8d}  wall {wall:9.4f} s  cpu {cpu:9.4f} s  "
            f"{1e6 * cpu / n:7.2f} us/piece (cpu)  degree 9 vs 7 cost {rel:.1e}",
            flush=True,
        )
        n *= 10
    return rows


def qp_rows(max_pieces: int = 1000) -> list[dict]:
    rows = []
    for n in (10, 100, 1000):
        if n > max_pieces:
            break
        w, t = problem(n, seed=1)
        free = trajgen.min_snap(w, t, continuity=4)
        vb = 0.95 * trajgen.max_abs_derivative(free, 1)
        ab = 0.95 * trajgen.max_abs_derivative(free, 2)
        bounds = {1: vb, 2: ab}
        traj, wall, cpu = timed(
            lambda w=w, t=t, b=bounds: trajgen.min_snap(w, t, continuity=4, bounds=b), 3
        )
        vr = float(np.max(trajgen.max_abs_derivative(traj, 1) / vb))
        ar = float(np.max(trajgen.max_abs_derivative(traj, 2) / ab))
        row = {
            "pieces": n,
            "wall_s": wall,
            "cpu_s": cpu,
            "peak_v_over_bound": vr,
            "peak_a_over_bound": ar,
            "cost_over_free": traj.cost(4) / free.cost(4),
            "interp_residual": float(np.abs(traj(t) - w).max()),
        }
        rows.append(row)
        print(
            f"QP (osqp)    N={n:>8d}  wall {wall:9.4f} s  cpu {cpu:9.4f} s  "
            f"peak v/bound {vr:.6f}  peak a/bound {ar:.6f}  cost/free {row['cost_over_free']:.4f}"
            f"  interp {row['interp_residual']:.1e}",
            flush=True,
        )
    return rows


def competitor_rows(python: str | None) -> list[dict]:
    if python is None:
        try:
            import minsnap_trajectories  # noqa: F401

            python = sys.executable
        except ImportError:
            print("minsnap-trajectories: not importable and no --competitor-python; skipped")
            return []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "competitor.py"
        script.write_text(COMPETITOR)
        for n in (10, 100, 300):  # theirs grows much faster than linearly
            w, t = problem(n, seed=2)
            ts = np.linspace(t[0], t[-1], 997)
            np.savez(Path(tmp) / "p.npz", w=w, t=t, ts=ts)
            repeats = 3 if n <= 100 else 1
            res = subprocess.run(
                [python, str(script), str(Path(tmp) / "p.npz"), str(repeats)],
                capture_output=True,
                text=True,
                check=True,
            )
            theirs = json.loads(res.stdout)
            traj, wall, _ = timed(lambda w=w, t=t: trajgen.min_snap(w, t), 20)
            diff = float(np.abs(np.array(theirs["pos"]) - traj(ts)).max())
            rows.append(
                {
                    "pieces": n,
                    "ours_s": wall,
                    "theirs_s": theirs["time"],
                    "speedup": theirs["time"] / wall,
                    "max_position_difference": diff,
                }
            )
            print(
                f"vs minsnap-trajectories 0.3.0  N={n:>5d}  ours {wall * 1e3:8.3f} ms  "
                f"theirs {theirs['time'] * 1e3:10.3f} ms  speed-up {theirs['time'] / wall:8.1f}x  "
                f"max |position difference| {diff:.1e} m",
                flush=True,
            )
    return rows


def cpp_rows(include: Path | None, sizes=(1000, 1_000_000), rounds: int = 3) -> list[dict]:
    """Ours against the C++ banded solver, interleaved (``rounds`` times) in this run."""
    if include is None:
        print("large_scale_traj_optimizer: no --cpp-include given; skipped")
        return []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp) / "driver.cpp", Path(tmp) / "driver"
        src.write_text(CPP_DRIVER)
        subprocess.run(
            ["g++", "-O3", "-march=native", "-DNDEBUG", f"-I{include}", "-I/usr/include/eigen3",
             str(src), "-o", str(exe)],
            check=True,
            capture_output=True,
        )
        for n in sizes:
            w, t = problem(n)
            data = Path(tmp) / "p.bin"
            with open(data, "wb") as f:
                np.array([n], dtype=np.int64).tofile(f)
                np.ascontiguousarray(w).tofile(f)
                np.diff(t).tofile(f)
            repeats = 20 if n <= 10_000 else 2
            best_cpp, best_ours, diff = np.inf, np.inf, np.nan
            cpu_cpp, cpu_ours = np.inf, np.inf
            for _ in range(rounds):
                out = subprocess.run(
                    [str(exe), str(data), str(repeats)], capture_output=True, text=True, check=True
                )
                theirs = json.loads(out.stdout)
                traj, wall, cpu = timed(lambda w=w, t=t: trajgen.min_snap(w, t), repeats)
                best_cpp, best_ours = min(best_cpp, theirs["time"]), min(best_ours, wall)
                cpu_cpp, cpu_ours = min(cpu_cpp, theirs["cpu"]), min(cpu_ours, cpu)
                diff = float(np.abs(traj(t[0] + theirs["t"]) - np.array(theirs["pos"])).max())
            rows.append({"pieces": n, "ours_s": best_ours, "cpp_s": best_cpp,
                         "ratio": best_ours / best_cpp, "ours_cpu_s": cpu_ours,
                         "cpp_cpu_s": cpu_cpp, "cpu_ratio": cpu_ours / cpu_cpp,
                         "position_difference": diff})
            print(
                f"vs C++ large_scale_traj_optimizer  N={n:>8d}  wall: ours {best_ours * 1e3:10.3f} "
                f"ms  C++ {best_cpp * 1e3:10.3f} ms  ratio {best_ours / best_cpp:5.2f}  cpu: ours "
                f"{cpu_ours * 1e3:10.3f} ms  C++ {cpu_cpp * 1e3:10.3f} ms  ratio "
                f"{cpu_ours / cpu_cpp:5.2f}  |position difference| {diff:.1e} m",
                flush=True,
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = harness_parser(__doc__)
    parser.add_argument("--max-pieces", type=int, default=None,
                        help="largest closed-form problem (default 10^6; --quick: 10^4)")
    parser.add_argument("--competitor-python", default=None)
    parser.add_argument("--cpp-include", type=Path, default=None,
                        help="include/ folder of a large_scale_traj_optimizer checkout")
    parser.add_argument("--only-cpp", action="store_true", help="only the C++ comparison")
    args = parser.parse_args(argv)
    if args.max_pieces is None:
        args.max_pieces = 10_000 if args.quick else 1_000_000
    record = Record("trajgen_scaling", args)
    if args.only_cpp:
        record.data["cpp"] = cpp_rows(args.cpp_include)
        record.write()
        return 0
    record.data.update({
        "cpp": cpp_rows(args.cpp_include),
        "closed_form": closed_form_rows(args.max_pieces),
        "sparse_kkt": general_rows(min(args.max_pieces, 1000 if args.quick else 100_000)),
        "qp": qp_rows(100 if args.quick else 1000),
        "competitor": competitor_rows(args.competitor_python),
    })
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
