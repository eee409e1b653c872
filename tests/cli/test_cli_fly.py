"""``microflight fly`` and the flight log: saturation reported against the actuators, the step
cap, the log's paths and repr, wind, gains and the log file.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import pytest
from _cli import (
    _write,
    cli,
    one_line_error,
)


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


@pytest.mark.integration
def test_fly_logs_and_takes_wind_and_gains(tmp_path):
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
