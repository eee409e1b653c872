"""trajgen.minimum_torque / feedforward / fastest_feasible against independent truth.

Independent references used here: numpy polynomial algebra for the constraints, a planar
closed-form pitch torque (tau_y = J_y theta'', theta = atan2(x'', z'' + g)) on a fine grid solved
with SciPy's SLSQP for the single-segment optimum, the Bee++ eq. (2) wing-force model for the
allocation, and the minimum-snap solution of the same constraints as the baseline.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npoly
from scipy.optimize import minimize

import plant
from plant.signals import GRAVITY
from trajgen.errors import InfeasibleError
from trajgen.fastest_feasible import fastest_feasible
from trajgen.feedforward import actuator_limits, feedforward
from trajgen.minimum_derivative import minimum_derivative
from trajgen.minimum_torque import minimum_torque, minimum_torque_solve

WP3 = np.array([[0.0, 0.0, 0.10], [0.05, 0.05, 0.12], [0.10, 0.0, 0.10]])


@pytest.fixture(scope="module")
def robobee():
    return plant.robobee()


@pytest.fixture(scope="module")
def bee():
    return plant.bee_plus_plus()


def _segment_derivative(traj, i: int, s: float, r: int) -> np.ndarray:
    """r-th time derivative of segment i at normalized time s, by numpy polynomial algebra."""
    c = traj.coefficients[i]
    h = traj.times[i + 1] - traj.times[i]
    return (
        np.array(
            [
                npoly.polyval(s, npoly.polyder(c[:, d], r)) if r else npoly.polyval(s, c[:, d])
                for d in range(c.shape[1])
            ]
        )
        / h**r
    )


def _dense_objective(traj, robot) -> float:
    return feedforward(traj, robot, samples_per_segment=4, quadrature_nodes=120).torque_objective


@pytest.fixture(scope="module")
def three_waypoints(robobee):
    t = np.array([0.0, 0.5, 1.0])
    res = minimum_torque_solve(WP3, t, robobee, limits=False)
    snap = minimum_derivative(WP3, t, order=4, degree=9, continuity=4, end_derivatives=4)
    return t, res, snap


def test_limits_off_never_worse_than_min_snap(three_waypoints, robobee):
    _, res, snap = three_waypoints
    j_torque, j_snap = _dense_objective(res.trajectory, robobee), _dense_objective(snap, robobee)
    assert j_torque <= j_snap * (1 + 1e-6)
    assert j_torque < 0.95 * j_snap  # the exact objective leaves room below minimum snap
    # the NLP's quadrature agrees with the 120-node check
    assert res.objective == pytest.approx(j_torque, rel=2e-3)


def test_constraints_hold(three_waypoints):
    t, res, _ = three_waypoints
    traj = res.trajectory
    assert traj.dim == 3 and traj.degree == 9
    np.testing.assert_allclose(traj.times, t)
    for i in range(2):
        np.testing.assert_allclose(_segment_derivative(traj, i, 0.0, 0), WP3[i], atol=1e-12)
        np.testing.assert_allclose(_segment_derivative(traj, i, 1.0, 0), WP3[i + 1], atol=1e-12)
    for r in range(1, 5):
        np.testing.assert_allclose(_segment_derivative(traj, 0, 0.0, r), 0, atol=1e-8)
        np.testing.assert_allclose(_segment_derivative(traj, 1, 1.0, r), 0, atol=1e-8)
        left, right = _segment_derivative(traj, 0, 1.0, r), _segment_derivative(traj, 1, 0.0, r)
        np.testing.assert_allclose(left, right, atol=1e-8 * 10**r)


def _smoothstep9(s):
    return 126 * s**5 - 420 * s**6 + 540 * s**7 - 315 * s**8 + 70 * s**9


@pytest.mark.integration
def test_single_segment_matches_planar_discretization(robobee):
    """Rest-to-rest along x, degree 13: four free coefficients each for x and z."""
    L, T, deg = 0.08, 0.6, 13
    wp = np.array([[0.0, 0.0, 0.1], [L, 0.0, 0.1]])
    res = minimum_torque_solve(wp, np.array([0.0, T]), robobee, degree=deg, limits=False)
    # independent: x = L B(s) + s^5 (1-s)^5 q_a(s), z = z0 + s^5 (1-s)^5 q_b(s), planar pitch
    s = np.linspace(0.0, 1.0, 3001)
    t = s * T
    Jy, taumax = robobee.inertia[1, 1], robobee.max_torque[1]
    fmin = 0.5 * robobee.mass * GRAVITY
    bump = npoly.polymul(npoly.polypow([0, 1], 5), npoly.polypow([1, -1], 5))
    base = L * np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70.0])

    def curves(p):
        cx = npoly.polyadd(base, npoly.polymul(bump, p[:4]))
        cz = npoly.polymul(bump, p[4:])
        ax = npoly.polyval(s, npoly.polyder(cx, 2)) / T**2
        az = npoly.polyval(s, npoly.polyder(cz, 2)) / T**2 + GRAVITY
        return cx, cz, ax, az

    def objective(p):
        _, _, ax, az = curves(p)
        theta = np.arctan2(ax, az)
        dd = np.gradient(np.gradient(theta, t), t)
        tau = Jy * dd / taumax
        return np.trapezoid(tau[5:-5] ** 2, t[5:-5]) / T

    def thrust_margin(p):
        _, _, ax, az = curves(p)
        return (robobee.mass * np.hypot(ax, az) - fmin)[::10] / fmin

    def solve(p0):
        return (
            minimize(
                lambda q: objective(q * L) * 1e6,
                p0 / L,
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": lambda q: thrust_margin(q * L)}],
                options={"ftol": 1e-15, "maxiter": 500},
            ).x
            * L
        )

    # our optimum in the independent parametrization (exact polynomial division)
    c = res.trajectory.coefficients[0]
    px, rx = npoly.polydiv(npoly.polysub(c[:, 0], base), bump)
    pz, rz = npoly.polydiv(npoly.polysub(c[:, 2], [0.1]), bump)
    assert np.abs(rx).max() < 1e-7 and np.abs(rz).max() < 1e-7
    p_ours = np.concatenate([px, pz])
    j_ours = objective(p_ours)
    # the planar closed form agrees with the flat map on our trajectory
    assert j_ours == pytest.approx(_dense_objective(res.trajectory, robobee), rel=2e-3)
    # SciPy from minimum-snap-like zero start does not beat us; from our point it cannot improve
    j_zero = objective(solve(np.zeros(8)))
    j_polish = objective(solve(p_ours))
    assert j_ours <= j_zero * (1 + 2e-3)
    assert j_polish == pytest.approx(j_ours, rel=2e-3)
    tt = np.linspace(0, T, 201)
    np.testing.assert_allclose(res.trajectory(tt)[:, 1], 0.0, atol=1e-9)
    assert j_ours < objective(np.zeros(8))  # better than the degree-9 rest-to-rest polynomial


def test_limits_hold_on_dense_grid_where_min_snap_violates(robobee):
    t = np.array([0.0, 0.23, 0.46])
    snap = minimum_derivative(WP3, t, order=4, degree=9, continuity=4, end_derivatives=4)
    t_fast = t * 0.45 / 0.46
    snap_fast = minimum_derivative(WP3, t_fast, order=4, degree=9, continuity=4, end_derivatives=4)
    assert feedforward(snap_fast, robobee).min_margin < 0  # minimum snap is outside the limits
    traj = minimum_torque(WP3, t_fast, robobee)
    ff = feedforward(traj, robobee, samples_per_segment=2000)
    assert ff.min_margin >= -1e-4
    assert ff.thrust.min() >= 0.5 * robobee.hover_thrust * (1 - 1e-4)
    assert feedforward(snap, robobee).min_margin > 0


@pytest.mark.integration
def test_infeasible_raises_with_binding_limit(robobee):
    with pytest.raises(InfeasibleError) as info:
        minimum_torque(WP3, np.array([0.0, 0.15, 0.3]), robobee)
    err = info.value
    assert err.binding_limit in actuator_limits(robobee).names
    assert isinstance(err.status, str) and err.margin < 0


@pytest.mark.integration
def test_fastest_feasible_is_on_the_limit(robobee):
    """Single segment of degree 11: two free coefficients per axis."""
    wp = np.array([[0.0, 0.0, 0.1], [0.06, 0.0, 0.1]])
    res = fastest_feasible(wp, robobee, rtol=2e-3, initial_duration=0.5, degree=11)
    assert res.infeasible_duration < res.duration <= res.infeasible_duration * 1.003
    ff = feedforward(res.trajectory, robobee, samples_per_segment=2000)
    assert ff.min_margin >= -1e-4
    assert res.margin < 5e-3  # the binding limit is active
    assert res.binding_limit in actuator_limits(robobee).names
    with pytest.raises(InfeasibleError):
        minimum_torque(wp, np.array([0.0, 0.98 * res.duration]), robobee, degree=11)
    # minimum snap of the same constraints is not within the limits at T* (the optimizer helps)
    snap = minimum_derivative(wp, res.times, order=4, degree=11, continuity=4, end_derivatives=4)
    assert feedforward(snap, robobee).min_margin < 0


def test_bee_per_wing_limits_match_eq2(bee):
    lim = actuator_limits(bee)
    assert lim.names[4:] == ("wing_force_1", "wing_force_2", "wing_force_3", "wing_force_4")
    rng = np.random.default_rng(7)
    for _ in range(5):
        f = rng.uniform(0.5, 1.5) * bee.hover_thrust
        tau = rng.uniform(-1, 1, 3) * np.array([2e-6, 2e-6, 3e-7])
        F = np.array(lim.function(f, tau)).ravel()[4:]
        force, torque = bee.wing_wrench(np.abs(F)) if np.all(F >= 0) else (None, None)
        if force is None:
            continue
        assert force[2] == pytest.approx(f, rel=1e-9)
        np.testing.assert_allclose(torque, tau, atol=1e-12)


def test_bee_minimum_torque_within_wing_limits(bee):
    t = np.array([0.0, 0.25, 0.5])
    traj = minimum_torque(WP3, t, bee)
    ff = feedforward(traj, bee, samples_per_segment=1000)
    assert ff.min_margin >= -1e-4
    snap = minimum_derivative(WP3, t, order=4, degree=9, continuity=4, end_derivatives=4)
    assert ff.torque_objective <= feedforward(snap, bee).torque_objective * (1 + 1e-6)


def test_yaw_options(robobee):
    t = np.array([0.0, 1.0, 2.0])
    const = minimum_torque(WP3, t, robobee, yaw=0.3, limits=False)
    assert const.dim == 4
    np.testing.assert_allclose(const(np.linspace(0, 2, 9))[:, 3], 0.3)
    yaw_wp = np.array([0.0, 0.5, 1.0])
    four = minimum_torque(WP3, t, robobee, yaw=yaw_wp, limits=False)
    assert four.dim == 4
    np.testing.assert_allclose(four(t)[:, 3], yaw_wp, atol=1e-10)
    np.testing.assert_allclose(four(t)[:, :3], WP3, atol=1e-10)


def test_hover_feedforward(robobee):
    from trajgen.polynomial import PiecewisePolynomial

    c = np.zeros((1, 10, 3))
    c[0, 0] = [0.0, 0.0, 0.15]
    ff = feedforward(PiecewisePolynomial(np.array([0.0, 1.0]), c), robobee)
    np.testing.assert_allclose(ff.thrust, robobee.mass * GRAVITY, rtol=1e-12)
    np.testing.assert_allclose(ff.torque, 0.0, atol=1e-18)
    np.testing.assert_allclose(ff.quaternion, np.tile([1.0, 0, 0, 0], (ff.t.size, 1)), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"waypoints": np.zeros((3, 2))}, "waypoints"),
        ({"times": np.array([0.0, 2.0, 1.0])}, "times"),
        ({"times": np.array([0.0, 1.0])}, "times"),
        ({"yaw": np.zeros(2)}, "yaw"),
        ({"weights": {"snap": 1.0}}, "weights"),
        ({"limits": "yes"}, "limits"),
        ({"min_thrust": -1.0}, "min_thrust"),
        ({"degree": 5}, "degree"),
        ({"robot": object()}, "robot"),
    ],
)
def test_bad_input_names_argument(robobee, kwargs, name):
    args = {"waypoints": WP3, "times": np.array([0.0, 0.5, 1.0]), "robot": robobee}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        minimum_torque(args.pop("waypoints"), args.pop("times"), args.pop("robot"), **args)


def test_thrust_rate_weight_trades_torque_for_thrust_rate(robobee, three_waypoints):
    t, plain, _ = three_waypoints
    weighted = minimum_torque(WP3, t, robobee, limits=False, weights={"thrust_rate": 1e-4})

    def thrust_rate_integral(traj):
        ff = feedforward(traj, robobee, samples_per_segment=2000, quadrature_nodes=2)
        return np.trapezoid(np.gradient(ff.thrust, ff.t) ** 2, ff.t)

    assert thrust_rate_integral(weighted) < thrust_rate_integral(plain.trajectory)
    assert _dense_objective(plain.trajectory, robobee) < _dense_objective(weighted, robobee)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
def test_feedforward_pitch_torque_matches_planar_closed_form(coef):
    """x-z motion with yaw 0 is pure pitch: tau_y = J_y theta'', theta = atan2(x'', z'' + g).

    theta'' by exact polynomial derivatives and the quotient rule, independent of the flat map.
    """
    robot = plant.robobee()
    from trajgen.polynomial import PiecewisePolynomial

    c = np.zeros((1, 6, 3))
    c[0, :, 0] = np.array(coef) * 0.02
    c[0, :3, 2] = [0.1, 0.0, 0.0]
    c[0, 3:, 2] = np.array(coef[:3]) * 0.01
    traj = PiecewisePolynomial(np.array([0.0, 0.5]), c)
    t = np.linspace(0.0, 0.5, 11)
    ff = feedforward(traj, robot, t=t)
    d = [traj(t, r) for r in range(5)]
    ax, az = d[2][:, 0], d[2][:, 2] + GRAVITY
    jx, jz, sx, sz = d[3][:, 0], d[3][:, 2], d[4][:, 0], d[4][:, 2]
    num, den = jx * az - ax * jz, ax**2 + az**2
    dnum, dden = sx * az - ax * sz, 2 * (ax * jx + az * jz)
    theta_dd = (dnum * den - num * dden) / den**2
    np.testing.assert_allclose(
        ff.torque[:, 1], robot.inertia[1, 1] * theta_dd, rtol=1e-7, atol=1e-16
    )
    np.testing.assert_allclose(ff.torque[:, [0, 2]], 0.0, atol=1e-16)
    np.testing.assert_allclose(ff.thrust, robot.mass * np.hypot(ax, az), rtol=1e-12)


def test_hover_waypoints_give_exact_hover(robobee):
    wp = np.array([[0.0, 0.0, 0.1]] * 3)
    res = minimum_torque_solve(wp, np.array([0.0, 1.0, 2.0]), robobee)
    np.testing.assert_allclose(res.trajectory(np.linspace(0, 2, 11)), np.tile(wp[0], (11, 1)))
    assert res.objective == 0.0


def test_options_are_one_dataclass_and_unknown_keywords_are_named(robobee):
    """The options live once (MinimumTorqueOptions); keywords are its fields, anything else is
    an error naming it (the 12-keyword signature was repeated in three functions)."""
    from microflight import MicroflightError
    from trajgen import MinimumTorqueOptions

    opts = MinimumTorqueOptions.of(MinimumTorqueOptions(degree=11), limits=False)
    assert (opts.degree, opts.limits) == (11, False)
    with pytest.raises(MicroflightError, match="limit: not an option"):
        minimum_torque(WP3, np.array([0.0, 0.5, 1.0]), robobee, limit=False)
