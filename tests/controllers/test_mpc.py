"""ModelPredictive: its QP against an independent solver, its unconstrained limit against LQR,
and its construction checks."""

from __future__ import annotations

import control
import numpy as np
import pytest
import qpsolvers

import plant
from controllers import ModelPredictive, MPCWeights
from microflight import InvalidInput

pytestmark = pytest.mark.filterwarnings("ignore::qpsolvers.warnings.SparseConversionWarning")

ROBOTS = {"bee++": plant.bee_plus_plus, "robobee": plant.robobee}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def mpc(request):
    return ModelPredictive(ROBOTS[request.param]())


def _clarabel(h, g, A, lba, uba, lbx, ubx):
    """The same QP solved densely by Clarabel (qpsolvers): two-sided rows as G x <= h."""
    rows, rhs = [], []
    for i in range(A.shape[0]):
        if np.isfinite(uba[i]):
            rows.append(A[i])
            rhs.append(uba[i])
        if np.isfinite(lba[i]):
            rows.append(-A[i])
            rhs.append(-lba[i])
    lb = np.where(np.isfinite(lbx), lbx, -1e20)
    ub = np.where(np.isfinite(ubx), ubx, 1e20)
    return qpsolvers.solve_qp(h, g, np.array(rows), np.array(rhs), lb=lb, ub=ub,
                              solver="clarabel", tol_gap_abs=1e-10, tol_gap_rel=1e-10,
                              tol_feas=1e-10)


def test_qp_solution_equals_clarabel_on_random_states(mpc):
    st = mpc.structure
    f = mpc.qp_function()
    rng = np.random.default_rng(3)
    active = 0
    for _ in range(12):
        # errors of a few cm, cm/s, a few tenths of a rad: moves often at their limits
        scale = np.concatenate([[0.03] * 3, [0.3] * 3, [0.3] * 3, [10.0] * 3,
                                [0.5] * mpc.model.n_actuator, [0.01] * 4])
        eps0 = rng.standard_normal(st.n_eps) * scale
        rho = rng.standard_normal(14) * np.r_[[0.3] * 3, [5.0] * 3, [50.0] * 3, [200] * 3, 1, 5]
        v, h, g, lba, uba, lbx, ubx = (np.array(x.full()).ravel() if x.shape[1] == 1
                                       else np.array(x.full()) for x in f(eps0, rho))
        ref = _clarabel(h, g, st.A_qp, lba, uba, lbx, ubx)
        assert ref is not None
        cv, cr = (0.5 * x @ h @ x + g @ x for x in (v, ref))
        assert abs(cv - cr) <= 1e-7 * (1 + abs(cr))
        np.testing.assert_allclose(v, ref, atol=1e-5)
        ax = st.A_qp @ v
        active += int(np.any(np.isclose(ax, uba, atol=1e-9) | np.isclose(ax, lba, atol=1e-9))
                      or np.any(np.isclose(v, lbx, atol=1e-9) | np.isclose(v, ubx, atol=1e-9)))
    assert active >= 3  # the draws exercise the constraints, not only the unconstrained case


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_unconstrained_first_move_is_the_lqr_move(name):
    ctrl = ModelPredictive(ROBOTS[name](), horizon=40)
    st, cost = ctrl.structure, ctrl.cost
    # python-control's own Riccati solution of the same weights: an independent LQR
    K, _, _ = control.dlqr(st.A, st.B, cost.Q, cost.R)
    rng = np.random.default_rng(0)
    f = ctrl.qp_function()
    for _ in range(3):
        eps0 = rng.standard_normal(st.n_eps) * 1e-4  # tiny: no constraint active
        v = np.array(f(eps0, np.zeros(14))[0].full()).ravel()
        lqr = -K @ eps0
        assert np.linalg.norm(v[:4] - lqr) <= 1e-6 * np.linalg.norm(lqr)


def test_limit_rows_are_the_robots_actuator_limits():
    robot = plant.bee_plus_plus()
    ctrl = ModelPredictive(robot)
    st = ctrl.structure
    # a move at a wing row's bound drives that wing exactly to its force limit
    w = np.linalg.lstsq(st.L, st.upper_w, rcond=None)[0]
    u = ctrl.model.u_hover + st.D * w
    F, _ = robot.wing_forces(u)
    assert np.isclose(F.max(), robot.wing_force_max, rtol=1e-9)


def test_bad_arguments_raise_invalid_input():
    robot = plant.robobee()
    for kw in ({"horizon": 0}, {"solver": "nope"}, {"max_iter": 0}, {"mpc_rate": 300.0},
               {"weights": {"position": -1.0}}, {"weights": 3}, {"weights": {"bogus": 1}},
               {"weights": MPCWeights(), "gains": MPCWeights()}):
        with pytest.raises(InvalidInput):
            ModelPredictive(robot, **kw)


def test_a_counter_off_by_rounding_still_ticks():
    """Regression: the stability tools' Newton polish moved the tick counter by rounding and the
    step compared it with 0 exactly, so it never solved again (RoboBee: 83 held modes)."""
    from plant import signals as sg

    robot = plant.robobee()
    ctrl = ModelPredictive(robot)
    y = np.zeros(sg.MEAS_DIM)
    y[sg.MEAS_QUAT] = [1.0, 0.0, 0.0, 0.0]
    y[sg.MEAS_POS] = [0.01, -0.02, 0.15]
    r = np.zeros(sg.REF_DIM)
    r[sg.REF_POS] = [0.0, 0.0, 0.15]
    xc = ctrl.initial_state(y, r)
    step = ctrl.step_function()
    xn0, u0 = (np.array(v.full()).ravel() for v in step(xc, y, r))
    xc[0] = 1e-15
    xn1, u1 = (np.array(v.full()).ravel() for v in step(xc, y, r))
    np.testing.assert_allclose(u1, u0, rtol=1e-12)
    assert not np.allclose(u0, ctrl.model.u_hover)  # it solved: a move off hover
    xc[0] = ctrl.ratio - 1 + 1e-12  # the last hold step: the counter wraps to 0
    assert step(xc, y, r)[0][0] == 0
