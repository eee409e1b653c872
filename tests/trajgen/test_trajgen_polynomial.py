"""PiecewisePolynomial: evaluation, exact cost, retiming, concatenation, persistence, plotting,
and the reference protocol (plant.signals layout)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.integrate import quad

import trajgen
from plant import signals
from trajgen import PiecewisePolynomial


def random_traj(seed=0, n=4, degree=5, dim=3):
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.3], 0.3 + np.cumsum(rng.uniform(0.2, 2.0, n))])
    return PiecewisePolynomial(times, rng.normal(size=(n, degree + 1, dim)))


def test_evaluation_matches_numpy_polynomials_in_physical_time():
    traj = random_traj()
    t = np.linspace(traj.times[0], traj.times[-1], 77)
    for r in range(4):
        got = traj(t, r)
        for k, tk in enumerate(t):
            i = min(np.searchsorted(traj.times, tk, side="right") - 1, traj.num_segments - 1)
            h = traj.times[i + 1] - traj.times[i]
            for j in range(traj.dim):
                # physical-time polynomial in (t - t_i): coefficients c_k / h^k
                c = traj.coefficients[i, :, j] / h ** np.arange(traj.degree + 1)
                want = P.polyval(tk - traj.times[i], P.polyder(c, r) if r else c)
                assert got[k, j] == pytest.approx(want, rel=1e-10, abs=1e-10)
    assert traj(t[3]).shape == (3,)
    assert traj(t).shape == (77, 3)


def test_cost_is_exact_against_quadrature():
    traj = random_traj(1)
    for order in (0, 1, 2, 3, 4):
        total = 0.0
        for i in range(traj.num_segments):
            for j in range(traj.dim):
                total += quad(
                    lambda x, j=j, r=order: traj(x, r)[j] ** 2,
                    traj.times[i],
                    traj.times[i + 1],
                    epsabs=0,
                    epsrel=1e-13,
                    limit=200,
                )[0]
        assert traj.cost(order) == pytest.approx(total, rel=1e-9)


def test_uniform_retiming_scales_derivatives():
    traj = random_traj(2)
    k = 2.5
    slow = traj.scaled(k)
    assert slow.duration == pytest.approx(k * traj.duration)
    s = np.linspace(0, 1, 31)
    t_old = traj.times[0] + s * traj.duration
    t_new = slow.times[0] + s * slow.duration
    for r in range(4):
        np.testing.assert_allclose(slow(t_new, r), traj(t_old, r) * k**-r, rtol=1e-10, atol=1e-12)
    assert slow.cost(3) == pytest.approx(traj.cost(3) * k ** (1 - 6))


def test_hold_outside_the_time_span_at_rest():
    traj = random_traj(3)
    before, after = traj.times[0] - 1.0, traj.times[-1] + 1.0
    np.testing.assert_allclose(traj(before), traj(traj.times[0]))
    np.testing.assert_allclose(traj(after), traj(traj.times[-1]))
    for r in (1, 2, 3, 4):
        assert np.all(traj(np.array([before, after]), r) == 0.0)


def test_concatenation_joins_end_to_start():
    a = trajgen.min_snap([[0, 0, 0], [1, 0, 0]], [0, 1])
    b = trajgen.min_jerk([[1, 0, 0], [1, 2, 0], [0, 0, 1]], [5, 6, 8])
    c = PiecewisePolynomial.concatenate([a, b])
    assert c.num_segments == 3 and c.degree == 7
    np.testing.assert_allclose(c.times, [0, 1, 2, 4])
    np.testing.assert_allclose(
        c([0, 1, 2, 4]), [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 0, 1]], atol=1e-12
    )
    np.testing.assert_allclose(c(1.5, 2), b(5.5, 2), atol=1e-9)
    with pytest.raises(ValueError, match="trajectories"):
        PiecewisePolynomial.concatenate([a, a])


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_save_load_round_trips_exactly(tmp_path, suffix):
    traj = random_traj(4)
    back = PiecewisePolynomial.load(traj.save(tmp_path / f"traj{suffix}"))
    assert np.array_equal(back.times, traj.times)
    assert np.array_equal(back.coefficients, traj.coefficients)


@pytest.mark.integration
def test_sample_and_plot(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    traj = trajgen.min_snap([[0, 0, 0], [1, 0, 1], [2, 1, 1]], [0, 1, 2.5])
    t, values = traj.sample(0.01, 2)
    assert t[0] == 0.0 and t[-1] == 2.5 and values.shape == (3, t.size, 3)
    fig = traj.plot()
    fig.savefig(tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 0


def test_reference_samples_layout_dim3_and_dim4():
    w = np.array([[0, 0, 0.1, 0.0], [0.1, 0.0, 0.15, 1.0], [0.2, 0.1, 0.15, 0.5]])
    traj4 = trajgen.min_snap(w, [0, 1, 2])
    traj3 = trajgen.min_snap(w[:, :3], [0, 1, 2])
    t = np.array([-1.0, 0.0, 0.4, 1.3, 2.0, 3.0])
    r4 = traj4.reference_samples(t)
    r3 = traj3.reference_samples(t)
    assert r4.shape == (t.size, signals.REF_DIM) and r3.shape == (t.size, signals.REF_DIM)
    for k, sl in enumerate(
        (signals.REF_POS, signals.REF_VEL, signals.REF_ACC, signals.REF_JERK, signals.REF_SNAP)
    ):
        np.testing.assert_allclose(r4[:, sl], traj4(t, k)[:, :3])
    np.testing.assert_allclose(r4[:, signals.REF_YAW], traj4(t)[:, 3])
    np.testing.assert_allclose(r4[:, signals.REF_YAW_RATE], traj4(t, 1)[:, 3])
    np.testing.assert_allclose(r4[:, signals.REF_YAW_ACC], traj4(t, 2)[:, 3])
    assert np.all(r3[:, signals.REF_YAW : signals.REF_POINT.stop] == 0.0)
    np.testing.assert_allclose(r4[0, signals.REF_POS], w[0, :3])  # held before the start
    np.testing.assert_allclose(r4[-1, signals.REF_POS], w[-1, :3], atol=1e-12)
    assert np.all(r4[[0, -1], 3:15] == 0.0)
    np.testing.assert_allclose(traj4.initial_position(), w[0, :3])
    assert traj4.initial_yaw() == pytest.approx(0.0) and traj3.initial_yaw() == 0.0
    with pytest.raises(ValueError, match="dim"):
        trajgen.min_snap([0.0, 1.0, 2.0], [0, 1, 2]).reference_samples(t)


def test_flight_starts_where_the_reference_is_at_t0_even_for_negative_times():
    """A flight starts at t = 0: a trajectory that began earlier starts the robot mid-path."""
    import controllers
    import plant

    w = np.array([[0, 0, 0.1, 0.0], [0.1, 0.0, 0.15, 1.0], [0.2, 0.1, 0.15, 0.5]])
    traj = trajgen.min_snap(w, [-1.0, 0.5, 2.0])
    np.testing.assert_allclose(traj.initial_position(), traj(0.0)[:3])
    assert traj.initial_yaw() == pytest.approx(traj(0.0)[3])
    assert not np.allclose(traj(0.0)[:3], w[0, :3])
    bee = plant.bee_plus_plus()
    log = plant.simulate(bee, controllers.BeeCascaded(bee), traj, 0.01, sensing="ideal")
    np.testing.assert_allclose(log.position[0], traj(0.0)[:3], atol=1e-6)
    np.testing.assert_allclose(log.reference_position[0], traj(0.0)[:3])


@pytest.mark.parametrize(
    "times,coeffs,match",
    [
        ([0, 1], np.zeros((2, 4, 3)), "coefficients"),
        ([0, 0], np.zeros((1, 4, 3)), "times"),
        ([0, 1], np.full((1, 4, 3), np.nan), "coefficients"),
        ([0, 1], np.zeros(4), "coefficients"),
    ],
)
def test_constructor_rejects_bad_input(times, coeffs, match):
    with pytest.raises(ValueError, match=match):
        PiecewisePolynomial(times, coeffs)


def test_bad_evaluation_arguments():
    traj = random_traj(5)
    with pytest.raises(ValueError, match="derivative"):
        traj(0.5, -1)
    with pytest.raises(ValueError, match="t: contains non-finite"):
        traj(np.nan)
    with pytest.raises(ValueError, match="t: must be a number"):
        traj("soon")
    with pytest.raises(ValueError, match="factor"):
        traj.scaled(0.0)
    with pytest.raises(ValueError, match="dt"):
        traj.sample(-1.0)
