"""controllers.stability: eq. 12 derived, its equilibria and Jacobians (Bena et al. 2022, III-D).

Independent truth: eq. 12 and the Jacobian eq. 13 written out by hand here in NumPy (with the sign
corrections documented in controllers/stability/attitude.py), the printed eq. 14, and the roots of
the per-axis 2x2 blocks ``λ² + (k_ω/J) λ + m_e k_q/(2J) = 0`` of a diagonal loop.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import controllers.stability as stab
from controllers import default_gains
from plant import bee_plus_plus, robobee
from plant.quaternion import quat_conjugate, quat_multiply

ROBOTS = {"Bee++": bee_plus_plus(), "RoboBee": robobee()}


def hat(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def qmul(p, q):
    return np.r_[p[0] * q[0] - p[1:] @ q[1:], p[0] * q[1:] + q[0] * p[1:] + np.cross(p[1:], q[1:])]


def eq12_by_hand(qe, we, J, Kq, Kw):
    """Eq. 12 as printed (NumPy)."""
    return np.r_[0.5 * qmul(np.r_[0, we], qe), -np.linalg.solve(J, Kq @ qe[1:] + Kw @ we)]


def eq13_by_hand(qe, we, J, Kq, Kw, printed=False):
    """Eq. 13; ``printed=False`` with the corrected signs of the Ω_e and N_e blocks."""
    m, n = qe[0], qe[1:]
    s = -1.0 if printed else 1.0
    A = np.zeros((7, 7))
    A[0, 1:4] = -0.5 * we
    A[0, 4:7] = -0.5 * n
    A[1:4, 0] = 0.5 * we
    A[1:4, 1:4] = s * 0.5 * hat(we)
    A[1:4, 4:7] = 0.5 * (m * np.eye(3) - s * hat(n))
    A[4:7, 1:4] = -np.linalg.solve(J, Kq)
    A[4:7, 4:7] = -np.linalg.solve(J, Kw)
    return A


def robot_loop(name):
    robot = ROBOTS[name]
    g = default_gains(robot)
    return robot.inertia, np.diag(g.kq), np.diag(g.kw)


def random_state(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q), rng.normal(scale=20.0, size=3)


@pytest.mark.parametrize("name", ROBOTS)
def test_derived_field_is_eq12(name):
    J, Kq, Kw = robot_loop(name)
    f = stab.attitude_vector_field(J, Kq, Kw)
    rng = np.random.default_rng(1)
    for _ in range(20):
        qe, we = random_state(rng)
        got = np.array(f(np.r_[qe, we]).full()).ravel()
        want = eq12_by_hand(qe, we, J, Kq, Kw)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_gyroscopic_off_adds_the_uncancelled_term():
    """With ω × Jω switched off (Sec. IV-A) the derived field differs from eq. 12 by exactly it."""
    J, Kq, Kw = robot_loop("RoboBee")
    f = stab.attitude_vector_field(J, Kq, Kw, gyroscopic=False)
    rng = np.random.default_rng(2)
    qe, we = random_state(rng)
    got = np.array(f(np.r_[qe, we]).full()).ravel()
    omega = -we  # reference at rest
    extra = np.linalg.solve(J, np.cross(omega, J @ omega))
    np.testing.assert_allclose(got[4:], eq12_by_hand(qe, we, J, Kq, Kw)[4:] + extra, rtol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_eq13_by_hand(name):
    J, Kq, Kw = robot_loop(name)
    jac = stab.attitude_jacobian(J, Kq, Kw)
    rng = np.random.default_rng(3)
    for _ in range(10):
        qe, we = random_state(rng)
        A = np.array(jac(np.r_[qe, we]).full())
        want = eq13_by_hand(qe, we, J, Kq, Kw)
        np.testing.assert_allclose(A, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
        # The printed eq. 13 is not the Jacobian of eq. 12 away from the equilibria.
        assert not np.allclose(A, eq13_by_hand(qe, we, J, Kq, Kw, printed=True))


@pytest.mark.parametrize("name", ROBOTS)
def test_equilibria_two_found_and_eq14(name):
    J, Kq, Kw = robot_loop(name)
    eqs = stab.attitude_equilibria(J, Kq, Kw)
    assert len(eqs) == 2
    plus, minus = eqs
    np.testing.assert_allclose(plus.q_e, [1, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(minus.q_e, [-1, 0, 0, 0], atol=1e-9)
    for e in eqs:
        np.testing.assert_allclose(e.omega_e, 0, atol=1e-6)
        assert e.jacobian.shape == (7, 7) and e.eigenvalues.shape == (7,)
        # Both are the same physical attitude (double cover).
        np.testing.assert_allclose(e.rotation, np.eye(3), atol=1e-9)
        assert e.physical_error_angle < 1e-6
    assert plus.stable and plus.verdict == "asymptotically stable"
    assert not minus.stable and minus.verdict == "unstable"
    # Eq. 14 as printed (the sign slips of eq. 13 vanish at the equilibria).
    eq14 = np.zeros((7, 7))
    eq14[1:4, 4:7] = -0.5 * np.eye(3)
    eq14[4:7, 1:4] = -np.linalg.solve(J, Kq)
    eq14[4:7, 4:7] = -np.linalg.solve(J, Kw)
    np.testing.assert_allclose(minus.jacobian, eq14, atol=1e-9 * np.abs(eq14).max())
    np.testing.assert_allclose(plus.jacobian, eq13_by_hand(plus.q_e, plus.omega_e, J, Kq, Kw),
                               atol=1e-9 * np.abs(eq14).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_eigenvalues_are_the_roots_of_the_2x2_blocks(name):
    J, Kq, Kw = robot_loop(name)
    for e in stab.attitude_equilibria(J, Kq, Kw):
        m = np.sign(e.q_e[0])
        roots = []
        for i in range(3):
            roots += list(np.roots([1.0, Kw[i, i] / J[i, i], m * Kq[i, i] / (2 * J[i, i])]))
        roots = np.array(roots)
        got = e.tangent_eigenvalues
        for r in roots:  # multiset match
            k = np.argmin(np.abs(got - r))
            assert abs(got[k] - r) < 1e-7 * np.abs(roots).max()
            got = np.delete(got, k)
        # The seventh eigenvalue is the unit-norm constraint's zero; [q_e; 0] a left eigenvector.
        assert abs(e.constraint_eigenvalue) < 1e-9
        n = np.r_[e.q_e, np.zeros(3)]
        np.testing.assert_allclose(n @ e.jacobian, 0, atol=1e-9)
        assert np.min(np.abs(e.eigenvalues)) < 1e-9
        # Unstable equilibrium: a root with positive real part, as eq. 14's claim says.
        assert (roots.real.max() > 0) == (m < 0)


@settings(max_examples=8, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1))
def test_equilibria_for_random_spd_gains(seed):
    """Any symmetric positive-definite J, K_q, K_ω: the same two equilibria, one stable."""
    rng = np.random.default_rng(seed)

    def spd(scale):
        M = rng.normal(size=(3, 3))
        return scale * (M @ M.T + 0.5 * np.eye(3))

    J, Kq, Kw = spd(1e-9), spd(1e-6), spd(1e-7)
    eqs = stab.attitude_equilibria(J, Kq, Kw, n_starts=32, seed=seed)
    assert [round(e.q_e[0]) for e in eqs] == [1, -1]
    assert [e.stable for e in eqs] == [True, False]


def test_equilibria_are_solved_for_not_assumed():
    """A law with a constant torque bias τ0 moves the equilibria to n_e = -K_q^-1 τ0."""
    J, Kq, Kw = robot_loop("Bee++")
    tau0 = np.array([3e-7, -2e-7, 1e-7])
    Jd, Kqd, Kwd = ca.DM(J), ca.DM(Kq), ca.DM(Kw)

    def law(q, w, q_d, w_d, dw_d):
        n_e = quat_multiply(quat_conjugate(q), q_d)[1:]
        return Kqd @ n_e + Kwd @ (w_d - w) + Jd @ dw_d + ca.cross(w, Jd @ w) + tau0

    eqs = stab.attitude_equilibria(J, Kq, Kw, torque_law=law)
    n = -np.linalg.solve(Kq, tau0)
    m = np.sqrt(1 - n @ n)
    assert len(eqs) == 2
    np.testing.assert_allclose(eqs[0].q_e, np.r_[m, n], atol=1e-9)
    np.testing.assert_allclose(eqs[1].q_e, np.r_[-m, n], atol=1e-9)
    assert eqs[0].stable and not eqs[1].stable


def test_shortest_way_law_makes_both_equilibria_stable():
    """BeeCascaded aims at ±q_d (m_e >= 0): the q_e = -1 equilibrium becomes stable."""
    J, Kq, Kw = robot_loop("Bee++")
    eqs = stab.attitude_equilibria(J, Kq, Kw, shortest=True)
    assert [e.stable for e in eqs] == [True, True]


def test_unstable_gain_reported():
    """A negative rate gain on one axis: no stable equilibrium, and the verdict says so."""
    J, Kq, Kw = robot_loop("Bee++")
    Kw = Kw.copy()
    Kw[2, 2] *= -1
    eqs = stab.attitude_equilibria(J, Kq, Kw)
    assert not any(e.stable for e in eqs)


@pytest.mark.parametrize("gyroscopic,autonomous", [(True, True), (False, False)])
def test_reference_dependence(gyroscopic, autonomous):
    J, Kq, Kw = robot_loop("RoboBee")
    dep = stab.reference_dependence(J, Kq, Kw, rng=np.random.default_rng(4),
                                    gyroscopic=gyroscopic)
    assert dep.autonomous is autonomous


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"J": np.ones((2, 2))}, "J must be"),
        ({"Kw": "stiff"}, "Kw must be"),
        ({"Kq": [1.0, np.nan, 1.0]}, "Kq contains non-finite"),
        ({"J": -np.eye(3)}, "J must be positive definite"),
        ({"n_starts": 0}, "n_starts"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"J": np.eye(3) * 1e-9, "Kq": np.ones(3) * 1e-6, "Kw": np.ones(3) * 1e-7}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        stab.attitude_equilibria(**args)


@settings(max_examples=10, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1))
def test_derived_field_is_eq12_for_random_full_gains(seed):
    """Eq. 12 holds for any inertia and full (non-diagonal, non-symmetric) gain matrices."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(3, 3))
    J = 1e-9 * (M @ M.T + np.eye(3))
    Kq, Kw = 1e-6 * rng.normal(size=(3, 3)), 1e-7 * rng.normal(size=(3, 3))
    f = stab.attitude_vector_field(J, Kq, Kw)
    qe, we = random_state(rng)
    got = np.array(f(np.r_[qe, we]).full()).ravel()
    want = eq12_by_hand(qe, we, J, Kq, Kw)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_sampled_axis_angle_quaternions_match_scipy():
    from scipy.spatial.transform import Rotation

    from controllers.stability._inputs import axis_angle_quaternions

    rng = np.random.default_rng(3)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0, 2 * np.pi, 50)
    q = axis_angle_quaternions(axis, angle)
    xyzw = Rotation.from_rotvec(axis * angle[:, None]).as_quat()
    truth = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    sign = np.sign(np.sum(q * truth, axis=1))[:, None]  # q and -q are the same rotation
    assert np.allclose(q, sign * truth, atol=1e-12)
