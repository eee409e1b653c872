"""The text of a :class:`~controllers.stability.report.StabilityReport`: its summary (the
answer first) and every table after it, as ``microflight stability`` prints them
(:meth:`StabilityReport.summary`, :meth:`StabilityReport.table`).
"""

from __future__ import annotations

import math

import numpy as np


def _fmt_vec(v, digits=3) -> str:
    return "[" + " ".join(f"{x:+.{digits}f}" for x in np.asarray(v, float)) + "]"


def _fmt_eigs(ev, n=6) -> str:
    out = []
    for z in np.asarray(ev)[:n]:
        out.append(f"{z.real:.3g}" if abs(z.imag) < 1e-9 else f"{z.real:.3g}{z.imag:+.3g}j")
    return ", ".join(out)


def details_table(rep) -> str:
    """Every table of a report after its summary: equilibria, Lyapunov checks, region of
    attraction, the margins of every loop, the latency sweep, the single-loop check, timings.

    Parameters
    ----------
    rep : StabilityReport
        The report.

    Returns
    -------
    str
        The text, lines separated by newlines.
    """
    out: list[str] = []
    line = out.append
    J, Kq, Kw = rep.J, rep.Kq, rep.Kw
    line(f"-- {rep.robot}: details --")
    line(f"J  = {np.array2string(J, precision=3)} kg m^2")
    line(f"Kq = {np.array2string(Kq, precision=3)} N m,  Kw = {np.array2string(Kw, precision=3)}"
          " N m s")
    line("\nEquilibria of eq. 12 (solved by Newton from 64 seeded starts; 7x7 Jacobian by CasADi)")
    line(f"  {'law':13s} {'q_e':30s} {'|omega_e|':>9s}  {'verdict':22s} tangent eigenvalues (1/s)")
    for label, eqs in (("as printed", rep.equilibria), ("shortest-way", rep.equilibria_shortest)):
        for e in eqs:
            line(f"  {label:13s} {_fmt_vec(e.q_e):30s} {np.linalg.norm(e.omega_e):9.1e}  "
                  f"{e.verdict:22s} {_fmt_eigs(e.tangent_eigenvalues)}")
    if rep.equilibria:
        e = rep.equilibria[0]
        line(f"  constraint eigenvalue {abs(e.constraint_eigenvalue):.1e}: {e.constraint_note}")
        line(f"  {e.double_cover_note}")

    line("\nLyapunov function eq. 15, V' = grad V . f by CasADi "
          "(eq. 17 claims V' = -w^T Kq^-1 Kw w)")
    line(f"  {'law':24s} {'V>0':>4s} {'Vdot<=0':>8s} {'eq.17':>6s} {'max Vdot':>10s} "
          f"{'max Vdot traj':>13s}  failing assumptions")
    for label, c in rep.lyapunov.items():
        bad = [k for k, ok in c.assumptions.items() if not ok]
        line(f"  {label:24s} {_yn(c.positive_definite):>4s} {_yn(c.holds):>8s} "
              f"{_yn(c.identity_holds):>6s} {c.max_vdot:10.3g} {c.max_vdot_trajectories:13.3g}  "
              f"{', '.join(bad) or '-'}")
        if bad and not (c.holds and c.identity_holds):
            what = " and ".join(n for n, ok in (("V' <= 0", c.holds),
                                                ("the eq. 17 identity", c.identity_holds))
                                if not ok)
            line(f"    NO: {what} fails here because the paper's derivation assumes "
                  f"{'; '.join(bad)}, which these gains / this law do not satisfy")
        if c.counterexample is not None:
            ce = c.counterexample
            line(f"    counterexample: q_e={_fmt_vec(ce['q_e'])} "
                  f"omega_e={_fmt_vec(ce['omega_e'], 2)} V={ce['V']:.3g} "
                  f"Vdot={ce['Vdot']:.3g} (eq. 17: {ce['Vdot_eq17']:.3g})")
    for label, f in rep.flights.items():
        line(f"  yaw-sine flight (eq. 19, 60 deg initial error) [{label}]: Vdot<=0 "
              f"{_yn(f['holds'])}, eq. 17 {_yn(f['identity_holds'])} (max rel. error "
              f"{f['max_identity_error']:.2g} at t = {f['worst_t']:.3f} s), V {f['V0']:.3g} -> "
              f"{f['V_end']:.2g}")
    for label, d in rep.reference.items():
        line(f"  eq. 12 independent of (q, w_d, dw_d) [{label}]: {_yn(d.autonomous)}"
              f" (max sensitivity {d.max_sensitivity:.2g})")
        if not d.autonomous:
            line("    NO: without the omega x J omega cancellation the error dynamics depend on "
                  "the attitude and the reference, so eq. 12 is not autonomous")

    if rep.region is not None:
        r, s = rep.region, rep.region_shortest
        line(f"\nRegion of attraction (eq. 12 simulated, {r.n_per_angle} random axes per angle, "
              f"{r.duration:.2f} s, RK4 dt {1e3 * r.dt:.2f} ms)")
        head = (f"  {'angle':>7s} {'converged':>9s} {'unwinding':>9s} {'path/err':>9s} "
                f"{'settle s':>8s}")
        line(head + ("   | shortest-way: converged unwinding" if s is not None else ""))
        for i, a in enumerate(r.angle_deg):
            row = (f"  {a:7.1f} {r.fraction_converged[i]:9.2f} {r.fraction_unwinding[i]:9.2f} "
                   f"{r.mean_path_ratio[i]:9.2f} {r.mean_settle_time[i]:8.3f}")
            if s is not None:
                row += f"   | {s.fraction_converged[i]:23.2f} {s.fraction_unwinding[i]:9.2f}"
            line(row)

    if rep.linear:
        line("\nClosed-loop linearization about hover (plant + motion capture + controller, "
              "lifted to the capture rate); loops broken at the measurement")
        for name, lin in rep.linear.items():
            if isinstance(lin, str):
                line(f"  {name}: {lin}")
                continue
            line(f"  {name}: {lin.system.nstates} states, dt {1e3 * lin.dt:.1f} ms, latency "
                  f"{1e3 * lin.latency:.0f} ms, {lin.verdict}, max|z| = {lin.spectral_radius:.6f}")
            dom = "; ".join(f"{p[2]:.2f} rad/s z={p[3]:.2f}" for p in lin.dominant[:4:2])
            line(f"    slowest poles (wn, damping): {dom}")
            if lin.verdict.startswith("marginal"):
                line(f"    {_MARGINAL}")
            if not lin.margins:
                line("    no margins: the loop is unstable (a margin is a distance from "
                      "instability)")
                continue
            line(f"    {'loop':13s} {'GM up':>7s} {'GM down':>8s} {'PM deg':>7s} {'wc rad/s':>9s} "
                  f"{'delay margin ms':>16s} {'OL unstable':>11s}")
            for ax, m in lin.margins.items():
                down = f"{m.gain_margin_down:8.3f}" if m.gain_margin_down > 0 else f"{'-':>8s}"
                line(f"    {ax:13s} {m.gain_margin_up:7.2f} {down} "
                      f"{m.phase_margin:7.1f} {m.crossover:9.2f} {1e3 * m.delay_margin:16.1f} "
                      f"{m.open_loop_unstable:11d}")
            odd = [ax for ax, m in lin.margins.items() if m.open_loop_unstable]
            if odd:
                line(f"    {', '.join(odd)}: broken there, the rest of the loop is open-loop "
                      "unstable (OL unstable poles), so a negative phase margin is not "
                      "instability; the '|xy open' rows are the attitude loop's own margins")
    for name, sw in rep.latency.items():
        line(f"\n  Margins vs latency ({name}): phase margin deg / delay margin ms")
        axes = ("x", "y", "z", "yaw", "roll|xy open")
        line(f"    {'latency ms':>10s} " + " ".join(f"{a:>15s}" for a in axes) + "  verdict")
        for lin in sw:
            if not lin.margins:
                cells = " ".join(f"{'no margins':>15s}" for a in axes)
            else:
                cells = " ".join(f"{lin.margins[a].phase_margin:6.1f} / "
                                 f"{1e3 * lin.margins[a].delay_margin:6.1f}" for a in axes)
            line(f"    {1e3 * lin.latency:10.0f} {cells}  {lin.verdict}")

    for name, lim in rep.latency_limits.items():
        if math.isinf(lim.latency):
            line(f"  {name}: still stable at {1e3 * lim.searched_up_to:.0f} ms latency")
        else:
            line(f"  {name}: the hover loop loses stability between {1e3 * lim.last_stable:.0f} "
                  f"and {1e3 * lim.latency:.0f} ms of latency (nominal "
                  f"{1e3 * lim.nominal:.0f} ms; bisection, {lim.n_linearizations} "
                  "linearizations)")

    a = rep.adaptive
    line("\nSingle-loop adaptive Lyapunov function eq. 24 (V' by CasADi along plant + controller,"
          " true parameters; eq. 28 claims V' = -K S_G^2 - S^T K S - a~^T D a~)")
    if a is None or isinstance(a, str):
        line(f"  {a}")
    else:
        line(f"  V' <= 0 everywhere: {_yn(a.holds)};  eq. 28 matches: {_yn(a.eq28_holds)} "
              f"(max rel. error {a.max_eq28_error:.2g})")
        if not a.eq28_holds:
            line("    NO: the printed eq. 28 differs from V' computed from eq. 24 along the plant "
                  "and controller; the sign of V' (first column), not eq. 28, decides stability")
        line(f"  max V' on {a.n_samples} sampled states: {a.max_vdot:.3g};  along flights "
              f"({a.n_flight_samples} samples): {a.max_vdot_flights:.3g};  V' > 0 on "
              f"{100 * a.fraction_positive:.1f} % of states")
        if a.counterexample is not None:
            ce = a.counterexample
            line(f"  counterexample ({ce['source']}): V={ce['V']:.3g} V'={ce['Vdot']:.3g} "
                  f"(eq. 28: {ce['Vdot_eq28']:.3g})")
            if "x_rb" in ce:
                line(f"    x_rb={_fmt_vec(ce['x_rb'], 3)} Gamma={ce['xa'][0]:.3f} "
                      f"a^={_fmt_vec(ce['xc'][1:4], 4)}")
    total = sum(rep.timings.values())
    line("\nTimings: " + ", ".join(f"{k} {v:.2f} s" for k, v in rep.timings.items())
          + f"; total {total:.1f} s\n")
    return "\n".join(out)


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


def summary_text(rep, source: str = "default gains") -> str:
    """The answer first: stable or not, the margins that matter, the latency limit, the
    attitude and Lyapunov verdicts, the region of attraction and the single-loop check.

    Parameters
    ----------
    rep : StabilityReport
        The report.
    source : str
        Where the gains came from (shown in the heading).

    Returns
    -------
    str
        The text, lines separated by newlines.
    """
    out: list[str] = []
    line = out.append
    line(f"== {rep.robot} ({source}) ==")
    for name, lin in rep.linear.items():
        if isinstance(lin, str):
            line(f"  {name}: {lin}")
            continue
        verdict = "STABLE" if lin.stable else ("marginal" if lin.verdict.startswith("marginal")
                                               else "UNSTABLE")
        line(f"  {name} hover at {1e3 * lin.latency:.0f} ms latency: {verdict} "
              f"(max |z| = {lin.spectral_radius:.6f})")
        if verdict == "marginal":
            line(f"    {_MARGINAL}")
        best = _best_margins(lin) if lin.margins else None
        if not lin.margins:
            line("    no margins: the loop is unstable")
        elif best is not None:
            gm, pm, dm = best
            line(f"    smallest margins: gain x{gm.gain_margin_up:.2f} ({gm.axis}), phase "
                  f"{pm.phase_margin:.1f} deg ({pm.axis}), delay {1e3 * dm.delay_margin:.1f} ms "
                  f"({dm.axis})")
    for name, sw in rep.latency.items():
        bad = [f"{1e3 * lin.latency:.0f}" for lin in sw if not lin.margins]
        if bad:
            line(f"  {name} at {', '.join(bad)} ms latency: UNSTABLE (no margins)")
    for name, lim in rep.latency_limits.items():
        if math.isinf(lim.latency):
            line(f"  {name} latency limit: still stable at {1e3 * lim.searched_up_to:.0f} ms")
        elif lim.latency == 0:
            line(f"  {name} latency limit: unstable even without latency")
        else:
            line(f"  {name} latency limit: stable up to {1e3 * lim.last_stable:.0f} ms, unstable "
                  f"from {1e3 * lim.latency:.0f} ms (nominal {1e3 * lim.nominal:.0f} ms)")
    att = [e for e in rep.equilibria if e.stable]
    line(f"  attitude law eq. 12: {len(att)} of {len(rep.equilibria)} equilibria stable as "
          "printed" + (f", {sum(e.stable for e in rep.equilibria_shortest)} of "
                       f"{len(rep.equilibria_shortest)} with the shortest-way law"
                       if rep.equilibria_shortest else ""))
    for label, c in rep.lyapunov.items():
        bad = [k for k, ok in c.assumptions.items() if not ok]
        line(f"  Lyapunov eq. 15 [{label}]: V' <= 0 {_yn(c.holds)}, eq. 17 {_yn(c.identity_holds)}"
              + (f" (assumption not met: {'; '.join(bad)})" if bad else ""))
    if rep.region is not None:
        r = rep.region
        conv = r.fraction_converged.min()
        unw = [a for a, f in zip(r.angle_deg, r.fraction_unwinding, strict=True) if f > 0]
        share = "every sampled error converges" if conv == 1 else \
            f"at least {100 * conv:.0f} % of the sampled errors converge"
        line(f"  region of attraction: {share} at every angle"
              + (f"; from {min(unw):g} deg on the printed law unwinds (turns the long way)"
                 if unw else ""))
    a = rep.adaptive
    if isinstance(a, str) or a is None:
        line(f"  single-loop eqs. 24-28: {a}")
    else:
        line(f"  single-loop eqs. 24-28: V' <= 0 {_yn(a.holds)}, eq. 28 {_yn(a.eq28_holds)}"
              + ("" if a.eq28_holds else " (the printed identity; the sign of V' decides)"))
    line(f"  ({sum(rep.timings.values()):.1f} s; --verbose for every table)\n")
    return "\n".join(out)


def _yn(flag: bool) -> str:
    return "yes" if flag else "NO"
