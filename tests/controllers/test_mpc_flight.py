"""ModelPredictive in the loop: the actuator limits hold on every step of aggressive flights,
the QP-failure fallback is counted and keeps them, a weight grid compiles one block, and a
campaign flies on a LocalCluster as in this process."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import plant
from controllers import ModelPredictive
from experiments import FlightConditions
from experiments.campaigns import campaign
from experiments.pipeline import FlightSpec, fly
from experiments.pipeline.path import flight_path_of

ROBOTS = {"bee++": plant.bee_plus_plus, "robobee": plant.robobee}
#: The most aggressive levels of the comparison's families (experiments.paths.FAMILIES).
AGGRESSIVE = [("infinity", 6.0), ("infinity", 8.0), ("waypoints", 0.25), ("waypoints", 0.35),
              ("yaw_sine", 24.0)]


def _commands_within_limits(robot, u: np.ndarray) -> float:
    """Largest excess of the commands ``u`` (K, 4) over the robot's limits, computed from the
    robot's own wrench maps, not from the MPC's constraint rows: the RoboBee's thrust and torque
    bounds; for the Bee++ also each wing's force from its actuator mapping (eq. (11))."""
    f, tau = u[:, 0], u[:, 1:4]
    ex = [np.max(-f) / robot.max_thrust, np.max(f - robot.max_thrust) / robot.max_thrust,
          np.max((np.abs(tau) - robot.max_torque) / robot.max_torque)]
    if hasattr(robot, "wing_force_max"):
        from plant.bee import direct_actuator_mapping

        us = ca.SX.sym("u", 4)
        gamma = direct_actuator_mapping(us, robot.k_f, robot.beta, robot.d1, robot.d2, robot.d3)
        F = robot.wing_force_max * np.array(
            ca.Function("gamma", [us], [gamma]).map(u.shape[0])(u.T).full()).T
        ex += [np.max(-F) / robot.wing_force_max,
               np.max(F - robot.wing_force_max) / robot.wing_force_max]
    return float(max(ex))


def _fly(robot, ctrl, fam, level, seed):
    path = flight_path_of(fam, level)
    opts = FlightSpec(robot.name, "mpc", fam, level).conditions.simulate_options(robot)
    return plant.simulate(robot, ctrl, path.reference, path.duration, seed=seed, **opts)


def _every_command_logged(log, ctrl) -> bool:
    """The MPC changes its command only on its solve steps (``mpc_rate``) and holds it over the
    steps in between; with ``m = log_rate / mpc_rate`` (2) log samples per held command, the
    logged command changes only at one phase modulo ``m``: then no command was held for less
    than ``m`` samples, and every command applied was logged."""
    m = int(round(log.info.get("log_rate", 1000.0) / ctrl.mpc_rate))
    u = log.command[np.all(np.isfinite(log.command), axis=1)]
    changed = np.flatnonzero(np.any(np.diff(u, axis=0) != 0, axis=1))
    return m >= 1 and changed.size > 0 and np.unique(changed % m).size == 1


_CONTROLLERS: dict = {}


def _controller(name: str, **kw) -> tuple:
    key = (name, tuple(sorted(kw.items())))
    if key not in _CONTROLLERS:
        robot = ROBOTS[name]()
        _CONTROLLERS[key] = (robot, ModelPredictive(robot, **kw))
    return _CONTROLLERS[key]


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(ROBOTS)), case=st.sampled_from(AGGRESSIVE),
       seed=st.integers(0, 2**16))
def test_limits_hold_on_every_step_of_aggressive_flights(name, case, seed):
    robot, ctrl = _controller(name)
    log = _fly(robot, ctrl, *case, seed)
    u = log.command[np.all(np.isfinite(log.command), axis=1)]
    assert u.shape[0] > 0.5 * log.t.size
    assert _every_command_logged(log, ctrl)
    assert _commands_within_limits(robot, u) <= 0.0
    if name == "bee++":  # the plant's own allocation produced every command exactly
        assert log.saturation_fraction() == 0.0


def test_failed_solves_fall_back_count_keep_the_limits_and_fly_the_same_compiled():
    """With three active-set iterations allowed the QP cannot converge whenever several limits
    become active: those steps apply the previous plan, the counter in the controller state goes
    up, and the limits still hold.  The compiled flight counts the same failures as the
    interpreted one (regression: CasADi's generated DAQP call aborted the whole step on a
    failed solve, so the compiled flight counted none)."""
    robot, ctrl = _controller("bee++", max_iter=3)
    path = flight_path_of("infinity", 8.0)
    k = ctrl.state_names.index("n_fallback")
    logs = [plant.simulate(robot, ctrl, path.reference, 0.6, seed=0, compile=c)
            for c in (False, True)]
    counts = [log.controller_state[:, k] for log in logs]
    solves = 0.6 * ctrl.mpc_rate
    assert 0 < counts[0][-1] < solves and np.all(np.diff(counts[0]) >= 0)
    np.testing.assert_array_equal(counts[1], counts[0])
    np.testing.assert_allclose(logs[1].position, logs[0].position, rtol=0, atol=1e-9)
    u = logs[1].command[np.all(np.isfinite(logs[1].command), axis=1)]
    assert _commands_within_limits(robot, u) <= 0.0
    # a well-posed controller does not fall back on that path; the summary carries both counts
    s = fly(FlightSpec("bee++", "mpc", "infinity", 8.0, 0))
    assert s.qp_fallbacks == 0 and s.limit_excess == 0.0


def test_weight_grid_compiles_one_block_and_each_point_is_its_baked_flight(
        monkeypatch, tmp_path, baked):
    from plant import _compiled
    from trajgen import references

    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "cache"))
    plant.clear_caches()
    before = _compiled.COMPILES[0]
    grid = {"gain.position": [0.5, 1.0, 2.0], "gain.velocity": [0.5, 2.0]}
    try:
        frame = campaign("infinity", controller="mpc", duration=0.6, grid=grid, samples=1,
                         workers=1, conditions=FlightConditions(disturbances="none"))
    finally:
        plant.clear_caches()
    assert _compiled.COMPILES[0] - before == 1
    assert len(frame) == 6 and frame["error"].isna().all()
    assert frame["rms_position"].nunique() == 6

    # one grid point flown again with its weights baked into an interpreted step
    robot = plant.bee_plus_plus()
    w0 = ModelPredictive(robot).weights
    row = frame[(frame["gain.position"] == 2.0) & (frame["gain.velocity"] == 0.5)].iloc[0]
    w = w0.replace(position=tuple(2.0 * np.asarray(w0.position)),
                   velocity=tuple(0.5 * np.asarray(w0.velocity)))
    log = plant.simulate(robot, baked(ModelPredictive(robot, weights=w)),
                         references.infinity(yaw=0.0, omega=1.0), 0.6, seed=int(row["seed"]),
                         disturbances=plant.Disturbances(), compile=False)
    from experiments import metrics

    ours = metrics.rms_position_norm(log, 0.5, float(log.t[-1]))
    assert ours == pytest.approx(row["rms_position"], rel=1e-7)


def test_campaign_on_a_local_cluster_equals_in_process():
    kw = dict(robot="robobee", controller="mpc", duration=0.6, vary={"mass": 0.1}, samples=3,
              seed=3)
    here = campaign("infinity", workers=1, **kw)
    there = campaign("infinity", workers=2, **kw)
    drop = ["wall_time", "worker"]
    assert here["error"].isna().all() and not here["crashed"].any()
    pd.testing.assert_frame_equal(here.drop(columns=drop).reset_index(drop=True),
                                  there.drop(columns=drop).reset_index(drop=True))
