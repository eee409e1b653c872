"""Differential flatness: analytic hover, finite differences, and open-loop flight of the inputs."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import plant
from plant.flatness import flat_function, flat_inputs
from plant.quaternion import euler_zyx, quat_conjugate, quat_multiply
from plant.rigid_body import dynamics_function, state_vector
from plant.signals import REF_DIM

BEE = plant.bee_plus_plus()


def figure_eight(t):
    """Analytic jets (K, 22) of a 3-D figure eight with a sinusoidal yaw."""
    t = np.atleast_1d(t)
    A, B, C, w = 0.05, 0.04, 0.02, 3.0
    out = np.zeros((t.size, REF_DIM))
    for n in range(5):  # n-th derivative of sin(w t + phase)
        out[:, 3 * n + 0] = A * w**n * np.sin(w * t + n * np.pi / 2)
        out[:, 3 * n + 1] = B * (2 * w) ** n * np.sin(2 * w * t + n * np.pi / 2)
        out[:, 3 * n + 2] = C * w**n * np.cos(w * t + n * np.pi / 2)
    out[:, 2] += 0.15
    out[:, 15] = 0.6 * np.sin(2 * t)
    out[:, 16] = 1.2 * np.cos(2 * t)
    out[:, 17] = -2.4 * np.sin(2 * t)
    return out


def test_hover_with_yaw():
    f = flat_function(BEE)
    for psi in (0.0, 0.7, -2.5, 3.0):
        q, w, dw, thrust, tau = (np.array(o).ravel() for o in f(np.zeros(15), [psi, 0, 0]))
        assert np.allclose(q, [np.cos(psi / 2), 0, 0, np.sin(psi / 2)], atol=1e-12)
        assert np.allclose(w, 0) and np.allclose(dw, 0) and np.allclose(tau, 0)
        assert thrust[0] == pytest.approx(BEE.hover_thrust)


def test_yaw_rate_in_hover_is_body_z():
    out = flat_function(BEE)(np.zeros(15), [0.3, 1.5, -2.0])
    assert np.allclose(np.array(out[1]).ravel(), [0, 0, 1.5])
    assert np.allclose(np.array(out[2]).ravel(), [0, 0, -2.0])
    assert np.allclose(np.array(out[4]).ravel(), BEE.inertia @ [0, 0, -2.0])


def test_rates_agree_with_finite_differences_and_yaw_is_zyx():
    h = 1e-5
    t = np.linspace(0, 2, 41)
    fi, fp, fm = (flat_inputs(BEE, figure_eight(t + d)) for d in (0.0, h, -h))
    # body rate from the quaternion increment q* (x) q(t+h) - independent of the symbolic jet
    for k in range(t.size):
        qm, qp = fm.quaternion[k], fp.quaternion[k]
        if qm @ qp < 0:
            qp = -qp
        dq = np.array(ca.evalf(quat_multiply(quat_conjugate(ca.DM(qm)), ca.DM(qp)))).ravel()
        omega_fd = dq[1:] / h  # 2 * vec / (2h)
        assert np.allclose(fi.angular_velocity[k], omega_fd, atol=1e-6)
    dw_fd = (fp.angular_velocity - fm.angular_velocity) / (2 * h)
    assert np.allclose(fi.angular_acceleration, dw_fd, atol=1e-3)
    ref = figure_eight(t)
    for k in range(t.size):
        e = np.array(ca.evalf(euler_zyx(ca.DM(fi.quaternion[k])))).ravel()
        assert np.angle(np.exp(1j * (e[2] - ref[k, 15]))) == pytest.approx(0, abs=1e-9)
    acc = ref[:, 6:9] + [0, 0, plant.GRAVITY]
    assert np.allclose(fi.thrust, BEE.mass * np.linalg.norm(acc, axis=1))


def test_open_loop_flat_inputs_follow_the_trajectory():
    """Integrate the rigid body (solve_ivp) under the flat thrust/torque: it tracks p(t)."""
    rb = dynamics_function()
    p = BEE.rigid_body_parameters()

    def rhs(t, x):
        fi = flat_inputs(BEE, figure_eight(t))
        w = np.r_[0, 0, fi.thrust[0], fi.torque[0], 0, 0, 0]
        return np.array(rb(x, w, p)).ravel()

    r0 = figure_eight(0.0)[0]
    f0 = flat_inputs(BEE, r0[None])
    x0 = state_vector(r0[0:3], r0[3:6], f0.quaternion[0], f0.angular_velocity[0])
    sol = solve_ivp(rhs, (0, 1.5), x0, rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(0, 1.5, 16)
    X = sol.sol(t).T
    assert np.max(np.abs(X[:, 0:3] - figure_eight(t)[:, 0:3])) < 1e-6
    q_ref = flat_inputs(BEE, figure_eight(t)).quaternion
    assert np.min(np.abs(np.einsum("ki,ki->k", X[:, 6:10], q_ref))) > 1 - 1e-9


def test_bad_reference_raises():
    with pytest.raises(ValueError, match="ref_samples"):
        flat_inputs(BEE, np.zeros((3, 5)))


def test_flatness_frame_is_the_controllers_eq6_frame():
    """The feedforward differentiates the attitude the controller targets (one eq. (6))."""
    from controllers.cascaded.attitude import desired_rotation
    from plant.flatness import flat_rotation

    rng = np.random.default_rng(7)
    for _ in range(20):
        a, psi = rng.normal(scale=5.0, size=3), rng.uniform(-np.pi, np.pi)
        f_a = BEE.mass * (a + np.array([0.0, 0.0, plant.GRAVITY]))
        R_flat = np.array(ca.evalf(flat_rotation(ca.DM(a), psi)))
        R_ctrl = np.array(ca.evalf(desired_rotation(ca.DM(f_a), psi)))
        assert np.allclose(R_flat, R_ctrl, atol=1e-12)


def test_flatness_finite_where_printed_eq6_is_singular():
    """b3 horizontal along y_c: eq. (6) divides by zero; the map stays finite and proper."""
    f = flat_function(BEE)
    flat = np.zeros(15)
    flat[6:9] = [0.0, 5.0, -plant.GRAVITY]  # a + g n3 = [0, 5, 0]: b3 = y_c for psi = 0
    flat[9:12] = [0.1, 0.2, 0.3]
    q, w, dw, thrust, tau = (np.array(o).ravel() for o in f(flat, np.array([0.0, 0.1, 0.0])))
    for v in (q, w, dw, thrust, tau):
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) < 1e3)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    assert thrust[0] == pytest.approx(BEE.mass * 5.0)


def test_time_derivatives_equal_the_full_jacobian_chain_rule():
    """omega and its derivative come from forward directional derivatives (jtimes); a second
    method, the whole Jacobian times the derivatives of its arguments, gives the same numbers
    on random flat outputs (including strong tilts and fast yaw)."""
    from plant.flatness import flat_outputs_to_state, flat_rotation
    from plant.quaternion import vee

    flat, yaw = ca.SX.sym("flat", 15), ca.SX.sym("yaw", 3)
    J = ca.DM(np.diag([1.4e-9, 1.6e-9, 0.9e-9]))
    _, omega, domega, _, _ = flat_outputs_to_state(flat, yaw, 9.5e-5, J)
    a, j, s = flat[6:9], flat[9:12], flat[12:15]

    def chain(expr, z, dz):
        return ca.reshape(ca.jacobian(ca.vec(expr), z) @ dz, expr.shape[0], expr.shape[1])

    R = flat_rotation(a, yaw[0])
    w2 = vee(R.T @ chain(R, ca.vertcat(a, yaw[0]), ca.vertcat(j, yaw[1])))
    dw2 = chain(w2, ca.vertcat(a, j, yaw[0], yaw[1]), ca.vertcat(j, s, yaw[1], yaw[2]))
    f = ca.Function("f", [flat, yaw], [omega, domega, w2, dw2])
    rng = np.random.default_rng(3)
    for _ in range(300):
        x = rng.standard_normal(15) * np.repeat([0.1, 0.5, 8.0, 50.0, 500.0], 3)
        y = rng.standard_normal(3) * [3.0, 5.0, 50.0]
        w, dw, w_ref, dw_ref = (np.array(v).ravel() for v in f(x, y))
        np.testing.assert_allclose(w, w_ref, rtol=1e-12, atol=1e-12 * np.abs(w_ref).max())
        np.testing.assert_allclose(dw, dw_ref, rtol=1e-12, atol=1e-12 * np.abs(dw_ref).max())
