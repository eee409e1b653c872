"""``microflight compare``: one's own trajectory flown faster and faster, nothing to fly
refused, latency, gains and wind changing the flights, titles that name everything.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import pytest
from _cli import (
    _fake_compare_result,
    _write,
    cli,
    one_line_error,
)


@pytest.mark.integration
def test_compare_flies_ones_own_trajectory_faster_and_faster(tmp_path):
    """M9: `compare --trajectory FILE --speeds`: time scaling by s multiplies the peak
    acceleration by s^2 (independent truth: the chain rule)."""
    import json

    traj = tmp_path / "own.json"
    assert cli("trajectory", "--waypoints", "0,0,0.15; 0.05,0,0.15", "--times", "0,1", "--out",
               traj).returncode == 0
    proc = cli("compare", "--trajectory", traj, "--speeds", "1,3", "--robots", "bee++",
               "--controllers", "cascaded", "--seeds", "1", "--workers", "1", "--no-figure",
               "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    points = json.loads((tmp_path / "out" / "compare.json").read_text())["points"]
    assert sorted(p["level"] for p in points) == [1.0, 3.0]
    assert {p["family"] for p in points} == {"trajectory"}
    slow, fast = sorted(points, key=lambda p: p["level"])
    assert fast["aggressiveness"] / slow["aggressiveness"] == pytest.approx(9.0, rel=0.02)
    one_line_error(cli("compare", "--speeds", "1,2", cwd=tmp_path), "--speeds: give --trajectory")


def test_trajectory_family_is_time_scaling():
    import numpy as np

    import trajgen
    from experiments.paths import TRAJECTORY_PAD, trajectory_family

    traj = trajgen.minimum_derivative(np.array([[0, 0, 0.15], [0.05, 0.02, 0.15]]), [0.0, 2.0])
    fam = trajectory_family(traj, speeds=(1, 2))
    p1, p2 = fam.build(1.0), fam.build(2.0)
    assert p1.duration == p2.duration == pytest.approx(2 * TRAJECTORY_PAD + 2.0)
    s = np.linspace(0, 1, 7)
    np.testing.assert_allclose(p2.reference(TRAJECTORY_PAD + s), traj(2 * s), atol=1e-12)
    np.testing.assert_allclose(p2.reference(TRAJECTORY_PAD + s, derivative=1),
                               2 * traj(2 * s, derivative=1), atol=1e-12)


@pytest.mark.integration
def test_compare_with_nothing_to_fly_is_refused(tmp_path):
    proc = cli("compare", "--robots", "bee++", "--controllers", "adaptive", "--families",
               "yaw_sine", "--seeds", "1", cwd=tmp_path)
    one_line_error(proc, "nothing to fly")


@pytest.mark.integration
def test_compare_latency_replaces_the_robots_latency():
    from experiments.compare import _latency_parameters
    from experiments.pipeline import apply_parameters
    from experiments.registry import make_robot

    # a set value, not a factor on the nominal latency: the very number asked for
    changed = apply_parameters(make_robot("robobee"), _latency_parameters(0.03))
    assert changed.sensing.latency == 0.03
    assert make_robot("robobee").sensing.latency != pytest.approx(0.03)
    assert "--latency MS" in cli("compare", "--help").stdout


@pytest.mark.integration
def test_compare_gains_and_wind_change_the_flights(tmp_path):
    """compare --gains FILE / --wind: each controller takes the file's section of its
    own gain fields (a `stability` file: BeeCascadedGains at the top, SingleLoopGains under
    "single_loop"), the wind blows on every flight; both change what is flown."""
    import json

    def run(name, *extra):
        out = tmp_path / name
        proc = cli("compare", "--quick", "--robots", "bee++", "--controllers", "cascaded",
                   "adaptive", "--families", "waypoints", "--ideal", "--disturbances", "none",
                   "--workers", "1", "--no-figure", "--out", out, *extra)
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stderr
        flights = json.loads((out / "compare.json").read_text())["flights"]
        return proc, {(f["controller"], f["level"]): f for f in flights}

    _, base = run("base")
    # softer position gains (cascaded) and slower lateral poles (s + 4)^3 (adaptive)
    gains = _write(tmp_path, "gains.json", json.dumps(
        {"kp": [0.002, 0.002, 0.002], "single_loop": {"lam": [12.0, 48.0, 64.0]}}))
    proc, tuned = run("gains", "--gains", gains)
    assert "cascaded (kp)" in proc.stderr and "adaptive (lam)" in proc.stderr
    _, windy = run("wind", "--wind", "0.3,0,0")
    assert base.keys() == tuned.keys() == windy.keys() and len(base) == 4
    for c in ("cascaded", "adaptive"):
        rows = [k for k in base if k[0] == c]
        assert all(base[k]["gains"] == {} and base[k]["wind"] is None for k in rows)
        assert all(set(tuned[k]["gains"]) == ({"kp"} if c == "cascaded" else {"lam"})
                   for k in rows)
        # the same flights with other gains: a different error (> 20 % apart somewhere)
        assert max(abs(tuned[k]["rms_position"] / base[k]["rms_position"] - 1) for k in rows) > 0.2
        # a 0.3 m/s wind through the body drag: far larger errors than still air
        assert all(windy[k]["wind"] == [0.3, 0.0, 0.0] for k in rows)
        assert all(windy[k]["rms_position"] > 5 * base[k]["rms_position"] for k in rows)
    one_line_error(cli("compare", "--quick", "--controllers", "adaptive", "--gains",
                       _write(tmp_path, "c.json", '{"kp": 0.003}')), "no section")
    one_line_error(cli("compare", "--wind", "1,2"), "--wind:")
    helped = cli("compare", "--help").stdout
    assert "--gains FILE" in helped and "--wind VX,VY,VZ" in helped


@pytest.mark.integration
def test_flight_and_compare_titles_name_everything_and_fit():
    import matplotlib

    matplotlib.use("Agg")
    import plant
    from controllers import BeeCascaded
    from experiments.figures import plot_attitude, plot_compare, plot_path_3d
    from trajgen import references as R

    robot = plant.bee_plus_plus()
    log = plant.simulate(robot, BeeCascaded(robot), R.hover((0, 0, 0.15)), 0.05, seed=3,
                         compile=False)
    for fig in (plot_path_3d(log, title="hover, seed 3"), plot_attitude(log, title="seed 3")):
        title = fig.axes[0].get_title()
        assert "Bee++ / BeeCascaded" in title and "seed 3" in title
    fig = plot_compare(_fake_compare_result())
    fig.canvas.draw()
    box = fig._suptitle.get_window_extent()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1  # not clipped
