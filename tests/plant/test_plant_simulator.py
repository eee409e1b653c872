"""plant.simulate with a simple hover controller of our own (quaternion PD + position PID)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import plant
from microflight import MicroflightError
from plant.quaternion import (
    quat_conjugate,
    quat_from_rotation_matrix,
    quat_multiply,
    rotation_matrix,
)
from plant.signals import GRAVITY, REF_DIM, resolve_yaw


class HoverRef:
    """Tiny duck-typed reference: hover at ``position`` with yaw ``yaw`` (optionally a step)."""

    def __init__(self, position=(0.0, 0.0, 0.15), yaw=0.0, step_time=None, step_yaw=0.0,
                 velocity=(0.0, 0.0, 0.0)):
        self.p = np.asarray(position, float)
        self.v = np.asarray(velocity, float)
        self.yaw, self.step_time, self.step_yaw = yaw, step_time, step_yaw

    def reference_samples(self, t):
        t = np.asarray(t, float)
        r = np.zeros((t.size, REF_DIM))
        r[:, 0:3] = self.p + t[:, None] * self.v
        r[:, 3:6] = self.v
        r[:, 15] = self.yaw
        if self.step_time is not None:
            r[t >= self.step_time, 15] = self.step_yaw
        return r

    def initial_position(self):
        return self.p.copy()

    def initial_yaw(self):
        return self.yaw


class HoverController:
    """Position PID -> desired attitude (Bena eq. 6 construction) -> quaternion PD torque.

    Gains from natural frequencies: attitude w_a, position w_p (rad/s), damping 0.8.
    """

    name = "TestHover"

    def __init__(self, robot, rate=None, w_att=40.0, w_pos=5.0):
        self.robot, self.rate = robot, float(rate or robot.controller_rate)
        self.w_att, self.w_pos = w_att, w_pos
        self._f = None

    @property
    def n_state(self):
        return 3

    def initial_state(self, y0, r0):
        return np.zeros(3)

    def step_function(self):
        if self._f is None:
            m, J = self.robot.mass, np.diag(self.robot.inertia)
            xc, y, r = ca.SX.sym("xc", 3), ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM)
            p, v, q, w = y[0:3], y[3:6], y[9:13], y[13:16]
            e, de = r[0:3] - p, r[3:6] - v
            wp = self.w_pos
            fa = m * (wp**2 * e + 1.6 * wp * de + 0.3 * wp**2 * xc + r[6:9]
                      + ca.vertcat(0, 0, GRAVITY))
            R = rotation_matrix(q)
            f = ca.dot(fa, R[:, 2])
            psi = resolve_yaw(r, p)[0]
            b3 = fa / ca.norm_2(fa)
            b1 = ca.cross(ca.vertcat(-ca.sin(psi), ca.cos(psi), 0), b3)
            b1 = b1 / ca.norm_2(b1)
            qd = quat_from_rotation_matrix(ca.horzcat(b1, ca.cross(b3, b1), b3))
            qe = quat_multiply(quat_conjugate(q), qd)
            ne = ca.if_else(qe[0] < 0, -qe[1:4], qe[1:4])
            wa = self.w_att
            Jm = ca.DM(np.diag(J))
            tau = 2 * wa**2 * (Jm @ ne) - 1.6 * wa * (Jm @ w) + ca.cross(w, Jm @ w)
            xc_next = xc + e / self.rate
            self._f = ca.Function("step", [xc, y, r], [xc_next, ca.vertcat(f, tau)])
        return self._f


BEE = plant.bee_plus_plus()
RB = plant.robobee()


@pytest.mark.integration
def test_hover_ideal_sensing_holds_position():
    log = plant.simulate(BEE, HoverController(BEE), HoverRef(), 2.0, sensing="ideal")
    assert not log.crashed
    assert log.t.size == 2000 and log.t[1] == pytest.approx(1e-3)
    assert np.all(log.rms_position_error(1.0) < 1e-3)


class ConstantController:
    """Outputs a fixed command (or NaN): open loop."""

    n_state = 0

    def __init__(self, command, rate=2000.0, name="Constant"):
        self.command, self.rate, self.name = np.asarray(command, float), rate, name
        y, r, xc = ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM), ca.SX.sym("xc", 0)
        self._f = ca.Function("step", [xc, y, r], [xc, ca.DM(self.command)])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(0)


class FlatFeedforward:
    """Open loop: the command is the flat thrust and torque of the reference sample."""

    n_state = 0
    name = "FlatFeedforward"

    def __init__(self, robot):
        self.rate = robot.controller_rate
        flat = plant.flatness.flat_function(robot)
        y, r, xc = ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM), ca.SX.sym("xc", 0)
        out = flat(r[0:15], ca.vertcat(*resolve_yaw(r, r[0:3])))
        self._f = ca.Function("step", [xc, y, r], [xc, ca.vertcat(out[3], out[4])])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(0)


HOVER_BEE = HoverController(BEE)
ZERO = ConstantController([0.0, 0, 0, 0])
NOISELESS = plant.Sensing(latency=6e-3, position_noise=0.0, attitude_noise=0.0)


def test_same_seed_same_log_and_noise_matters():
    a = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.5, seed=3, compile=False)
    b = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.5, seed=3, compile=False)
    c = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.5, seed=4, compile=False)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.measurement, b.measurement)
    assert not np.array_equal(a.measurement, c.measurement)
    assert not a.crashed and np.all(a.rms_position_error() < 2e-3)


def test_delay_line_sample_and_hold_and_filtered_derivatives_in_free_fall():
    """Zero command: x(t) = x0 + vx t, z(t) = z0 - g t^2 / 2 exactly; the measurement is that
    motion sampled at 500 Hz, held, and delayed by the latency (3 samples)."""
    vx, z0 = 0.2, 0.9
    log = plant.simulate(BEE, ZERO, HoverRef((0, 0, z0)), 0.3, sensing=NOISELESS,
                         initial_velocity=(vx, 0, 0), compile=False)
    assert not log.crashed
    t = log.t
    t_cap = np.floor(t * 500 + 1e-9) / 500 - 6e-3  # last capture tick, minus the latency
    t_cap = np.maximum(t_cap, 0)  # before that the line holds the initial pose
    y = log.measurement
    assert np.allclose(y[:, 0], vx * t_cap, atol=1e-12)
    assert np.allclose(y[:, 2], z0 - 0.5 * GRAVITY * t_cap**2, atol=1e-10)
    assert np.allclose(log.position[:, 2], z0 - 0.5 * GRAVITY * t**2, atol=1e-10)
    late = t > 0.2  # filters settled: the difference of a line is exact, of a parabola linear
    assert np.allclose(y[late, 3], vx, atol=1e-6)
    assert np.allclose(y[late, 8], -GRAVITY, atol=1e-3)


@pytest.mark.integration
def test_crash_ground_contact_truncates_log():
    log = plant.simulate(BEE, ZERO, HoverRef((0, 0, 0.15)), 1.0, compile=False)
    assert log.crashed and log.crash_reason.startswith("ground contact")
    t_hit = np.sqrt(2 * 0.15 / GRAVITY)
    assert log.t[-1] == pytest.approx(t_hit, abs=2e-3)
    assert log.position[-1, 2] < 0 <= log.position[-2, 2]
    assert np.all(np.isfinite(log.position))


@pytest.mark.integration
def test_crash_attitude_arena_and_non_finite():
    hov = ConstantController([BEE.hover_thrust, 0, 0, 0])
    log = plant.simulate(BEE, hov, HoverRef(), 1.0, initial_angular_velocity=(20.0, 0, 0),
                         sensing="ideal", compile=False)
    assert log.crashed and "attitude" in log.crash_reason
    assert log.t[-1] == pytest.approx(np.pi / 2 / 20.0, abs=2e-3)
    log = plant.simulate(BEE, hov, HoverRef(), 1.0, initial_velocity=(3.0, 0, 0),
                         sensing="ideal", compile=False)
    assert log.crashed and "arena" in log.crash_reason
    assert log.t[-1] == pytest.approx(0.5 / 3.0, abs=3e-3)
    # a NaN command is clipped by the actuator model; an overflowing state is not
    log = plant.simulate(BEE, hov, HoverRef(), 1.0, sensing="ideal", compile=False,
                         initial_angular_velocity=(1e200, 0, 1e200))
    assert log.crashed and "non-finite" in log.crash_reason
    assert np.all(np.isfinite(log.position)) and np.all(np.isfinite(log.quaternion))


def test_disturbance_force_and_drag_in_free_fall():
    m = BEE.mass
    d = plant.Disturbances(force=(m * 1.0, 0, 0))
    log = plant.simulate(BEE, ZERO, HoverRef((0, 0, 0.9)), 0.3, sensing="ideal",
                         disturbances=d, compile=False)
    assert np.allclose(log.position[:, 0], 0.5 * log.t**2, atol=1e-10)
    b, w = 2e-4, 0.5
    d = plant.Disturbances(drag=b, wind=(0, w, 0))
    log = plant.simulate(BEE, ZERO, HoverRef((0, 0, 0.9)), 0.3, sensing="ideal",
                         disturbances=d, compile=False)
    assert np.allclose(log.velocity[:, 1], w * (1 - np.exp(-b / m * log.t)), atol=1e-8)


@pytest.mark.integration
def test_random_torque_statistics():
    sd, tc = 2e-8, 0.05
    d = plant.Disturbances(random_torque_std=(sd, 0, sd), random_torque_time=tc)
    hold = ConstantController([BEE.hover_thrust, 0, 0, 0])
    log = plant.simulate(BEE, hold, HoverRef(), 1.0, sensing="ideal", disturbances=d,
                         arena=1e6, seed=5, compile=False, initial_attitude=(0, 0, 0))
    tau = log.disturbance_torque
    assert np.all(tau[:, 1] == 0)
    s = tau[:, [0, 2]]
    assert np.std(s) == pytest.approx(sd, rel=0.3)
    lag = int(tc * 1000)
    rho = np.mean([np.corrcoef(s[:-lag, i], s[lag:, i])[0, 1] for i in range(2)])
    assert rho == pytest.approx(np.exp(-1), abs=0.2)


def test_parasitic_isp_force_switch():
    cmd = ConstantController([BEE.hover_thrust, 0, 2e-7, 0])
    on = plant.simulate(BEE, cmd, HoverRef(), 0.01, sensing="ideal", compile=False)
    off = plant.simulate(BEE, cmd, HoverRef(), 0.01, sensing="ideal", compile=False,
                         disturbances=plant.Disturbances(parasitic=False))
    assert on.force[0, 0] == pytest.approx(np.tan(BEE.beta) * 2e-7 / BEE.d2, rel=1e-9)
    assert off.force[0, 0] == 0
    assert np.allclose(on.torque[0], [0, 2e-7, 0], atol=1e-16)


@pytest.mark.integration
def test_substeps_do_not_change_the_flight():
    a = plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, position_offset=(0.01, -0.01, 0.005),
                       compile=False)
    b = plant.simulate(BEE, HOVER_BEE, HoverRef(), 1.0, position_offset=(0.01, -0.01, 0.005),
                       plant_substeps=4, compile=False)
    assert np.max(np.abs(a.position - b.position)) < 1e-6


@pytest.mark.integration
def test_flat_inputs_flown_open_loop_follow_the_trajectory():
    from test_plant_flatness import figure_eight

    half = 0.5 / BEE.controller_rate

    class Eight:
        """Samples taken mid-period: the held command is then second-order accurate."""

        def reference_samples(self, t):
            return figure_eight(np.asarray(t) + half)

        def initial_position(self):
            return figure_eight(0.0)[0, 0:3]

        def initial_yaw(self):
            return figure_eight(0.0)[0, 15]

    r0 = figure_eight(0.0)[0]
    fi = plant.flatness.flat_inputs(BEE, r0[None])
    log = plant.simulate(BEE, FlatFeedforward(BEE), Eight(), 1.5, sensing="ideal",
                         disturbances=plant.Disturbances.none(), compile=False,
                         initial_velocity=r0[3:6], initial_attitude=fi.quaternion[0],
                         initial_angular_velocity=fi.angular_velocity[0])
    assert not log.crashed
    truth = figure_eight(log.t)
    assert np.max(np.abs(log.position - truth[:, 0:3])) < 1e-4
    assert np.max(np.abs(log.euler[:, 2] - truth[:, 15])) < 1e-4
    assert log.saturation_fraction() == 0


def test_batch_equals_single_flights():
    refs = [HoverRef(), HoverRef((0.05, 0, 0.2), yaw=0.5)]
    logs = plant.simulate_batch(BEE, HOVER_BEE, refs, 0.3, seeds=[1, 2], compile=False)
    chunked = plant.simulate_batch(BEE, HOVER_BEE, refs, 0.3, seeds=[1, 2], compile=False,
                                   chunk=1, parallelization="thread")
    mapped = plant.simulate_batch(BEE, HOVER_BEE, refs, 0.3, seeds=[1, 2], compile=False,
                                  parallelization="thread")
    assert np.array_equal(chunked[1].position, logs[1].position)
    assert np.allclose(mapped[0].position, logs[0].position, rtol=0, atol=1e-14)
    for ref, seed, log in zip(refs, [1, 2], logs, strict=True):
        one = plant.simulate(BEE, HOVER_BEE, ref, 0.3, seed=seed, compile=False)
        assert np.allclose(log.position, one.position, rtol=0, atol=1e-14)
        assert np.allclose(log.controller_state, one.controller_state, rtol=0, atol=1e-14)


def test_built_flight_is_cached():
    from plant import _builds as builds

    plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.2, compile=False)
    n = len(builds._FLIGHT_CACHE)
    plant.simulate(BEE, HOVER_BEE, HoverRef((0.1, 0, 0.1)), 0.2, seed=9, compile=False)
    plant.simulate(plant.bee_plus_plus(mass=100e-6), HOVER_BEE, HoverRef(), 0.2, compile=False)
    assert len(builds._FLIGHT_CACHE) == n


@pytest.mark.integration
def test_robobee_hover_with_thrust_lag_and_offsets():
    """Without the unknowns our plain PID hovers tightly; the true offsets of the default
    RoboBee push it away (what the adaptive controller is for), in the predicted direction."""
    ctrl = HoverController(RB, w_att=30.0, w_pos=4.0)
    clean = plant.robobee(torque_offset=(0, 0, 0), misalignment=(0, 0), thrust_offset=0.0)
    log = plant.simulate(clean, ctrl, HoverRef(), 1.0, compile=False)
    assert not log.crashed and log.actuator_state.shape[1] == 1
    assert np.all(np.abs(log.position_error[-200:]) < 2e-3)
    log = plant.simulate(RB, ctrl, HoverRef(), 1.0, compile=False)
    assert not log.crashed
    # roll offset tau_x > 0 tilts b3 towards -n2; pitch offset tau_y < 0 tilts it towards -n1
    assert log.position_error[-1, 1] < -5e-3 and log.position_error[-1, 0] < -5e-3


def test_bad_options_raise():
    with pytest.raises(ValueError, match="unknown simulate option"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.1, no_such=1)
    with pytest.raises(ValueError, match="log_rate"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.1, log_rate=300.0)
    with pytest.raises(ValueError, match="reference"):
        plant.simulate(BEE, HOVER_BEE, object(), 0.1)
    with pytest.raises(ValueError, match="duration"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), -1.0)
    with pytest.raises(ValueError, match="sensing"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.1, sensing="perfect")


@pytest.mark.parametrize("options, name", [
    (dict(initial_velocity=(1.0, 2.0)), "initial_velocity"),
    (dict(initial_velocity=(np.nan, 0.0, 0.0)), "initial_velocity"),
    (dict(initial_angular_velocity=(np.inf, 0.0, 0.0)), "initial_angular_velocity"),
    (dict(position_offset=(0.0, 0.0)), "position_offset"),
    (dict(position_offset=(np.nan, 0.0, 0.0)), "position_offset"),
    (dict(initial_attitude=(np.nan, 0.0, 0.0)), "initial_attitude"),
    (dict(initial_attitude=(2.0, 0.0, 0.0, 0.0)), "initial_attitude"),  # not a unit quaternion
    (dict(initial_attitude=(0.0, 0.0)), "initial_attitude"),
    (dict(arena="big"), "arena"),
    (dict(seed=-1), "seed"),
    (dict(seed="a"), "seed"),
    (dict(seed=1.5), "seed"),
])
def test_bad_initial_state_options_name_the_option(options, name):
    with pytest.raises(ValueError, match=name):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.01, **options)


def test_duration_that_is_not_a_number_names_duration():
    with pytest.raises(ValueError, match="duration"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), "long")


NEEDS_CC = pytest.mark.skipif(not plant._compiled.compiler_available(), reason="no C compiler")
_LOGGED = ("position", "velocity", "quaternion", "angular_velocity", "command", "force", "torque",
           "measurement", "controller_state", "saturation")


@pytest.mark.integration
@NEEDS_CC
def test_compiled_flight_equals_interpreted(tmp_path, monkeypatch):
    """The compiled block and CasADi's interpreter evaluate the same expression graph."""
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path))
    a = plant.simulate(BEE, HOVER_BEE, HoverRef((0.02, 0, 0.12), yaw=0.3), 0.2, seed=2,
                       compile=False)
    b = plant.simulate(BEE, HOVER_BEE, HoverRef((0.02, 0, 0.12), yaw=0.3), 0.2, seed=2,
                       compile=True)
    assert a.t.size == b.t.size == 200 and not a.crashed
    for name in _LOGGED:
        x, y = getattr(a, name), getattr(b, name)
        scale = max(float(np.max(np.abs(x))), 1e-300)
        assert np.allclose(y, x, rtol=1e-12, atol=1e-12 * scale), name


def test_default_start_at_rest_and_ideal_measurement_is_the_true_state():
    ref = HoverRef((0.05, -0.02, 0.2), yaw=0.7)
    log = plant.simulate(BEE, HOVER_BEE, ref, 0.3, sensing="ideal", compile=False,
                         position_offset=(0.01, 0, 0))
    assert np.allclose(log.position[0], [0.06, -0.02, 0.2])
    assert np.allclose(log.velocity[0], 0) and np.allclose(log.angular_velocity[0], 0)
    assert log.euler[0, 2] == pytest.approx(0.7) and np.allclose(log.euler[0, :2], 0)
    y = log.measurement
    assert np.array_equal(y[:, 0:3], log.position) and np.array_equal(y[:, 3:6], log.velocity)
    assert np.array_equal(y[:, 9:13], log.quaternion)
    assert np.array_equal(y[:, 13:16], log.angular_velocity)
    # acceleration: finite difference of the logged velocity (1 kHz) vs the measured one
    acc_fd = np.gradient(log.velocity, log.t, axis=0)
    assert np.max(np.abs(acc_fd[5:-5] - y[5:-5, 6:9])) < 0.05 * np.max(np.abs(y[:, 6:9]))


@pytest.mark.integration
@NEEDS_CC
def test_default_is_compiled_and_falls_back_with_a_warning(tmp_path, monkeypatch):
    from plant import _builds as builds
    from plant import _compiled as compiled

    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "cache"))
    ref = HoverRef((0, 0, 0.12))
    ctrl = HoverController(BEE, w_pos=4.0)
    log = plant.simulate(BEE, ctrl, ref, 0.05)
    # piece keys: (step key, inner steps, log samples, compiled, reverse derivative)
    kinds = {k[3] for k in builds._FLIGHT_CACHE if len(k) == 5 and k[0][1] ==
             id(ctrl.step_function())}
    assert kinds == {True}
    assert list((tmp_path / "cache").glob("*.so"))  # the compiled block went to the cache
    again = plant.simulate(BEE, ctrl, ref, 0.05, compile=False)
    assert np.allclose(again.position, log.position, rtol=0, atol=1e-12)
    # a cache directory that cannot be created: the default flies interpreted and says so once,
    # True raises naming the remedy
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "file" / "cache"))
    monkeypatch.setattr(compiled, "_FALLBACK_WARNED", [False])
    monkeypatch.setattr(builds, "_BLOCK_CACHE", {})  # build the block again
    other = HoverController(BEE, w_pos=5.5)
    with pytest.warns(RuntimeWarning, match="interpreted.*10x slower.*not a writable"):
        assert plant.simulate(BEE, other, ref, 0.02).t.size == 20
    with pytest.raises(MicroflightError, match="MICROFLIGHT_CACHE_DIR"):
        plant.simulate(BEE, HoverController(BEE, w_pos=6.0), ref, 0.02, compile=True)


@pytest.mark.integration
@NEEDS_CC
def test_compiled_block_is_loaded_from_the_disk_cache(tmp_path, monkeypatch):
    """A second build (in-memory caches cleared, as in a new process) compiles nothing and
    reuses the library; another duration reuses the same duration-independent block."""
    from plant import _compiled as compiled

    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path))
    plant.clear_caches()
    ctrl, ref = HoverController(BEE, w_pos=3.0), HoverRef((0, 0, 0.1))
    n0 = compiled.COMPILES[0]
    a = plant.simulate(BEE, ctrl, ref, 0.05, seed=1, compile=True)
    (lib,) = tmp_path.glob("*.so")
    stamp = lib.stat().st_mtime_ns
    assert compiled.COMPILES[0] == n0 + 1
    plant.clear_caches()  # what a new process starts with
    b = plant.simulate(BEE, ctrl, ref, 0.05, seed=1, compile=True)
    c = plant.simulate(BEE, ctrl, ref, 0.08, seed=1, compile=True)
    assert compiled.COMPILES[0] == n0 + 1 and lib.stat().st_mtime_ns == stamp
    assert list(tmp_path.glob("*.so")) == [lib] and not list(tmp_path.glob(".build_*"))
    assert np.array_equal(a.position, b.position) and c.t.size == 80


def test_long_flights_chain_outer_pieces_exactly(monkeypatch):
    """A flight longer than ``OUTER_PIECE`` log samples (here 7 + 7 + 6) is the same flight."""
    from plant import _closed_loop as closed_loop

    whole = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.02, seed=4, compile=False)
    plant.clear_caches()
    monkeypatch.setattr(closed_loop, "OUTER_PIECE", 7)
    try:
        pieces = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.02, seed=4, compile=False)
    finally:
        plant.clear_caches()  # no flight of 7-sample pieces outlives the test
    assert pieces.t.size == whole.t.size == 20
    for name in _LOGGED:
        assert np.array_equal(getattr(pieces, name), getattr(whole, name)), name


def test_compile_true_without_a_compiler_names_compile(monkeypatch):
    from plant import _builds as builds
    from plant import _compiled as compiled

    monkeypatch.setattr(builds, "compiler_available", lambda: False)
    monkeypatch.setattr(compiled, "_FALLBACK_WARNED", [False])
    with pytest.raises(ValueError, match="compile"):
        plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.01, compile=True)
    with pytest.warns(RuntimeWarning, match="no C compiler"):  # default: interpreted, warned
        log = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.01)
    assert log.t.size == 10


def test_robobee_thrust_lag_response_and_saturation_log():
    """Gamma(t) = (T_c - T_o) + (g - (T_c - T_o)) exp(-gamma t) from the hover start."""
    Tc = GRAVITY + 2.0
    cmd = ConstantController([RB.mass * Tc, 0, 0, 0], rate=RB.controller_rate)
    log = plant.simulate(RB, cmd, HoverRef(), 0.05, sensing="ideal", compile=False)
    target = Tc - RB.thrust_offset
    expected = target + (GRAVITY - target) * np.exp(-RB.thrust_lag * log.t)
    assert np.allclose(log.actuator_state[:, 0], expected, rtol=0, atol=1e-8)
    assert not log.saturated.any()
    big = ConstantController([1.0, 0, 0, 0], rate=RB.controller_rate)
    log = plant.simulate(RB, big, HoverRef(), 0.01, sensing="ideal", compile=False)
    assert log.saturated.all() and log.saturation_fraction() == 1.0
    assert log.actuator_state[-1, 0] < RB.max_thrust / RB.mass


def test_clear_caches_forgets_built_flights_and_rebuilds_the_same():
    """plant.clear_caches() is the public way to start cold; the next flight is the same."""
    from plant import _builds as builds

    a = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.02, seed=5, compile=False)
    assert builds._FLIGHT_CACHE
    plant.clear_caches()
    assert not builds._FLIGHT_CACHE and not builds._STEP_CACHE and not builds._BLOCK_CACHE
    b = plant.simulate(BEE, HOVER_BEE, HoverRef(), 0.02, seed=5, compile=False)
    assert np.array_equal(a.position, b.position)
