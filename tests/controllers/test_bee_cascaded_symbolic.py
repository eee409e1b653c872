"""Symbolic checks of the Bee++ attitude stage (Bena et al. 2022, eqs. 6-8, 12, 18).

Truth here is independent of the code under test: the closed-loop error dynamics of eq. 12 are
rebuilt from the rigid-body model (eq. 3) by CasADi's chain rule, rotation-matrix properties,
and the paper's definitions of the desired frame.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.cascaded.attitude import (
    attitude_error,
    attitude_torque,
    body_frame_reference,
    desired_quaternion,
    desired_rotation,
    shortest_desired_quaternion,
    yaw_rate_reference,
)
from plant.quaternion import euler_zyx, quat_kinematics, quat_multiply, rotation_matrix

J = np.diag([2.5e-9, 2.7e-9, 4e-9]) + 1e-10 * np.array([[0, 1, 0], [1, 0, 0.5], [0, 0.5, 0]])
KQ = np.diag([4.5e-6, 5e-6, 1.6e-6])
KW = np.diag([1.2e-7, 1.1e-7, 1.0e-7])


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _error_dynamics(omega_frame: str) -> ca.Function:
    """(state) -> (residual of eq. 12 line 1, residual of line 2), by the chain rule.

    ``omega_frame`` says how the desired-frame rate ``w_D`` (D components) is passed to eq. 8:
    ``"body"`` (R^T R_d w_D, our claim) or ``"desired"`` (w_D unchanged, a wrong choice).
    """
    q, qd = ca.SX.sym("q", 4), ca.SX.sym("qd", 4)
    w, wD, dwD = ca.SX.sym("w", 3), ca.SX.sym("wD", 3), ca.SX.sym("dwD", 3)
    Rd = rotation_matrix(qd)
    if omega_frame == "body":
        omega_d, domega_d = body_frame_reference(q, w, Rd @ wD, Rd @ dwD)
    else:
        omega_d, domega_d = wD, dwD
    tau = attitude_torque(q, w, qd, omega_d, domega_d, ca.DM(J), ca.DM(KQ), ca.DM(KW))
    # Rigid body, eq. 3, and the desired frame's own kinematics.
    q_dot = quat_kinematics(q, w)
    qd_dot = quat_kinematics(qd, wD)
    w_dot = ca.solve(ca.DM(J), tau - ca.cross(w, ca.DM(J) @ w))
    q_e = attitude_error(q, qd)
    dq_e = ca.jacobian(q_e, q) @ q_dot + ca.jacobian(q_e, qd) @ qd_dot
    omega_e = omega_d - w
    domega_e = (ca.jacobian(omega_d, q) @ q_dot + ca.jacobian(omega_d, qd) @ qd_dot
                + ca.jacobian(omega_d, wD) @ dwD + ca.jacobian(omega_d, w) @ w_dot
                - w_dot)
    line1 = dq_e - 0.5 * quat_multiply(ca.vertcat(0, omega_e), q_e)
    line2 = domega_e + ca.solve(ca.DM(J), ca.DM(KQ) @ q_e[1:4] + ca.DM(KW) @ omega_e)
    return ca.Function("res", [q, qd, w, wD, dwD], [line1, line2])


def _random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (_unit(rng.normal(size=4)), _unit(rng.normal(size=4)), 5 * rng.normal(size=3),
               5 * rng.normal(size=3), 50 * rng.normal(size=3))


def test_eq12_holds_with_omega_d_in_body_frame():
    res = _error_dynamics("body")
    for state in _random_states(50):
        l1, l2 = res(*state)
        assert np.max(np.abs(np.asarray(l1))) < 1e-9
        # line 2 is an angular acceleration of order |J^-1 Kq| ~ 1e3: relative check.
        assert np.max(np.abs(np.asarray(l2))) < 1e-6


def test_eq12_fails_with_omega_d_in_desired_frame():
    """The frame matters: passing D-frame components breaks eq. 12 (this test can fail)."""
    res = _error_dynamics("desired")
    worst = max(float(np.max(np.abs(np.asarray(res(*s)[0])))) for s in _random_states(10))
    assert worst > 1e-2


def test_attitude_error_is_relative_rotation():
    """R(q_e) = R(q)^T R(q_d): q_e is D relative to B (eq. 7)."""
    for q, qd, *_ in _random_states(20, seed=1):
        Re = np.asarray(rotation_matrix(ca.DM(attitude_error(ca.DM(q), ca.DM(qd)))))
        R, Rd = np.asarray(rotation_matrix(ca.DM(q))), np.asarray(rotation_matrix(ca.DM(qd)))
        np.testing.assert_allclose(Re, R.T @ Rd, atol=1e-12)


def test_small_error_torque_is_kq_half_angle():
    """For a small rotation theta about a body axis, tau = Kq * theta/2 * axis (+ damping)."""
    theta = 1e-4
    q = _unit([0.9, 0.1, -0.2, 0.3])
    axis = _unit([0.3, -0.5, 0.8])
    dq = np.concatenate([[np.cos(theta / 2)], np.sin(theta / 2) * axis])
    qd = np.asarray(quat_multiply(ca.DM(q), ca.DM(dq))).ravel()
    z = ca.DM.zeros(3)
    tau = np.asarray(attitude_torque(ca.DM(q), z, ca.DM(qd), z, z, J, KQ, KW)).ravel()
    np.testing.assert_allclose(tau, KQ @ axis * theta / 2, rtol=1e-6)


def test_gyroscopic_switch_is_exactly_the_coupling_term():
    q = _unit([1, 0.2, 0.1, -0.3])
    w = np.array([3.0, -2.0, 7.0])
    z = ca.DM.zeros(3)
    on = attitude_torque(ca.DM(q), ca.DM(w), ca.DM(q), z, z, J, KQ, KW)
    off = attitude_torque(ca.DM(q), ca.DM(w), ca.DM(q), z, z, J, KQ, KW, gyroscopic=False)
    np.testing.assert_allclose(np.asarray(on - off).ravel(), np.cross(w, J @ w), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(off).ravel(), -KW @ w, rtol=1e-12)


def test_eq18_is_yaw_rate_in_body_frame():
    q = _unit([0.8, 0.3, -0.1, 0.4])
    R = np.asarray(rotation_matrix(ca.DM(q)))
    w = np.array([1.0, 2.0, 3.0])
    wd, dwd = yaw_rate_reference(ca.DM(q), ca.DM(w), 2.0, 5.0)
    np.testing.assert_allclose(np.asarray(wd).ravel(), 2.0 * R[2, :], atol=1e-14)
    np.testing.assert_allclose(np.asarray(dwd).ravel(), 5.0 * R[2, :] - np.cross(w, 2 * R[2, :]),
                               atol=1e-13)


angles = st.floats(-np.pi, np.pi, allow_nan=False)
forces = st.lists(st.floats(-1e-2, 1e-2, allow_nan=False), min_size=3, max_size=3)


@pytest.mark.integration
@settings(max_examples=300, deadline=None)
@given(f_a=forces, psi=angles)
def test_desired_rotation_is_proper_everywhere(f_a, psi):
    """Eq. 6 with fallbacks gives a finite rotation matrix for every f_a (even 0) and psi_d."""
    R = np.asarray(desired_rotation(ca.DM(f_a), psi))
    assert np.all(np.isfinite(R))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    n = np.linalg.norm(f_a)
    if n > 1e-8:
        np.testing.assert_allclose(R[:, 2], np.asarray(f_a) / n, atol=1e-9)
    q = np.asarray(desired_quaternion(ca.DM(f_a), psi)).ravel()
    assert abs(np.linalg.norm(q) - 1) < 1e-9 and q[0] >= 0
    np.testing.assert_allclose(np.asarray(rotation_matrix(ca.DM(q))), R, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(f_a=forces, psi=angles)
def test_desired_yaw_is_psi_d(f_a, psi):
    """Eq. 6 puts b1d in the vertical plane of heading psi_d, so its Z-Y-X yaw is psi_d."""
    f = np.asarray(f_a)
    if f[2] < 0.3 * np.linalg.norm(f) or np.linalg.norm(f) < 1e-6:
        return  # yaw of a frame tilted beyond 72 deg / upside down is not psi_d by definition
    yaw = float(euler_zyx(desired_quaternion(ca.DM(f_a), psi))[2])
    assert np.angle(np.exp(1j * (yaw - psi))) == pytest.approx(0.0, abs=1e-9)


def test_desired_rotation_continuous_at_hover_and_singular_heading():
    """b3d parallel to y_psi (90 deg roll) is handled; b1d keeps pointing along +x_psi."""
    for f in ([0, 1e-3, 0], [0, 1e-3, 1e-5], [0, -1e-3, 0], [0, 0, 1e-3], [0, 0, 0]):
        R = np.asarray(desired_rotation(ca.DM(f), 0.0))
        assert np.all(np.isfinite(R))
        assert R[0, 0] > 0.99
    # Upside down (b3d = -n3), eq. 6 as printed gives b1d = -x_psi.
    assert float(desired_rotation(ca.DM([0, 0, -1e-3]), 0.0)[0, 0]) == pytest.approx(-1.0)
    # Either side of the fallback threshold (roll about x_psi), b1d does not flip.
    a = np.asarray(desired_rotation(ca.DM([0, 1e-3, 0.99e-4]), 0.0))
    b = np.asarray(desired_rotation(ca.DM([0, 1e-3, 1.01e-4]), 0.0))
    assert np.linalg.norm(a[:, 0] - b[:, 0]) < 1e-2


def test_shortest_quaternion_gives_nonnegative_scalar_part():
    for q, qd, *_ in _random_states(30, seed=2):
        qs = np.asarray(shortest_desired_quaternion(ca.DM(q), ca.DM(qd))).ravel()
        assert np.allclose(qs, qd) or np.allclose(qs, -qd)
        assert float(attitude_error(ca.DM(q), ca.DM(qs))[0]) >= 0


def test_thrust_command_is_eq5_projection_on_body_z():
    """Eq. 5: ``f = f_a . b3`` with b3 the body z axis (truth: scipy's rotation of e3)."""
    from scipy.spatial.transform import Rotation

    from controllers.cascaded.controller import thrust_command

    rng = np.random.default_rng(11)
    for _ in range(10):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        f_a = rng.normal(scale=1e-3, size=3)
        b3 = Rotation.from_quat([q[1], q[2], q[3], q[0]]).apply([0.0, 0.0, 1.0])
        assert float(thrust_command(ca.DM(f_a), ca.DM(q))) == pytest.approx(f_a @ b3, rel=1e-12)
