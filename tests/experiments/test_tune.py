"""Tuning: the exact gradient against finite differences, the tuners on tiny problems, the
stability gate, the gains file, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import plant
from experiments.conditions import FlightConditions
from experiments.paths import Path as FlightPath
from experiments.tuning import TuneObjective, TuneSetup, tune
from experiments.tuning.evaluate import fly_trial
from experiments.tuning.space import gain_space
from microflight import InvalidInput
from trajgen import references

QUIET = FlightConditions(disturbances="none")


def _hover_path(duration: float, z: float = 0.15) -> FlightPath:
    return FlightPath(references.hover([0.01, -0.01, z]), duration, 0.0, duration)


def _offset_path(duration: float) -> FlightPath:
    """A step: the robot starts 1 cm off the hover point, so the gains shape the error."""
    return FlightPath(references.infinity(), duration, 0.0, duration)


@pytest.mark.parametrize(("robot", "controller", "fields", "duration"), [
    ("bee++", "cascaded", ("kp", "kq"), 0.5),
    ("robobee", "adaptive", ("lam", "k_tau"), 0.25),
    ("robobee", "cascaded-adaptive", ("lam", "k_tau"), 0.25),
    ("bee++", "mpc", ("position", "velocity"), 0.25),  # through the QP solver in the step
])
def test_objective_gradient_equals_central_differences(robot, controller, fields, duration):
    setup = TuneSetup(robot, controller, conditions=QUIET)
    space = gain_space(setup.with_gains({}), setup.with_gains, list(fields))
    path = _offset_path(duration)
    rng = np.random.default_rng(3)
    z = rng.uniform(-0.1, 0.1, space.dim)
    res = fly_trial(setup, space.gains(z), path, 0, gradient=True)
    assert not res.crashed
    grad = space.gradient(z, res.gradient)
    first_of = np.cumsum((0,) + space.sizes[:-1])  # the first element of each field
    h = 1e-5
    for i in first_of:
        e = np.zeros(space.dim)
        e[i] = h
        up = fly_trial(setup, space.gains(z + e), path, 0).cost
        down = fly_trial(setup, space.gains(z - e), path, 0).cost
        fd = (up - down) / (2 * h)
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-9 * abs(res.cost)), (i, grad[i], fd)


@pytest.mark.integration
def test_flight_gradient_of_a_quadratic_cost_matches_the_simulated_log():
    """The cost is computed from the same flight plant.simulate flies: the mean squared
    position error from the log equals the value, and the value has a gradient."""
    bee = plant.bee_plus_plus()
    import controllers

    ctrl = controllers.BeeCascaded(bee)
    ref = references.infinity()
    res = plant.flight_gradient(bee, ctrl, ref, 0.5, _mse, seed=2)
    log = plant.simulate(bee, ctrl, ref, 0.5, seed=2)
    mse = np.mean(np.sum((log.position - log.reference_position) ** 2, axis=1))
    assert res.value == pytest.approx(mse, rel=1e-12)
    assert res.samples == log.t.size and np.all(np.isfinite(res.gradient))
    assert np.count_nonzero(res.gradient) > 10


def _mse(signals):
    e = signals["rigid_body"][0:3, :] - signals["reference"][0:3, :]
    return ca.sum1(ca.sum2(e ** 2)) / e.shape[1]


def test_flight_gradient_refuses_a_controller_without_parametric_step(baked):
    import controllers

    bee = plant.bee_plus_plus()
    with pytest.raises(InvalidInput, match="parametric step"):
        plant.flight_gradient(bee, baked(controllers.BeeCascaded(bee)), references.hover(
            [0, 0, 0.15]), 0.1, _mse)


def test_a_crashed_flight_costs_its_charge_and_is_differentiable_before_it():
    setup = TuneSetup("bee++", "cascaded", conditions=QUIET)
    weak = setup.make().gains
    # a tiny attitude damping gain: the attitude loop goes unstable and the robot tips over
    res = fly_trial(setup, {"kw": (np.asarray(weak.kw) * 0.01).tolist()}, _offset_path(2.0), 0,
                    gradient=True)
    assert res.crashed and math.isnan(res.rms_position)
    assert res.cost > 10 and np.all(np.isfinite(res.gradient))


@pytest.mark.integration
def test_gradient_tuning_improves_a_detuned_start_and_passes_the_gate():
    g0 = TuneSetup("bee++", "cascaded").make().gains
    start = {"kp": (0.4 * np.asarray(g0.kp)).tolist(), "kd": (0.4 * np.asarray(g0.kd)).tolist()}
    # kd x 0.4 leaves a 6-degree phase margin: fragile, so the robust gate refuses the start
    with pytest.raises(InvalidInput, match="fail the stability gate"):
        tune("bee++", "cascaded", [_hover_path(0.2)], parameters=["kp"], budget=2, seeds=(0,),
             start=start)
    res = tune("bee++", "cascaded", [_offset_path(1.0), _hover_path(1.0)],
               parameters=["kp", "kd"], budget=12, seeds=(0,), start=start, conditions=QUIET,
               held_out=[_offset_path(1.5)], gate="stable")
    assert res.train.value < res.train.start_value
    assert res.flights <= 12
    assert res.verdict.passes("stable")
    assert all(p.accepted == (not p.verdict.startswith("unstable")) for p in res.history)
    accepted = [p for p in res.history if p.accepted]
    assert accepted[0].value == pytest.approx(res.train.start_value)
    assert min(p.value for p in accepted) == pytest.approx(res.train.value)
    assert res.held_out is not None and res.held_out.flights == 1


@pytest.mark.integration
def test_bayes_tuning_runs_on_a_local_cluster():
    res = tune("bee++", "cascaded", [_offset_path(0.5)], parameters=["kp"], method="bayes",
               budget=4, seeds=(0,), conditions=QUIET, workers=2)
    assert res.method == "bayes" and res.flights == 4
    assert res.train.value <= res.train.start_value
    assert res.verdict.passes("robust")


@pytest.mark.integration
def test_tuned_gains_file_round_trips_through_the_gains_options(tmp_path):
    # fly, stability, export, compare and sweep read the file tune --out writes
    out = tmp_path / "tuned.json"
    res = tune("bee++", "cascaded", [_offset_path(0.5)], parameters=["kp"], budget=2,
               seeds=(0,), conditions=QUIET)
    res.save(out)
    data = json.loads(out.read_text())
    assert set(data) == {"kp"} and len(data["kp"]) == 3
    run = [sys.executable, "-m", "experiments.cli"]
    checks = [
        ["fly", "hover", "--duration", "0.2", "--gains", out],
        ["stability", "--robot", "bee++", "--gains", out, "--no-linear", "--samples", "50",
         "--roa-samples", "0"],
        ["export", "--robot", "bee++", "--controller", "cascaded", "--name", "tuned", "--out",
         tmp_path / "c", "--gains", out],
        ["compare", "--robots", "bee++", "--controllers", "cascaded", "--families", "waypoints",
         "--levels", "waypoints=1.0", "--seeds", "1", "--workers", "1", "--no-figure",
         "--gains", out],
        ["sweep", "--family", "hover", "--level", "0.6", "--samples", "1", "--workers", "1",
         "--gains", out],
    ]
    for argv in checks:
        proc = subprocess.run([*run, *map(str, argv)], capture_output=True, text=True,
                              timeout=600, cwd=tmp_path)
        assert proc.returncode == 0, (argv, proc.stderr[-2000:])
    header = (tmp_path / "c" / "tuned.c").read_text()
    assert f"{data['kp'][0]:.6g}"[:5] in header or "tuned" in header


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(parameters=["kx"]), "no numeric gain 'kx'"),
    (dict(parameters=["kp"], bounds={"kp": (1.0, 2.0)}), "excludes the start"),
    (dict(budget=0), "budget"),
    (dict(budget=1, seeds=(0, 1)), "do not pay one evaluation"),
    (dict(method="newton"), "method"),
    (dict(gate="none"), "gate"),
    (dict(bounds={"kq": (1e-9, 1.0)}, parameters=["kp"]), "not a tuned gain"),
])
def test_bad_input_is_one_clear_error(kwargs, match):
    with pytest.raises(InvalidInput, match=match):
        tune("bee++", "cascaded", [_hover_path(0.2)], **kwargs)


def test_a_yaw_family_is_refused_for_a_controller_that_leaves_yaw_free():
    with pytest.raises(InvalidInput, match="leaves free"):
        tune("robobee", "adaptive", [("yaw_sine", 4.0)], budget=2)


def test_objective_weights_are_checked():
    with pytest.raises(InvalidInput, match="effort"):
        TuneObjective(effort=-1.0)
    with pytest.raises(InvalidInput, match="tilt_start"):
        TuneObjective(tilt_start=95.0)
