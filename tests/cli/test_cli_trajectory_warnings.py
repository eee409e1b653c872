"""``microflight trajectory``: the stretch for --bounds is bisected (issue 27, L2); warnings
name every waypoint outside the arena (L3) and consecutive identical waypoints (L4); --out
creates missing folders only inside the working directory (L5); a yaw column gets its peaks
printed (L6)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import trajgen

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict:
    """This tree first on the path, whatever the working directory."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path}


def _trajectory(*args, cwd):
    return subprocess.run([sys.executable, "-m", "experiments.cli", "trajectory", *map(str, args)],
                          capture_output=True, text=True, timeout=300, env=_env(), cwd=cwd)


@pytest.mark.integration
def test_warnings_name_every_waypoint_outside_and_the_repeated_ones_and_yaw_peaks(tmp_path):
    rows = [[0, 0, 0.15, 0], [0.1, 0, 0.15, 0.5], [0.1, 0, 0.15, 0.5], [0.9, 0, 0.15, 0],
            [0.9, 0, 1.5, 1], [0.9, 0.2, 1.5, 0], [0.1, 0, 0.2, 0], [0.8, 0, 0.2, 0]]
    (tmp_path / "wp.csv").write_text("\n".join(",".join(map(str, r)) for r in rows) + "\n")
    p = _trajectory("--waypoints", "wp.csv", "--out", "t.json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    warn = [ln for ln in p.stderr.splitlines() if "warning" in ln]
    assert len(warn) == 2, p.stderr
    assert "4 of 8 waypoints (4-6, 8) lie outside the arena" in warn[0]
    assert "waypoints 2 and 3 are identical" in warn[1] and "hover in place" in warn[1]
    (line,) = [ln for ln in p.stdout.splitlines() if "peak yaw rate" in ln]
    rate, acc = (float(v) for v in re.findall(r"([\d.e+-]+) rad/s", line)[:2])
    traj = trajgen.PiecewisePolynomial.load(tmp_path / "t.json")
    t = np.linspace(traj.times[0], traj.times[-1], 200001)  # a second method: dense sampling
    assert rate == pytest.approx(np.abs(traj(t, 1)[:, 3]).max(), rel=1e-3)
    assert acc == pytest.approx(np.abs(traj(t, 2)[:, 3]).max(), rel=1e-3)


@pytest.mark.integration
def test_out_creates_missing_folders_only_inside_the_working_directory(tmp_path):
    far = Path("/nonexistent-microflight-l5") / "x.json"
    assert not far.parent.exists()
    p = _trajectory("--out", far, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert "--out" in line and "does not exist" in line and "working directory" in line
    assert not far.parent.exists()
    p = _trajectory("--out", Path("sub") / "dir" / "x.json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "sub" / "dir" / "x.json").is_file()


@pytest.mark.integration
def test_bounds_stretch_is_bisected_to_the_shortest_feasible_times(tmp_path):
    (tmp_path / "hop.csv").write_text("x,y,z\n0,0,0.15\n0.05,0,0.2\n0.1,0,0.15\n")
    bounds = {1: 0.02, 2: 0.1, 3: 1.0}
    p = _trajectory("--waypoints", "hop.csv", "--bounds", "v=0.02,a=0.1,3=1", "--out", "h.json",
                    cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "times stretched" in p.stdout
    traj = trajgen.PiecewisePolynomial.load(tmp_path / "h.json")
    peaks = {r: trajgen.max_abs_derivative(traj, r) for r in bounds}
    assert all(np.all(peaks[r] <= b * (1 + 1e-3)) for r, b in bounds.items())
    # the shortest feasible times: 0.3 % faster, the same waypoints and bounds are infeasible
    waypoints = np.loadtxt(tmp_path / "hop.csv", delimiter=",", skiprows=1)
    with pytest.raises(trajgen.InfeasibleError):
        trajgen.minimum_derivative(waypoints, traj.times / 1.003, bounds=bounds)
    # and so a bound is reached (to 0.3 %), not met with room to spare
    assert max(peaks[r].max() / b for r, b in bounds.items()) > 0.997
