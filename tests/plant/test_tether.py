"""The power tether (plant.tether) against closed-form beam and torsion results, at rest,
and in flight: off changes nothing, a stiffness-free weightless tether changes nothing, and the
twist accumulates with yaw over several turns."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import plant
from microflight import MicroflightError
from plant.quaternion import quat_from_euler_zyx
from trajgen import references

TETHER = plant.tether.tether_function()
E, G, RHO, L, N = 117e9, 46e9, 8960.0, 0.2, 5
D52 = 0.0199e-3  # 52 AWG, from a printed wire table (0.00078 in)


def _state(p, euler=(0.0, 0.0, 0.0)):
    q = np.array(ca.evalf(quat_from_euler_zyx(*euler))).ravel()
    return np.concatenate([p, np.zeros(3), q, np.zeros(3)])


def _rotation(euler):
    return np.array(ca.evalf(plant.quaternion.rotation_matrix(quat_from_euler_zyx(*euler))))


def _wrench(t: plant.Tether, x, twist=0.0):
    f, tau, rate = TETHER(x, twist, t.vector())
    return np.array(f).ravel(), np.array(tau).ravel(), float(rate)


def _rest_position(t: plant.Tether, euler=(0.0, 0.0, 0.0)):
    """Centre of mass putting the attachment point at anchor + L a."""
    return np.asarray(t.anchor) + L * t.axis - _rotation(euler) @ np.asarray(t.attachment)


@pytest.mark.parametrize("gauge, table_mm", [(51, 0.0224), (52, 0.0199), (40, 0.0799)])
def test_awg_diameters_match_a_printed_wire_table(gauge, table_mm):
    assert plant.tether.awg_diameter(gauge) == pytest.approx(table_mm * 1e-3, rel=0.01)


def test_cantilever_tip_load_gives_delta_fl3_over_3ei():
    """A tip load alone: deflection F L^3 / (3 E I), tip slope 3 delta / (2 L), no tip moment."""
    t = plant.Tether(hanging_length=0.0)
    EI = N * E * math.pi * D52**4 / 64
    delta = 1e-4
    theta = 3 * delta / (2 * L)
    euler = (0.0, theta, 0.0)  # pitch: b3 (the wire's tangent) leans towards +n1
    p = _rest_position(t, euler) + np.array([delta, 0.0, 0.0])
    f, tau_b, _ = _wrench(t, _state(p, euler))
    F = delta * 3 * EI / L**3
    assert f == pytest.approx([-F, 0.0, 0.0], rel=1e-2, abs=1e-6 * F)
    # no moment about the attachment point: the body torque is r_c x f only
    r_c = _rotation(euler) @ np.asarray(t.attachment)
    moment = _rotation(euler) @ tau_b - np.cross(r_c, f)
    assert np.max(np.abs(moment)) < 1e-4 * F * L


def test_cantilever_end_moment_gives_theta_ml_over_ei():
    """An end moment alone: tip slope M L / (E I), deflection M L^2 / (2 E I), no tip force."""
    t = plant.Tether(hanging_length=0.0)
    EI = N * E * math.pi * D52**4 / 64
    theta = 1e-3
    euler = (0.0, theta, 0.0)
    p = _rest_position(t, euler) + np.array([L * theta / 2, 0.0, 0.0])
    f, tau_b, _ = _wrench(t, _state(p, euler))
    M = EI * theta / L
    assert np.max(np.abs(f)) < 1e-4 * M / L
    moment = _rotation(euler) @ tau_b
    assert moment == pytest.approx([0.0, -M, 0.0], rel=1e-2, abs=1e-6 * M)  # restoring


@pytest.mark.parametrize("from_above", [False, True])
def test_torsion_is_gj_phi_over_l_per_wire_and_restores_yaw(from_above):
    t = plant.Tether(hanging_length=0.0, from_above=from_above)
    k = N * G * (math.pi * D52**4 / 32) / L  # N m / rad
    yaw = 0.3
    # the robot yawed by +0.3 rad from rest: the twist state is a . (yaw axis) * yaw
    twist = float(t.axis[2]) * yaw
    euler = (0.0, 0.0, yaw)
    f, tau_b, _ = _wrench(t, _state(_rest_position(t, euler), euler), twist)
    assert tau_b == pytest.approx([0.0, 0.0, -k * yaw], rel=0.02, abs=1e-12 * k)  # table: 3 digits
    assert np.max(np.abs(f)) < 1e-12
    # the twist rate is the angular velocity about the tether axis
    x = _state(_rest_position(t, euler), euler)
    x[10:13] = [0.0, 0.0, 2.0]
    assert _wrench(t, x)[2] == pytest.approx(2.0 * t.axis[2])


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_rest_has_only_the_hanging_weight(yaw):
    euler = (0.0, 0.0, yaw)
    bare = plant.Tether(hanging_length=0.0)
    f, tau, _ = _wrench(bare, _state(_rest_position(bare, euler), euler))
    assert np.max(np.abs(f)) < 1e-15 and np.max(np.abs(tau)) < 1e-18
    t = plant.Tether(hanging_length=0.1)
    f, tau, _ = _wrench(t, _state(_rest_position(t, euler), euler))
    weight = N * RHO * math.pi * D52**2 / 4 * 9.81 * 0.1
    assert f == pytest.approx([0.0, 0.0, -weight], rel=0.02, abs=1e-15)
    assert np.max(np.abs(tau)) < 1e-18  # through the centre of mass (attachment on b3)


def test_at_rest_puts_the_rest_configuration_at_the_point():
    point = np.array([0.0, 0.0, 0.15])
    for from_above in (False, True):
        t = plant.Tether.at_rest(point, hanging_length=0.0, from_above=from_above)
        f, tau, _ = _wrench(t, _state(point, (0.0, 0.0, 0.7)))
        assert np.max(np.abs(f)) < 1e-15 and np.max(np.abs(tau)) < 1e-18


@pytest.mark.parametrize("bad", [dict(wires=0), dict(free_length=0.0), dict(gauge=2.5),
                                 dict(hanging_length=1.0), dict(anchor=(0, 0)),
                                 dict(youngs_modulus=-1.0)])
def test_bad_fields_name_the_field(bad):
    with pytest.raises(MicroflightError, match=next(iter(bad))):
        plant.Tether(**bad)


def _yaw_off_flight(tether, duration=0.6, torque=(0.0, 0.0, 0.0), random=(3e-7, 3e-7, 1.65e-7)):
    from experiments.flights import nominal_controller

    ctrl = nominal_controller("bee++", "cascaded", yaw="off")
    bee = plant.bee_plus_plus()
    d = plant.Disturbances(random_torque_std=random, torque=torque, tether=tether)
    return plant.simulate(bee, ctrl, references.hover((0, 0, 0.15)), duration, seed=4,
                          disturbances=d, compile=False)


@pytest.mark.integration
def test_weightless_stiffless_tether_flies_bit_for_bit_as_none():
    zero = plant.Tether(youngs_modulus=0.0, shear_modulus=0.0, density=0.0)
    a, b = _yaw_off_flight(None), _yaw_off_flight(zero)
    for name in ("position", "quaternion", "command", "disturbance_torque", "controller_state"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.integration
def test_twist_accumulates_with_yaw_over_several_turns():
    """A steady yaw torque with yaw control off spins the robot past 2 pi: the tether's torque
    is -k (unwrapped yaw change), not of the wrapped angle."""
    t = plant.Tether.at_rest((0, 0, 0.15), hanging_length=0.0)
    tau = 6e-7
    log = _yaw_off_flight(t, duration=3.0, torque=(0.0, 0.0, tau), random=0.0)
    assert not log.crashed, log.crash_reason
    turned = log.euler[:, 2] - log.euler[0, 2]  # rad, unwrapped
    assert np.max(np.abs(turned)) > 2 * math.pi
    k = N * G * (math.pi * D52**4 / 32) / L
    # logged disturbance torque about b3 = the constant one plus the tether's, -k (turned)
    tether_z = log.disturbance_torque[:, 2] - tau
    assert np.max(np.abs(tether_z + k * turned)) < 0.03 * k * np.max(np.abs(turned))
