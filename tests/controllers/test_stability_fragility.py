"""The stability verdict says when margins are fragile (issue 27, M3, L1, L9, L10).

A Bee++ with its attitude gain ``kq`` halved is "STABLE" with a 10.6° phase margin and crashes in
the arena; the verdict flags it (phase margin, sensitivity peak) and not the designed defaults,
and reports the disturbance-to-attitude gain of the linearization.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

import controllers
import plant
from controllers.stability import fragility, linearize_hover, torque_to_attitude

BEE = plant.bee_plus_plus()
GAINS = controllers.default_gains(BEE)
HALF_KQ = GAINS.replace(kq=tuple(np.asarray(GAINS.kq) / 2))


@pytest.fixture(scope="module")
def lins():
    return {label: linearize_hover(BEE, controllers.BeeCascaded(BEE, gains=g))
            for label, g in (("default", GAINS), ("half kq", HALF_KQ))}


@pytest.mark.integration
def test_halved_kq_is_flagged_fragile_and_the_defaults_are_not(lins):
    default, half = (fragility(lins[k].margins) for k in ("default", "half kq"))
    assert lins["half kq"].stable and lins["default"].stable  # both "STABLE" by the poles
    assert not default.fragile, default.flags
    assert half.fragile
    assert any(f.startswith("phase margin") for f in half.flags)
    assert any(f.startswith("sensitivity peak") for f in half.flags)
    assert half.sensitivity_peak.sensitivity_peak > default.sensitivity_peak.sensitivity_peak
    # Ms is the inverse distance of the loop gain to -1: Ms >= 1 / (1 - 1/GM) bounds
    for m in lins["half kq"].margins.values():
        assert m.sensitivity_peak >= 1 / (1 - 1 / m.gain_margin_up) - 1e-6


@pytest.mark.integration
def test_torque_to_attitude_static_gain_is_the_attitude_law_balance(lins):
    """Under a constant yaw torque the yaw error settles where the law's torque balances it:
    kq_z vec(q_e)_z = tau_z, so the rotation angle is 2 tau_z / kq_z (Bena et al. eq. 8)."""
    for label, g in (("default", GAINS), ("half kq", HALF_KQ)):
        gain = torque_to_attitude(lins[label], BEE.arena.random_torque_std,
                                  BEE.arena.random_torque_time)
        assert gain.static == pytest.approx(2 / g.kq[2], rel=1e-3)
        assert gain.peak >= gain.static
    rms = {k: torque_to_attitude(v, BEE.arena.random_torque_std,
                                 BEE.arena.random_torque_time).rms for k, v in lins.items()}
    assert np.all(rms["half kq"][:2] > 2 * rms["default"][:2])


class _Lin:
    """A stand-in linearization: attitude x+ = a x + tau on each axis."""

    def __init__(self, a, dt=0.002):
        n = 3
        C = np.zeros((6, n))
        C[3:6] = np.eye(n)
        self.system = control.StateSpace(a * np.eye(n), np.zeros((n, 6)), C, np.eye(6), dt)
        self.torque_input = np.eye(n)


@pytest.mark.integration
@pytest.mark.parametrize("a", [0.0, 0.9])
def test_torque_to_attitude_rms_is_the_analytic_ar_response(a):
    """x+ = a x + tau with tau a Gauss-Markov process (alpha, sigma): Var x =
    sigma^2 (1 + a alpha) / ((1 - a^2)(1 - a alpha))."""
    sigma, tc, dt = np.array([1.0, 2.0, 3.0]), 0.05, 0.002
    alpha = math.exp(-dt / tc)
    gain = torque_to_attitude(_Lin(a, dt), sigma, tc)
    expected = sigma * math.sqrt((1 + a * alpha) / ((1 - a**2) * (1 - a * alpha)))
    assert gain.rms == pytest.approx(expected, rel=1e-9)
    assert gain.static == pytest.approx(1 / (1 - a))
    assert gain.peak == pytest.approx(1 / (1 - a), rel=1e-3)  # at the lowest frequency


ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict:
    """This tree first on the path, whatever the working directory."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path}


def _stability(*args, tmp_path=None):
    cmd = [sys.executable, "-m", "experiments.cli", "stability", "--robot", "bee++",
           "--samples", "50", "--roa-samples", "0", "--latency", "", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_env())


@pytest.mark.integration
def test_check_exits_1_on_unstable_gains(tmp_path):
    gains = tmp_path / "gains.json"
    gains.write_text(json.dumps({"kp": [10 * k for k in GAINS.kp]}))
    p = _stability("--gains", str(gains), "--check")
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert "BeeCascaded hover at 6 ms latency: UNSTABLE" in p.stdout
    assert p.stderr.strip().splitlines()[-1].startswith("check failed: Bee++ BeeCascaded hover "
                                                        "loop unstable")


@pytest.mark.integration
def test_default_verdict_flies_and_reads_well():
    p = _stability("--check", "--fly", "1", "--verbose")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "Traceback" not in p.stderr
    assert "margins not fragile" in out and "FRAGILE" not in out.split("SingleLoopAdaptive")[0]
    assert "BeeCascaded arena hover: 0 of 1 crashed in 5 s" in out
    assert "sensitivity peak Ms" in out and "disturbance torque to attitude" in out
    assert "--verbose for every table" not in out  # L9: no hint when verbose
    # L10: a check that holds although an assumption is not met says so without contradiction
    assert ("holds here, although the paper's assumption (omega x J omega cancelled by the "
            "law) is not met") in out
    assert "(assumption not met" not in out
