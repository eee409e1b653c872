"""Time allocation: analytic cost gradient vs finite differences, allocation, retiming."""

from __future__ import annotations

import numpy as np
import pytest

import trajgen


def _times(h):
    return np.concatenate([[0.0], np.cumsum(h)])


@pytest.mark.parametrize("order", [2, 3, 4])
def test_cost_gradient_matches_finite_differences(order):
    rng = np.random.default_rng(order)
    w = rng.normal(size=(6, 3))
    h = rng.uniform(0.5, 2.0, 5)
    cost, grad = trajgen.cost_gradient(w, _times(h), order=order)
    assert cost == pytest.approx(trajgen.minimum_derivative(w, _times(h), order=order).cost(order))
    fd = np.empty_like(h)
    for i in range(h.size):
        e = np.zeros_like(h)
        e[i] = 1e-5 * h[i]
        cp = trajgen.minimum_derivative(w, _times(h + e), order=order).cost(order)
        cm = trajgen.minimum_derivative(w, _times(h - e), order=order).cost(order)
        fd[i] = (cp - cm) / (2 * e[i])
    np.testing.assert_allclose(grad, fd, rtol=1e-6)


def test_allocation_with_fixed_total_time_lowers_the_cost():
    rng = np.random.default_rng(1)
    w = np.cumsum(rng.normal(size=(6, 3)), axis=0)
    guess = trajgen.allocate_times(w, v_max=1.0, a_max=2.0, optimize=False)
    best = trajgen.allocate_times(w, v_max=1.0, a_max=2.0)
    assert np.all(np.diff(best) > 0)
    assert best[-1] == pytest.approx(guess[-1])
    assert trajgen.min_snap(w, best).cost(4) < trajgen.min_snap(w, guess).cost(4)
    fixed = trajgen.allocate_times(w, total_time=12.0, start_time=3.0)
    assert fixed[0] == 3.0 and fixed[-1] == pytest.approx(15.0)


def test_allocation_with_time_weight_is_stationary():
    rng = np.random.default_rng(2)
    w = np.cumsum(rng.normal(size=(5, 3)), axis=0)
    weight = 10.0
    t = trajgen.allocate_times(w, time_weight=weight)
    _, grad = trajgen.cost_gradient(w, t)
    np.testing.assert_allclose(grad + weight, 0.0, atol=1e-3 * weight)


def test_heuristic_handles_repeated_waypoints_and_profiles():
    w = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 4, 0.0]])
    h = trajgen.heuristic_durations(w, v_max=1.0, a_max=1.0)
    assert np.all(h > 0)
    assert h[0] == pytest.approx(2.0)  # triangular: 2 sqrt(d / a)
    assert h[2] == pytest.approx(4.0 + 1.0)  # trapezoidal: d / v + v / a


def test_scale_to_limits_meets_the_tightest_limit_exactly():
    w = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 1.0]])
    traj = trajgen.min_snap(w, [0, 0.5, 1.0, 1.5])
    out = trajgen.scale_to_limits(traj, v_max=0.5, a_max=1.0)
    tt = np.linspace(out.times[0], out.times[-1], 40001)
    v = np.linalg.norm(out(tt, 1), axis=1).max()
    a = np.linalg.norm(out(tt, 2), axis=1).max()
    assert v <= 0.5 * (1 + 1e-9) and a <= 1.0 * (1 + 1e-9)
    assert max(v / 0.5, a / 1.0) == pytest.approx(1.0, rel=1e-6)
    assert out.duration > traj.duration
    relaxed = trajgen.scale_to_limits(out, v_max=10.0)
    assert relaxed.duration == out.duration  # never shrinks unless asked
    with pytest.raises(ValueError, match="v_max"):
        trajgen.scale_to_limits(traj)
    with pytest.raises(ValueError, match="a_max"):
        trajgen.scale_to_limits(traj, a_max=-1.0)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"v_max": 0.0}, "v_max"),
        ({"a_max": np.nan}, "a_max"),
        ({"total_time": -1.0}, "total_time"),
        ({"time_weight": 1.0, "total_time": 2.0}, "time_weight"),
        ({"time_weight": -1.0}, "time_weight"),
    ],
)
def test_allocate_times_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        trajgen.allocate_times([[0, 0, 0], [1, 0, 0], [2, 0, 0]], **kwargs)


@pytest.mark.parametrize("kwargs", [{}, {"time_weight": 1e-3}, {"total_time": 10.0}])
def test_repeated_waypoint_gets_a_dwell_not_a_vanishing_segment(kwargs):
    """A repeated waypoint (hover) used to get a 3.4e-11 s segment (or a crash on
    non-increasing times).  Its dwell is at least the documented minimum, and the peak
    acceleration stays below that of stopping at rest on the shortest moving leg (the
    analytic rest-to-rest minimum-snap peak, 7.5132 d / T^2, of the profile
    35 s^4 - 84 s^5 + 70 s^6 - 20 s^7)."""
    from trajgen.timing import MIN_DWELL_FRACTION

    w = np.array([[0, 0, 0.1], [0.1, 0, 0.15], [0.1, 0, 0.15], [0.2, 0.05, 0.1], [0, 0, 0.1]])
    t = trajgen.allocate_times(w, v_max=0.1, **kwargs)
    h = np.diff(t)
    guess = np.diff(trajgen.allocate_times(w, v_max=0.1, optimize=False, **kwargs))
    moving = np.linalg.norm(np.diff(w, axis=0), axis=1) > 0
    assert h[1] >= MIN_DWELL_FRACTION * guess[moving].mean() * (1 - 1e-9)
    traj = trajgen.min_snap(w, t)
    dist = np.linalg.norm(np.diff(w, axis=0), axis=1)
    rest_to_rest = 7.5132 * dist[moving] / h[moving] ** 2
    assert trajgen.max_norm_derivative(traj, 2) <= rest_to_rest.max()


def test_cost_and_gradient_keep_their_digits_on_a_long_path():
    """A long path of short steps (20 000 collinear waypoints 1 cm apart, 200 m in all): the
    cost agrees with the integral of the squared snap computed from the coefficients and with
    that of the time-reversed path, and the gradient far from both ends vanishes (the optimal
    knot derivatives there are those of a constant speed: zero snap).  Taking positions
    relative to the first waypoint made each segment's terms as large as its squared distance
    from it (up to 4e4 m^2 for a 1e-4 m^2 step), so the cost lost 6 digits here, and at 10^6
    waypoints went negative and the allocation failed with non-increasing times."""
    n = 20_000
    w = np.zeros((n, 3))
    w[:, 0] = 0.01 * np.arange(n)
    w[:, 2] = 0.15
    t = 0.1 * np.arange(n)
    cost, grad = trajgen.cost_gradient(w, t)
    reversed_cost, reversed_grad = trajgen.cost_gradient(w[::-1], t)
    assert cost == pytest.approx(trajgen.min_snap(w, t).cost(4), rel=1e-9)
    assert cost == pytest.approx(reversed_cost, rel=1e-10)
    np.testing.assert_allclose(grad, reversed_grad[::-1], rtol=1e-7, atol=1e-10 * abs(grad[0]))
    assert np.abs(grad[n // 4 : 3 * n // 4]).max() < 1e-10 * abs(grad[0])


def test_an_optimizer_gone_astray_leaves_the_heuristic_times(monkeypatch):
    """Should the optimizer return durations that vanish in the sum (here: one free part
    e^800 times the others, so they underflow to 0 beside it), the allocation keeps the
    heuristic guess rather than return times that are not increasing."""
    import scipy.optimize

    import trajgen.timing as timing

    w = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])

    def astray(fun, x0, **kwargs):
        return scipy.optimize.OptimizeResult(x=np.array([800.0, 0.0, 0.0]))

    monkeypatch.setattr(timing, "minimize", astray)
    t = trajgen.allocate_times(w, v_max=1.0)
    np.testing.assert_allclose(t, trajgen.allocate_times(w, v_max=1.0, optimize=False))
