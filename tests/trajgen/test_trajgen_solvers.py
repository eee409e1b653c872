"""trajgen solvers against independent truth: analytic polynomials, a dense KKT solve written
here in physical time, and the QP path."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import trajgen
from trajgen.constraints import equality_constraints

rng0 = np.random.default_rng(2024)


def dense_reference(waypoints, times, order, degree, continuity, end_derivatives):
    """Independent solver: physical-time monomials ``sum a_k (t - t_i)^k``, dense KKT (numpy)."""
    w = np.asarray(waypoints, float)
    w = w[:, None] if w.ndim == 1 else w
    t = np.asarray(times, float)
    h = np.diff(t)
    n, nc = h.size, degree + 1
    fact = [
        np.array([np.prod(range(k - r + 1, k + 1)) if k >= r else 0.0 for k in range(nc)])
        for r in range(nc + 1)
    ]

    def row(r, tau):  # d^r/dt^r of (t - t_i)^k at t - t_i = tau
        return np.array([fact[r][k] * tau ** (k - r) if k >= r else 0.0 for k in range(nc)])

    H = np.zeros((n * nc, n * nc))
    for i in range(n):
        for j in range(order, nc):
            for k in range(order, nc):
                p = j + k - 2 * order + 1
                H[i * nc + j, i * nc + k] = fact[order][j] * fact[order][k] * h[i] ** p / p
    rows, rhs = [], []
    for i in range(n):
        a = np.zeros(n * nc)
        a[i * nc : (i + 1) * nc] = row(0, 0.0)
        rows.append(a)
        rhs.append(w[i])
        a = np.zeros(n * nc)
        a[i * nc : (i + 1) * nc] = row(0, h[i])
        rows.append(a)
        rhs.append(w[i + 1])
    for i in range(n - 1):
        for r in range(1, continuity + 1):
            a = np.zeros(n * nc)
            a[i * nc : (i + 1) * nc] = row(r, h[i])
            a[(i + 1) * nc : (i + 2) * nc] = -row(r, 0.0)
            rows.append(a)
            rhs.append(np.zeros(w.shape[1]))
    for r in range(1, end_derivatives + 1):
        a = np.zeros(n * nc)
        a[:nc] = row(r, 0.0)
        rows.append(a)
        rhs.append(np.zeros(w.shape[1]))
        a = np.zeros(n * nc)
        a[(n - 1) * nc :] = row(r, h[-1])
        rows.append(a)
        rhs.append(np.zeros(w.shape[1]))
    A, b = np.array(rows), np.array(rhs)
    kkt = np.block([[2 * H, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    sol = np.linalg.solve(kkt, np.vstack([np.zeros((n * nc, w.shape[1])), b]))
    a = sol[: n * nc].reshape(n, nc, -1)
    cost = float(sum(a[:, :, d].ravel() @ H @ a[:, :, d].ravel() for d in range(w.shape[1])))

    def evaluate(tt, r=0):
        i = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, n - 1)
        return np.array([row(r, x - t[j]) @ a[j] for x, j in zip(tt, i, strict=True)])

    return cost, evaluate


def random_problem(rng, n, dim, spread=True):
    w = rng.normal(size=(n + 1, dim))
    h = rng.uniform(0.3, 3.0, n) if spread else np.ones(n)
    return w, np.concatenate([[0.5], 0.5 + np.cumsum(h)])


@pytest.mark.parametrize("T", [1.0, 2.5, 0.01])
def test_single_segment_minimum_snap_is_the_textbook_polynomial(T):
    """Rest-to-rest minimum snap: p(s) = a + (b - a)(35 s^4 - 84 s^5 + 70 s^6 - 20 s^7)."""
    a, b = np.array([0.3, -1.0, 2.0]), np.array([1.3, 4.0, -2.0])
    traj = trajgen.min_snap(np.vstack([a, b]), [0.0, T])
    t = np.linspace(0.0, T, 57)
    s = t / T
    expected = a + (b - a) * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7)[:, None]
    np.testing.assert_allclose(traj(t), expected, rtol=0, atol=1e-12)
    ds = (140 * s**3 - 420 * s**4 + 420 * s**5 - 140 * s**6) / T
    np.testing.assert_allclose(traj(t, 1), (b - a) * ds[:, None], atol=1e-9 / T)


@pytest.mark.parametrize(
    "order,degree,continuity,end",
    [
        (4, None, None, None),
        (3, None, None, None),
        (2, None, None, None),
        (1, None, None, None),
        (5, None, None, None),
        (6, None, None, None),
        (4, 9, 5, 2),  # higher degree, sparse KKT path
        (4, 8, 4, 4),  # end derivatives above order-1
        (3, 5, 2, 0),  # free ends (natural conditions)
        (2, 4, 1, 1),
        (4, 7, 3, 3),  # continuity m-1 (Hermite path, same optimum)
        (3, 7, 6, 2),  # continuity above 2m-2 with extra degree
    ],
)
def test_closed_form_matches_independent_dense_kkt(order, degree, continuity, end):
    rng = np.random.default_rng(7 + order)
    w, t = random_problem(rng, 6, 3)
    traj = trajgen.minimum_derivative(
        w, t, order=order, degree=degree, continuity=continuity, end_derivatives=end
    )
    d = 2 * order - 1 if degree is None else degree
    c = min(2 * order - 2, d - 1) if continuity is None else continuity
    e = order - 1 if end is None else end
    cost, evaluate = dense_reference(w, t, order, d, c, e)
    assert traj.cost(order) == pytest.approx(cost, rel=1e-8)
    tt = np.linspace(t[0], t[-1], 41)
    np.testing.assert_allclose(traj(tt), evaluate(tt), atol=1e-7 * np.abs(w).max())


@pytest.mark.parametrize(
    "order,degree,continuity", [(4, None, 4), (4, None, 3), (3, None, 2), (2, None, 1), (4, 8, 4)]
)
def test_closed_form_matches_qp_path(order, degree, continuity):
    rng = np.random.default_rng(3)
    w, t = random_problem(rng, 8, 3)
    kw = {"order": order, "degree": degree, "continuity": continuity}
    a = trajgen.minimum_derivative(w, t, **kw)  # the same optimum as the default continuity
    b = trajgen.minimum_derivative(w, t, solver="osqp", **kw)
    assert b.cost(order) == pytest.approx(a.cost(order), rel=1e-8)
    tt = np.linspace(t[0], t[-1], 101)
    np.testing.assert_allclose(b(tt), a(tt), atol=1e-6)


@pytest.mark.parametrize("solver", ["closed_form", "osqp"])
def test_units_do_not_change_the_answer(solver):
    """Centimetres and milliseconds give the same trajectory, derivatives scaled accordingly."""
    rng = np.random.default_rng(11)
    w = np.cumsum(rng.normal(size=(7, 3)) * 0.05, axis=0)
    t = np.arange(7.0)
    kw = {"continuity": 4, "solver": solver}
    if solver == "osqp":
        free = trajgen.min_snap(w, t, continuity=4)
        kw["bounds"] = {1: 0.95 * trajgen.max_abs_derivative(free, 1)}
    si = trajgen.min_snap(w, t, **kw)
    if solver == "osqp":
        kw["bounds"] = {1: kw["bounds"][1] * 100.0 / 1000.0}
    cm_ms = trajgen.min_snap(w * 100.0, t * 1000.0, **kw)
    tt = np.linspace(0, 6, 61)
    np.testing.assert_allclose(cm_ms(tt * 1000.0) / 100.0, si(tt), atol=1e-7)
    np.testing.assert_allclose(cm_ms(tt * 1000.0, 1) * 10.0, si(tt, 1), atol=1e-6)


def _jumps(traj, r):
    knots = traj.times[1:-1]
    eps = 1e-9 * traj.duration
    return traj(knots - eps, r) - traj(knots + eps, r) if knots.size else np.zeros((0, traj.dim))


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 6),
    dim=st.integers(1, 4),
    order=st.integers(2, 5),
    extra=st.integers(0, 2),
    seed=st.integers(0, 2**32 - 1),
)
def test_properties_interpolation_continuity_ends_optimality(n, dim, order, extra, seed):
    rng = np.random.default_rng(seed)
    w, t = random_problem(rng, n, dim)
    degree = 2 * order - 1 + extra
    cont = min(2 * order - 2, degree - 1) - extra  # vary continuity as well
    end = order - 1
    if n + 1 + 2 * end < order:
        return
    traj = trajgen.minimum_derivative(
        w, t, order=order, degree=degree, continuity=cont, end_derivatives=end, unwrap=False
    )
    scale = max(1.0, float(np.abs(w).max()))
    np.testing.assert_allclose(traj(t), w, atol=1e-9 * scale)
    for r in range(1, cont + 1):
        jump = _jumps(traj, r)
        vals = np.abs(traj(t, r)).max() + 1.0
        assert np.all(np.abs(jump) <= 1e-6 * vals * (10.0**r))
    for r in range(1, end + 1):
        np.testing.assert_allclose(traj(t[[0, -1]], r), 0.0, atol=1e-7 * scale * 10.0**r)
    # the optimum beats random feasible perturbations (null space of the constraints)
    A, _ = equality_constraints(
        w, t, order=order, degree=degree, continuity=cont, end_derivatives=end
    )
    null = sla.null_space(A.toarray())
    if null.shape[1] == 0:
        return
    base = traj.cost(order)
    for _ in range(3):
        delta = null @ rng.normal(size=(null.shape[1], dim)) * 1e-3 * scale
        pert = trajgen.PiecewisePolynomial(
            t, traj.coefficients + delta.reshape(traj.coefficients.shape)
        )
        assert pert.cost(order) >= base * (1 - 1e-9) - 1e-12
        np.testing.assert_allclose(pert(t), w, atol=1e-8 * scale)


def test_bounds_hold_everywhere_dense_grid_and_roots():
    rng = np.random.default_rng(5)
    w = np.cumsum(rng.normal(size=(11, 3)) * 0.3, axis=0)
    t = np.arange(11.0)
    free = trajgen.min_snap(w, t, continuity=4)
    vfree = trajgen.max_abs_derivative(free, 1)
    afree = trajgen.max_abs_derivative(free, 2)
    vb, ab = 0.95 * vfree, 0.95 * afree
    traj = trajgen.min_snap(w, t, continuity=4, bounds={1: vb, 2: ab})
    tt = np.linspace(t[0], t[-1], 20001)
    tol = 1e-6
    assert np.all(np.abs(traj(tt, 1)) <= vb * (1 + tol))
    assert np.all(np.abs(traj(tt, 2)) <= ab * (1 + tol))
    assert np.all(trajgen.max_abs_derivative(traj, 1) <= vb * (1 + tol))
    assert np.all(trajgen.max_abs_derivative(traj, 2) <= ab * (1 + tol))
    np.testing.assert_allclose(traj(t), w, atol=1e-6)
    assert traj.cost(4) >= free.cost(4) * (1 - 1e-6)  # bounds can only cost more
    assert np.any(np.abs(free(tt, 1)) > vb)  # the bound really was active


def test_exact_extrema_agree_with_a_dense_grid():
    rng = np.random.default_rng(9)
    w, t = random_problem(rng, 5, 3)
    traj = trajgen.min_snap(w, t)
    tt = np.linspace(t[0], t[-1], 200001)
    for r in range(4):
        grid = np.abs(traj(tt, r)).max(axis=0)
        exact = trajgen.max_abs_derivative(traj, r)
        assert np.all(exact >= grid * (1 - 1e-12))
        np.testing.assert_allclose(exact, grid, rtol=1e-5)
    speed = np.linalg.norm(traj(tt, 1), axis=1).max()
    assert trajgen.max_norm_derivative(traj, 1) == pytest.approx(speed, rel=1e-6)


def test_infeasible_bounds_raise_infeasible_error_naming_solver_and_status():
    w = np.array([[0.0], [1.0], [2.0]])
    with pytest.raises(trajgen.InfeasibleError, match=r"osqp.*status"):
        trajgen.min_snap(w, [0.0, 1.0, 2.0], continuity=4, bounds={1: 0.5})


def test_bounds_without_freedom_name_the_binding_derivative():
    """With bounds and default continuity the problem has room, so the "the equality
    constraints alone fix the trajectory" case needs an explicit continuity; its unique
    answer is checked against the bounds."""
    with pytest.raises(trajgen.InfeasibleError, match=r"bounds\[1\].*velocity.*axis 0"):
        trajgen.min_snap(
            [[0.0], [1.0], [2.0]], [0.0, 1.0, 2.0], degree=7, continuity=6, bounds={1: 0.5}
        )


def test_repeated_waypoint_and_single_segment_are_valid():
    w = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0.0]])
    traj = trajgen.min_snap(w, [0, 1, 2, 3])
    np.testing.assert_allclose(traj([0, 1, 2, 3]), w, atol=1e-12)
    one = trajgen.min_jerk([0.0, 1.0], [0, 2])
    assert one.num_segments == 1 and one.dim == 1


def test_yaw_is_unwrapped_the_short_way_round():
    w = np.array([[0, 0, 0, 3.0], [1, 0, 0, -3.0]])
    traj = trajgen.min_snap(w, [0.0, 1.0])
    yaw = traj(np.linspace(0, 1, 101))[:, 3]
    assert np.ptp(yaw) == pytest.approx(2 * np.pi - 6.0, abs=1e-9)  # 0.28 rad, not 6 rad
    assert np.cos(yaw[-1]) == pytest.approx(np.cos(-3.0)) and np.sin(yaw[-1]) == pytest.approx(
        np.sin(-3.0)
    )


@pytest.mark.parametrize("fn", [trajgen.min_snap, trajgen.min_jerk])
def test_fixed_order_wrappers_reject_an_order(fn):
    with pytest.raises(ValueError, match="order"):
        fn([[0, 0], [1, 1], [2, 0]], [0.0, 1.0, 2.0], order=2)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"waypoints": [[0, np.nan], [1, 1]]}, "waypoints.*non-finite"),
        ({"times": [0.0, 1.0, 1.0]}, "times.*strictly increasing"),
        ({"times": [0.0, np.inf, 2.0]}, "times.*non-finite"),
        ({"times": [0.0, 1.0]}, "times.*3 rows"),
        ({"waypoints": [[0, 0]]}, "waypoints.*at least 2"),
        ({"waypoints": np.zeros((3, 2, 2))}, "waypoints.*shape"),
        ({"order": 7}, "order"),
        ({"order": 2.5}, "order"),
        ({"degree": 3, "continuity": 3, "end_derivatives": 3}, "degree.*constraints"),
        ({"continuity": -1}, "continuity"),
        ({"end_derivatives": 99}, "end_derivatives"),
        ({"solver": "nope"}, "solver"),
        ({"bounds": {1: -1.0}}, "bounds"),
        ({"bounds": {1: [1.0, 2.0, 3.0]}}, r"bounds\[1\]"),
        ({"bounds": {1: 1.0}, "solver": "closed_form"}, "solver"),
        ({"waypoints": [0.0, 1.0], "times": [0.0, 1.0], "end_derivatives": 0}, "determined"),
    ],
)
def test_bad_input_raises_value_error_naming_the_argument(kwargs, match):
    args = {"waypoints": [[0, 0], [1, 1], [2, 0]], "times": [0.0, 1.0, 2.0]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        trajgen.minimum_derivative(args.pop("waypoints"), args.pop("times"), **args)


@pytest.mark.parametrize("degree", [None, 9])
def test_position_bound_stops_overshoot_far_from_the_origin(degree):
    """Position bounds see the centring of the QP (waypoints around 5 m); both QP paths."""
    w = 5.0 + np.array([0.0, 1.0, 0.0, 1.0, 1.0, 0.0])
    t = np.array([0.0, 1.0, 1.3, 2.3, 2.6, 3.6])
    free = trajgen.min_snap(w, t, degree=degree, continuity=4)
    assert trajgen.max_abs_derivative(free, 0)[0] > 6.0 + 1e-3  # overshoots above 6 m
    capped = trajgen.min_snap(w, t, degree=degree, continuity=4, bounds={0: 6.05})
    tt = np.linspace(t[0], t[-1], 20001)
    assert capped(tt).max() <= 6.05 * (1 + 1e-9)
    assert trajgen.max_abs_derivative(capped, 0)[0] <= 6.05 * (1 + 1e-9)
    np.testing.assert_allclose(capped(t)[:, 0], w, atol=1e-7)


def test_qp_with_free_end_derivatives_matches_closed_form():
    rng = np.random.default_rng(12)
    w, t = random_problem(rng, 5, 2)
    a = trajgen.min_jerk(w, t, end_derivatives=1)
    b = trajgen.min_jerk(w, t, end_derivatives=1, solver="osqp")
    assert b.cost(3) == pytest.approx(a.cost(3), rel=1e-8)


@pytest.mark.parametrize("row_block,chunk", [(5, 1), (6, 2), (8, 4), (9, 5), (19, 6)])
def test_closed_form_blocks_do_not_change_the_answer(monkeypatch, row_block, chunk):
    """Blocks of rows (band conversion) and of segments (assembly, coefficients) that end
    anywhere, including a last block shorter than the bandwidth, against the dense KKT."""
    import trajgen.closed_form as cf

    rng = np.random.default_rng(11)
    w, t = random_problem(rng, 6, 3)  # 7 knots x 3 unknowns = 21 band rows
    whole = trajgen.min_snap(w, t)
    monkeypatch.setattr(cf, "ROW_BLOCK", row_block)
    monkeypatch.setattr(cf, "CHUNK", chunk)
    traj = trajgen.min_snap(w, t)
    cost, evaluate = dense_reference(w, t, 4, 7, 6, 3)
    assert traj.cost(4) == pytest.approx(cost, rel=1e-8)
    tt = np.linspace(t[0], t[-1], 41)
    np.testing.assert_allclose(traj(tt), evaluate(tt), atol=1e-7 * np.abs(w).max())
    np.testing.assert_allclose(traj.coefficients, whole.coefficients, rtol=0, atol=1e-12)
