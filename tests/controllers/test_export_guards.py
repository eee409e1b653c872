"""What the export refuses, and the status every entry point returns.

* ``--out DIR`` never replaces a file the export did not write (the user's ``Makefile``,
  a symlink) unless ``--force``; a file of an earlier export is replaced silently.
* ``--name _x`` is one line, exit 2 (it was a CasADi traceback).
* Gains whose step is not finite or absurd near hover (``kq: 1e300``) are refused; the paper
  gains times 10 are not.  A float export refuses a constant float cannot hold.
* ``NAME_initial_state`` and ``NAME_actuator_map`` return 1 on a non-finite input (a NaN gave
  all-zero wings / a zero state with no status), -1 on NULL, 0 otherwise, like ``NAME_step``.
"""

from __future__ import annotations

import ctypes
import json
import shutil

import casadi as ca
import numpy as np
import pytest

from controllers import export_c
from controllers.export._in_loop import compile_shared
from controllers.export._single import single_precision
from experiments.cli import main
from experiments.registry import make_controller, make_robot
from microflight import InvalidInput
from plant import signals as sg

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
DP = ctypes.POINTER(ctypes.c_double)


def _p(a: np.ndarray):
    return np.ascontiguousarray(a, dtype=float).ctypes.data_as(DP)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def _export_cli(out, *extra) -> list[str]:
    return ["export", "--robot", "robobee", "--controller", "adaptive", "--name", "rb",
            "--out", str(out), *extra]


def test_export_never_overwrites_the_users_files_without_force(tmp_path, capsys):
    out = tmp_path / "pkg"
    out.mkdir()
    mine = {"Makefile": "all:\n\techo my own build\n", "example_main.c": "int main(void){}\n"}
    for name, text in mine.items():
        (out / name).write_text(text)
    assert main(_export_cli(out)) == 2
    err = _one_line(capsys)
    assert "not written by microflight export" in err and "--force" in err
    assert {n: (out / n).read_text() for n in mine} == mine  # untouched
    assert not (out / "rb.c").exists()  # nothing written at all
    # A symlink named like an output is never written through, even with --force.
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("keep me\n")
    (out / "rb.h").symlink_to(victim)
    assert main(_export_cli(out)) == 2
    capsys.readouterr()
    assert main(_export_cli(out, "--force")) == 0
    assert "my own build" not in (out / "Makefile").read_text()
    assert not (out / "rb.h").is_symlink() and victim.read_text() == "keep me\n"
    # The files of an earlier export are ours: exporting again needs no --force.
    assert main(_export_cli(out, "--float", "--target", "cortex-m4f")) == 0
    meta = json.loads((out / "rb.json").read_text())
    assert (meta["precision"], meta["target"]) == ("float", "cortex-m4f")
    makefile = (out / "Makefile").read_text()
    assert "arm-none-eabi-" in makefile and "-mfpu=fpv4-sp-d16 -mfloat-abi=hard" in makefile
    assert "run-host:" in makefile
    for name in ("rb.c", "rb.h", "rb.json", "Makefile", "example_main.c"):
        assert "microflight-export: generated file" in (out / name).read_text()


def test_underscore_names_are_one_line(tmp_path, capsys):
    for bad in ("_x", "__rb", "_Rb"):
        assert main(_export_cli(tmp_path / "x", "--name", bad)) == 2
        assert "starts with '_'" in _one_line(capsys)
    with pytest.raises(InvalidInput, match="starts with '_'"):
        export_c(make_controller("adaptive", make_robot("robobee")), tmp_path, name="_x")


class _DividesByRate:
    """A stateless controller whose thrust is 1 / (body rate): infinite at hover."""

    name, rate, n_state = "bad", 1000.0, 0

    def __init__(self, robot) -> None:
        self.robot = robot
        xc, y, r = ca.SX.sym("xc", 0), ca.SX.sym("y", sg.MEAS_DIM), ca.SX.sym("r", sg.REF_DIM)
        u = ca.vertcat(1.0 / y[sg.MEAS_OMEGA.start], ca.SX.zeros(3))
        self._f = ca.Function("step", [xc, y, r], [xc, u])
        self._i = ca.Function("initial_state", [y, r], [ca.SX(0, 1)])

    def step_function(self):
        return self._f

    def initial_state_function(self):
        return self._i

    def initial_state(self, y0, r0):
        return np.zeros(0)


def test_absurd_or_non_finite_gains_are_refused(tmp_path, capsys):
    gains = tmp_path / "g.json"
    gains.write_text(json.dumps({"kq": 1e300}))
    cmd = ["export", "--robot", "bee++", "--controller", "cascaded", "--name", "bc", "--out",
           str(tmp_path / "o"), "--gains", str(gains)]
    assert main(cmd) == 2
    err = _one_line(capsys)
    assert "gains:" in err and "times the robot's limit" in err
    assert not (tmp_path / "o" / "bc.c").exists()
    robot = make_robot("bee++")
    ctrl = make_controller("cascaded", robot)
    with pytest.raises(InvalidInput, match="not finite at hover"):
        export_c(_DividesByRate(robot), tmp_path / "nan", name="nan")
    assert not (tmp_path / "nan").exists()
    # Ten times the paper gains is a tuning choice, not an absurd one: exported.
    bold = make_controller("cascaded", robot, gains=ctrl.gains.replace(
        kq=np.asarray(ctrl.gains.kq) * 10, kw=np.asarray(ctrl.gains.kw) * 10))
    assert export_c(bold, tmp_path / "bold", name="bold").source.is_file()


def test_float_export_refuses_constants_float_cannot_hold():
    with pytest.raises(InvalidInput, match="exceeds the range of single precision"):
        single_precision("static const float k = 1e39;")
    # A model's "tiny positive" guard stays tiny and positive instead of flushing to 0.
    assert single_precision("a = fmax(b, 1e-300);") == "a = fmaxf(b, 1.175494351e-38f);"
    assert single_precision('x = sqrt(2.5) * 1e3; /* sqrt(2.) */ s = "1.5";') == (
        'x = sqrtf(2.5f) * 1e3f; /* sqrt(2.) */ s = "1.5";')
    assert single_precision("casadi_sqrt(x) + my_sin(1.f)") == "casadi_sqrt(x) + my_sin(1.f)"


def test_initial_state_and_actuator_map_return_a_status(tmp_path):
    robot = make_robot("bee++")
    ctrl = make_controller("adaptive", robot)
    exported = export_c(ctrl, tmp_path / "pkg", name="st")
    lib = ctypes.CDLL(str(compile_shared(exported, tmp_path / "b")))
    for fn in ("st_step", "st_initial_state", "st_actuator_map"):
        getattr(lib, fn).restype = ctypes.c_int
    assert "int st_initial_state(" in exported.header.read_text()
    assert "int st_actuator_map(" in exported.header.read_text()
    y, r = np.zeros(sg.MEAS_DIM), np.zeros(sg.REF_DIM)
    y[sg.MEAS_QUAT.start] = 1.0
    xc0 = np.zeros(ctrl.n_state)
    assert lib.st_initial_state(_p(y), _p(r), xc0.ctypes.data_as(DP)) == 0
    np.testing.assert_allclose(xc0, ctrl.initial_state(y, r), rtol=1e-12, atol=1e-300)
    for k in (0, sg.MEAS_QUAT.start, sg.MEAS_OMEGA.start):
        bad = y.copy()
        bad[k] = np.nan
        assert lib.st_initial_state(_p(bad), _p(r), xc0.ctypes.data_as(DP)) == 1
    bad_r = r.copy()
    bad_r[sg.REF_YAW] = np.inf
    assert lib.st_initial_state(_p(y), _p(bad_r), xc0.ctypes.data_as(DP)) == 1
    assert lib.st_initial_state(None, _p(r), xc0.ctypes.data_as(DP)) == -1
    wing = np.zeros(4)
    u = np.array([robot.hover_thrust, 0.0, 0.0, 0.0])
    assert lib.st_actuator_map(_p(u), wing.ctypes.data_as(DP)) == 0
    np.testing.assert_allclose(wing, robot.hover_thrust / (4 * robot.k_f), rtol=1e-12)
    for k in range(4):
        for value in (np.nan, np.inf, -np.inf):
            bad = u.copy()
            bad[k] = value
            assert lib.st_actuator_map(_p(bad), wing.ctypes.data_as(DP)) == 1, (k, value)
    assert lib.st_actuator_map(_p(u), None) == -1
