"""C export: the exported C is warning-free C99, equals the CasADi controller, and flies the same.

Each robot/controller pair is exported and compiled once (module-scoped fixture) with
``gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2``; the same object file is loaded with ctypes
for the step-by-step comparisons and, through a CasADi external, flown in the simulator's loop.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import shutil
import subprocess
import sys
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from _export_cases import CASES, IDS
from _export_cases import assert_close as _assert_close

import plant
from controllers import export_c
from controllers.export import fly_exported, load_external, signal_layout
from controllers.export._in_loop import compile_shared
from experiments.papers.chirarattananon import min_snap_trajectory
from experiments.registry import make_controller, make_robot
from microflight import MicroflightError
from plant import signals as sg
from plant.bee import inclined_stroke_wrench, inverse_actuator_mapping
from plant.quaternion import quat_from_euler_zyx
from trajgen import references as R

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
NAME = "mf_ctl"
N_SAMPLES = 1000
DP = ctypes.POINTER(ctypes.c_double)


def _p(a: np.ndarray):
    return a.ctypes.data_as(DP)


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def case(request, tmp_path_factory):
    robot_name, ctrl_name = request.param
    robot = make_robot(robot_name)
    ctrl = make_controller(ctrl_name, robot)
    d = tmp_path_factory.mktemp(f"export-{ctrl_name}")
    exported = export_c(ctrl, d / "pkg", name=NAME)
    lib = compile_shared(exported, d / "build", cflags=STRICT)  # -Werror: warnings fail here
    cdll = ctypes.CDLL(str(lib))
    cdll.mf_ctl_step.restype = ctypes.c_int
    return SimpleNamespace(robot=robot, ctrl=ctrl, exported=exported, lib=lib, cdll=cdll,
                           obj=d / "build" / f"{NAME}.o")


def _random_inputs(robot, ctrl, rng: np.random.Generator, n: int):
    """(xc, y, r) samples: half around hover, half along aggressive references."""
    ts = rng.uniform(0.0, 2 * math.pi, n)
    refs = [R.hover((0.0, 0.0, 0.15), yaw=0.3).reference_samples(ts[: n // 4]),
            R.hover((0.02, -0.01, 0.1), yaw=R.yaw_pointing((0.1, 0.0, 0.15), t_on=0.0)
                    ).reference_samples(ts[n // 4: n // 2]),
            R.infinity(yaw=R.yaw_sine()).reference_samples(ts[n // 2: 3 * n // 4]),
            min_snap_trajectory(1.0).reference_samples(rng.uniform(0.0, 2.0, n - 3 * n // 4))]
    r = np.vstack(refs)
    aggressive = np.arange(n) >= n // 2
    s = np.where(aggressive, 3.0, 1.0)[:, None]
    y = np.zeros((n, sg.MEAS_DIM))
    y[:, sg.MEAS_POS] = r[:, sg.REF_POS] + 0.01 * s * rng.standard_normal((n, 3))
    y[:, sg.MEAS_VEL] = r[:, sg.REF_VEL] + 0.1 * s * rng.standard_normal((n, 3))
    y[:, sg.MEAS_ACC] = r[:, sg.REF_ACC] + 1.0 * s * rng.standard_normal((n, 3))
    eul = 0.2 * s * rng.standard_normal((n, 3))
    quat = ca.Function("q", [e := ca.SX.sym("e", 3)], [quat_from_euler_zyx(e[0], e[1], e[2])])
    y[:, sg.MEAS_QUAT] = np.asarray(quat.map(n)(eul.T)).T * rng.uniform(0.9, 1.1, (n, 1))
    y[:, sg.MEAS_OMEGA] = 3.0 * s * rng.standard_normal((n, 3))
    xc = np.array([ctrl.initial_state(y[k], r[k]) for k in range(n)])
    xc = xc + 1e-3 * (1.0 + np.abs(xc)) * rng.standard_normal(xc.shape)
    return xc, y, r


def test_compiles_warning_free_and_defines_only_the_entry_points(case):
    """-Werror compile passed in the fixture; the object has the entry points only, no data."""
    nm = subprocess.run(["nm", str(case.obj)], capture_output=True, text=True, check=True).stdout
    defined = {m.group(2) for m in re.finditer(r"^\S*\s+([A-Z])\s+(\S+)$", nm, re.M)
               if m.group(1) not in "U"}
    expect = {f"{NAME}_step", f"{NAME}_initial_state"}
    if case.exported.has_actuator_map:
        expect.add(f"{NAME}_actuator_map")
    assert defined == expect
    # No mutable globals: no (initialized or zeroed) data of any kind in the object.
    assert not re.search(r"^\S*\s+[bBdDcC]\s", nm, re.M)
    undefined = set(re.findall(r"^\s+U\s+(\S+)$", nm, re.M))
    assert not undefined & {"malloc", "calloc", "realloc", "free", "printf", "fprintf"}
    src = case.exported.source.read_text()
    assert set(re.findall(r"#include\s*<([^>]+)>", src)) <= {"math.h", "string.h"}
    assert re.findall(r'#include\s*"([^"]+)"', src) == [f"{NAME}.h"]
    assert "#include" not in case.exported.header.read_text()


def test_header_macros_and_json_layout(case):
    h = case.exported.header.read_text()
    macros = dict(re.findall(rf"#define {NAME}_(\w+) (\S+)", h))
    assert int(macros["N_STATE"]) == case.ctrl.n_state
    assert float(macros["RATE_HZ"]) == case.ctrl.rate == case.robot.controller_rate
    assert (int(macros["MEAS_DIM"]), int(macros["REF_DIM"]), int(macros["CMD_DIM"])) == (16, 22, 4)
    meta = json.loads(case.exported.files["json"].read_text())
    lay = meta["layout"]
    assert [e["index"] for e in lay["measurement"]] == list(range(16))
    # spot checks against plant.signals itself
    assert lay["measurement"][sg.MEAS_QUAT.start]["name"] == "quaternion_w"
    assert lay["reference"][sg.REF_YAW] == {"index": 15, "name": "yaw_d", "unit": "rad"}
    assert lay["command"][sg.CMD_THRUST]["unit"] == "N"
    assert all(e["unit"] for k in ("measurement", "reference", "command") for e in lay[k])
    assert len(lay["state"]) == case.ctrl.n_state
    assert meta["rate_hz"] == case.ctrl.rate
    assert meta["robot"]["name"] == case.robot.name
    assert meta["controller"]["class"] == type(case.ctrl).__name__
    import microflight

    assert meta["toolkit"]["microflight"] == microflight.__version__
    gains = meta["controller"]["gains"]
    for field, value in gains.items():
        if isinstance(value, list | float | int) and not isinstance(value, bool):
            np.testing.assert_array_equal(value, np.asarray(getattr(case.ctrl.gains, field)))


def test_step_equals_casadi_step(case):
    rng = np.random.default_rng(14)
    xc, y, r = _random_inputs(case.robot, case.ctrl, rng, N_SAMPLES)
    f = case.ctrl.step_function().map(N_SAMPLES)
    xn_py, u_py = (np.asarray(a).T for a in f(xc.T, y.T, r.T))
    n = case.ctrl.n_state
    xn_c, u_c = np.zeros((N_SAMPLES, n)), np.zeros((N_SAMPLES, 4))
    for k in range(N_SAMPLES):
        xk, yk, rk = (np.ascontiguousarray(a[k]) for a in (xc, y, r))
        out_x, out_u = np.zeros(n), np.zeros(4)
        assert case.cdll.mf_ctl_step(_p(xk), _p(yk), _p(rk), _p(out_x), _p(out_u)) == 0
        xn_c[k], u_c[k] = out_x, out_u
    assert np.all(np.isfinite(u_py))
    _assert_close(u_c, u_py)
    _assert_close(xn_c, xn_py)
    # In place (xc_next = xc) gives the same; a non-finite input is refused with 1.
    xk = np.ascontiguousarray(xc[0])
    u0 = np.zeros(4)
    assert case.cdll.mf_ctl_step(_p(xk), _p(y[0].copy()), _p(r[0].copy()), _p(xk), _p(u0)) == 0
    np.testing.assert_allclose(xk, xn_py[0], rtol=1e-12, atol=1e-300)
    bad = y[0].copy()
    bad[0] = np.nan
    assert case.cdll.mf_ctl_step(_p(xc[0].copy()), _p(bad), _p(r[0].copy()), _p(np.zeros(n)),
                                 _p(u0)) == 1
    assert case.cdll.mf_ctl_step(_p(xc[0].copy()), None, _p(r[0].copy()), _p(np.zeros(n)),
                                 _p(u0)) == -1


def test_initial_state_equals_python(case):
    rng = np.random.default_rng(41)
    _, y, r = _random_inputs(case.robot, case.ctrl, rng, N_SAMPLES)
    n = case.ctrl.n_state
    for k in range(N_SAMPLES):
        out = np.zeros(n)
        case.cdll.mf_ctl_initial_state(_p(y[k].copy()), _p(r[k].copy()), _p(out))
        expect = case.ctrl.initial_state(y[k], r[k])
        np.testing.assert_allclose(out, expect, rtol=1e-12, atol=1e-300)


def test_actuator_map_equals_the_plant(case):
    if not isinstance(case.robot, plant.BeePlusPlus):
        assert not case.exported.has_actuator_map
        assert "actuator_map" not in case.exported.header.read_text()
        return
    rob = case.robot
    rng = np.random.default_rng(9)
    u = np.column_stack([rob.hover_thrust * rng.uniform(0.2, 1.8, N_SAMPLES),
                         rob.max_torque * rng.uniform(-0.8, 0.8, (N_SAMPLES, 3))])
    wing = np.zeros((N_SAMPLES, 4))
    for k in range(N_SAMPLES):
        out = np.zeros(4)
        case.cdll.mf_ctl_actuator_map(_p(u[k].copy()), _p(out))
        wing[k] = out
    assert np.all((wing >= 0) & (wing <= 1))
    # The simulator's actuator model (Function 'actuator') produces, for each command, the
    # wrench that the C drive levels produce through eq. (2) -- both sides of the saturation.
    act = rob.actuator_function(parasitic=True).map(N_SAMPLES)
    force, torque, _, saturated = (np.asarray(a).T for a in act(u.T, np.zeros((0, N_SAMPLES))))
    F = ca.SX.sym("F", 4)
    wrench = ca.Function("w", [F], list(inclined_stroke_wrench(F, rob.beta, rob.d1, rob.d2,
                                                               rob.d3))).map(N_SAMPLES)
    f_c, t_c = (np.asarray(a).T for a in wrench((wing * rob.wing_force_max).T))
    _assert_close(f_c, force)
    _assert_close(t_c, torque)
    sat = saturated.ravel() > 0
    assert 0.1 * N_SAMPLES < sat.sum() < 0.9 * N_SAMPLES  # both branches exercised
    # Unsaturated: eq. (10) maps the drive levels back to the command exactly.
    back = np.asarray(ca.Function("m", [g := ca.SX.sym("g", 4)], [inverse_actuator_mapping(
        g, rob.k_f, rob.beta, rob.d1, rob.d2, rob.d3)]).map(N_SAMPLES)(wing.T)).T
    _assert_close(back[~sat], u[~sat])
    for k in range(0, N_SAMPLES, 50):  # and the robot's own per-wing forces
        np.testing.assert_allclose(wing[k] * rob.wing_force_max, rob.wing_forces(u[k])[0],
                                   rtol=1e-12, atol=1e-18)


def _scenarios(robot):
    """A paper scenario per robot: Bee++ hover and infinity (Bena et al.), RoboBee the
    1.5-s minimum-snap waypoint path of Chirarattananon et al. (hover, path, hover)."""
    if isinstance(robot, plant.BeePlusPlus):
        return [R.hover((0.0, 0.0, 0.15)), R.infinity()]
    return [min_snap_trajectory(1.5)]


@pytest.mark.integration
def test_closed_loop_flight_of_the_exported_c_equals_the_python_flight(case):
    step = load_external(case.exported, "step", library=case.lib)
    init = load_external(case.exported, "initial_state", library=case.lib)
    for ref in _scenarios(case.robot):
        c_flight = fly_exported(case.robot, case.ctrl, ref, 5.0, step=step, initial_state=init,
                                seed=5)
        log = plant.simulate(case.robot, case.ctrl, ref, 5.0, seed=5, compile=False)
        assert not log.crashed
        n_inner = int(round(case.ctrl.rate / log.info["log_rate"]))
        p_c = c_flight.position[::n_inner]
        assert p_c.shape == log.position.shape
        # the robot really moved (noise alone moves a hover by ~0.1 mm), by far more than 1e-9
        assert np.ptp(log.position, axis=0).max() > 1e-5
        assert np.abs(p_c - log.position).max() < 1e-9


@pytest.mark.integration
def test_float_export_flies_within_a_micrometre_of_double(tmp_path):
    """20-s Bee++ infinity flight, cascaded controller exported in float vs the double flight.

    Bound: float has a 2^-24 relative spacing, 9e-9 m at the 15-cm flight height, so rounding
    the measurement and the controller's arithmetic perturbs the loop by ~1e-8 m; a stable loop
    does not accumulate it (same noise in both flights).  1 um is ~100x that and still ~100x
    below the motion-capture noise the controller sees; a float bug (a wrong constant, a
    truncated gain) moves the robot by far more.  Measured: 0.6 nm here;
    benchmarks/export_timing.py gives 15 nm (Bee++, single loop) and 0.3-0.35 um on the RoboBee,
    whose 10-kHz state updates lose most to the rounding of their tiny per-step increments.
    """
    robot = plant.bee_plus_plus()
    ctrl = make_controller("cascaded", robot)
    exported = export_c(ctrl, tmp_path / "f", name="mf_f", precision="float")
    # -Werror as for double; -O0 since only the result matters here (the -O2 build is above)
    lib = compile_shared(exported, tmp_path / "b", cflags=STRICT[:-1] + ("-O0",))
    step = load_external(exported, "step", library=lib)
    init = load_external(exported, "initial_state", library=lib)
    ref = R.infinity()
    f_flight = fly_exported(robot, ctrl, ref, 20.0, step=step, initial_state=init, seed=2)
    log = plant.simulate(robot, ctrl, ref, 20.0, seed=2, compile=False)
    n_inner = int(round(ctrl.rate / log.info["log_rate"]))
    diff = f_flight.position[::n_inner] - log.position
    rms = np.sqrt(np.mean(np.sum(diff**2, axis=1)))
    assert 0 < rms < 1e-6
    assert "float" in exported.header.read_text() and "double" not in re.sub(
        r"/\*.*?\*/", "", exported.header.read_text(), flags=re.S)


@pytest.mark.integration
def test_cli_export_then_make_runs_the_example(tmp_path, capsys):
    gains = tmp_path / "gains.json"  # a `microflight stability` gains file: its section is used
    gains.write_text(json.dumps({"kp": [4e-3, 4e-3, 6e-3], "single_loop": {"k_gamma": 9.0}}))
    out = tmp_path / "c"
    cmd = [sys.executable, "-c", "import sys; from experiments.cli import main; "
           "sys.exit(main())", "export", "--robot", "bee++", "--controller", "adaptive",
           "--name", "bee_ctl", "--out", str(out), "--gains", str(gains)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    meta = json.loads((out / "bee_ctl.json").read_text())
    assert meta["controller"]["gains"]["k_gamma"] == 9.0
    run = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    u = [float(v) for v in re.findall(r"^u\[\d\] = (\S+)$", run.stdout, re.M)]
    wing = [float(v) for v in re.findall(r"^wing\[\d\] = (\S+)$", run.stdout, re.M)]
    robot = plant.bee_plus_plus()
    # At rest, level, on the reference: the command is the weight and no torque, and each wing
    # carries a quarter of it (eq. (11)).
    np.testing.assert_allclose(u, [robot.hover_thrust, 0, 0, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(wing, robot.hover_thrust / (4 * robot.k_f), rtol=1e-12)
    # A bad name is one line on stderr, exit status 2; --float is accepted.
    from experiments.cli import main

    assert main(["export", "--robot", "robobee", "--controller", "adaptive", "--name", "9lives",
                 "--out", str(tmp_path / "x"), "--float"]) == 2
    err = capsys.readouterr().err
    assert "name must be a C identifier" in err and len(err.strip().splitlines()) == 1
    assert main(["export", "--robot", "robobee", "--controller", "cascaded", "--name", "rb",
                 "--out", str(tmp_path / "x"), "--gains", str(tmp_path / "none.json")]) == 2
    assert "--gains: no such file" in capsys.readouterr().err


def test_bad_arguments_raise_microflight_error(tmp_path):
    ctrl = make_controller("adaptive", make_robot("robobee"))
    with pytest.raises(MicroflightError, match="name"):
        export_c(ctrl, tmp_path, name="int")
    with pytest.raises(MicroflightError, match="precision"):
        export_c(ctrl, tmp_path, name="ok", precision="half")

    class NoInitialState:
        n_state, rate, robot = ctrl.n_state, ctrl.rate, ctrl.robot
        step_function = ctrl.step_function
        initial_state = ctrl.initial_state

    with pytest.raises(MicroflightError, match="initial_state_function"):
        export_c(NoInitialState(), tmp_path, name="ok")


class _StatelessPD:
    """A stateless altitude PD (n_state = 0), to export the xc = NULL case."""

    name, rate, n_state = "pd", 2000.0, 0

    def __init__(self, robot) -> None:
        self.robot = robot
        xc, y, r = ca.SX.sym("xc", 0), ca.SX.sym("y", sg.MEAS_DIM), ca.SX.sym("r", sg.REF_DIM)
        e = r[sg.REF_POS] - y[sg.MEAS_POS]
        f = robot.mass * (sg.GRAVITY + 40.0 * e[2] - 9.0 * y[sg.MEAS_VEL][2])
        self._f = ca.Function("step", [xc, y, r], [xc, ca.vertcat(f, -1e-6 * y[sg.MEAS_OMEGA])])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(0)

    def initial_state_function(self):
        y0, r0 = ca.SX.sym("y0", sg.MEAS_DIM), ca.SX.sym("r0", sg.REF_DIM)
        return ca.Function("initial_state", [y0, r0], [ca.SX(0, 1)])


def test_stateless_controller_exports_with_null_state(tmp_path):
    ctrl = _StatelessPD(plant.robobee())
    exported = export_c(ctrl, tmp_path / "pd", name="pd0")
    assert exported.n_state == 0 and not exported.has_actuator_map
    lib = ctypes.CDLL(str(compile_shared(exported, tmp_path / "b", cflags=STRICT)))
    assert "#define pd0_N_STATE 0" in exported.header.read_text()
    rng = np.random.default_rng(3)
    for _ in range(20):
        y, r = rng.standard_normal(sg.MEAS_DIM), rng.standard_normal(sg.REF_DIM)
        u = np.zeros(4)
        assert lib.pd0_step(None, _p(y), _p(r), None, _p(u)) == 0
        np.testing.assert_allclose(u, np.asarray(ctrl.step_function()(np.zeros(0), y, r)[1])
                                   .ravel(), rtol=1e-12)
        lib.pd0_initial_state(_p(y), _p(r), None)


def test_signal_layout_covers_plant_signals():
    for layout, dim in (("measurement", sg.MEAS_DIM), ("reference", sg.REF_DIM),
                        ("command", sg.CMD_DIM)):
        rows = signal_layout(layout)
        assert [e["index"] for e in rows] == list(range(dim))
        for e in rows:
            value = getattr(sg, e["signal"])
            idx = range(*value.indices(dim)) if isinstance(value, slice) else [value]
            assert e["index"] in idx
