"""controllers.stability: single-loop Lyapunov check (Chirarattananon et al. 2014, eqs. 24-28),
margin consistency, the report and ``microflight stability``.

Independent truth: at a hover fixed point of the closed loop every derivative vanishes, so
V̇ = 0; V̇ by CasADi against the slope of V along a short ideal-sensing flight of the real
simulator (a second method); a gain of exactly the reported gain margin put on a loop's
measurement moves a closed-loop pole onto the unit circle.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import controllers
import plant
from controllers.stability import linear
from controllers.stability.adaptive import adaptive_lyapunov_check, adaptive_lyapunov_rate_function
from experiments.cli import main
from trajgen import references


@pytest.fixture(scope="module")
def robobee_loop():
    robot = plant.robobee()
    return robot, controllers.SingleLoopAdaptive(robot)


@pytest.mark.integration
def test_adaptive_vdot_vanishes_at_the_hover_fixed_point(robobee_loop):
    """At a fixed point of the closed loop every state derivative is 0, so V̇ = ∇V · 0 = 0."""
    robot, ctrl = robobee_loop
    lin = linear.linearize_hover(robot, ctrl, sensing=plant.Sensing.perfect(), margins=False)
    from controllers.stability.linear import _lifted_loop

    layout = _lifted_loop(robot, ctrl, plant.Sensing.perfect(), 1).layout
    S = layout.state_slices()
    x = lin.x_hover
    F = adaptive_lyapunov_rate_function(robot, ctrl)
    V, Vd, _ = (float(v) for v in F(x[S["rigid_body"]], x[S["actuator"]], x[S["controller"]],
                                     linear.hover_reference()))
    # Scale: V̇ at a 1-cm position offset from the same state.
    x2 = x.copy()
    x2[S["rigid_body"].start] += 0.01
    _, Vd2, _ = (float(v) for v in F(x2[S["rigid_body"]], x2[S["actuator"]],
                                      x2[S["controller"]], linear.hover_reference()))
    assert V >= 0 and lin.fixed_point_residual < 1e-10
    assert abs(Vd) < 1e-6 * abs(Vd2)


def test_adaptive_vdot_matches_slope_along_flight(robobee_loop):
    """dV/dt of the logged flight (ideal sensing) against CasADi's V̇ at the logged states."""
    robot, ctrl = robobee_loop
    log = plant.simulate(robot, ctrl, references.hover((0.0, 0.0, 0.15)), 0.3, sensing="ideal",
                         position_offset=(0.02, -0.01, 0.01), log_rate=2000.0, compile=False)
    F = adaptive_lyapunov_rate_function(robot, ctrl)
    x_rb = np.hstack([log.position, log.velocity, log.quaternion, log.angular_velocity])
    n = log.t.size
    V, Vd, _ = (np.array(o.full()).ravel() for o in F.map(n)(
        x_rb.T, log.actuator_state.T, log.controller_state.T, log.reference.T))
    slope = np.gradient(V, log.t)
    k = slice(n // 4, 3 * n // 4)  # away from the start transient of the filters
    scale = np.abs(Vd[k]).max()
    assert np.median(np.abs(slope[k] - Vd[k])) < 0.05 * scale


def test_adaptive_check_reports_violation_with_state(robobee_loop):
    robot, ctrl = robobee_loop
    res = adaptive_lyapunov_check(robot, ctrl, rng=np.random.default_rng(0), n_samples=1500)
    assert not res.eq28_holds  # the proof's idealizations: eq. 28 is not exact on the plant
    if not res.holds:
        ce = res.counterexample
        F = adaptive_lyapunov_rate_function(robot, ctrl)
        _, Vd, _ = F(ce["x_rb"], ce["xa"], ce["xc"], linear.hover_reference())
        assert float(Vd) == pytest.approx(ce["Vdot"]) and ce["Vdot"] > 0


def test_adaptive_check_rejects_direct_thrust():
    robot = plant.bee_plus_plus()
    with pytest.raises(ValueError, match="actuator state"):
        adaptive_lyapunov_rate_function(robot, controllers.SingleLoopAdaptive(robot))


@pytest.mark.integration
def test_gain_margin_puts_a_pole_on_the_unit_circle():
    robot = plant.bee_plus_plus()
    lin = linear.linearize_hover(robot, controllers.BeeCascaded(robot))
    sys = lin.system
    for i, axis in ((0, "x"), (2, "z")):
        gm = lin.margins[axis].gain_margin_up
        B, C = sys.B[:, [i]], sys.C[[i], :]

        def rho(k, B=B, C=C):
            return np.abs(np.linalg.eigvals(sys.A + (k - 1) * B @ C)).max()

        assert rho(0.97 * gm) < 1 < rho(1.03 * gm)


@pytest.mark.integration
def test_cli_stability_table_and_json(capsys, tmp_path):
    gains = tmp_path / "g.json"
    gains.write_text(json.dumps({"kq": [[4.5e-6, 0, 1e-6], [0, 4.5e-6, 0], [1e-6, 0, 1.6e-6]]}))
    code = main(["stability", "--robot", "bee++", "--no-linear", "--samples", "300",
                 "--roa-samples", "1", "--gains", str(gains), "--verbose"])
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("== Bee++ (gains ")  # the summary comes first
    assert "NO: " in out  # every NO row is explained in one line
    assert "Equilibria of eq. 12" in out and "asymptotically stable" in out and "unstable" in out
    assert "Kq^-1 J symmetric" in out  # the non-diagonal gain breaks eq. 17 and is named
    code = main(["stability", "--robot", "bee++", "--no-linear", "--samples", "200",
                 "--roa-samples", "1", "--json"])
    rows = json.loads(capsys.readouterr().out)
    assert code == 0 and rows[0]["robot"] == "Bee++"
    eqs = rows[0]["equilibria"]
    assert [e["stable"] for e in eqs] == [True, False]
    assert rows[0]["lyapunov_eq15_17"]["eq. 8 as printed"]["holds"] is True


def test_cli_stability_bad_gains(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"nonsense": 1}))
    assert main(["stability", "--robot", "bee++", "--gains", str(bad)]) == 2
    assert "--gains" in capsys.readouterr().err


def test_report_prints_itself_as_the_cli_does(capsys):
    """``StabilityReport.summary()``/``table()`` are the text ``microflight stability`` prints
    (a notebook gets the terminal's text), and they carry the report's own numbers."""
    from controllers.stability.report import stability_report

    robot = plant.bee_plus_plus()
    rep = stability_report(robot, seed=0, n_samples=200, roa_per_angle=1, linear=False)
    summary, table = rep.summary(verbose=True), rep.table()
    assert summary.startswith("== Bee++ (default gains) ==")
    stable = sum(e.stable for e in rep.equilibria)
    assert f"{stable} of {len(rep.equilibria)} equilibria stable" in summary
    assert table.startswith("-- Bee++: details --") and "Equilibria of eq. 12" in table
    assert f"{rep.region.fraction_converged[0]:9.2f}" in table
    assert main(["stability", "--robot", "bee++", "--no-linear", "--samples", "200",
                 "--roa-samples", "1", "--verbose"]) == 0
    out = capsys.readouterr().out

    def strip_timings(text: str) -> list[str]:  # wall-clock times differ from run to run
        return [ln for ln in text.splitlines()
                if "Timings:" not in ln and not re.fullmatch(r"  \([\d.]+ s\)", ln)]

    assert strip_timings(out) == strip_timings(f"{summary}\n{table}\n")


def test_the_report_linearizes_the_mpc_beside_the_papers_controllers():
    """The MPC's local law about hover is linear: the report gives its verdict and margins like
    the other controllers' (``microflight stability`` prints them)."""
    from controllers.stability.report import stability_report

    robot = plant.robobee()
    rep = stability_report(robot, seed=0, n_samples=100, roa_per_angle=0, latencies=(),
                           latency_search=False, shortest=False)
    lin = rep.linear["ModelPredictive"]
    assert lin.stable and lin.margins
    dm = min(m.delay_margin for m in lin.margins.values())
    assert 0 < dm < 0.05
    assert "ModelPredictive hover at 12 ms latency: STABLE" in rep.summary()
    assert rep.to_dict()["linearization"]["ModelPredictive"]["verdict"] == lin.verdict
