"""Robot models: the papers' numbers, eqs. (2), (9)-(11), saturation, RoboBee offsets."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import plant
from plant.bee import direct_actuator_mapping, inverse_actuator_mapping

BEE = plant.bee_plus_plus()
RB = plant.robobee()


def test_contract_attributes():
    for r in (BEE, RB):
        assert r.inertia.shape == (3, 3) and r.mass > 0 and r.name
        assert r.max_thrust > r.hover_thrust
        assert r.max_torque.shape == (3,) and np.all(r.max_torque > 0)
    assert BEE.mass == pytest.approx(95e-6) and BEE.inertia[2, 2] == pytest.approx(4e-9)
    assert RB.mass == pytest.approx(80e-6)
    assert BEE.controller_rate == 2000 and RB.controller_rate == 10000
    assert RB.sensing.latency == pytest.approx(12e-3) and RB.sensing.rate == 500
    assert plant.GRAVITY == 9.81
    # RoboBee unknowns default to non-zero values
    assert np.all(np.abs(RB.torque_offset) > 0) and np.all(np.abs(RB.misalignment) > 0)
    assert RB.thrust_offset != 0 and RB.thrust_lag > 0


def test_max_yaw_torque_of_a_diagonal_pair_matches_paper():
    """Bena et al. Sec. II-B/IV-D: one diagonal pair at the force limit, ~1.13e-6 N m."""
    fmax = BEE.wing_force_max
    for forces, sign in (([fmax, 0, 0, fmax], 1), ([0, fmax, fmax, 0], -1)):
        force, torque = BEE.wing_wrench(forces)
        assert torque[2] == pytest.approx(sign * 1.13e-6, rel=5e-3)
        assert np.allclose(torque[:2], 0, atol=1e-15)
        assert np.allclose(force[:2], 0, atol=1e-15)  # diagonal pair: no lateral force


@settings(deadline=None)
@given(st.floats(0, 0.7e-3))
def test_equal_wings_give_no_torque_and_no_lateral_force(f):
    force, torque = BEE.wing_wrench([f] * 4)
    assert np.allclose(torque, 0, atol=1e-18)
    assert np.allclose(force[:2], 0, atol=1e-18)
    assert force[2] == pytest.approx(4 * f * math.cos(math.radians(5)))


def test_wing_wrench_equals_point_forces_normal_to_inclined_stroke_planes():
    """Independent geometry: wing i at (x_i, y_i, 0), force F_i n_i, torque r_i x F_i n_i."""
    rng = np.random.default_rng(1)
    b, d = math.radians(5), 9.3e-3
    pos = np.array([[-d, -d, 0], [d, -d, 0], [-d, d, 0], [d, d, 0]])  # 1 back-right .. 4 front-left
    normals = np.array([[math.sin(b), 0, math.cos(b)] if p[0] < 0 else
                        [-math.sin(b), 0, math.cos(b)] for p in pos])  # inclined inwards
    for _ in range(20):
        F = rng.uniform(0, 0.7e-3, 4)
        force, torque = BEE.wing_wrench(F)
        vecs = F[:, None] * normals
        assert np.allclose(force, vecs.sum(0), rtol=1e-12, atol=1e-18)
        assert np.allclose(torque, np.cross(pos, vecs).sum(0), rtol=1e-12, atol=1e-20)


def test_parasitic_force_is_along_b1_and_constructive_for_pitch():
    """Sec. II-B: pitch mode gives a b1 force (~0.12-0.14 mN) in the direction of the motion."""
    fmax = BEE.wing_force_max
    force, torque = BEE.wing_wrench([fmax, 0, fmax, 0])  # back pair: positive pitch torque
    assert torque[1] > 0 and force[0] > 0
    assert 0.1e-3 < force[0] < 0.15e-3


def test_eq10_and_eq11_are_inverse_maps():
    g = ca.SX.sym("g", 4)
    args = (BEE.k_f, BEE.beta, BEE.d1, BEE.d2, BEE.d3)
    back = direct_actuator_mapping(inverse_actuator_mapping(g, *args), *args)
    J = ca.evalf(ca.jacobian(back, g))
    assert np.allclose(np.array(J), np.eye(4), atol=1e-12)


def test_eq10_is_the_physical_wrench_of_the_drive_levels():
    """f_i = k_f gamma_i is the b3 part of wing i: eq. (10) equals eq. (2) + lever arms."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        gamma = rng.uniform(0, 1, 4)
        u = np.array(ca.evalf(inverse_actuator_mapping(ca.DM(gamma), BEE.k_f, BEE.beta, BEE.d1,
                                                       BEE.d2, BEE.d3))).ravel()
        force, torque = BEE.wing_wrench(gamma * BEE.wing_force_max)
        assert np.allclose(u, np.r_[force[2], torque], rtol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.2, 1.8), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_feasible_commands_are_produced_exactly(fs, r, p, y):
    f = fs * BEE.hover_thrust
    tau = np.array([r, p, y]) * 0.3 * BEE.max_torque
    act = BEE.actuator_function(parasitic=False)
    force, torque, _, sat = act(np.r_[f, tau], [])
    gamma = np.array(ca.evalf(direct_actuator_mapping(ca.DM(np.r_[f, tau]), BEE.k_f, BEE.beta,
                                                      BEE.d1, BEE.d2, BEE.d3))).ravel()
    if np.all(gamma <= 1) and np.all(gamma >= 0):
        assert float(sat) == 0
        assert np.allclose(np.array(torque).ravel(), tau, rtol=1e-9, atol=1e-16)
        assert float(force[2]) == pytest.approx(f, rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.5, 1.5), st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
def test_saturation_keeps_thrust_first_and_records_it(fs, r, p, y):
    f = fs * BEE.hover_thrust
    tau = np.array([r, p, y]) * BEE.max_torque
    F, sat = BEE.wing_forces(np.r_[f, tau])
    assert np.all(F >= -1e-15) and np.all(F <= BEE.wing_force_max * (1 + 1e-12))
    force, torque = BEE.wing_wrench(F)
    assert force[2] == pytest.approx(f, rel=1e-9)  # thrust kept
    if sat:
        # roll/pitch direction kept; no axis overshoots its command
        assert np.all(np.abs(torque) <= np.abs(tau) * (1 + 1e-9) + 1e-18)
        if np.linalg.norm(torque[:2]) > 1e-12:
            c = torque[:2] @ tau[:2] / (np.linalg.norm(torque[:2]) * np.linalg.norm(tau[:2]))
            assert c == pytest.approx(1, abs=1e-9)
    else:
        assert np.allclose(torque, tau, rtol=1e-9, atol=1e-16)


def test_huge_command_clips_and_flags():
    F, sat = BEE.wing_forces([1.0, 0, 0, 0])
    assert sat and np.allclose(F, BEE.wing_force_max)
    F, sat = BEE.wing_forces([-1.0, 0, 0, 0])
    assert sat and np.allclose(F, 0)


def test_max_thrust_and_torque_at_hover():
    """4 F_max cos(beta) = 2.79 mN (paper: 2.9 mN at 75 deg); yaw at hover = m g d3 tan(beta)."""
    assert BEE.max_thrust == pytest.approx(4 * 0.7e-3 * math.cos(math.radians(5)))
    assert BEE.max_torque[2] == pytest.approx(BEE.hover_thrust * 9.3e-3 * math.tan(BEE.beta))
    assert BEE.max_torque[0] == pytest.approx(BEE.hover_thrust * 9.3e-3)
    # the in-flight yaw torque of Sec. IV-D (5.7e-7) is within the hover limit
    assert 5.7e-7 < BEE.max_torque[2] < 1.13e-6


def test_quasi_steady_force_law_reproduces_60deg_thrust():
    """Eq. (1): force ~ a^2; at 60 deg stroke four wings give ~1.8 mN (Sec. IV-B, Fig. 5)."""
    total = 4 * BEE.force_coefficient * BEE.flap_frequency**2 * math.radians(30) ** 2
    assert total == pytest.approx(1.8e-3, rel=0.02)
    a = BEE.wing_amplitudes([BEE.wing_force_max] * 4)
    assert np.allclose(a, math.radians(37.5))


def test_robobee_actuator_model_is_the_adaptive_controllers_model():
    """Gamma' = gamma (T_c - T_o - Gamma); F_b = m Gamma [eps_x, -eps_y, 1]; tau = tau_c + tau_o."""
    act = RB.actuator_function()
    Gamma = 9.0
    u = np.array([RB.mass * 10.0, 1e-7, -2e-7, 5e-8])
    force, torque, dxa, sat = (np.array(o).ravel() for o in act(u, [Gamma]))
    ex, ey = RB.misalignment
    assert np.allclose(force, RB.mass * Gamma * np.array([ex, -ey, 1]), rtol=1e-12)
    assert np.allclose(torque, u[1:] + np.array(RB.torque_offset), rtol=1e-12)
    assert dxa[0] == pytest.approx(RB.thrust_lag * (10.0 - RB.thrust_offset - Gamma))
    assert sat[0] == 0
    _, torque, dxa, sat = (np.array(o).ravel() for o in act([1.0, 1.0, 0, 0], [Gamma]))
    assert sat[0] == 1 and torque[0] == pytest.approx(RB.torque_limit[0])
    assert dxa[0] == pytest.approx(RB.thrust_lag * (RB.max_thrust / RB.mass - Gamma))


def test_parametric_actuator_function_matches_built_in():
    for r in (BEE, RB):
        xa = r.hover_actuator_state()
        u = np.r_[r.hover_thrust * 1.1, 2e-7, -1e-7, 1e-7]
        a = r.actuator_function()(u, xa)
        b = r.actuator_function(parametric=True)(u, xa, r.actuator_parameters(), r.mass)
        for x, y in zip(a, b, strict=True):
            assert np.allclose(np.array(x), np.array(y), rtol=1e-14, atol=0)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="wing_forces"):
        BEE.wing_wrench([1, 2, 3])
    with pytest.raises(ValueError, match="wing_forces"):
        BEE.wing_wrench([1e-4, -1e-4, 1e-4, 1e-4])  # a magnitude cannot be negative
    with pytest.raises(ValueError, match="mass"):
        plant.bee_plus_plus(mass=-1.0)
    with pytest.raises(ValueError, match="inertia must be positive definite"):
        plant.bee_plus_plus(inertia=-np.diag([1.0, 1.0, 4.0]) * 1e-9)
    with pytest.raises(ValueError, match="inertia must be symmetric"):
        plant.bee_plus_plus(inertia=np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 4.0]]) * 1e-9)
    with pytest.raises(ValueError, match="beta"):
        plant.bee_plus_plus(beta=float("nan"))
    with pytest.raises(ValueError, match="d3"):
        plant.bee_plus_plus(d3=0.0)
    with pytest.raises(ValueError, match="random_torque_std"):
        plant.Disturbances(random_torque_std=(1e-7, 0.0))
    with pytest.raises(ValueError, match="torque_offset"):
        plant.robobee(torque_offset=(1.0, 2.0))
    with pytest.raises(TypeError):
        plant.robobee(no_such_field=1)


def test_max_torque_of_changed_robots_uses_their_own_numbers():
    """The actuator map behind ``max_torque`` is built once per robot class (a campaign's
    perturbed robots each need it); every instance still gets the torque of its own numbers:
    the closed forms of the Bee++ at hover (m g d1, m g d3 tan(beta)) and the RoboBee's limit."""
    import dataclasses

    first = BEE.max_torque  # builds the class's map with the nominal numbers
    bee = dataclasses.replace(BEE, mass=1.3 * BEE.mass, d1=1.1 * BEE.d1, d3=0.8 * BEE.d3,
                              beta=math.radians(7.0))
    g = bee.hover_thrust
    assert bee.max_torque[0] == pytest.approx(g * bee.d1, rel=1e-12)
    assert bee.max_torque[2] == pytest.approx(g * bee.d3 * math.tan(bee.beta), rel=1e-12)
    assert not np.allclose(bee.max_torque, first)
    rb = dataclasses.replace(plant.robobee(), torque_limit=(2e-6, 3e-6, 4e-7))
    assert rb.max_torque == pytest.approx([2e-6, 3e-6, 4e-7], rel=1e-12)
