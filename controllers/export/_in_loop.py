"""The exported C in the loop: load it into CasADi and fly it against the simulator's plant.

:func:`load_external` compiles the exported ``NAME.c`` itself (not a regenerated copy) together
with a small adapter that gives ``NAME_step``, ``NAME_initial_state`` and ``NAME_actuator_map``
CasADi's external-function calling convention, and loads the result with ``casadi.external``.
:func:`fly_exported` then flies any step function with the controller's signature in the
simulator's closed loop: per controller period, the measurement comes from
:func:`plant.closed_loop_step` (sensing), the step computes the command, and the same
:func:`plant.closed_loop_step` advances sensing, plant and disturbances with that command held --
one ``mapaccum`` over the flight, no Python loop over time.  With the controller's own CasADi
step it reproduces :func:`plant.simulate` (tests check it), so a flight of the exported C that
equals the Python flight shows the C code flies the same.
"""

from __future__ import annotations

import dataclasses
import hashlib
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import (
    Disturbances,
    Sensing,
    closed_loop_layout,
    closed_loop_parameters,
    closed_loop_step,
    initial_closed_loop_state,
)
from plant.quaternion import quat_from_euler_zyx
from plant.rigid_body import state_vector
from plant.signals import CMD_DIM, MEAS_DIM, REF_DIM

_FUNCTIONS = ("step", "initial_state", "actuator_map")
#: Controller steps per inner mapaccum of :func:`fly_exported`.
_PIECE = 500


def _adapter(name: str, real: str, n: int, has_map: bool) -> str:
    """C source of the CasADi external API over the exported entry points (double in/out)."""
    m = max(n, 1)
    sig = {"step": ([n, MEAS_DIM, REF_DIM], [n, CMD_DIM]),
           "initial_state": ([MEAS_DIM, REF_DIM], [n]), "actuator_map": ([CMD_DIM], [4])}
    calls = {
        "step": f"{real} a0[{m}], a1[{MEAS_DIM}], a2[{REF_DIM}], b0[{m}], b1[{CMD_DIM}];\n"
                f"  CP(a0, 0, {n}); CP(a1, 1, {MEAS_DIM}); CP(a2, 2, {REF_DIM});\n"
                f"  (void){name}_step(a0, a1, a2, b0, b1);  /* NaN outputs pass on as NaN */\n"
                f"  OUT(b0, 0, {n}); OUT(b1, 1, {CMD_DIM});",
        "initial_state": f"{real} a0[{MEAS_DIM}], a1[{REF_DIM}], b0[{m}];\n"
                         f"  CP(a0, 0, {MEAS_DIM}); CP(a1, 1, {REF_DIM});\n"
                         f"  (void){name}_initial_state(a0, a1, b0);\n  OUT(b0, 0, {n});",
        "actuator_map": f"{real} a0[{CMD_DIM}], b0[4];\n  CP(a0, 0, {CMD_DIM});\n"
                        f"  (void){name}_actuator_map(a0, b0);\n  OUT(b0, 0, 4);",
    }
    out = [f'#include "{name}.h"', "typedef long long int ext_int; /* casadi_int */",
           "#define CP(dst, k, len) do { int i_; for (i_ = 0; i_ < (len); ++i_) "
           "(dst)[i_] = arg[k] ? arg[k][i_] : 0; } while (0)",
           "#define OUT(src, k, len) do { int i_; if (res[k]) for (i_ = 0; i_ < (len); ++i_) "
           "res[k][i_] = (src)[i_]; } while (0)"]
    for fn in _FUNCTIONS:
        if fn == "actuator_map" and not has_map:
            continue
        ins, outs = sig[fn]
        ext = f"ext_{fn}"
        sps = sorted(set(ins + outs))
        out += [f"static const ext_int {ext}_sp{k}[3] = {{{k}, 1, 1}};" for k in sps]
        def table(sizes, ext=ext):
            cases = " ".join(f"case {i}: return {ext}_sp{k};" for i, k in enumerate(sizes))
            return f"switch (i) {{ {cases} default: return 0; }}"
        out.append(f"""
int {ext}(const double **arg, double **res, ext_int *iw, double *w, int mem)
{{
  {calls[fn]}
  (void)iw; (void)w; (void)mem;
  return 0;
}}
ext_int {ext}_n_in(void) {{ return {len(ins)}; }}
ext_int {ext}_n_out(void) {{ return {len(outs)}; }}
const ext_int *{ext}_sparsity_in(ext_int i) {{ {table(ins)} }}
const ext_int *{ext}_sparsity_out(ext_int i) {{ {table(outs)} }}
int {ext}_work(ext_int *sz_arg, ext_int *sz_res, ext_int *sz_iw, ext_int *sz_w)
{{
  if (sz_arg) *sz_arg = {len(ins)};
  if (sz_res) *sz_res = {len(outs)};
  if (sz_iw) *sz_iw = 0;
  if (sz_w) *sz_w = 0;
  return 0;
}}""")
    return "\n".join(out) + "\n"


def compile_shared(exported, build_dir=None, *, cflags=("-std=c99", "-O2")) -> Path:
    """Compile the exported ``NAME.c`` and the CasADi adapter into a shared library.

    Parameters
    ----------
    exported : ExportedController
        What :func:`controllers.export_c` wrote.
    build_dir : str or Path, optional
        Where the adapter, the objects and the library go; default a new temporary directory.
    cflags : tuple of str
        Flags ``NAME.c`` is compiled with (besides ``-fPIC``), e.g. ``("-std=c99", "-Wall",
        "-Wextra", "-Werror", "-pedantic", "-O2")``; its object file is ``build_dir/NAME.o``.

    Returns
    -------
    Path
        The ``.so`` file.
    """
    d = Path(tempfile.mkdtemp(prefix="mf-export-") if build_dir is None else build_dir)
    d.mkdir(parents=True, exist_ok=True)
    name = exported.name
    adapter = d / f"{name}_casadi_adapter.c"
    adapter.write_text(_adapter(name, exported.precision, exported.n_state,
                                exported.has_actuator_map))
    obj, aobj = d / f"{name}.o", d / f"{name}_casadi_adapter.o"
    # A library path is loaded once per process (dlopen): name it by its content.
    digest = hashlib.sha256(exported.source.read_bytes() + adapter.read_bytes()
                            + " ".join(cflags).encode()).hexdigest()[:12]
    lib = d / f"lib{name}_{digest}.so"
    if lib.exists():
        return lib
    inc = f"-I{exported.directory}"
    for cmd in (["gcc", *cflags, "-fPIC", "-c", str(exported.source), "-o", str(obj)],
                ["gcc", "-std=c99", "-O2", "-fPIC", inc, "-c", str(adapter), "-o", str(aobj)],
                ["gcc", "-shared", str(obj), str(aobj), "-o", str(lib), "-lm"]):
        try:
            subprocess.run(cmd, check=True, capture_output=True, text=True)
        except FileNotFoundError:
            raise InvalidInput("compiling the exported C needs gcc on the PATH") from None
        except subprocess.CalledProcessError as exc:
            raise InvalidInput(f"{' '.join(cmd)} failed: {exc.stderr.strip()}") from None
    return lib


def load_external(exported, function: str = "step", library: Path | None = None
                  ) -> ca.Function:
    """One exported entry point as a ``casadi.external`` Function (double in and out).

    Parameters
    ----------
    exported : ExportedController
        What :func:`controllers.export_c` wrote.
    function : str
        ``"step"`` ((xc, y, r) -> (xc_next, u)), ``"initial_state"`` ((y0, r0) -> xc0) or
        ``"actuator_map"`` (u -> wing).
    library : Path, optional
        A library from :func:`compile_shared`; default: compile one now.

    Returns
    -------
    casadi.Function
        Evaluates the compiled exported C (a float export is called in float).
    """
    if function not in _FUNCTIONS or (function == "actuator_map"
                                      and not exported.has_actuator_map):
        raise InvalidInput(f"function must be one of the exported {_FUNCTIONS} (the "
                               f"actuator map only for robots with one), got {function!r}")
    lib = compile_shared(exported) if library is None else Path(library)
    return ca.external(f"ext_{function}", str(lib))


@dataclasses.dataclass(frozen=True)
class InLoopFlight:
    """A flight of :func:`fly_exported`, one row per controller step.

    Attributes
    ----------
    t : (K,) s
    position : (K, 3) m, at the start of each step.
    command : (K, 4), the command of each step.
    """

    t: np.ndarray
    position: np.ndarray
    command: np.ndarray


class _HeldCommand:
    """A stand-in controller whose state is the command to apply: ``(xc, y, r) -> (xc, xc)``."""

    name = "held-command"
    n_state = CMD_DIM

    def __init__(self, rate: float) -> None:
        self.rate = rate
        xc, y, r = ca.SX.sym("xc", CMD_DIM), ca.SX.sym("y", MEAS_DIM), ca.SX.sym("r", REF_DIM)
        self._f = ca.Function("step", [xc, y, r], [xc, xc])

    def step_function(self) -> ca.Function:
        return self._f

    def initial_state(self, y0, r0) -> np.ndarray:
        return np.zeros(CMD_DIM)


def fly_exported(robot, controller, reference, duration: float, *, step: ca.Function,
                 initial_state: ca.Function | None = None, seed: int = 0,
                 sensing: Sensing | None = None, disturbances=None) -> InLoopFlight:
    """Fly ``step`` in place of ``controller``'s CasADi step in the simulator's closed loop.

    Parameters
    ----------
    robot : plant.Robot
        The robot flown.
    controller : plant.protocol.Controller
        Gives the rate, the state size and (unless ``initial_state``) the initial state.
    reference
        As for :func:`plant.simulate`; the robot starts at rest at its initial position and yaw.
    duration : float
        Flight time (s).
    step : casadi.Function
        ``(xc, y, r) -> (xc_next, u)``: e.g. ``load_external(exported)`` or
        ``controller.step_function()``.
    initial_state : casadi.Function, optional
        ``(y0, r0) -> xc0`` (e.g. ``load_external(exported, "initial_state")``); default
        ``controller.initial_state``.
    seed : int
        As for :func:`plant.simulate` (the same seed draws the same noise).
    sensing : plant.Sensing, optional
        Default: the robot's realistic motion capture.
    disturbances : plant.Disturbances, optional
        Default: none but the Bee++'s parasitic ISP force.

    Returns
    -------
    InLoopFlight
        Positions and commands at every controller step.
    """
    rate = float(controller.rate)
    sens = robot.sensing if sensing is None else sensing
    disturbances = Disturbances() if disturbances is None else disturbances
    opts = {"sensing": sens, "disturbances": disturbances}
    held = _HeldCommand(rate)
    F = closed_loop_step(robot, held, **opts)
    S = closed_loop_layout(robot, held, **opts).state_slices()
    n_base = S["controller"].start
    meas = closed_loop_layout(robot, held, **opts).log_slices()["measurement"]
    n_c = int(controller.n_state)
    N = max(1, int(np.ceil(duration * rate - 1e-9)))
    t = np.arange(N) / rate
    R = np.asarray(reference.reference_samples(t), dtype=float)
    ratio = 1 if sens.ideal else int(round(rate / sens.rate))
    ticks = (np.arange(N) % ratio == 0).astype(float)[None, :]
    rng = np.random.default_rng(seed)
    yaw0 = float(reference.initial_yaw())
    q0 = np.array(ca.evalf(quat_from_euler_zyx(0.0, 0.0, yaw0))).ravel()
    x_rb = state_vector(np.asarray(reference.initial_position(), float), np.zeros(3), q0,
                        np.zeros(3))
    x0 = initial_closed_loop_state(robot, controller, x_rb, R[0], sens, rng, disturbances)
    if initial_state is not None:
        y0 = (np.concatenate([x_rb[0:6], np.zeros(3), x_rb[6:13]]) if sens.ideal
              else x0[S["sensor"]][-MEAS_DIM:])
        x0 = np.concatenate([x0[:n_base], np.asarray(initial_state(y0, R[0]), float).ravel()])
    noise = rng.standard_normal((F.size1_in(3), N))
    theta, delta = closed_loop_parameters(robot, controller, disturbances)

    Z = ca.MX.sym("z", n_base + n_c)
    r, tick = ca.MX.sym("r", REF_DIM), ca.MX.sym("tick")
    nz, th, de = (ca.MX.sym(s, F.size1_in(i)) for s, i in (("noise", 3), ("theta", 4),
                                                           ("delta", 5)))
    # The measurement part and the state update of the closed-loop step as separate SX
    # functions (each keeps only the instructions it needs).
    sx = F.sx_in()
    sx_next, sx_log = F(*sx)
    measure = ca.Function("measure", sx, [sx_log[meas]])
    advance = ca.Function("advance", sx, [sx_next])
    base, xc = Z[:n_base], Z[n_base:]
    y = measure(ca.vertcat(base, ca.DM.zeros(CMD_DIM)), r, tick, nz, th, de)
    xc_next, u = step(xc, y, r)
    x_next = advance(ca.vertcat(base, u), r, tick, nz, th, de)
    one = ca.Function("one", [Z, r, tick, nz, th, de],
                      [ca.vertcat(x_next[:n_base], xc_next), ca.vertcat(base[0:3], u)])
    if x0.size != n_base + n_c:
        raise InvalidInput(f"controller state size {x0.size - n_base} != n_state {n_c}")
    # Two levels of mapaccum (CasADi builds one over >= 10 000 steps slowly): pieces of
    # _PIECE steps, chained; the inputs are padded to whole pieces and the tail dropped.
    m = min(_PIECE, N)
    n_pad = -N % m
    pad = (lambda a: np.hstack([a, np.repeat(a[:, -1:], n_pad, 1)])) if n_pad else (
        lambda a: a)
    inner = one.mapaccum("steps", m)
    Zi, Ri, Ti, Ni = (ca.MX.sym(k, n, m) if k != "z" else ca.MX.sym(k, n)
                      for k, n in (("z", Z.numel()), ("r", REF_DIM), ("t", 1),
                                   ("n", nz.numel())))
    zs, outs = inner(Zi, Ri, Ti, Ni, th, de)
    piece = ca.Function("piece", [Zi, Ri, Ti, Ni, th, de], [zs[:, -1], outs])
    flight = piece.mapaccum("flight", (N + n_pad) // m)
    _, out = flight(x0, pad(R.T), pad(ticks), pad(noise), theta, np.asarray(delta, float))
    out = np.asarray(out)[:, :N]
    out = out.T
    return InLoopFlight(t=t, position=out[:, 0:3], command=out[:, 3:7])
