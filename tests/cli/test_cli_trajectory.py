"""``microflight trajectory``: limits that fixed times cannot meet, bounds and norm limits
held, the fastest feasible search bounded in time, waypoint files named by file and line,
trajectory files of another version, the figure's units.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from _cli import (
    _env,
    _load,
    _write,
    cli,
    np_all_le,
    one_line_error,
)

WP6 = "0,0,0.15; 0.1,0.05,0.2; 0.2,0,0.15; 0.1,-0.05,0.1; 0,0,0.15; 0.05,0.05,0.15"
WP6_ARRAY = [[0, 0, 0.15], [0.1, 0.05, 0.2], [0.2, 0, 0.15], [0.1, -0.05, 0.1], [0, 0, 0.15],
             [0.05, 0.05, 0.15]]


@pytest.mark.integration
def test_a_limit_fixed_times_cannot_meet_is_refused(tmp_path):
    proc = cli("trajectory", "--waypoints", "0,0,0; 0.1,0,0; 0.2,0,0", "--times", "0,0.5,1",
               "--a-max", "0.1")
    one_line_error(proc, "--a-max: the timing is fixed by --times")
    wp = tmp_path / "wp.json"
    wp.write_text('{"waypoints": [[0, 0, 0], [0.1, 0, 0]], "times": [0, 1]}')
    one_line_error(cli("trajectory", "--waypoints", wp, "--v-max", "0.5"), "--v-max:")


@pytest.mark.integration
def test_bounds_and_norm_limits_all_hold(tmp_path):
    """M3: bounds infeasible on the allocated times stretch them, peaks per axis next to the
    bounds; M2: --a-max (a norm) holds together with --bounds."""
    import trajgen

    out = tmp_path / "t.json"
    proc = cli("trajectory", "--waypoints", WP6, "--v-max", "0.15", "--bounds", "v=0.15,a=0.5",
               "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "times stretched" in proc.stdout
    assert "(bound 0.15 per axis: met)" in proc.stdout
    assert "(bound 0.5 per axis: met)" in proc.stdout
    traj = _load(out)
    assert np_all_le(trajgen.max_abs_derivative(traj, 1), 0.15)
    assert np_all_le(trajgen.max_abs_derivative(traj, 2), 0.5)
    assert trajgen.max_norm_derivative(traj, 1) <= 0.15 * (1 + 1e-6)

    proc = cli("trajectory", "--waypoints", WP6, "--a-max", "0.05", "--bounds", "v=0.15,a=0.5",
               "--out", out)
    assert proc.returncode == 0, proc.stderr
    traj = _load(out)
    assert trajgen.max_norm_derivative(traj, 2) <= 0.05 * (1 + 1e-6)
    assert np_all_le(trajgen.max_abs_derivative(traj, 1), 0.15)


@pytest.mark.integration
def test_fastest_feasible_is_bounded_in_time_with_a_clear_answer():
    """M6: six Bee++ waypoints took > 12 min; a time limit ends it with what is known."""
    import plant
    import trajgen
    from trajgen.fastest_feasible import TimeLimitError

    with pytest.raises(TimeLimitError, match="no answer within 1 s") as info:
        trajgen.fastest_feasible(WP6_ARRAY, plant.bee_plus_plus(), time_limit=1.0)
    assert len(info.value.bracket) == 2


@pytest.mark.integration
def test_fastest_feasible_stops_on_ctrl_c(tmp_path):
    script = tmp_path / "ff.py"
    script.write_text(
        "import plant, trajgen\n"
        "try:\n"
        f"    trajgen.fastest_feasible({WP6_ARRAY}, plant.bee_plus_plus(), time_limit=None)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted')\n")
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True, env=_env())
    time.sleep(5.0)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert out.strip() == "interrupted"


@pytest.mark.integration
@pytest.mark.parametrize("make, needle", [
    (lambda d: ["--times", "0,1,1", "--waypoints", "0,0,0.1; 0.1,0,0.1; 0.2,0,0.1"],
     "--times: must be strictly increasing, but time 3 (1 s) <= time 2 (1 s)"),
    (lambda d: ["--waypoints="], "--waypoints: empty"),
    (lambda d: ["--waypoints", _write(d, "e.csv", "")], "e.csv holds no waypoints"),
    (lambda d: ["--waypoints", _write(d, "c.csv", "0\n1\n")], "c.csv: 1 column; waypoints are"),
    (lambda d: ["--waypoints", _write(d, "r.json", "[[0, 0, 0], [1, 2]]")],
     "r.json, row 2: 2 values, but row 1 has 3"),
    (lambda d: ["--waypoints", _write(d, "b.csv", "0,0,0.1\n\n0.1,zz,0.1\n")],
     "b.csv, line 3: 'zz' is not a number"),
    (lambda d: ["--waypoints", _write(d, "j.json", "[[0, 0, 0],\n [1, 2, 3")],
     "j.json, line 2: not valid JSON"),
    (lambda d: ["--waypoints", "0,0,0,0,0; 1,1,1,1,1"], "5 columns; waypoints are x,y,z"),
    (lambda d: ["--waypoints", "0,0; 1,1"], "2 columns"),
    (lambda d: ["--times=-5,-4,-3", "--waypoints", "0,0,0.1; 0.1,0,0.1; 0.2,0,0.1"],
     "--times: starts at -5 s"),
    (lambda d: ["--waypoints", d], "is a folder, not a waypoint file"),
])
def test_waypoint_errors_name_the_file_and_line(make, needle, tmp_path):
    line = one_line_error(cli("trajectory", *make(tmp_path)), needle)
    assert "array(" not in line and "np.float64" not in line  # no NumPy reprs


@pytest.mark.integration
def test_header_row_accepted_and_outside_the_arena_warned(tmp_path):
    csv = _write(tmp_path, "h.csv", "x,y,z\n0,0,0.15\n0.1,0,0.15\n")
    proc = cli("trajectory", "--waypoints", csv)
    assert proc.returncode == 0 and proc.stderr == ""
    proc = cli("trajectory", "--waypoints", "0,0,0.15; 10,0,0.15")
    assert proc.returncode == 0
    assert "warning: waypoint 2 [10.0, 0.0, 0.15] m lies outside the arena" in proc.stderr


@pytest.mark.integration
def test_trajectory_file_of_an_unknown_version_is_refused(tmp_path):
    import json

    import trajgen
    from microflight import MicroflightError

    traj = trajgen.min_snap([[0, 0, 0.15], [0.1, 0, 0.15]], [0.0, 1.0])
    good = tmp_path / "t.json"
    traj.save(good)
    assert trajgen.PiecewisePolynomial.load(good).dim == 3
    data = json.loads(good.read_text())
    data["format"] = "microflight.PiecewisePolynomial/99"
    bad = _write(tmp_path, "v99.json", json.dumps(data))
    with pytest.raises(MicroflightError, match="not a trajectory format this version reads"):
        trajgen.PiecewisePolynomial.load(bad)
    one_line_error(cli("fly", "--trajectory", bad), "PiecewisePolynomial/99")
    # times before 0: refused up front instead of a negative duration later
    early = tmp_path / "early.json"
    traj.shifted(-5.0).save(early)
    one_line_error(cli("fly", "--trajectory", early), "starts at t = -5 s")


def test_trajectory_figure_units_and_yaw_on_its_own_axis():
    import matplotlib

    matplotlib.use("Agg")
    import numpy as np

    import trajgen

    wp = np.array([[0, 0, 0.15, 0.0], [0.1, 0, 0.15, 1.0], [0.2, 0.05, 0.15, 0.5]])
    fig = trajgen.min_snap(wp, [0.0, 1.0, 2.0]).plot()
    labels = [a.get_ylabel() for a in fig.axes]
    assert "velocity (m/s)" in labels and "acceleration (m/s^2)" in labels
    assert "yaw (rad/s)" in labels  # yaw on a twin axis with its own unit
    for a in fig.axes:
        names = [ln.get_label() for ln in a.get_lines()]
        assert not ("yaw" in names and "x" in names)  # never on the x/y/z axes
