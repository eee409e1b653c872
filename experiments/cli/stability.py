"""``microflight stability``: the papers' stability claims re-checked numerically, as a table."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from experiments.cli import FIGURE_SUFFIXES, UserError, check_output
from experiments.registry import robot_names

HELP = ("equilibria, eigenvalues, Lyapunov checks, region of attraction and loop margins of both "
        "controllers (Bena et al. 2022 eqs. 12-17, Chirarattananon et al. 2014 eqs. 24-28)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight stability``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--robot", choices=[*robot_names(), "all"], default="all",
                   help="robot (default: all)")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="JSON file: BeeCascadedGains fields (kp, ki, kd, kq, kw, integral_limit; "
                   "kq/kw may be 3x3 matrices for the attitude analyses) and optionally "
                   '"single_loop": {SingleLoopGains fields}')
    p.add_argument("--json", action="store_true", help="print the full results as JSON")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="every table after the summary (equilibria, Lyapunov, region of "
                   "attraction, margins of every loop, latency sweep)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the samples (default 0)")
    p.add_argument("--samples", type=int, default=2000,
                   help="sampled states per Lyapunov check (default 2000)")
    p.add_argument("--roa-samples", type=int, default=12,
                   help="initial errors per angle for the region of attraction (default 12)")
    p.add_argument("--latency", type=str, default=None, metavar="MS,MS,...",
                   help="latencies (ms) of the margin sweep (default: 0, nominal, 2x nominal)")
    p.add_argument("--no-linear", action="store_true",
                   help="skip the closed-loop linearizations and margins")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE",
                   help="write the margins-vs-latency figure(s) to FILE (one per robot)")


def _load_gains(path: Path | None, robot):
    from controllers import default_gains
    from controllers.single_loop.gains import default_gains as sl_default

    g, sl, Kq, Kw = default_gains(robot), None, None, None
    if path is None:
        return g, sl, Kq, Kw
    from experiments.cli.flight_options import read_gains_file

    data = dict(read_gains_file(path))
    sl_over = data.pop("single_loop", None)
    for key in ("kq", "kw"):
        if key in data and np.asarray(data[key], float).shape == (3, 3):
            M = np.asarray(data.pop(key), float)
            if key == "kq":
                Kq = M
            else:
                Kw = M
    try:
        g = g.replace(**data) if data else g
        if sl_over:
            sl = sl_default(robot).replace(**sl_over)
    except (TypeError, ValueError) as exc:
        raise UserError(f"--gains: {exc}") from exc
    return g, sl, Kq, Kw


def _fmt_vec(v, digits=3) -> str:
    return "[" + " ".join(f"{x:+.{digits}f}" for x in np.asarray(v, float)) + "]"


def _fmt_eigs(ev, n=6) -> str:
    out = []
    for z in np.asarray(ev)[:n]:
        out.append(f"{z.real:.3g}" if abs(z.imag) < 1e-9 else f"{z.real:.3g}{z.imag:+.3g}j")
    return ", ".join(out)


def _print_report(rep) -> None:
    J, Kq, Kw = rep.J, rep.Kq, rep.Kw
    print(f"-- {rep.robot}: details --")
    print(f"J  = {np.array2string(J, precision=3)} kg m^2")
    print(f"Kq = {np.array2string(Kq, precision=3)} N m,  Kw = {np.array2string(Kw, precision=3)}"
          " N m s")
    print("\nEquilibria of eq. 12 (solved by Newton from 64 seeded starts; 7x7 Jacobian by CasADi)")
    print(f"  {'law':13s} {'q_e':30s} {'|omega_e|':>9s}  {'verdict':22s} tangent eigenvalues (1/s)")
    for label, eqs in (("as printed", rep.equilibria), ("shortest-way", rep.equilibria_shortest)):
        for e in eqs:
            print(f"  {label:13s} {_fmt_vec(e.q_e):30s} {np.linalg.norm(e.omega_e):9.1e}  "
                  f"{e.verdict:22s} {_fmt_eigs(e.tangent_eigenvalues)}")
    if rep.equilibria:
        e = rep.equilibria[0]
        print(f"  constraint eigenvalue {abs(e.constraint_eigenvalue):.1e}: {e.constraint_note}")
        print(f"  {e.double_cover_note}")

    print("\nLyapunov function eq. 15, V' = grad V . f by CasADi "
          "(eq. 17 claims V' = -w^T Kq^-1 Kw w)")
    print(f"  {'law':24s} {'V>0':>4s} {'Vdot<=0':>8s} {'eq.17':>6s} {'max Vdot':>10s} "
          f"{'max Vdot traj':>13s}  failing assumptions")
    for label, c in rep.lyapunov.items():
        bad = [k for k, ok in c.assumptions.items() if not ok]
        print(f"  {label:24s} {_yn(c.positive_definite):>4s} {_yn(c.holds):>8s} "
              f"{_yn(c.identity_holds):>6s} {c.max_vdot:10.3g} {c.max_vdot_trajectories:13.3g}  "
              f"{', '.join(bad) or '-'}")
        if bad and not (c.holds and c.identity_holds):
            what = " and ".join(n for n, ok in (("V' <= 0", c.holds),
                                                ("the eq. 17 identity", c.identity_holds))
                                if not ok)
            print(f"    NO: {what} fails here because the paper's derivation assumes "
                  f"{'; '.join(bad)}, which these gains / this law do not satisfy")
        if c.counterexample is not None:
            ce = c.counterexample
            print(f"    counterexample: q_e={_fmt_vec(ce['q_e'])} "
                  f"omega_e={_fmt_vec(ce['omega_e'], 2)} V={ce['V']:.3g} "
                  f"Vdot={ce['Vdot']:.3g} (eq. 17: {ce['Vdot_eq17']:.3g})")
    for label, f in rep.flights.items():
        print(f"  yaw-sine flight (eq. 19, 60 deg initial error) [{label}]: Vdot<=0 "
              f"{_yn(f['holds'])}, eq. 17 {_yn(f['identity_holds'])} (max rel. error "
              f"{f['max_identity_error']:.2g} at t = {f['worst_t']:.3f} s), V {f['V0']:.3g} -> "
              f"{f['V_end']:.2g}")
    for label, d in rep.reference.items():
        print(f"  eq. 12 independent of (q, w_d, dw_d) [{label}]: {_yn(d.autonomous)}"
              f" (max sensitivity {d.max_sensitivity:.2g})")
        if not d.autonomous:
            print("    NO: without the omega x J omega cancellation the error dynamics depend on "
                  "the attitude and the reference, so eq. 12 is not autonomous")

    if rep.region is not None:
        r, s = rep.region, rep.region_shortest
        print(f"\nRegion of attraction (eq. 12 simulated, {r.n_per_angle} random axes per angle, "
              f"{r.duration:.2f} s, RK4 dt {1e3 * r.dt:.2f} ms)")
        head = (f"  {'angle':>7s} {'converged':>9s} {'unwinding':>9s} {'path/err':>9s} "
                f"{'settle s':>8s}")
        print(head + ("   | shortest-way: converged unwinding" if s is not None else ""))
        for i, a in enumerate(r.angle_deg):
            line = (f"  {a:7.1f} {r.fraction_converged[i]:9.2f} {r.fraction_unwinding[i]:9.2f} "
                    f"{r.mean_path_ratio[i]:9.2f} {r.mean_settle_time[i]:8.3f}")
            if s is not None:
                line += f"   | {s.fraction_converged[i]:23.2f} {s.fraction_unwinding[i]:9.2f}"
            print(line)

    if rep.linear:
        print("\nClosed-loop linearization about hover (plant + motion capture + controller, "
              "lifted to the capture rate); loops broken at the measurement")
        for name, lin in rep.linear.items():
            if isinstance(lin, str):
                print(f"  {name}: {lin}")
                continue
            print(f"  {name}: {lin.system.nstates} states, dt {1e3 * lin.dt:.1f} ms, latency "
                  f"{1e3 * lin.latency:.0f} ms, {lin.verdict}, max|z| = {lin.spectral_radius:.6f}")
            dom = "; ".join(f"{p[2]:.2f} rad/s z={p[3]:.2f}" for p in lin.dominant[:4:2])
            print(f"    slowest poles (wn, damping): {dom}")
            if lin.verdict.startswith("marginal"):
                print(f"    {_MARGINAL}")
            if not lin.margins:
                print("    no margins: the loop is unstable (a margin is a distance from "
                      "instability)")
                continue
            print(f"    {'loop':13s} {'GM up':>7s} {'GM down':>8s} {'PM deg':>7s} {'wc rad/s':>9s} "
                  f"{'delay margin ms':>16s} {'OL unstable':>11s}")
            for ax, m in lin.margins.items():
                down = f"{m.gain_margin_down:8.3f}" if m.gain_margin_down > 0 else f"{'-':>8s}"
                print(f"    {ax:13s} {m.gain_margin_up:7.2f} {down} "
                      f"{m.phase_margin:7.1f} {m.crossover:9.2f} {1e3 * m.delay_margin:16.1f} "
                      f"{m.open_loop_unstable:11d}")
            odd = [ax for ax, m in lin.margins.items() if m.open_loop_unstable]
            if odd:
                print(f"    {', '.join(odd)}: broken there, the rest of the loop is open-loop "
                      "unstable (OL unstable poles), so a negative phase margin is not "
                      "instability; the '|xy open' rows are the attitude loop's own margins")
    for name, sw in rep.latency.items():
        print(f"\n  Margins vs latency ({name}): phase margin deg / delay margin ms")
        axes = ("x", "y", "z", "yaw", "roll|xy open")
        print(f"    {'latency ms':>10s} " + " ".join(f"{a:>15s}" for a in axes) + "  verdict")
        for lin in sw:
            if not lin.margins:
                cells = " ".join(f"{'no margins':>15s}" for a in axes)
            else:
                cells = " ".join(f"{lin.margins[a].phase_margin:6.1f} / "
                                 f"{1e3 * lin.margins[a].delay_margin:6.1f}" for a in axes)
            print(f"    {1e3 * lin.latency:10.0f} {cells}  {lin.verdict}")

    for name, lim in rep.latency_limits.items():
        if math.isinf(lim.latency):
            print(f"  {name}: still stable at {1e3 * lim.searched_up_to:.0f} ms latency")
        else:
            print(f"  {name}: the hover loop loses stability between {1e3 * lim.last_stable:.0f} "
                  f"and {1e3 * lim.latency:.0f} ms of latency (nominal "
                  f"{1e3 * lim.nominal:.0f} ms; bisection, {lim.n_linearizations} "
                  "linearizations)")

    a = rep.adaptive
    print("\nSingle-loop adaptive Lyapunov function eq. 24 (V' by CasADi along plant + controller,"
          " true parameters; eq. 28 claims V' = -K S_G^2 - S^T K S - a~^T D a~)")
    if a is None or isinstance(a, str):
        print(f"  {a}")
    else:
        print(f"  V' <= 0 everywhere: {_yn(a.holds)};  eq. 28 matches: {_yn(a.eq28_holds)} "
              f"(max rel. error {a.max_eq28_error:.2g})")
        if not a.eq28_holds:
            print("    NO: the printed eq. 28 differs from V' computed from eq. 24 along the plant "
                  "and controller; the sign of V' (first column), not eq. 28, decides stability")
        print(f"  max V' on {a.n_samples} sampled states: {a.max_vdot:.3g};  along flights "
              f"({a.n_flight_samples} samples): {a.max_vdot_flights:.3g};  V' > 0 on "
              f"{100 * a.fraction_positive:.1f} % of states")
        if a.counterexample is not None:
            ce = a.counterexample
            print(f"  counterexample ({ce['source']}): V={ce['V']:.3g} V'={ce['Vdot']:.3g} "
                  f"(eq. 28: {ce['Vdot_eq28']:.3g})")
            if "x_rb" in ce:
                print(f"    x_rb={_fmt_vec(ce['x_rb'], 3)} Gamma={ce['xa'][0]:.3f} "
                      f"a^={_fmt_vec(ce['xc'][1:4], 4)}")
    total = sum(rep.timings.values())
    print("\nTimings: " + ", ".join(f"{k} {v:.2f} s" for k, v in rep.timings.items())
          + f"; total {total:.1f} s\n")


_MARGINAL = ("marginal: a pole on the unit circle is an adaptive estimate that hover does not "
             "excite (a continuum of hover states), not a growing mode")


def _best_margins(lin):
    """The margins that matter: over the loops that are open-loop stable when broken (where a
    phase margin means what it says), the smallest gain, phase and delay margins."""
    ms = [m for m in lin.margins.values() if not m.open_loop_unstable]
    if not ms:
        return None
    gm = min(ms, key=lambda m: m.gain_margin_up)
    pm = min(ms, key=lambda m: m.phase_margin)
    dm = min(ms, key=lambda m: m.delay_margin)
    return gm, pm, dm


def _print_summary(rep, source: str) -> None:
    """The answer first: stable or not, the margins that matter, the latency limit."""
    print(f"== {rep.robot} ({source}) ==")
    for name, lin in rep.linear.items():
        if isinstance(lin, str):
            print(f"  {name}: {lin}")
            continue
        verdict = "STABLE" if lin.stable else ("marginal" if lin.verdict.startswith("marginal")
                                               else "UNSTABLE")
        print(f"  {name} hover at {1e3 * lin.latency:.0f} ms latency: {verdict} "
              f"(max |z| = {lin.spectral_radius:.6f})")
        if verdict == "marginal":
            print(f"    {_MARGINAL}")
        best = _best_margins(lin) if lin.margins else None
        if not lin.margins:
            print("    no margins: the loop is unstable")
        elif best is not None:
            gm, pm, dm = best
            print(f"    smallest margins: gain x{gm.gain_margin_up:.2f} ({gm.axis}), phase "
                  f"{pm.phase_margin:.1f} deg ({pm.axis}), delay {1e3 * dm.delay_margin:.1f} ms "
                  f"({dm.axis})")
    for name, sw in rep.latency.items():
        bad = [f"{1e3 * lin.latency:.0f}" for lin in sw if not lin.margins]
        if bad:
            print(f"  {name} at {', '.join(bad)} ms latency: UNSTABLE (no margins)")
    for name, lim in rep.latency_limits.items():
        if math.isinf(lim.latency):
            print(f"  {name} latency limit: still stable at {1e3 * lim.searched_up_to:.0f} ms")
        elif lim.latency == 0:
            print(f"  {name} latency limit: unstable even without latency")
        else:
            print(f"  {name} latency limit: stable up to {1e3 * lim.last_stable:.0f} ms, unstable "
                  f"from {1e3 * lim.latency:.0f} ms (nominal {1e3 * lim.nominal:.0f} ms)")
    att = [e for e in rep.equilibria if e.stable]
    print(f"  attitude law eq. 12: {len(att)} of {len(rep.equilibria)} equilibria stable as "
          "printed" + (f", {sum(e.stable for e in rep.equilibria_shortest)} of "
                       f"{len(rep.equilibria_shortest)} with the shortest-way law"
                       if rep.equilibria_shortest else ""))
    for label, c in rep.lyapunov.items():
        bad = [k for k, ok in c.assumptions.items() if not ok]
        print(f"  Lyapunov eq. 15 [{label}]: V' <= 0 {_yn(c.holds)}, eq. 17 {_yn(c.identity_holds)}"
              + (f" (assumption not met: {'; '.join(bad)})" if bad else ""))
    if rep.region is not None:
        r = rep.region
        conv = r.fraction_converged.min()
        unw = [a for a, f in zip(r.angle_deg, r.fraction_unwinding, strict=True) if f > 0]
        share = "every sampled error converges" if conv == 1 else \
            f"at least {100 * conv:.0f} % of the sampled errors converge"
        print(f"  region of attraction: {share} at every angle"
              + (f"; from {min(unw):g} deg on the printed law unwinds (turns the long way)"
                 if unw else ""))
    a = rep.adaptive
    if isinstance(a, str) or a is None:
        print(f"  single-loop eqs. 24-28: {a}")
    else:
        print(f"  single-loop eqs. 24-28: V' <= 0 {_yn(a.holds)}, eq. 28 {_yn(a.eq28_holds)}"
              + ("" if a.eq28_holds else " (the printed identity; the sign of V' decides)"))
    print(f"  ({sum(rep.timings.values()):.1f} s; --verbose for every table)\n")


def _yn(flag: bool) -> str:
    return "yes" if flag else "NO"


def _adaptive_logs(robot):
    """One ideal-sensing hover flight from a 2-cm offset, single-loop controller (eqs. 24-28)."""
    import plant
    from controllers import SingleLoopAdaptive
    from trajgen import references as R

    if robot.n_actuator_state == 0:
        return []
    log = plant.simulate(robot, SingleLoopAdaptive(robot), R.hover((0.0, 0.0, 0.15)), 2.0,
                         sensing="ideal", position_offset=(0.02, -0.01, 0.01), compile=False)
    return [log]


@contextlib.contextmanager
def _progress(label: str):
    """``progress(stage)`` for :func:`stability_report`: a tqdm line on stderr, only on a
    terminal (no carriage returns in logs)."""
    from tqdm import tqdm

    bar = tqdm(total=None, desc=f"stability {label}", file=sys.stderr, leave=False,
               disable=not sys.stderr.isatty(), bar_format="{desc}: {postfix} {elapsed}")

    def show(stage: str) -> None:
        bar.set_postfix_str(stage)

    try:
        yield show
    finally:
        bar.close()


def run(args: argparse.Namespace) -> int:
    """Run ``microflight stability``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from controllers.stability import plot_latency_sweep
    from controllers.stability.report import stability_report
    from experiments.registry import make_robot

    names = list(robot_names()) if args.robot == "all" else [args.robot]
    if args.plot is not None and args.no_linear:
        raise UserError("--plot: the figure shows the margins of the linearizations, which "
                        "--no-linear skips; drop one of them")
    check_output(args.plot, "--plot", suffixes=FIGURE_SUFFIXES)
    if args.samples < 1 or args.roa_samples < 0:
        raise UserError("--samples must be >= 1 and --roa-samples >= 0")
    lats = None
    if args.latency is not None:
        try:
            lats = [float(s) * 1e-3 for s in args.latency.split(",") if s.strip()]
        except ValueError as exc:
            raise UserError(f"--latency: expected comma-separated numbers (ms), got "
                            f"{args.latency!r}") from exc
        if any(not (x >= 0 and math.isfinite(x)) for x in lats):
            raise UserError("--latency: latencies must be finite and >= 0")
    out = []
    for name in names:
        robot = make_robot(name)
        g, sl, Kq, Kw = _load_gains(args.gains, robot)
        with _progress(robot.name) as bar:
            rep = stability_report(robot, Kq=Kq, Kw=Kw, bee_gains=g, single_loop_gains=sl,
                                   seed=args.seed, n_samples=args.samples,
                                   roa_per_angle=args.roa_samples, linear=not args.no_linear,
                                   latencies=lats, adaptive_logs=_adaptive_logs(robot),
                                   progress=bar)
        if args.plot is not None and rep.latency.get("BeeCascaded"):
            path = args.plot if len(names) == 1 else args.plot.with_name(
                f"{args.plot.stem}_{name.replace('+', 'p')}{args.plot.suffix}")
            path.parent.mkdir(parents=True, exist_ok=True)
            plot_latency_sweep(rep.latency["BeeCascaded"], path)
        if args.json:
            out.append(rep.to_dict())
        else:
            _print_summary(rep, "default gains" if args.gains is None else f"gains {args.gains}")
            if args.verbose:
                _print_report(rep)
    if args.json:
        print(json.dumps(out, indent=1))
    return 0
