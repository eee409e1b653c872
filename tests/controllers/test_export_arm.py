"""Export for a real flight computer: single precision throughout, a Cortex-M4F object, an ARM core.

* ``--float`` code computes in float only: no ``double`` type, math function or literal in the
  text (host ``gcc -Wdouble-promotion -Wfloat-conversion -Werror``), and the object that
  ``arm-none-eabi-gcc`` builds for the Cortex-M4F (the export's own ``--target cortex-m4f``
  Makefile) calls no double routine or conversion (``arm-none-eabi-nm -u``).
* On recorded flight inputs, the export built for 32-bit ARM and run under ``qemu-arm`` equals
  the CasADi step: double (``arm-linux-gnueabihf-gcc -static``) to 1e-12; float (the M4F object
  itself, with newlib's libm) equals the host float build, which
  ``tests/controllers/test_export.py`` flies
  within 1 um of the double flight, and the CasADi step within float's precision.

Without the toolchain these tests skip, the install line as their reason.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from _export_cases import CASES, IDS, assert_close

import plant
from controllers import export_c
from controllers.export import _arm
from controllers.export._single import MATH_FUNCTIONS, single_precision
from experiments.papers.chirarattananon import min_snap_trajectory
from experiments.registry import make_controller, make_robot
from trajgen import references as R

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
NAME = "mf_fc"
M4F_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "make")
#: Float against the double CasADi step, relative to each signal's scale: float's spacing is
#: 6e-8, and the controllers subtract positions (0.15 m) to get mm errors (x ~150); measured
#: 3.1e-7 (Bee++ cascaded).  A float bug (a double constant cut to the wrong value, a gain
#: truncated) is off by 1e-3 or more.
FLOAT_REL = 1e-5
#: The M4F float object (newlib's sinf, atan2f ...) against the host float build (glibc's):
#: a few float ulps where the libraries round differently.
FLOAT_VS_HOST_REL = 1e-6


def _need(*tools: str) -> None:
    missing = _arm.missing_tools(*tools)
    if missing:
        pytest.skip(f"needs {', '.join(missing)}: {_arm.APT_LINE}")


def _code(text: str) -> str:
    """C text without comments and string literals."""
    return re.sub(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"', " ", text, flags=re.S)


def _double_symbols(undefined: set[str]) -> set[str]:
    """Undefined symbols that are double math functions or double soft-float routines."""
    return {s for s in undefined if s in MATH_FUNCTIONS or s in ("sincos", "__aeabi_f2d",
                                                                 "__aeabi_d2f")
            or s.startswith("__aeabi_d") or re.fullmatch(r"__aeabi_\w+2d", s)}


def _nm_undefined(obj) -> set[str]:
    out = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True,
                         check=True).stdout
    return set(re.findall(r"U\s+(\S+)", out))


def _recorded(robot, ctrl):
    """(xc, y, r) of a 0.5-s paper flight: each logged measurement and reference with the
    controller state logged before it, and the CasADi step's outputs on them."""
    ref = R.infinity() if isinstance(robot, plant.BeePlusPlus) else min_snap_trajectory(1.5)
    log = plant.simulate(robot, ctrl, ref, 0.5, seed=4, compile=False)
    y, r = log.measurement, log.reference
    xc = np.vstack([ctrl.initial_state(y[0], r[0]), log.controller_state[:-1]])
    xc = xc.reshape(len(y), ctrl.n_state)
    k = len(y)
    xn, u = (np.asarray(a).T for a in ctrl.step_function().map(k)(xc.T, y.T, r.T))
    xc0 = np.asarray(ctrl.initial_state_function().map(k)(y.T, r.T)).T
    wing = None
    if isinstance(robot, plant.BeePlusPlus):
        out = robot.drive_level_function().map(k)(u.T)
        wing = np.asarray(out[0] if isinstance(out, list | tuple) else out).T
    return SimpleNamespace(xc=xc, y=y, r=r, xn=xn.reshape(k, -1), u=u, xc0=xc0.reshape(k, -1),
                           wing=wing)


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def case(request, tmp_path_factory):
    robot_name, ctrl_name = request.param
    robot = make_robot(robot_name)
    ctrl = make_controller(ctrl_name, robot)
    d = tmp_path_factory.mktemp(f"arm-{robot_name}-{ctrl_name}".replace("+", "p"))
    single = export_c(ctrl, d / "float", name=NAME, precision="float", target="cortex-m4f")
    return SimpleNamespace(robot=robot, ctrl=ctrl, d=d, single=single)


@pytest.mark.integration
def test_float_source_is_single_precision_throughout(case):
    """No double type, math call or literal in NAME.c / NAME.h; gcc finds no promotion."""
    for path in (case.single.source, case.single.header):
        code = _code(path.read_text())
        assert not re.search(r"\bdouble\b", code)
        calls = set(re.findall(r"\b(\w+)\s*\(", code))
        assert not calls & set(MATH_FUNCTIONS), calls & set(MATH_FUNCTIONS)
        literals = re.findall(r"(?<![\w.])(\d+\.\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?"
                              r"|\d+[eE][-+]?\d+)([fF]?)", code)
        assert literals and all(suffix for _, suffix in literals)
    done = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror",
                           "-Wdouble-promotion", "-Wfloat-conversion", "-O2", "-c",
                           str(case.single.source), "-o", str(case.d / "host_float.o")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.integration
def test_cortex_m4f_makefile_builds_an_object_without_double_routines(case):
    """The export's own --target cortex-m4f Makefile: a warning-free M4F object with no data,
    whose only calls are float routines; `make run-host` still runs the example here."""
    _need(*M4F_TOOLS)
    d = case.single.directory
    mk = (d / "Makefile").read_text()
    assert "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard" in mk
    done = subprocess.run(["make", "-C", str(d), "CFLAGS=-std=c99 -Wall -Wextra -pedantic "
                           "-Werror -Wdouble-promotion -O2"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    sizes = re.search(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+\w+\s+\S*" + NAME + r"\.o$",
                      done.stdout, re.M)
    assert sizes, done.stdout
    text, data, bss = map(int, sizes.groups())
    assert text > 1000 and data == 0 and bss == 0
    assert (d / f"lib{NAME}.a").is_file()
    undefined = _nm_undefined(d / f"{NAME}.o")
    assert "sqrtf" in undefined  # the float routines are there ...
    assert not _double_symbols(undefined), _double_symbols(undefined)  # ... and no double one
    host = subprocess.run(["make", "-C", str(d), "run-host"], capture_output=True, text=True)
    assert host.returncode == 0, host.stderr
    u = [float(v) for v in re.findall(r"^u\[\d\] = (\S+)$", host.stdout, re.M)]
    np.testing.assert_allclose(u, [case.robot.hover_thrust, 0, 0, 0], rtol=1e-6, atol=1e-12)


@pytest.mark.integration
def test_emulated_arm_equals_casadi_on_recorded_flight_inputs(case):
    """Double on armhf to 1e-12; the M4F float object to the host float build and to float's
    precision of the CasADi step; every entry point, and status 1 on a NaN input."""
    _need(_arm.CROSS_CC, _arm.EMULATOR, *M4F_TOOLS)
    rec = _recorded(case.robot, case.ctrl)
    nan_y = rec.y[:1].copy()
    nan_y[0, 0] = np.nan
    xc, y, r = (np.vstack([a, a[:1]]) for a in (rec.xc, rec.y, rec.r))
    y[-1] = nan_y
    double = export_c(case.ctrl, case.d / "double", name=NAME)
    prog = _arm.build_emulated(double, case.d / "b-double", core="armhf")
    got = _arm.run_emulated(prog, double, xc, y, r)
    obj = case.single.directory / f"{NAME}.o"
    if not obj.is_file():
        subprocess.run(["make", "-C", str(case.single.directory)], check=True,
                       capture_output=True)
    m4f = _arm.build_emulated(case.single, case.d / "b-m4f", core="cortex-m4f", m4f_object=obj)
    got_f = _arm.run_emulated(m4f, case.single, xc, y, r)
    host = _arm.build_emulated(case.single, case.d / "b-host", core="host")
    got_h = _arm.run_emulated(host, case.single, xc, y, r, emulator=None)
    for res in (got, got_f, got_h):
        np.testing.assert_array_equal(res["rc_step"], [0] * len(rec.y) + [1])
        np.testing.assert_array_equal(res["rc_init"], [0] * len(rec.y) + [1])
    ok = slice(0, len(rec.y))
    pairs = [("u", rec.u), ("xc_next", rec.xn), ("xc0", rec.xc0)]
    if rec.wing is not None:
        pairs.append(("wing", rec.wing))
        for res in (got, got_f):
            assert np.all(res["rc_map"][ok] == 0)
    for key, expect in pairs:
        if expect.shape[1] == 0:
            continue
        assert_close(got[key][ok], expect, rel=1e-12)
        assert_close(got_f[key][ok], expect, rel=FLOAT_REL)
        assert_close(got_f[key][ok], got_h[key][ok], rel=FLOAT_VS_HOST_REL)
    # the inputs were those of a flight that moved
    assert np.ptp(rec.y[:, 0:3], axis=0).max() > 1e-3


def test_single_precision_rewrites_any_casadi_code_a_qp_solver_too(tmp_path):
    """A CasADi-generated QP solver (qrqp, what an MPC embeds) in float: rewritten, its M4F
    object calls no double routine (without the rewrite it calls sqrt, fmax, __aeabi_dmul)."""
    _need("arm-none-eabi-gcc", "arm-none-eabi-nm")
    H, A = ca.DM([[2.0, 0.5], [0.5, 1.0]]), ca.DM([[1.0, 1.0]])
    qp = ca.conic("qp", "qrqp", {"h": H.sparsity(), "a": A.sparsity()},
                  {"print_iter": False, "print_header": False, "print_info": False,
                   "error_on_fail": False})
    g = ca.MX.sym("g", 2)
    f = ca.Function("solve", [g], [qp(h=H, g=g, a=A, lba=-1, uba=1)["x"]])
    cg = ca.CodeGenerator("qp.c", {"casadi_real": "float", "casadi_int": "int",
                                   "with_header": False})
    cg.add(f)
    raw = cg.dump()
    objs = {}
    for label, text in (("raw", raw), ("single", single_precision(raw))):
        src = tmp_path / f"{label}.c"
        src.write_text(text)
        objs[label] = tmp_path / f"{label}.o"
        subprocess.run(["arm-none-eabi-gcc", "-std=c99", *_arm.CORTEX_M4F, "-O1", "-c",
                        str(src), "-o", str(objs[label])], check=True, capture_output=True)
    assert _double_symbols(_nm_undefined(objs["raw"])) >= {"sqrt", "__aeabi_dmul"}
    assert not _double_symbols(_nm_undefined(objs["single"]))
    assert '"' in raw and re.findall(r'"[^"\n]*"', raw) == re.findall(
        r'"[^"\n]*"', single_precision(raw))  # string literals untouched
