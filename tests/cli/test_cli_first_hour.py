"""The first hour of a new user: every command answers in one line, never a traceback.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
and checks the exit status, that stderr has no traceback, and the one-line message.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import microflight

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def cli(*argv, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """Run ``microflight ARGV`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "experiments.cli", *map(str, argv)],
                          capture_output=True, text=True, cwd=cwd, env=_env(), timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess, needle: str, status: int = 2) -> str:
    """Assert a one-line error containing ``needle`` and exit ``status``; return the line."""
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0], lines[0]
    return lines[0]


def test_version():
    proc = cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"microflight {microflight.__version__}"


@pytest.mark.integration
def test_ctrl_c_is_one_line_exit_130_at_once(tmp_path):
    """M1: Ctrl-C in a multi-process `reproduce` stops at once (workers ended, not awaited)."""
    # stderr to a file, and wait for the process itself: a C compiler started by a worker for a
    # first-time build may hold an inherited pipe open after the command has returned
    log = tmp_path / "stderr.txt"
    with log.open("w") as f:
        p = subprocess.Popen([sys.executable, "-m", "experiments.cli", "reproduce", "--workers",
                              "2"], stdout=subprocess.DEVNULL, stderr=f, cwd=tmp_path,
                             env=_env())
        time.sleep(4.0)
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
    err = log.read_text()
    assert p.returncode == 130, err
    assert "Traceback" not in err
    assert [ln for ln in err.splitlines() if ln.strip()] == ["microflight reproduce: interrupted"]


def test_other_exceptions_are_bugs_with_a_traceback(monkeypatch, capsys):
    """Only MicroflightError is a user's error; a library bug must show as one."""
    import experiments.cli.fly as fly
    from experiments.cli import main

    def boom(args):
        raise ValueError("a bug, not the user's fault")

    monkeypatch.setattr(fly, "run", boom)
    with pytest.raises(ValueError, match="a bug"):
        main(["fly", "hover"])


def _limit_memory(limit_bytes: int = 3 << 30):
    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))
    return apply


@pytest.mark.integration
def test_stability_of_a_loop_too_slow_to_analyse_is_one_line_under_a_memory_limit(tmp_path):
    """H1: positive, finite gains with almost no damping once needed ~1e8 RK4 steps (23 GB)."""
    gains = tmp_path / "g.json"
    gains.write_text('{"kq": [4.5e-6, 4.5e-6, 4.6e-6], "kw": 1e-12}')
    proc = subprocess.run([sys.executable, "-m", "experiments.cli", "stability", "--robot",
                           "bee++", "--gains", str(gains), "--samples", "20"],
                          capture_output=True, text=True, env=_env(), timeout=120,
                          preexec_fn=_limit_memory())
    one_line_error(proc, "too slow to analyse")
    assert "bad_alloc" not in proc.stderr


def test_step_cap_in_the_api():
    import numpy as np

    from controllers.stability import TooSlowToAnalyse, simulate_attitude_error

    J = np.diag([2.5e-9, 2.5e-9, 4e-9])
    x0 = np.array([[np.cos(0.5), np.sin(0.5), 0, 0, 0, 0, 0]])
    with pytest.raises(TooSlowToAnalyse, match="too slow to analyse"):
        simulate_attitude_error(J, [4.5e-6] * 3, [1e-12] * 3, x0)
    # an explicit horizon within the cap still runs
    sim = simulate_attitude_error(J, [4.5e-6] * 3, [1e-12] * 3, x0, dt=1e-3, duration=0.5)
    assert sim.x_final.shape == (1, 7)


@pytest.mark.integration
def test_a_command_far_beyond_the_actuators_is_reported_as_saturation(tmp_path):
    """H2 (flight metrics): a 2-ms segment commands ~1e5 x the torque limit; the printout must
    say so instead of an RMS torque command of 1e20 uN m and "saturated 0.0 %"."""
    traj = tmp_path / "short.json"
    proc = cli("trajectory", "--waypoints", "0,0,0.15; 0.01,0,0.15; 0.1,0,0.15", "--times",
               "0,0.002,1.5", "--out", traj)
    assert proc.returncode == 0, proc.stderr
    proc = cli("fly", "--trajectory", traj, "--duration", "0.3")
    assert proc.returncode == 0, proc.stderr
    peak = next(ln for ln in proc.stdout.splitlines() if "peak torque cmd" in ln)
    ratio = float(peak.split()[3])
    assert ratio > 1e3 and "beyond the actuators, saturated" in peak
    sat = next(ln for ln in proc.stdout.splitlines() if ln.strip().startswith("saturated"))
    assert " 0 %" not in sat and "0.0 %" not in sat
    assert "RMS command" not in proc.stdout  # the unphysical RMS of the command is not printed


def test_command_excess_against_a_hand_made_log():
    from types import SimpleNamespace

    import numpy as np

    from experiments.metrics import command_excess

    t = np.linspace(0, 1, 5)
    cmd = np.zeros((5, 4))
    cmd[3, 2] = -6.0  # axis 2, five times its limit, at t = 0.75
    cmd[1, 1] = 1.5
    log = SimpleNamespace(t=t, command=cmd)
    robot = SimpleNamespace(max_torque=np.array([1.0, 1.2, 0.5]))
    ex = command_excess(log, robot)
    assert (ex.axis, ex.t, ex.ratio, ex.limit) == (1, 0.75, 5.0, 1.2)


WP6 = "0,0,0.15; 0.1,0.05,0.2; 0.2,0,0.15; 0.1,-0.05,0.1; 0,0,0.15; 0.05,0.05,0.15"


def _load(path):
    import trajgen

    return trajgen.PiecewisePolynomial.load(path)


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


def np_all_le(values, bound) -> bool:
    return all(v <= bound * (1 + 1e-6) for v in values)


@pytest.mark.integration
@pytest.mark.parametrize("argv, needle", [
    (["trajectory", "--out", "{file}/x.json"], "--out: cannot write"),
    (["trajectory", "--plot", "{file}/x.png"], "--plot: cannot write"),
    (["sweep", "--samples", "2", "--json", "{file}/s.json"], "--json: cannot write"),
    (["reproduce", "--figures", "{file}/figs"], "--figures: cannot write"),
    (["compare", "--quick", "--out", "{file}"], "--out: "),
    (["fly", "hover", "--duration", "0.2", "--plot", "{file}/p.png"], "--plot: cannot write"),
    (["stability", "--plot", "{file}/m.png"], "--plot: cannot write"),
])
def test_output_paths_are_checked_first_in_one_line(argv, needle, tmp_path):
    """M4/M5: an output path under an existing file fails at once, before any flight."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    proc = cli(*[a.replace("{file}", str(blocker)) for a in argv], cwd=tmp_path, timeout=30)
    one_line_error(proc, needle)
    assert proc.stdout == ""  # nothing was computed


@pytest.mark.integration
def test_any_oserror_on_a_users_path_is_one_line(tmp_path):
    """M4: an OSError the checks do not foresee, on a path the user gave (a folder given as
    the waypoint file), is still one line."""
    proc = cli("trajectory", "--waypoints", tmp_path, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("argv", [["trajectory", "--plot", "."], ["fly", "hover", "--plot", "."]])
def test_a_folder_as_an_output_file_is_refused(argv, tmp_path):
    one_line_error(cli(*argv, cwd=tmp_path), "is a folder")
    assert list(tmp_path.iterdir()) == []


def test_flightlog_refuses_a_folder_and_names_the_real_file(tmp_path):
    import plant
    from controllers import BeeCascaded
    from microflight import MicroflightError
    from trajgen import references as R

    robot = plant.bee_plus_plus()
    log = plant.simulate(robot, BeeCascaded(robot), R.hover((0, 0, 0.15)), 0.05, seed=0,
                         compile=False)
    with pytest.raises(MicroflightError, match="is a folder"):
        log.to_npz(tmp_path)
    with pytest.raises(MicroflightError, match="is a folder"):
        log.to_csv(tmp_path)
    written = log.to_npz(tmp_path / "flight")
    assert written == tmp_path / "flight.npz" and written.is_file()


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
def test_stability_summary_first_and_no_margins_for_an_unstable_loop(tmp_path):
    """M11: a short summary (verdict, margins that matter, latency limit) unless --verbose;
    M8: at 24 ms the RoboBee hover loop is unstable: "UNSTABLE (no margins)", never -42 deg."""
    proc = cli("stability", "--robot", "robobee", "--latency", "24", "--samples", "50",
               "--roa-samples", "1", "--plot", tmp_path / "m.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0] == "== RoboBee (default gains) =="
    assert "STABLE" in lines[1] and "latency" in lines[1]
    # short: at most six lines per controller's loop and ten for the rest (three controllers:
    # the papers' two and the MPC)
    loops = [ln for ln in lines if " hover at " in ln and "latency:" in ln]
    assert len(loops) == 3 and len(lines) <= 6 * len(loops) + 10 and "--verbose" in lines[-1]
    assert any("at 24 ms latency: UNSTABLE (no margins)" in ln for ln in lines)
    assert any("latency limit: stable up to" in ln for ln in lines)
    assert any("marginal: a pole on the unit circle" in ln for ln in lines)
    assert "\r" not in proc.stderr  # progress only on a terminal
    assert (tmp_path / "m.png").stat().st_size > 0


@pytest.mark.integration
def test_unstable_linearization_has_no_margins_and_json_null():
    import dataclasses
    import json
    import math

    import controllers
    import plant
    from controllers.stability import linearize_hover
    from controllers.stability.report import _jsonable, _lin_dict

    robot = plant.robobee()
    sens = dataclasses.replace(robot.sensing, latency=0.024)
    lin = linearize_hover(robot, controllers.BeeCascaded(robot), sensing=sens)
    assert lin.verdict == "unstable" and lin.spectral_radius > 1
    assert lin.margins == {}
    d = _jsonable(_lin_dict(lin))
    assert d["margins"] is None and d["verdict"] == "unstable"
    text = json.dumps(_jsonable({"gm": math.inf, "x": [math.nan, 1.0]}))
    assert text == '{"gm": null, "x": [null, 1.0]}'


@pytest.mark.integration
def test_stability_progress_on_a_terminal(tmp_path):
    """M6: progress of the slow parts on stderr when it is a terminal."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    proc = subprocess.run([sys.executable, "-m", "experiments.cli", "stability", "--robot",
                           "bee++", "--no-linear", "--samples", "50", "--roa-samples", "1"],
                          stdout=subprocess.PIPE, stderr=slave, env=_env(), timeout=120,
                          cwd=tmp_path)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        err += chunk
    os.close(master)
    assert proc.returncode == 0
    text = err.decode(errors="replace")
    assert "stability Bee++" in text and "region of attraction" in text


WP6_ARRAY = [[0, 0, 0.15], [0.1, 0.05, 0.2], [0.2, 0, 0.15], [0.1, -0.05, 0.1], [0, 0, 0.15],
             [0.05, 0.05, 0.15]]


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
def test_notebook_01_shows_figures_inline_and_writes_only_under_out(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    path = ROOT / "notebooks" / "01_trajectories.ipynb"
    nb = nbformat.read(path, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "matplotlib.use" not in code
    env_backend = os.environ.pop("MPLBACKEND", None)  # a notebook uses the kernel's inline one
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images, "no figure shown inline"
    written = [p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()]
    assert written and all(p.parts[0] == "out" for p in written), written


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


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


def test_flightlog_repr_is_one_short_line():
    import plant
    from controllers import BeeCascaded
    from trajgen import references as R

    robot = plant.bee_plus_plus()
    log = plant.simulate(robot, BeeCascaded(robot), R.hover((0, 0, 0.15)), 0.1, seed=0,
                         compile=False)
    text = repr(log)
    assert "\n" not in text and len(text) < 120 and "array" not in text
    assert text.startswith("FlightLog(Bee++ / BeeCascaded, ") and "not crashed" in text


def test_long_time_lists_are_abridged():
    from experiments.cli.trajectory import _fmt_times

    text = _fmt_times([float(i) for i in range(1000)])
    assert text.count(",") < 12 and "(992 more)" in text and text.endswith("999]")


@pytest.mark.integration
@pytest.mark.parametrize("argv, needle", [
    (["fly", "yaw-sine", "--controller", "adaptive", "--duration", "0.2"],
     "--controller adaptive: it leaves the yaw angle free"),
    (["sweep", "--family", "yaw_sine", "--controller", "adaptive", "--samples", "1"],
     "--controller adaptive: it leaves the yaw angle free"),
    (["stability", "--plot", "m.png", "--no-linear"], "--plot: the figure shows the margins"),
])
def test_meaningless_requests_are_explained(argv, needle, tmp_path):
    one_line_error(cli(*argv, cwd=tmp_path), needle)
    assert not (tmp_path / "m.png").exists()


@pytest.mark.integration
def test_also_fly_log_wind_and_gains(tmp_path):
    """fly --log keeps the flight (npz: every array; csv: a row per sample); --wind pushes the
    robot downwind (F = drag (wind - v), +x here); --gains FILE is applied and checked."""

    import plant

    npz = tmp_path / "out" / "flight.npz"
    proc = cli("fly", "hover", "--duration", "0.4", "--ideal", "--disturbances", "none",
               "--wind", "1,0,0", "--log", npz, cwd=tmp_path)  # out/ is made inside the cwd
    assert proc.returncode == 0, proc.stderr
    assert f"log: {npz}" in proc.stdout and "wind 1,0,0 m/s" in proc.stdout
    log = plant.FlightLog.load(npz)
    err = log.position_error[log.t > 0.1]
    assert err[:, 0].mean() > 1e-3 and abs(err[:, 1]).max() < 1e-6  # downwind, no side drift
    csv = tmp_path / "flight.csv"
    log.to_csv(csv)  # what --log FILE.csv writes
    assert csv.read_text().splitlines()[0].startswith("t,p_x,p_y,p_z")
    from controllers import default_gains
    from experiments.cli.flight_options import load_gains

    gains = load_gains(_write(tmp_path, "g.json", '{"kp": [0.002, 0.002, 0.002]}'),
                       default_gains(plant.bee_plus_plus()))
    assert tuple(gains.kp) == (0.002, 0.002, 0.002)
    from experiments.cli import UserError

    with pytest.raises(UserError, match="--gains: no such file"):  # was a bare OSError
        load_gains(tmp_path / "missing.json", default_gains(plant.bee_plus_plus()))
    one_line_error(cli("fly", "hover", "--gains", _write(tmp_path, "b.json", '{"kpp": 1}')),
                   "unknown field")
    one_line_error(cli("fly", "hover", "--latency", "-1"), "--latency: must be")
    one_line_error(cli("fly", "hover", "--log", tmp_path / "f.txt"), "--log:")


@pytest.mark.integration
def test_also_compare_latency_replaces_the_robots_latency():
    from experiments.compare import _latency_parameters
    from experiments.pipeline import apply_parameters
    from experiments.registry import make_robot

    # a set value, not a factor on the nominal latency: the very number asked for
    changed = apply_parameters(make_robot("robobee"), _latency_parameters(0.03))
    assert changed.sensing.latency == 0.03
    assert make_robot("robobee").sensing.latency != pytest.approx(0.03)
    assert "--latency MS" in cli("compare", "--help").stdout


@pytest.mark.integration
def test_also_compare_gains_and_wind_change_the_flights(tmp_path):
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
def test_also_notebooks_extra_and_make_target():
    import shutil
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert any(d.startswith("jupyterlab") for d in extras["notebooks"])
    if shutil.which("make") is None:
        pytest.skip("make not installed")
    dry = subprocess.run(["make", "-n", "notebooks"], cwd=ROOT, capture_output=True, text=True)
    assert dry.returncode == 0, dry.stderr
    assert "'.[notebooks]'" in dry.stdout
    assert "env -u MPLBACKEND" in dry.stdout and "jupyter lab notebooks/" in dry.stdout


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


def _fake_compare_result():
    from experiments.compare_result import ComparePoint, CompareResult

    key = ("bee++", "cascaded")
    pts = [ComparePoint("bee++", "cascaded", "infinity", lv, 0.1 * lv, 0.02, 0.03, 0.0, 0.1, 0.0, 1)
           for lv in (1.0, 2.0)]
    from experiments.conditions import FlightConditions

    return CompareResult(points=pts, summaries=[], pairs=[key], skipped=[],
                         families=("infinity",), seeds=(0,), conditions=FlightConditions(),
                         factor=2.0, baselines={key: (0.02, 0.05)},
                         breakdowns={(*key, "infinity"): None},
                         degradations={(*key, "infinity"): None})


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
