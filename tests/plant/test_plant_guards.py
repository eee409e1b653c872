"""Flights sized before they run, inputs refused with their units, truthful crash reasons, and a
floor a robot can rest on and take off from."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from test_plant_simulator import (
    BEE,
    HOVER_BEE,
    RB,
    ConstantController,
    HoverController,
    HoverRef,
)

import plant
from microflight import MicroflightError
from plant import _builds as builds
from plant import _closed_loop as closed_loop
from plant.signals import GRAVITY, REF_DIM

ROOT = Path(__file__).resolve().parents[2]


def test_oversized_flights_are_refused_before_allocating():
    """Under a 1.5-GB address-space limit a regression (allocating first) fails with a
    MemoryError instead of swapping; the guard refuses with the estimate and the way out, and a
    small flight still flies under the same limit."""
    code = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (1500 * 2**20, resource.RLIM_INFINITY))
        sys.path.insert(0, {str(ROOT / "tests" / "plant")!r})
        import plant
        from microflight import MicroflightError
        from test_plant_simulator import BEE, RB, HoverController, HoverRef
        cases = [
            lambda: plant.simulate(BEE, HoverController(BEE), HoverRef(), 1e6, compile=False),
            lambda: plant.simulate(RB, HoverController(RB), HoverRef(), 1e4, compile=False),
            lambda: plant.simulate_batch(BEE, HoverController(BEE), HoverRef(), 1000.0,
                                         seeds=list(range(16)), compile=False,
                                         parallelization="thread"),  # a mapped chunk
        ]
        for case in cases:
            try:
                case()
            except MicroflightError as exc:
                print("REFUSED", exc)
            else:
                print("FLEW")
        log = plant.simulate(BEE, HoverController(BEE), HoverRef(), 0.05, compile=False)
        print("SMALL", log.t.size)
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    env.pop("MICROFLIGHT_MEMORY_LIMIT", None)
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    refused = [ln for ln in lines if ln.startswith("REFUSED")]
    assert len(refused) == 3, proc.stdout
    for line in refused:
        assert "GB" in line and "shorter flight" in line and "log_rate" in line
    assert "smaller chunk" in refused[2] and "16 flights" in refused[2]
    assert "SMALL 50" in lines


def test_memory_estimate_and_limit_option(monkeypatch):
    monkeypatch.delenv("MICROFLIGHT_MEMORY_LIMIT", raising=False)
    one = plant.flight_memory(BEE, HOVER_BEE, 10.0)
    step = plant.flight_memory(BEE, HOVER_BEE, 20.0) - one
    assert step > 0 and plant.flight_memory(BEE, HOVER_BEE, 30.0) - 2 * step == one  # linear
    assert plant.flight_memory(BEE, HOVER_BEE, 10.0, flights=4) == 4 * one
    assert plant.flight_memory(BEE, HOVER_BEE, 10.0, log_rate=100.0) < one
    with pytest.raises(MicroflightError, match=r"needs about .* GB.*memory_limit option"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, memory_limit=1e5)
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", "100k")
    with pytest.raises(MicroflightError, match="MICROFLIGHT_MEMORY_LIMIT"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0)
    with pytest.raises(MicroflightError, match="memory_limit"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, memory_limit=-1)


def test_long_flight_streams_its_inputs(monkeypatch):
    """The per-step inputs (22 reference + 1 tick per step, 10 steps per log sample here) are
    made piece by piece: the flight's peak NumPy memory stays far below what holding them all
    would take, and the flight equals the one-piece flight bit for bit."""
    ctrl = HoverController(RB, w_att=30.0, w_pos=4.0)
    whole = plant.simulate(RB, ctrl, HoverRef(), 0.5, seed=1, log_rate=100.0, compile=False)
    monkeypatch.setattr(closed_loop, "OUTER_PIECE", 5)
    tracemalloc.start()
    pieces = plant.simulate(RB, ctrl, HoverRef(), 0.5, seed=1, log_rate=100.0, compile=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    steps = 5000
    all_inputs = 8 * steps * (REF_DIM + 1)
    assert peak < 0.5 * all_inputs + 8 * steps * 9, peak  # the noise is drawn at once
    assert peak < plant.flight_memory(RB, ctrl, 0.5, log_rate=100.0)  # the estimate holds
    assert np.array_equal(pieces.position, whole.position)
    assert np.array_equal(pieces.measurement, whole.measurement)


def test_log_rate_below_one_sample_per_flight_is_refused():
    with pytest.raises(MicroflightError, match=r"log_rate 0.01 Hz.*raise log_rate to at least 1"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, log_rate=0.01)
    with pytest.raises(MicroflightError, match="log_rate"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, log_rate=float("inf"))


def test_latency_in_milliseconds_typed_as_seconds_is_refused():
    with pytest.raises(MicroflightError, match=r"in seconds.*12 s.*did you mean 12 ms"):
        plant.Sensing(latency=12)
    with pytest.raises(MicroflightError, match=r"delay line of 10000 samples.*latency is in s"):
        plant.Sensing(latency=0.5, rate=20000.0)
    assert plant.Sensing(latency=0.5).delay_samples == 250  # long but allowed


@pytest.mark.parametrize("rate", [float("inf"), None, float("nan"), -5.0, "fast"])
def test_controller_rate_must_be_finite_and_positive(rate):
    ctrl = ConstantController([BEE.hover_thrust, 0, 0, 0])
    ctrl.rate = rate
    with pytest.raises(MicroflightError, match="controller.rate must be a positive, finite"):
        plant.simulate(BEE, ctrl, HoverRef(), 0.01)


def test_batch_arguments_are_checked():
    with pytest.raises(MicroflightError, match="seeds is an empty list"):
        plant.simulate_batch(BEE, HOVER_BEE, HoverRef(), 0.01, seeds=[])
    with pytest.raises(MicroflightError, match="parallelization must be one of serial"):
        plant.simulate_batch(BEE, HOVER_BEE, HoverRef(), 0.01, parallelization="gpu")


@pytest.mark.integration
def test_cli_reports_a_refused_flight_as_one_line():
    code = ("import sys; from experiments.cli import main; "
            "sys.exit(main(['fly', 'hover', '--duration', '1e7', '--ideal']))")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "GB" in proc.stderr and "shorter flight" in proc.stderr


class NanAfter:
    """Hover command until t0, then NaN (sqrt of a negative): a controller that breaks."""

    n_state = 1
    name = "NanAfter"

    def __init__(self, robot, t0=0.05, rate=2000.0):
        self.rate, h = rate, 1.0 / rate
        xc, y, r = ca.SX.sym("xc", 1), ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM)
        thrust = robot.hover_thrust * ca.sqrt(t0 - xc) / ca.sqrt(t0)
        self._f = ca.Function("step", [xc, y, r], [xc + h, ca.vertcat(thrust, 0, 0, 0)])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(1)


@pytest.mark.parametrize("robot", [BEE, RB], ids=["bee", "robobee"])
def test_non_finite_controller_output_is_its_own_crash_reason(robot):
    ctrl = NanAfter(robot, rate=robot.controller_rate)
    log = plant.simulate(robot, ctrl, HoverRef(), 0.5, sensing="ideal", compile=False)
    assert log.crashed and log.crash_reason.startswith("controller output not finite")
    assert log.t[-1] == pytest.approx(0.05, abs=2e-3)
    assert np.all(np.isfinite(log.command)) and np.all(np.isfinite(log.position))


def test_robot_rests_on_the_floor_and_takes_off():
    """Thrust 0.5 m g from the floor: it stays on the floor, exactly; thrust 1.5 m g: it takes
    off with z = g t^2 / 4 (net acceleration g / 2 up)."""
    floor = HoverRef((0.0, 0.0, 0.0))
    rest = plant.simulate(BEE, ConstantController([0.5 * BEE.hover_thrust, 0, 0, 0]), floor,
                          0.2, sensing="ideal", compile=False)
    assert not rest.crashed, rest.crash_reason
    assert np.all(rest.position[:, 2] == 0.0) and np.all(rest.velocity[:, 2] == 0.0)
    assert np.all(rest.measurement[:, 8] == 0.0)  # ideal sensing: the floor holds it, no fall
    up = plant.simulate(BEE, ConstantController([1.5 * BEE.hover_thrust, 0, 0, 0]), floor, 0.2,
                        sensing="ideal", compile=False)
    assert not up.crashed, up.crash_reason
    assert np.allclose(up.position[:, 2], GRAVITY * up.t**2 / 4, rtol=0, atol=1e-12)


@pytest.mark.integration
def test_closed_loop_take_off_from_rest_on_the_floor():
    """The hover controller, started at rest on the floor with its target 5 cm up, flies."""
    log = plant.simulate(BEE, HOVER_BEE, HoverRef((0.0, 0.0, 0.05)), 1.5,
                         position_offset=(0.0, 0.0, -0.05), seed=2)
    assert not log.crashed, log.crash_reason
    assert log.position[0, 2] == 0.0 and np.min(log.position[:, 2]) >= 0.0
    assert abs(log.position[-1, 2] - 0.05) < 5e-3


def test_soft_landing_rests_hard_landing_and_tipping_crash():
    hold = ConstantController([0.9 * BEE.hover_thrust, 0, 0, 0])
    soft = plant.simulate(BEE, hold, HoverRef((0, 0, 1e-3)), 0.3, sensing="ideal",
                          initial_velocity=(0, 0, -0.1), compile=False)
    assert not soft.crashed, soft.crash_reason
    assert soft.position[-1, 2] == 0.0 and soft.velocity[-1, 2] == 0.0
    hard = plant.simulate(BEE, ConstantController([0.0, 0, 0, 0]), HoverRef((0, 0, 0.05)), 0.5,
                          sensing="ideal", compile=False)
    speed = np.sqrt(2 * GRAVITY * 0.05)
    assert hard.crashed and hard.crash_reason.startswith("ground contact")
    reported = float(hard.crash_reason.split("touched down at ")[1].split(" m/s")[0])
    assert reported == pytest.approx(speed, abs=0.02)
    tip = plant.simulate(BEE, ConstantController([0.5 * BEE.hover_thrust, 0, 0, 0]),
                         HoverRef((0, 0, 0)), 0.5, sensing="ideal", compile=False,
                         initial_angular_velocity=(20.0, 0, 0))
    assert tip.crashed and tip.crash_reason.startswith("tipped over on the floor")
    assert tip.t[-1] == pytest.approx(np.pi / 4 / 20.0, abs=2e-3)


@pytest.mark.parametrize("sensing", ["realistic", "ideal"])
def test_floor_model_leaves_flights_that_never_touch_it_bit_for_bit(monkeypatch, sensing):
    ref = HoverRef((0.02, 0.0, 0.12), yaw=0.3)
    with_floor = plant.simulate(BEE, HOVER_BEE, ref, 0.3, seed=7, sensing=sensing, compile=False)
    build = closed_loop.build_closed_loop_step
    monkeypatch.setattr(closed_loop, "build_closed_loop_step",
                        lambda *a, **kw: build(*a, **{**kw, "floor": None}))  # no floor at all
    for name in ("_STEP_CACHE", "_BLOCK_CACHE", "_FLIGHT_CACHE"):
        monkeypatch.setattr(builds, name, {})
    without = plant.simulate(BEE, HOVER_BEE, ref, 0.3, seed=7, sensing=sensing, compile=False)
    for name in ("position", "velocity", "quaternion", "command", "measurement",
                 "controller_state"):
        assert np.array_equal(getattr(with_floor, name), getattr(without, name)), name
