"""Rigid body: conservation laws, norm drift, and agreement with an independent integrator."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from plant.quaternion import quat_from_euler_zyx, rotation_matrix
from plant.rigid_body import (
    dynamics_function,
    rigid_body_parameters,
    rk4_function,
    rotational_dynamics,
    state_vector,
)
from plant.signals import GRAVITY

J = np.diag([1.4e-9, 2.5e-9, 4.0e-9])
P = rigid_body_parameters(95e-6, J)


def _integrate_rk4(x0, w, h, n, normalize=False):
    step = rk4_function(normalize)
    xs = step.mapaccum(n)(x0, np.tile(w, (n, 1)).T, P, h)
    return np.array(xs).T


def test_torque_free_conserves_momentum_and_energy():
    q0 = np.array(ca.evalf(quat_from_euler_zyx(0.3, -0.2, 1.0))).ravel()
    x0 = state_vector(quaternion=q0, angular_velocity=[8.0, 0.5, -5.0])
    xs = _integrate_rk4(x0, np.zeros(9), 1e-4, 20000)
    q = ca.SX.sym("q", 4)
    Rf = ca.Function("R", [q], [rotation_matrix(q)]).map(xs.shape[0])
    R = np.array(Rf(xs[:, 6:10].T)).reshape(3, xs.shape[0], 3)
    w = xs[:, 10:13]
    Jw = w @ J
    L = np.einsum("ikj,kj->ki", R, Jw)  # inertial angular momentum R J w
    L0 = R[:, 0, :] @ Jw[0]
    E = 0.5 * np.einsum("ki,ki->k", w, Jw)
    E0 = 0.5 * x0[10:13] @ J @ x0[10:13]
    assert np.max(np.linalg.norm(L - L0, axis=1)) < 1e-8 * np.linalg.norm(L0)
    assert np.max(np.abs(E - E0)) < 1e-8 * E0
    # the motion is not trivial: omega really tumbles
    assert np.ptp(w[:, 1]) > 1.0


@pytest.mark.integration
def test_quaternion_norm_drift_is_small_and_normalization_removes_it():
    x0 = state_vector(angular_velocity=[20.0, -15.0, 10.0])
    raw = _integrate_rk4(x0, np.zeros(9), 5e-4, 40000)
    drift = np.abs(np.linalg.norm(raw[:, 6:10], axis=1) - 1)
    assert drift.max() < 1e-6
    assert drift[-1] > 0  # RK4 alone does drift...
    normed = _integrate_rk4(x0, np.zeros(9), 5e-4, 40000, normalize=True)
    assert np.abs(np.linalg.norm(normed[:, 6:10], axis=1) - 1).max() < 1e-14  # ...projection not


def test_rk4_agrees_with_solve_ivp_on_the_same_function():
    f = dynamics_function()
    q0 = np.array(ca.evalf(quat_from_euler_zyx(0.1, 0.2, -0.4))).ravel()
    x0 = state_vector([0.0, 0.1, 0.15], [0.05, -0.02, 0.1], q0, [1.0, -2.0, 0.5])
    w = np.array([1e-5, -2e-5, 1.0e-3, 2e-9, -1e-9, 5e-10, 1e-6, 0.0, -2e-6])
    T, h = 0.5, 5e-4
    sol = solve_ivp(lambda t, x: np.array(f(x, w, P)).ravel(), (0, T), x0, rtol=1e-12,
                    atol=1e-14, method="DOP853")
    xs = _integrate_rk4(x0, w, h, int(round(T / h)))
    assert np.max(np.abs(xs[-1] - sol.y[:, -1])) < 1e-9


def test_free_fall_is_exact_parabola():
    x0 = state_vector([0.1, 0.2, 0.5], [0.3, -0.1, 1.0])
    xs = _integrate_rk4(x0, np.zeros(9), 1e-3, 400)
    t = 0.4
    expected = x0[0:3] + x0[3:6] * t - 0.5 * GRAVITY * np.array([0, 0, 1]) * t**2
    assert np.allclose(xs[-1, 0:3], expected, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=13, max_size=13),
       st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_rotational_dynamics_matches_full_function(xr, wr):
    x = np.array(xr)
    x[6:10] = x[6:10] + np.array([1.5, 0, 0, 0])
    x[6:10] /= np.linalg.norm(x[6:10])
    x[10:13] *= 30
    tau = np.array(wr[:3]) * 1e-7
    dq, dw = rotational_dynamics(J)(x[6:10], x[10:13], tau)
    dx = np.array(dynamics_function()(x, np.r_[0, 0, 0, tau, 0, 0, 0], P)).ravel()
    assert np.allclose(np.array(dq).ravel(), dx[6:10], rtol=1e-12, atol=1e-12)
    assert np.allclose(np.array(dw).ravel(), dx[10:13], rtol=1e-10, atol=1e-6)
    # Euler's equation, written independently with numpy
    w = x[10:13]
    assert np.allclose(dx[10:13], np.linalg.solve(J, tau - np.cross(w, J @ w)), rtol=1e-9)
