"""The parametric step of the single-loop and cascaded adaptive controllers (``plant.protocol``).

The property that matters: one parametric step -- built, and compiled, once per structure --
serves every gain point and every nominal robot.  The truth it is checked against is the
ordinary ``step_function`` (the definition the C export and the stability tools use) of a
controller built with those gains, and flights through the simulator's non-parametric path.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import plant
from controllers import CascadedAdaptive, SingleLoopAdaptive
from controllers.single_loop.gains import SingleLoopGains
from controllers.single_loop.parametric import LAYOUT, unpack
from plant import signals as sg

CLASSES = (SingleLoopAdaptive, CascadedAdaptive)
ROBOTS = {"robobee": plant.robobee, "bee++": plant.bee_plus_plus}


def _samples(rng, ctrl, n=20):
    """``n`` realistic ``(xc, y, r)``: near hover, unit quaternion, estimates near zero."""
    out = []
    for _ in range(n):
        q = np.array([1.0, *(0.1 * rng.standard_normal(3))])
        y = np.zeros(sg.MEAS_DIM)
        y[sg.MEAS_POS] = 0.01 * rng.standard_normal(3) + [0.0, 0.0, 0.05]
        y[sg.MEAS_VEL] = 0.1 * rng.standard_normal(3)
        y[sg.MEAS_ACC] = 0.5 * rng.standard_normal(3)
        y[sg.MEAS_QUAT] = q / np.linalg.norm(q)
        y[sg.MEAS_OMEGA] = 2.0 * rng.standard_normal(3)
        r = 0.01 * rng.standard_normal(sg.REF_DIM)
        r[sg.REF_POS] += [0.0, 0.0, 0.05]
        xc = ctrl.initial_state(y, r)
        xc = xc + 1e-3 * np.abs(xc).max() * rng.standard_normal(xc.size)
        out.append((xc, y, r))
    return out


def _eval(f, *args):
    return [np.asarray(v, dtype=float).ravel() for v in f(*args)]


def _same(a, b):
    for x, z in zip(a, b, strict=True):
        np.testing.assert_allclose(x, z, rtol=1e-12, atol=0)


def _changed_gains(g: SingleLoopGains, rng) -> SingleLoopGains:
    """Every numeric field moved: factors in [0.7, 1.4], offsets on the initial estimates."""
    f = lambda x: np.asarray(x) * rng.uniform(0.7, 1.4, np.shape(x))  # noqa: E731
    return dataclasses.replace(
        g, lam=f(g.lam), Lam=f(g.Lam), k_gamma=float(f(g.k_gamma)), k_tau=f(g.k_tau),
        thrust_lag=float(f(g.thrust_lag)), upsilon=f(g.upsilon), delta=f(g.delta),
        psi=f(g.psi), a0=np.array([0.3, 0.01, -0.02]), tau_o0=np.array([1e-8, -2e-8, 5e-9]),
        min_thrust=float(f(g.min_thrust)))


def test_the_vector_holds_every_numeric_gain_field_and_the_nominal_model():
    robot = plant.robobee()
    c = SingleLoopAdaptive(robot)
    numeric = [f.name for f in dataclasses.fields(SingleLoopGains)
               if not isinstance(getattr(c.gains, f.name), str)]
    assert [name for name, _ in LAYOUT[3:]] == numeric  # the dataclass order, none left out
    k = unpack(ca.DM(c.parameter_vector()), LAYOUT)
    assert float(k["mass"]) == robot.mass
    np.testing.assert_array_equal(np.asarray(k["inertia"]), robot.inertia)
    assert float(k["max_thrust"]) == robot.max_thrust
    for name in numeric:
        np.testing.assert_array_equal(np.asarray(k[name]).ravel(),
                                      np.atleast_1d(getattr(c.gains, name)))
    cas = CascadedAdaptive(robot)
    f = cas.factors
    assert cas.parameter_vector().size == c.parameter_vector().size + 3 == 40
    np.testing.assert_array_equal(cas.parameter_vector()[-3:], [f.tilt_rate, f.k_d, f.k_p])


def test_structure_keys_separate_what_changes_the_step():
    robot = plant.robobee()
    a, b = SingleLoopAdaptive(robot), SingleLoopAdaptive(robot, gains=_changed_gains(
        SingleLoopAdaptive(robot).gains, np.random.default_rng(1)))
    assert a.structure_key() == b.structure_key()
    assert a.parametric_step_function() is b.parametric_step_function()  # built once
    keys = {cls(robot, adaptive=ad, rate=rate).structure_key()
            for cls in CLASSES for ad in (True, False) for rate in (1e4, 5e3)}
    assert len(keys) == 8


@pytest.mark.parametrize("adaptive", [True, False])
@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_parametric_step_is_the_step_at_every_gain_point(cls, robot_name, adaptive):
    rng = np.random.default_rng(7)
    robot = ROBOTS[robot_name]()
    ctrl = cls(robot, adaptive=adaptive)
    step = ctrl.parametric_step_function()
    samples = _samples(rng, ctrl)
    for xc, y, r in samples:  # at its own numbers
        _same(_eval(step, xc, y, r, ctrl.parameter_vector()), _eval(ctrl.step_function(), xc, y, r))
    # Other gains, and a heavier robot with another inertia: the original controller's
    # parametric step fed the new controller's numbers is the new controller's step.
    heavy = dataclasses.replace(robot, mass=1.3 * robot.mass,
                                inertia=robot.inertia @ np.diag([1.2, 0.8, 1.1]))
    others = [cls(robot, gains=_changed_gains(ctrl.gains, rng), adaptive=adaptive),
              cls(heavy, adaptive=adaptive)]
    for other in others:
        assert other.structure_key() == ctrl.structure_key()
        pc = other.parameter_vector()
        assert not np.allclose(pc, ctrl.parameter_vector())
        moved = 0
        for xc, y, r in samples:
            ours = _eval(step, xc, y, r, pc)
            _same(ours, _eval(other.step_function(), xc, y, r))
            moved += not np.allclose(ours[1], _eval(ctrl.step_function(), xc, y, r)[1])
        assert moved == len(samples)  # the numbers do change the command


@pytest.mark.integration
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_flight_with_changed_gains_is_the_step_function_flight(cls, baked):
    from trajgen import references

    robot = plant.robobee()
    nominal = cls(robot)
    g = nominal.gains
    ctrl = cls(robot, gains=g.replace(lam=g.lam * 1.25, k_tau=g.k_tau * 0.8, psi=g.psi * 1.5))
    ref = references.hover([0.0, 0.0, 0.05])
    log = plant.simulate(robot, ctrl, ref, 1.0, seed=0, compile=False)
    flat = plant.simulate(robot, baked(ctrl), ref, 1.0, seed=0, compile=False)
    assert not log.crashed and not flat.crashed
    np.testing.assert_allclose(log.position, flat.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.quaternion, flat.quaternion, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.angular_velocity, flat.angular_velocity, rtol=0, atol=1e-10)
    # and the gains did change the flight
    other = plant.simulate(robot, nominal, ref, 1.0, seed=0, compile=False)
    assert np.max(np.abs(other.position - log.position)) > 1e-6


@pytest.mark.integration
def test_adaptive_gain_grid_compiles_exactly_one_block(monkeypatch, tmp_path, baked):
    from experiments import FlightConditions, campaign, metrics
    from experiments.paths import FAMILIES
    from plant import _compiled

    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "cache"))
    plant.clear_caches()  # nothing built or loaded: the next flight builds (and compiles) again
    before = _compiled.COMPILES[0]
    grid = {"gain.lam": [0.8, 1.25], "gain.k_tau": [1.0, 1.2]}
    try:
        frame = campaign("infinity", robot="robobee", controller="adaptive", duration=0.6,
                         grid=grid, samples=1, workers=1,
                         conditions=FlightConditions(disturbances="none"))
    finally:
        plant.clear_caches()  # forget the libraries of the temporary cache
    assert _compiled.COMPILES[0] - before == 1
    assert len(frame) == 4 and frame["error"].isna().all() and not frame["crashed"].any()
    assert frame["rms_position"].nunique() == 4

    # One grid point, independently: its gains baked into an interpreted step.
    robot = plant.robobee()
    g = SingleLoopAdaptive(robot).gains
    row = frame[(frame["gain.lam"] == 0.8) & (frame["gain.k_tau"] == 1.2)].iloc[0]
    ctrl = SingleLoopAdaptive(robot, gains=g.replace(lam=g.lam * 0.8, k_tau=g.k_tau * 1.2))
    path = FAMILIES["infinity"].build(1.0)
    log = plant.simulate(robot, baked(ctrl), path.reference, 0.6, seed=int(row["seed"]),
                         disturbances=plant.Disturbances(), compile=False)
    ours = metrics.rms_position_norm(log, path.t0, float(log.t[-1]))
    assert ours == pytest.approx(row["rms_position"], rel=1e-9)
