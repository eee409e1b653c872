"""A third-party robot and controller fly through every tool without a package edit.

``tests/plugins/heavybee`` is a plugin *outside* the source tree: a 30 %-heavier Bee++
(``heavybee.HeavyBee``, own inertia, wing-force limits and arena model) and a hover-and-track PD
controller (``heavybee.HoverPD``, one CasADi step to the ``plant.Controller`` protocol), declared
as entry points by ``heavybee-0.1.dist-info/entry_points.txt``. Putting that folder on
``sys.path`` is what ``pip install`` does; the registry then finds them through
``importlib.metadata`` like any installed plugin.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import plant
from experiments import registry
from microflight import MicroflightError
from trajgen import references

PLUGIN_DIR = Path(__file__).resolve().parents[1] / "plugins" / "heavybee"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def heavybee(monkeypatch):
    """The plugin installed (its dist-info on sys.path) and its entry points loaded."""
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    registry.load_entry_points(force=True)
    import heavybee as module

    yield module
    for kind, name in (("robot", "heavybee"), ("controller", "hover-pd")):
        if name in (registry.robot_names() if kind == "robot" else registry.controller_names()):
            registry.unregister(kind, name)


def test_entry_points_are_found_by_importlib_metadata(heavybee):
    eps = {ep.name: ep.value for ep in metadata.entry_points(group="microflight.robots")}
    assert eps.get("heavybee") == "heavybee:ROBOT"
    assert "heavybee" in registry.robot_names() and "hover-pd" in registry.controller_names()
    robot = registry.make_robot("heavybee")
    assert isinstance(robot, heavybee.HeavyBee)
    assert robot.mass == pytest.approx(1.3 * 95e-6) and robot.short_name == "heavybee"
    # its own actuator limits, through the robot's own description of them
    from trajgen.feedforward import actuator_limits

    lim = actuator_limits(robot)
    assert lim.upper[lim.names.index("wing_force_1")] == pytest.approx(1.3 * 0.7e-3)
    assert robot.arena_disturbances().random_torque_std[0] == pytest.approx(1.3 * 3.0e-7)


@pytest.mark.integration
def test_the_plugin_robot_and_controller_fly_through_plant_simulate(heavybee):
    robot = registry.make_robot("heavybee")
    ctrl = registry.make_controller("hover-pd", robot)
    assert isinstance(ctrl, plant.Controller)
    log = plant.simulate(robot, ctrl, references.hover([0.0, 0.0, 0.15]), 1.5, seed=0,
                         disturbances=robot.arena_disturbances())
    assert not log.crashed
    assert np.linalg.norm(log.rms_position_error(t0=0.5)) < 0.05  # Bee++ cascaded: ~3 cm
    # hover thrust is the heavier weight: the mean commanded thrust is 1.3 m_bee g
    assert np.mean(log.command[log.t > 0.5, 0]) == pytest.approx(robot.mass * 9.81, rel=0.02)


def test_default_gains_for_the_plugin_class_are_the_plugins(heavybee):
    from controllers import BeeCascaded, default_gains
    from controllers.cascaded.gains import design_spec

    robot = registry.make_robot("heavybee")
    assert design_spec(robot) is heavybee.HEAVY_DESIGN
    g = default_gains(robot)
    # eq. 8 axis J theta'' = -(kq/2) theta - kw theta': natural frequency sqrt(kq / (2 J))
    assert np.sqrt(g.kq[0] / (2 * robot.inertia[0, 0])) == pytest.approx(26.0)
    assert BeeCascaded(robot).gains == g


@pytest.mark.integration
def test_compare_and_sweep_fly_the_plugin_pair_next_to_the_papers_controller(heavybee):
    from experiments import compare, sweep

    res = compare(robots=["heavybee"], controllers=["hover-pd", "cascaded"],
                  families=["waypoints"], levels={"waypoints": (2.0,)}, seeds=(0,), workers=1)
    assert set(res.pairs) == {("heavybee", "hover-pd"), ("heavybee", "cascaded")}
    errors = {p.controller: p.rms_error for p in res.points}
    assert all(0 < e < 0.10 for e in errors.values()), errors  # cm-scale, nothing crashed
    assert not any(s.crashed for s in res.summaries)
    sw = sweep(robot="heavybee", controller="hover-pd", family_name="waypoints", level=2.0,
               samples=2, vary={"mass": 0.05}, workers=1)
    assert len(sw.summaries) == 2 and not any(s.crashed for s in sw.summaries)
    masses = {dict(s.spec.perturbation)["mass"] for s in sw.summaries}
    assert len(masses) == 2  # the robot really was perturbed per sample


def test_stability_linearizes_the_plugin_closed_loop(heavybee):
    from controllers.stability import linearize_hover

    robot = registry.make_robot("heavybee")
    lin = linearize_hover(robot, registry.make_controller("hover-pd", robot), margins=False)
    assert lin.stable and lin.spectral_radius < 1
    assert lin.fixed_point_residual < 1e-9  # hover of the heavier robot is the fixed point


def test_a_robot_class_without_default_gains_is_an_explicit_error(heavybee):
    from controllers import SingleLoopAdaptive

    bare = plant.Robot(name="bare", mass=1e-4, inertia=np.eye(3) * 1e-9, controller_rate=1e3,
                       sensing=plant.Sensing())
    with pytest.raises(MicroflightError, match="no default single-loop gains for a Robot"):
        SingleLoopAdaptive(bare)
    with pytest.raises(MicroflightError, match="has no arena disturbance model"):
        bare.arena_disturbances()


def _microflight() -> list[str]:
    script = Path(sys.executable).with_name("microflight")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from experiments.cli import main; sys.exit(main())"]


@pytest.mark.integration
def test_microflight_compare_cli_flies_the_plugin(tmp_path):
    """``microflight compare --robots heavybee --controllers hover-pd --quick`` in a new process
    that finds the plugin only through its entry points."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PLUGIN_DIR), str(ROOT), env.get("PYTHONPATH", "")])
    cmd = [*_microflight(), "compare", "--robots", "heavybee",
           "--controllers", "hover-pd", "--families", "waypoints", "--quick", "--workers", "1",
           "--no-figure", "--out", str(tmp_path)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads((tmp_path / "compare.json").read_text())
    assert out["pairs"] == [["heavybee", "hover-pd"]]
    assert {f["robot"] for f in out["flights"]} == {"heavybee"} and len(out["flights"]) == 2
    helped = subprocess.run([*_microflight(), "compare", "--help"],
                            env=env, capture_output=True, text=True, timeout=120)
    assert "heavybee" in helped.stdout and "hover-pd" in helped.stdout
