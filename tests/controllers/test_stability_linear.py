"""controllers.stability.linear: closed-loop linearization about hover and loop margins.

Independent truth: python-control's own ``linearize`` (finite differences) as a cross-check of
the CasADi Jacobians; the altitude loop, decoupled at hover, must lose exactly ``ω_c ΔL`` of phase
margin at an unchanged crossover when the latency grows by ``ΔL`` (a pure delay in the loop);
the sensitivity identity ``S = 1 / (1 + L)`` on the frequency grid.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

import controllers
import plant
from controllers import stability
from controllers.stability import linear
from plant import bee_plus_plus, robobee


@pytest.fixture(scope="module")
def bee_lin():
    robot = bee_plus_plus()
    return robot, linear.linearize_hover(robot, controllers.BeeCascaded(robot))


def test_hover_linearization_is_stable_state_space(bee_lin):
    robot, lin = bee_lin
    assert isinstance(lin.system, control.StateSpace)
    assert lin.system.dt == pytest.approx(1 / robot.sensing.rate)
    assert lin.stable and lin.spectral_radius < 1
    assert lin.fixed_point_residual < 1e-10
    assert lin.latency == pytest.approx(robot.sensing.latency)
    np.testing.assert_allclose(lin.system.D, np.eye(6))


def test_jacobian_matches_python_control_linearize(bee_lin):
    """Cross-check only: control.linearize differentiates the lifted map numerically."""
    robot, lin = bee_lin
    loop = linear._lifted_loop(robot, controllers.BeeCascaded(robot), robot.sensing, 1)

    def lifted(_t, x, u, _params):
        xk = np.array(loop.tick(x, u)[0].full()).ravel()
        for _ in range(loop.n - 1):
            xk = np.array(loop.free(xk)[0].full()).ravel()
        return xk

    sys = control.nlsys(lifted, None, states=lin.x_hover.size,
                        inputs=6, outputs=lin.x_hover.size, dt=lin.dt)
    fd = control.linearize(sys, lin.x_hover, np.zeros(6))
    scale = np.abs(lin.system.A).max()
    np.testing.assert_allclose(fd.A, lin.system.A, atol=1e-5 * scale)
    np.testing.assert_allclose(fd.B, lin.system.B, atol=1e-5 * np.abs(lin.system.B).max())


def test_position_margins_reported(bee_lin):
    _, lin = bee_lin
    for axis in ("x", "y", "z"):
        m = lin.margins[axis]
        assert m.open_loop_unstable == 0
        assert 0 < m.phase_margin < 90 and m.crossover > 0
        assert m.gain_margin_up > 1 and m.delay_margin > 0
        assert m.delay_margin == pytest.approx(math.radians(m.phase_margin) / m.crossover,
                                               rel=1e-6)


def test_sensitivity_identity(bee_lin):
    """On the grid, S_ii = 1 / (1 + L_i) with L_i from its own state space (loop_gain)."""
    _, lin = bee_lin
    omega = np.logspace(-1, 2, 7)
    S = stability.sensitivity_response(lin.system, omega)
    L = stability.loop_gain(lin.system, 2)
    Lw = np.array([complex(L(np.exp(1j * w * lin.dt))) for w in omega])
    np.testing.assert_allclose(S[:, 2, 2], 1 / (1 + Lw), rtol=1e-6)


@pytest.mark.integration
def test_latency_costs_altitude_phase_exactly():
    robot = bee_plus_plus()
    sweep = stability.latency_sweep(robot, controllers.BeeCascaded, [0.0, 0.01])
    m0, m1 = sweep[0].margins["z"], sweep[1].margins["z"]
    assert sweep[1].latency - sweep[0].latency == pytest.approx(0.01)
    assert m1.crossover == pytest.approx(m0.crossover, rel=1e-6)
    lost = math.degrees(m0.crossover * 0.01)
    assert m0.phase_margin - m1.phase_margin == pytest.approx(lost, abs=0.05)
    assert m1.delay_margin == pytest.approx(m0.delay_margin - 0.01, abs=2e-4)


@pytest.mark.integration
def test_single_loop_has_marginal_estimate_direction():
    """Unexcited adaptive estimates at hover: a pole on the unit circle (a continuum of
    hover states), reported as marginal rather than stable."""
    robot = robobee()
    lin = linear.linearize_hover(robot, controllers.SingleLoopAdaptive(robot), margins=False)
    assert abs(lin.spectral_radius - 1) < 1e-9
    assert lin.verdict.startswith("marginal")
    assert not lin.stable


@pytest.mark.integration
def test_latency_limit_agrees_with_nonlinear_flights(bee_lin):
    """Second method: the full nonlinear simulator hovers just below the linear latency limit
    and loses the hover just above it.  Third: the inner attitude loop's delay margin (position
    loops open) plus the nominal latency lands on the same limit for the Bee++."""
    import dataclasses

    from trajgen import references

    robot = bee_plus_plus()
    lim = stability.latency_limit(robot, controllers.BeeCascaded, max_latency=0.03)
    assert lim.last_stable < lim.latency <= 0.03
    T = 1 / robot.sensing.rate
    inner = bee_lin[1].margins["roll|xy open"].delay_margin + robot.sensing.latency
    assert lim.last_stable - T <= inner <= lim.latency + T

    def fly(latency):
        r = dataclasses.replace(robot, sensing=dataclasses.replace(robot.sensing,
                                                                   latency=latency))
        return plant.simulate(r, controllers.BeeCascaded(r), references.hover((0, 0, 0.15)), 4.0,
                              seed=0, compile=False)

    ok, bad = fly(lim.last_stable - T), fly(lim.latency + 2 * T)
    assert not ok.crashed and np.linalg.norm(ok.rms_position_error(t0=2.0)) < 0.05
    assert bad.crashed or np.linalg.norm(bad.rms_position_error(t0=2.0)) > \
        5 * np.linalg.norm(ok.rms_position_error(t0=2.0))


def test_split_modules_export_through_the_package_without_a_shim():
    """Regression: linear.py and latency.py imported each other through a __getattr__ shim."""
    from controllers.stability import adaptive, latency, margins, report

    for name in ("LatencyLimit", "latency_limit", "latency_sweep", "plot_latency_sweep"):
        assert getattr(latency, name) is getattr(stability, name)
        assert not hasattr(linear, name)
    for name in ("LoopMargins", "loop_gain", "loop_margins", "sensitivity_response"):
        assert getattr(margins, name) is getattr(stability, name)
    assert stability.stability_report is report.stability_report
    assert stability.StabilityReport is report.StabilityReport
    assert stability.adaptive_lyapunov_check is adaptive.adaptive_lyapunov_check
    assert {"stability_report", "StabilityReport", "adaptive_lyapunov_check"} <= set(
        stability.__all__)


def test_a_hover_that_diverges_is_named_unstable_not_a_linear_algebra_error():
    """A candidate whose noise-free hover leaves the finite numbers (a tuner's extreme gains in
    notebook 07) reached a least-squares step with NaN and raised LinAlgError; it is refused as
    unstable, and the tuning gate counts it so."""
    from controllers.stability import linearize_hover
    from experiments.tuning.gate import stability_verdict
    from microflight import InvalidInput

    class NanStart(controllers.BeeCascaded):
        def initial_state(self, y, r):
            return np.full(np.shape(super().initial_state(y, r)), np.nan)

    robot = plant.bee_plus_plus()
    ctrl = NanStart(robot)
    with pytest.raises(InvalidInput, match="diverged"):
        linearize_hover(robot, ctrl)
    assert not stability_verdict(robot, ctrl).stable
