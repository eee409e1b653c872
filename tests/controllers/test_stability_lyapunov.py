"""controllers.stability: Lyapunov checks (Bena et al. 2022, eqs. 15-17) and region of attraction.

Every "holds" is paired with a gain choice that breaks an assumption of the printed proof, and the
reported counterexample is re-evaluated by hand here (eq. 12 and the gradient of eq. 15 in NumPy).
The RK4 fold is checked against SciPy's adaptive integrator on eq. 12 written by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controllers.stability as stab
from controllers import default_gains
from plant import bee_plus_plus, robobee

ROBOTS = {"Bee++": bee_plus_plus(), "RoboBee": robobee()}


def robot_loop(name):
    robot = ROBOTS[name]
    g = default_gains(robot)
    return robot.inertia, np.diag(g.kq), np.diag(g.kw)


def vdot_by_hand(qe, we, J, Kq, Kw, gyroscopic=True):
    """dV/dt of eq. 15 along the closed loop (reference at rest), NumPy."""
    n = qe[1:]
    omega = -we
    tau = Kq @ n + Kw @ we + (np.cross(omega, J @ omega) if gyroscopic else 0)
    domega = np.linalg.solve(J, tau - np.cross(omega, J @ omega))
    dwe = -domega
    dm = -0.5 * we @ n
    P = np.linalg.solve(Kq, J)
    return 0.5 * dwe @ P @ we + 0.5 * we @ P @ dwe - 2 * dm


@pytest.mark.parametrize("name", ROBOTS)
def test_lyapunov_holds_for_default_gains(name):
    J, Kq, Kw = robot_loop(name)
    c = stab.lyapunov_check(J, Kq, Kw, rng=np.random.default_rng(0), n_samples=2000,
                            n_trajectories=8)
    assert c.holds and c.identity_holds and c.positive_definite
    assert c.counterexample is None
    assert c.max_vdot <= 0 and c.max_vdot_trajectories <= 1e-9
    assert all(c.assumptions.values())


def test_non_commuting_gain_breaks_eq17():
    """K_q^-1 J not symmetric (K_q not diagonal in J's axes): eq. 17 fails, V̇ > 0 somewhere."""
    J = np.diag([1.4e-9, 2.0e-9, 4e-9])
    Kq = np.array([[2e-6, 5e-7, 0], [5e-7, 2e-6, 0], [0, 0, 1e-6]])
    Kw = np.array([4e-8, 4e-8, 5e-8])
    c = stab.lyapunov_check(J, Kq, Kw, rng=np.random.default_rng(1), n_samples=4000,
                            n_trajectories=0)
    assert not c.assumptions["Kq^-1 J symmetric"]
    assert not c.identity_holds and not c.holds
    ce = c.counterexample
    assert ce["Vdot"] > 0
    hand = vdot_by_hand(ce["q_e"], ce["omega_e"], J, Kq, np.diag(Kw))
    assert ce["Vdot"] == pytest.approx(hand, rel=1e-8)


def test_gyroscopic_term_off_breaks_eq17_for_robobee():
    """Sec. IV-A (ω × Jω off): V̇ gains ω_e^T K_q^-1 (ω × J ω); an unequal K_q exposes it.

    RoboBee inertia with a slow yaw loop (K_q⁻¹J far from a multiple of I).  The gains are fixed
    here rather than taken from the defaults: whether the defaults expose the term depends on how
    close their per-axis bandwidths are, which is a tuning choice, not what this test is about.
    """
    J = ROBOTS["RoboBee"].inertia
    Kq = np.diag([1.136e-6, 1.072e-6, 5.76e-8])
    Kw = np.diag([4.544e-8, 4.288e-8, 6.48e-9])
    c = stab.lyapunov_check(J, Kq, Kw, rng=np.random.default_rng(2), n_samples=4000,
                            n_trajectories=0, gyroscopic=False)
    assert not c.assumptions["omega x J omega cancelled by the law"]
    assert not c.identity_holds and not c.holds
    ce = c.counterexample
    hand = vdot_by_hand(ce["q_e"], ce["omega_e"], J, Kq, Kw, gyroscopic=False)
    assert ce["Vdot"] > 0 and ce["Vdot"] == pytest.approx(hand, rel=1e-8)


def test_gyroscopic_off_is_harmless_with_scalar_kq():
    """With K_q = k I, ω_e^T K_q^-1 (ω × J ω) = 0: eq. 17 still holds although ω × Jω is off."""
    J = np.diag([1.4e-9, 2.0e-9, 4e-9])
    c = stab.lyapunov_check(J, np.full(3, 2e-6), np.array([4e-8, 5e-8, 6e-8]),
                            rng=np.random.default_rng(3), n_samples=2000, n_trajectories=0,
                            gyroscopic=False)
    assert c.holds and c.identity_holds


def test_indefinite_rate_gain_breaks_vdot_sign():
    J, Kq, Kw = robot_loop("Bee++")
    Kw = Kw.copy()
    Kw[0, 0] *= -1
    c = stab.lyapunov_check(J, Kq, Kw, rng=np.random.default_rng(4), n_samples=2000,
                            n_trajectories=4)
    assert not c.assumptions["sym(Kq^-1 Kw) positive definite"]
    assert not c.holds and c.identity_holds  # eq. 17 is right, its sign is not
    assert c.counterexample["Vdot"] > 0


def test_negative_kq_makes_v_indefinite():
    J, Kq, Kw = robot_loop("Bee++")
    c = stab.lyapunov_check(J, -Kq, Kw, rng=np.random.default_rng(5), n_samples=500,
                            n_trajectories=0)
    assert not c.positive_definite


def test_rk4_fold_matches_scipy():
    J, Kq, Kw = robot_loop("RoboBee")
    rng = np.random.default_rng(6)
    q0 = rng.normal(size=(3, 4))
    q0 /= np.linalg.norm(q0, axis=1, keepdims=True)
    x0 = np.hstack([q0, rng.normal(scale=5.0, size=(3, 3))])
    sim = stab.simulate_attitude_error(J, Kq, Kw, x0, dt=5e-4, duration=0.3)

    def rhs(_t, x):
        qe, we = x[:4], x[4:]
        dq = 0.5 * np.r_[-we @ qe[1:], qe[0] * we + np.cross(we, qe[1:])]
        return np.r_[dq, -np.linalg.solve(J, Kq @ qe[1:] + Kw @ we)]

    for k in range(3):
        ref = solve_ivp(rhs, (0, sim.duration), x0[k], rtol=1e-11, atol=1e-12).y[:, -1]
        np.testing.assert_allclose(sim.x_final[k], ref, atol=1e-7)


def test_region_of_attraction_and_unwinding():
    J, Kq, Kw = robot_loop("Bee++")
    angles = [30.0, 150.0, 210.0, 359.5]
    roa = stab.region_of_attraction(J, Kq, Kw, rng=np.random.default_rng(7), angles_deg=angles,
                                    n_per_angle=6)
    np.testing.assert_array_equal(roa.fraction_converged, 1.0)  # eq. 12: almost global
    np.testing.assert_array_equal(roa.fraction_unwinding, [0, 0, 1, 1])
    assert roa.mean_path_ratio[-1] > 50  # 0.5 deg of physical error, a full turn travelled
    short = stab.region_of_attraction(J, Kq, Kw, rng=np.random.default_rng(7), angles_deg=angles,
                                      n_per_angle=6, shortest=True)
    np.testing.assert_array_equal(short.fraction_converged, 1.0)
    np.testing.assert_array_equal(short.fraction_unwinding, 0.0)
    assert np.all(short.mean_path_ratio < 2)


def test_region_of_attraction_reports_divergence():
    J, Kq, Kw = robot_loop("Bee++")
    roa = stab.region_of_attraction(J, Kq, -Kw, rng=np.random.default_rng(8), angles_deg=[20.0],
                                    n_per_angle=4, duration=0.5, dt=1e-3)
    assert roa.fraction_converged[0] == 0.0


def test_region_bad_angles():
    J, Kq, Kw = robot_loop("Bee++")
    with pytest.raises(ValueError, match="angles_deg"):
        stab.region_of_attraction(J, Kq, Kw, rng=np.random.default_rng(0), angles_deg=[400.0])


def test_yaw_sine_flight_eq17_needs_the_gyroscopic_term():
    """Along a real rigid-body flight with the moving yaw reference of eq. 19, V̇ equals eq. 17
    with ω × Jω cancelled and not without it; V decays to zero in both (tracking)."""
    J, Kq, Kw = robot_loop("RoboBee")
    on = stab.attitude_flight(J, Kq, Kw, duration=1.5)
    off = stab.attitude_flight(J, Kq, Kw, duration=1.5, gyroscopic=False)
    assert on.identity_holds and on.holds
    assert not off.identity_holds
    assert on.V[-1] < 1e-6 * on.V[0] and off.V[-1] < 1e-6 * off.V[0]
    # The flight follows the rigid body: the final attitude is the yaw reference.
    psi = np.pi / 4 * np.sin(4.0 * on.t[-1])
    np.testing.assert_allclose(on.q[-1], [np.cos(psi / 2), 0, 0, np.sin(psi / 2)], atol=1e-5)


def test_yaw_sine_flight_non_commuting_gain_breaks_eq17():
    J = np.diag([1.4e-9, 2.0e-9, 4e-9])
    Kq = np.array([[2e-6, 0, 6e-7], [0, 2e-6, 0], [6e-7, 0, 1e-6]])
    fl = stab.attitude_flight(J, Kq, np.array([4e-8, 4e-8, 5e-8]), duration=1.0,
                              initial_error_deg=120.0)
    assert not fl.identity_holds
