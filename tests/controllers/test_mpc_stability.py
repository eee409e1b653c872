"""The stability tools on ModelPredictive: its local law around hover (constraints inactive) is
linear, so the closed loop linearizes like the other controllers' -- through CasADi's derivative
of the QP solution, checked here against finite differences of the same loop."""

from __future__ import annotations

import numpy as np
import pytest

import plant
from controllers import ModelPredictive
from controllers.stability import linearize_hover
from controllers.stability.linear import _lifted_loop

ROBOTS = {"bee++": plant.bee_plus_plus, "robobee": plant.robobee}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def linearized(request):
    robot = ROBOTS[request.param]()
    ctrl = ModelPredictive(robot)
    return robot, ctrl, linearize_hover(robot, ctrl)


def test_hover_loop_is_stable_with_positive_margins(linearized):
    robot, ctrl, lin = linearized
    assert lin.verdict == "asymptotically stable", lin.verdict
    assert lin.fixed_point_residual < 1e-5
    # the fallback counter is bookkeeping: left out of the system (no pole at 1 for it)
    n_loop = lin.x_hover.size
    assert lin.system.nstates == n_loop - len(ctrl.bookkeeping_states)
    for axis in ("x", "y", "z", "yaw", "roll|xy open", "pitch|xy open"):
        m = lin.margins[axis]
        assert m.gain_margin > 1 and m.phase_margin > 0 and m.delay_margin > 0, axis
    assert lin.latency == pytest.approx(robot.sensing.latency, abs=1 / robot.sensing.rate)


def test_linearization_through_the_qp_matches_finite_differences():
    """Second method: central differences of the lifted loop (capture period) at the hover
    state against the Jacobian the tool takes symbolically through the QP solver."""
    robot = plant.bee_plus_plus()
    ctrl = ModelPredictive(robot)
    lin = linearize_hover(robot, ctrl, margins=False)
    loop = _lifted_loop(robot, ctrl, robot.sensing, 1)
    x = lin.x_hover
    S = loop.layout.state_slices()
    drop = S["controller"].start + ctrl.state_names.index("n_fallback")
    keep = np.setdiff1d(np.arange(x.size), [drop, S["controller"].start])  # and the tick count
    h = 1e-6 * np.maximum(1.0, np.abs(x))
    fd = np.zeros((x.size, x.size))
    for j in keep:
        e = np.zeros(x.size)
        e[j] = h[j]
        fp = np.array(loop.lifted(x + e).full()).ravel()
        fm = np.array(loop.lifted(x - e).full()).ravel()
        fd[:, j] = (fp - fm) / (2 * h[j])
    A = lin.system.A
    full_keep = np.setdiff1d(np.arange(x.size), [drop])
    pos = {k: i for i, k in enumerate(full_keep)}
    rows = [pos[k] for k in keep]
    Asub = A[np.ix_(rows, rows)]
    scale = np.maximum(1.0, np.abs(fd[np.ix_(keep, keep)]))
    assert np.max(np.abs(Asub - fd[np.ix_(keep, keep)]) / scale) < 1e-4
