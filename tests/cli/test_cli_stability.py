"""``microflight stability``: the answer first, one line when a loop is too slow to analyse,
no margins for an unstable loop, progress only on a terminal.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from _cli import (
    _env,
    _limit_memory,
    cli,
    one_line_error,
)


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
