"""``microflight fly``: --fail-on-crash exits 1 (issue 27, L1); the RMS yaw error of a controller
that leaves yaw free says so (L8)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import controllers
import plant

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict:
    """This tree first on the path, whatever the working directory."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path}


def _fly(*args):
    return subprocess.run([sys.executable, "-m", "experiments.cli", "fly", "hover", *args],
                          capture_output=True, text=True, timeout=300, env=_env())


@pytest.mark.integration
def test_fail_on_crash_exits_1_with_one_line(tmp_path):
    g = controllers.default_gains(plant.bee_plus_plus())
    gains = tmp_path / "g.json"
    gains.write_text(json.dumps({"kp": [10 * k for k in g.kp]}))  # unstable hover loop
    p = _fly("--gains", str(gains), "--duration", "1.5", "--fail-on-crash")
    assert p.returncode == 1, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    assert "crashed          yes: attitude past 90 deg" in p.stdout
    assert "(yaw left free" not in p.stdout  # the cascaded controller tracks yaw
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith("fly: the flight crashed (attitude past 90 deg")


@pytest.mark.integration
def test_adaptive_yaw_error_is_marked_free_and_a_good_flight_exits_0():
    p = _fly("--controller", "adaptive", "--duration", "0.2", "--fail-on-crash")
    assert p.returncode == 0, p.stderr
    (line,) = [ln for ln in p.stdout.splitlines() if "RMS yaw error" in ln]
    assert line.endswith("deg (yaw left free by this controller)")
