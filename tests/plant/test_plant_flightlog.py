"""FlightLog metrics/export/plot, sensing noise statistics, and the closed-loop step map."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from test_plant_simulator import BEE, HOVER_BEE, ConstantController, HoverRef

import plant
from plant._flightlog import FlightLog, wrap_angle


def _synthetic_log(K=201):
    t = np.linspace(0, 2, K)
    pos = np.column_stack([0.01 * np.sin(3 * t), 0.02 * np.ones(K), 0.15 + 0.005 * t])
    ref = np.zeros((K, 22))
    ref[:, 2] = 0.15
    yaw = np.pi - 0.01 + 0.05 * t  # crosses +-pi: the error must wrap
    q = np.column_stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)])
    cmd = np.column_stack([np.full(K, 1e-3), 1e-7 * np.cos(t), 0 * t, 0 * t])
    sat = (np.arange(K) % 4 == 0)
    return FlightLog(
        t=t, position=pos, velocity=np.zeros((K, 3)), quaternion=q,
        angular_velocity=np.zeros((K, 3)), reference=ref, reference_yaw=np.full(K, np.pi),
        command=cmd, force=np.zeros((K, 3)), torque=np.zeros((K, 3)),
        disturbance_torque=np.zeros((K, 3)), saturated=sat, saturation=sat.astype(float),
        measurement=np.zeros((K, 16)), controller_state=np.zeros((K, 2)),
        actuator_state=np.zeros((K, 0)), robot_name="R", controller_name="C")


def test_metrics_against_direct_formulas():
    log = _synthetic_log()
    t = log.t
    e = log.position - log.reference_position
    assert np.allclose(log.rms_position_error(), np.sqrt(np.mean(e**2, axis=0)))
    w = (t >= 0.5) & (t <= 1.5)
    assert np.allclose(log.rms_position_error(0.5, 1.5), np.sqrt(np.mean(e[w] ** 2, axis=0)))
    yaw_true = np.pi - 0.01 + 0.05 * t
    yaw_err = wrap_angle(yaw_true - np.pi)
    assert np.max(np.abs(yaw_err)) < 0.1  # wrapped, not ~2 pi
    assert log.rms_yaw_error() == pytest.approx(np.sqrt(np.mean(yaw_err**2)))
    assert np.allclose(log.euler[:, 2], yaw_true, atol=1e-9)  # unwrapped across pi
    assert log.saturation_fraction() == pytest.approx(np.mean(np.arange(t.size) % 4 == 0))
    assert log.control_effort()[1] == pytest.approx(1e-7 * np.sqrt(np.mean(np.cos(t) ** 2)))
    assert log.max_position_error() == pytest.approx(np.max(np.linalg.norm(e, axis=1)))
    m = log.metrics(0.5)
    assert m["rms_x"] == pytest.approx(log.rms_position_error(0.5)[0]) and not m["crashed"]
    with pytest.raises(ValueError, match="window"):
        log.rms_position_error(5.0, 6.0)


@pytest.mark.integration
def test_export_roundtrip_and_plot(tmp_path):
    log = plant.simulate(BEE, HOVER_BEE, HoverRef(yaw=0.3), 0.2, compile=False)
    path = log.to_npz(tmp_path / "f.npz")
    back = FlightLog.load(path)
    for name in ("t", "position", "quaternion", "command", "measurement", "controller_state",
                 "saturated", "reference"):
        assert np.array_equal(getattr(back, name), getattr(log, name))
    assert back.crashed == log.crashed and back.robot_name == "Bee++"
    csv = log.to_csv(tmp_path / "f.csv")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    header = csv.read_text().splitlines()[0].split(",")
    assert data.shape == (log.t.size, len(header))
    assert np.allclose(data[:, header.index("p_z")], log.position[:, 2])
    assert np.allclose(data[:, header.index("euler_yaw")], log.euler[:, 2])
    fig = log.plot(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000 and len(fig.axes) == 7


@pytest.mark.integration
def test_mocap_noise_and_filtered_velocity_statistics():
    """The robot hovers exactly still (exact hover command, no disturbance): the measurement
    error is the noise.  Position noise std = sigma_p; the filtered difference of white noise
    has std sigma_p / T * sqrt(2 (1 - alpha)^2 / (1 + alpha)) (derived in closed form)."""
    sens = plant.Sensing(latency=6e-3, position_noise=1e-4, attitude_noise=2e-3)
    hold = ConstantController([BEE.hover_thrust, 0, 0, 0])
    log = plant.simulate(BEE, hold, HoverRef(), 4.0, sensing=sens, seed=11,
                         disturbances=plant.Disturbances.none(), compile=False)
    assert np.allclose(log.position, log.position[0], atol=1e-12)
    y = log.measurement[::2]  # one row per capture (500 Hz)
    e_p = y[:, 0:3] - log.position[0]
    assert np.std(e_p) == pytest.approx(1e-4, rel=0.05)
    ang = 2 * np.arccos(np.clip(np.abs(y[:, 9]), 0, 1))  # rotation angle of the noise
    assert np.sqrt(np.mean(ang**2) / 3) == pytest.approx(2e-3, rel=0.05)
    T, alpha = 1 / 500, math.exp(-2 * math.pi * sens.velocity_cutoff / 500)
    sd_v = 1e-4 / T * math.sqrt(2 * (1 - alpha) ** 2 / (1 + alpha))
    assert np.std(y[50:, 3:6]) == pytest.approx(sd_v, rel=0.07)


def test_closed_loop_step_fixed_point_and_stable_linearization():
    """At hover the closed-loop step maps the state to itself; its Jacobian (latency and
    sample-and-hold included) has spectral radius < 1 for our hover controller, and the same
    loop with a 10x slower capture-rate latency is unstable."""
    ref = HoverRef()
    r = ref.reference_samples(np.zeros(1))[0]
    theta, delta = plant.closed_loop_parameters(BEE, HOVER_BEE)
    radii = []
    for latency in (6e-3, 60e-3):
        sens = plant.Sensing(latency=latency)
        f = plant.closed_loop_step(BEE, HOVER_BEE, sensing=sens)
        lay = plant.closed_loop_layout(BEE, HOVER_BEE, sensing=sens)
        x_rb = plant.rigid_body.state_vector(ref.initial_position())
        x0 = plant.initial_closed_loop_state(BEE, HOVER_BEE, x_rb, r, sens)
        assert x0.size == lay.n_state
        # one capture period (4 steps) is the period of the multi-rate loop
        X = ca.SX.sym("x", lay.n_state)  # SX: exact symbolic Jacobian of the inlined loop
        Z = X
        for k in range(4):
            Z = f(Z, r, 1.0 if k == 0 else 0.0, np.zeros(f.size1_in("noise")), theta, delta)[0]
        period = ca.Function("period", [X], [Z, ca.jacobian(Z, X)])
        x1, A = period(x0)
        assert np.allclose(np.array(x1).ravel(), x0, atol=1e-12)
        radii.append(np.max(np.abs(np.linalg.eigvals(np.array(A)))))
    assert radii[0] < 1 < radii[1]
