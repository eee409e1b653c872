"""Bounded minimum-derivative trajectories: the defaults work with bounds, bounds are
never exceeded and an active one is reached to 0.1 %, problems without freedom return their
unique answer, every QP backend agrees, and no solver writes to the terminal.

Independent truths: exact extrema by root finding and a 20 000-point grid; a dense-grid QP
written here (monomials in physical time, Gauss-Legendre cost, the bound imposed only at
samples: a relaxation of the true problem, so its cost is a lower bound of the optimum)."""

from __future__ import annotations

import io
import logging
import os
import sys
import warnings

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import trajgen

QP_SOLVERS = [s for s in ("osqp", "clarabel", "piqp") if s in qpsolvers.available_solvers]
#: The relative tightness the contract promises for an active bound.
TIGHT = 1e-3
#: Round-off allowed above a bound.
OVER = 1e-9


def four_waypoints():
    """The issue's case: 4 waypoints over 6 s, the unbounded peak speed just above 1 m/s."""
    w = np.array([[0.0, 0.0, 0.0], [1.7, 0.4, 0.2], [3.6, 0.9, 0.1], [5.0, 1.0, 0.3]])
    return 0.65 * w, np.array([0.0, 2.0, 4.0, 6.0])


def assert_bounded_and_tight(traj, bounds, free):
    tt = np.linspace(traj.times[0], traj.times[-1], 20_000)
    for r, b in bounds.items():
        b = np.broadcast_to(np.asarray(b, float), (traj.dim,))
        exact = trajgen.max_abs_derivative(traj, r)
        grid = np.abs(traj(tt, r)).max(axis=0)
        assert np.all(exact <= b * (1 + OVER)), (r, exact / b)
        assert np.all(grid <= b * (1 + OVER)), (r, grid / b)
    # an axis whose unbounded optimum breaks a bound must reach one of its bounds to 0.1 %:
    # were every bound slack by more, no Bernstein row would be active and the answer would be
    # the unbounded optimum
    ratio = np.zeros((len(bounds), traj.dim))
    broken = np.zeros(traj.dim, dtype=bool)
    for k, (r, b) in enumerate(bounds.items()):
        b = np.broadcast_to(np.asarray(b, float), (traj.dim,))
        ratio[k] = trajgen.max_abs_derivative(traj, r) / b
        broken |= trajgen.max_abs_derivative(free, r) > b * (1 + TIGHT)
    assert broken.any(), "the test case must make a bound active"
    assert np.all(ratio.max(axis=0)[broken] >= 1 - TIGHT), ratio


def test_defaults_and_a_speed_bound_give_a_bounded_trajectory():
    w, t = four_waypoints()
    free = trajgen.min_snap(w, t)
    peak = float(trajgen.max_abs_derivative(free, 1).max())
    assert 1.0 < peak < 1.1  # the bound below is active
    traj = trajgen.minimum_derivative(w, t, bounds={1: 1.0}, solver="osqp")
    assert traj.degree == 7  # the smallest degree that leaves room here
    assert_bounded_and_tight(traj, {1: 1.0}, free)
    np.testing.assert_allclose(traj(t), w, atol=1e-9)
    # snap-continuous (the default continuity with bounds is the order)
    knots, eps = t[1:-1], 1e-7
    for r in range(1, 5):
        jump = np.abs(traj(knots - eps, r) - traj(knots + eps, r)).max()
        assert jump < 1e-4 * (1 + np.abs(traj(knots, r)).max())


@pytest.mark.parametrize("order", [2, 3, 4])
def test_defaults_with_speed_and_acceleration_bounds_for_every_order(order):
    rng = np.random.default_rng(order)
    w = np.cumsum(rng.normal(size=(6, 2)) * 0.4, axis=0)
    t = np.arange(6.0) * 1.5
    free = trajgen.minimum_derivative(w, t, order=order)
    bounds = {1: 0.97 * trajgen.max_abs_derivative(free, 1)}
    if order == 4:  # (for minimum jerk here, both bounds together are infeasible)
        bounds[2] = 0.99 * trajgen.max_abs_derivative(free, 2)
    traj = trajgen.minimum_derivative(w, t, order=order, bounds=bounds)
    assert traj.degree == (4 if order == 2 else 2 * order - 1)  # the documented choice
    assert traj.num_segments == 5
    assert_bounded_and_tight(traj, bounds, free)
    assert traj.cost(order) >= free.cost(order) * (1 - 1e-9)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 5), frac=st.floats(0.8, 0.98))
def test_property_speed_bound_never_exceeded_and_reached(seed, n, frac):
    """Either the bound holds and is reached to 0.1 %, or the problem is infeasible: then the
    dense-grid reference (independent) must be infeasible too with a bound 0.1 % tighter (a
    grid solution of that would break the bound between samples by far less, i.e. the problem
    would be feasible and our hull refinement should have found it)."""
    rng = np.random.default_rng(seed)
    w = np.cumsum(rng.normal(size=(n + 1, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 2.0, n))])
    free = trajgen.min_snap(w, t)
    b = frac * trajgen.max_abs_derivative(free, 1)
    try:
        traj = trajgen.min_snap(w, t, bounds={1: b})
    except trajgen.InfeasibleError:
        if "clarabel" in QP_SOLVERS:
            with pytest.raises(AssertionError, match="infeasible"):
                dense_grid_reference(w, t, 4, 4, 3, b * (1 - TIGHT), samples=200)
        return
    assert_bounded_and_tight(traj, {1: b}, free)


def test_nearly_infeasible_bound_is_found_feasible_by_finer_hulls():
    """Regression: with the coarse starting hulls this problem was declared infeasible although
    a trajectory within the bound exists (found with finer sub-intervals)."""
    rng = np.random.default_rng(2381)
    w = np.cumsum(rng.normal(size=(4, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 2.0, 3))])
    free = trajgen.min_snap(w, t)
    b = 0.828125 * trajgen.max_abs_derivative(free, 1)
    traj = trajgen.min_snap(w, t, bounds={1: b})
    assert_bounded_and_tight(traj, {1: b}, free)


def dense_grid_reference(w, t, order, continuity, end, bound, samples=400, degree=None):
    """Independent bounded optimum: monomials ``sum a_k (t - t_i)^k`` in physical time, the
    cost by Gauss-Legendre quadrature, the bounds on ``samples`` points per segment, solved by
    Clarabel (interior point) for each axis.  ``bound`` is a (D,) speed bound or a dict
    ``{derivative: (D,)}``.  Returns the cost summed over axes."""
    bounds = bound if isinstance(bound, dict) else {1: bound}
    d = 2 * order - 1 if degree is None else degree
    n, nc = len(t) - 1, d + 1
    h = np.diff(t)

    def drow(tau, r):
        k = np.arange(nc)
        fac = np.array([np.prod(np.arange(kk - r + 1, kk + 1)) if kk >= r else 0.0 for kk in k])
        return fac * np.where(k >= r, np.asarray(tau, float)[..., None] ** np.maximum(k - r, 0), 0)

    xg, wg = np.polynomial.legendre.leggauss(nc + 2)
    P = np.zeros((n * nc, n * nc))
    for i in range(n):
        tau = 0.5 * h[i] * (xg + 1)
        rows = drow(tau, order)
        P[i * nc : (i + 1) * nc, i * nc : (i + 1) * nc] = (rows.T * (0.5 * h[i] * wg)) @ rows
    total = 0.0
    for j in range(w.shape[1]):
        A, b = [], []
        for i in range(n):
            for tau, val in ((0.0, w[i, j]), (h[i], w[i + 1, j])):
                row = np.zeros(n * nc)
                row[i * nc : (i + 1) * nc] = drow(tau, 0)
                A.append(row)
                b.append(val)
        for i in range(n - 1):
            for r in range(1, continuity + 1):
                row = np.zeros(n * nc)
                row[i * nc : (i + 1) * nc] = drow(h[i], r)
                row[(i + 1) * nc : (i + 2) * nc] = -drow(0.0, r)
                A.append(row)
                b.append(0.0)
        for r in range(1, end + 1):
            for i, tau in ((0, 0.0), (n - 1, h[-1])):
                row = np.zeros(n * nc)
                row[i * nc : (i + 1) * nc] = drow(tau, r)
                A.append(row)
                b.append(0.0)
        gs, hs = [], []
        for r, bnd in bounds.items():
            g = np.zeros((n * samples, n * nc))
            for i in range(n):
                g[i * samples : (i + 1) * samples, i * nc : (i + 1) * nc] = drow(
                    np.linspace(0, h[i], samples), r
                )
            gs += [g, -g]
            hs += [np.full(2 * n * samples, np.broadcast_to(bnd, (w.shape[1],))[j])]
        G = np.vstack(gs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x = qpsolvers.solve_qp(
                sp.csc_matrix(P), np.zeros(n * nc), sp.csc_matrix(G),
                np.concatenate(hs), sp.csc_matrix(np.array(A)), np.array(b),
                solver="clarabel",
            )
        assert x is not None, "the dense-grid reference is infeasible"
        total += float(x @ P @ x)
    return total


@pytest.mark.skipif("clarabel" not in QP_SOLVERS, reason="the reference uses Clarabel")
def test_bounded_cost_is_the_optimum_against_a_dense_grid_reference():
    w, t = four_waypoints()
    bound = np.array([1.0, 1.0, 1.0])
    traj = trajgen.min_snap(w, t, bounds={1: bound})
    ref = dense_grid_reference(w, t, 4, 4, 3, bound)
    # the grid reference is a relaxation: its cost can only be lower; ours is within 0.1 %
    assert traj.cost(4) >= ref * (1 - 1e-6)
    assert traj.cost(4) <= ref * (1 + 1e-3)


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_every_backend_gives_the_same_bounded_optimum_as_osqp(solver):
    w, t = four_waypoints()
    bounds = {1: 1.0, 2: 1.2}
    ref = trajgen.min_snap(w, t, bounds=bounds, solver="osqp")
    traj = trajgen.min_snap(w, t, bounds=bounds, solver=solver)
    assert traj.cost(4) == pytest.approx(ref.cost(4), rel=1e-6)
    tt = np.linspace(0, 6, 301)
    np.testing.assert_allclose(traj(tt), ref(tt), atol=1e-5)
    np.testing.assert_allclose(traj(tt, 1), ref(tt, 1), atol=1e-5)
    free = trajgen.min_snap(w, t)
    assert_bounded_and_tight(traj, {1: 1.0}, free)


@pytest.mark.parametrize("solver", QP_SOLVERS)
@pytest.mark.parametrize("order", [2, 3, 4])
def test_single_segment_with_every_backend_is_the_unique_answer(solver, order):
    """One segment of degree 2m-1 with m-1 zero end derivatives has no freedom: the answer is
    the closed-form polynomial (checked against the analytic rest-to-rest profile)."""
    w = np.array([[0.0, 1.0], [2.0, -1.0]])
    t = np.array([1.0, 3.0])
    traj = trajgen.minimum_derivative(w, t, order=order, solver=solver)
    s = np.linspace(0, 1, 41)
    # rest-to-rest profile: the regularized incomplete beta function I_s(m, m)
    from scipy.special import betainc

    expect = w[0] + (w[1] - w[0]) * betainc(order, order, s)[:, None]
    np.testing.assert_allclose(traj(1.0 + 2.0 * s), expect, atol=1e-10)


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_no_freedom_checks_the_bounds_on_the_unique_answer(solver):
    w = np.array([[0.0], [1.0]])
    ok = trajgen.min_snap(w, [0.0, 2.0], degree=7, bounds={1: 1.2}, solver=solver)
    assert trajgen.max_abs_derivative(ok, 1)[0] == pytest.approx(35 / 32)  # 35/16 * mean speed
    with pytest.raises(trajgen.InfeasibleError, match=r"bounds\[2\].*acceleration.*axis 0"):
        trajgen.min_snap(w, [0.0, 2.0], degree=7, bounds={1: 1.2, 2: 0.5}, solver=solver)


def test_bounded_single_segment_defaults_pick_a_degree_with_room():
    w = np.array([[0.0], [1.0]])
    traj = trajgen.min_snap(w, [0.0, 2.0], bounds={2: 1.85})
    assert traj.degree == 9  # the documented choice: two free coefficients
    free = trajgen.min_snap(w, [0.0, 2.0])
    assert trajgen.max_abs_derivative(free, 2)[0] > 1.85 * (1 + TIGHT)
    assert_bounded_and_tight(traj, {2: 1.85}, free)


@pytest.mark.parametrize("solver", ["auto", *QP_SOLVERS])
def test_solvers_are_silent(capfd, solver):
    w, t = four_waypoints()
    trajgen.min_snap(w, t, solver=solver)  # unbounded
    trajgen.min_snap(w[:2], t[:2], solver=solver)  # no freedom
    trajgen.min_snap(w, t, bounds={1: 1.0, 2: 1.2}, solver=solver)  # bounded
    if solver != "auto":
        trajgen.min_snap(w, t, degree=8, continuity=4, bounds={1: 1.0}, solver=solver)
        with pytest.raises(trajgen.InfeasibleError):
            trajgen.min_snap(w, t, bounds={1: 0.5}, solver=solver)
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="C stdio via ctypes")
def test_silencing_catches_c_level_prints_and_logs_them(capfd, caplog):
    """What a backend prints from C (OSQP's ``ERROR in validate_data`` lines) whatever its
    options say lands in the ``trajgen.qp`` log, not on the terminal."""
    import ctypes

    from trajgen._quiet import silenced

    libc = ctypes.CDLL(None)
    with caplog.at_level(logging.DEBUG, logger="trajgen.qp"), silenced("test backend"):
        libc.printf(b"ERROR from C\n")
        os.write(2, b"raw on fd 2\n")
        print("from Python")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert "ERROR from C" in caplog.text
    assert "raw on fd 2" in caplog.text
    assert "from Python" in caplog.text


def test_silencing_from_many_threads_restores_the_terminal(capfd):
    """Concurrent solves (threaded Dask workers) share one redirection: afterwards stdout and
    stderr are the terminal's again."""
    from concurrent.futures import ThreadPoolExecutor

    w, t = four_waypoints()
    with ThreadPoolExecutor(4) as pool:
        list(pool.map(lambda b: trajgen.min_snap(w, t, bounds={1: b}), [1.0, 1.01, 1.02, 1.0]))
    assert not isinstance(sys.stdout, io.StringIO)
    print("visible")
    os.write(2, b"visible too\n")
    out, err = capfd.readouterr()
    assert out == "visible\n"
    assert err == "visible too\n"



@pytest.mark.filterwarnings("error")
def test_overlapping_solves_share_one_warning_region():
    """Two threads' solves overlap: the first leaves while the second still solves.  With a
    ``catch_warnings`` per solve, the first one's exit restored the filters under the second,
    whose backend warnings then escaped (osqp's raise_error PendingDeprecationWarning reached
    the test summary).  Now the regions are one, shared like the output redirection: what the
    second solve warns is ignored until the last leaves, then the filters are as before."""
    import warnings

    from trajgen._quiet import silenced

    before = list(warnings.filters)
    first, second = silenced("A"), silenced("B")
    first.__enter__()
    second.__enter__()
    first.__exit__(None, None, None)  # the first solve is done, the second is not
    warnings.warn("a backend's deprecation", PendingDeprecationWarning, stacklevel=1)
    second.__exit__(None, None, None)
    assert warnings.filters == before
    with pytest.raises(PendingDeprecationWarning):
        warnings.warn("after the solves", PendingDeprecationWarning, stacklevel=1)

