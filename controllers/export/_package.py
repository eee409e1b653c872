"""``controllers.export_c``: a controller (and the Bee++ drive-level map) as a C99 package.

The controller's CasADi step is the one definition; :mod:`controllers.export._codegen` turns it
(and the controller's initial-state function, and the robot's drive-level map where it has one)
into static C, and this module writes the thin wrapper with the plain entry points, the header,
the layout file and a buildable example.
"""

from __future__ import annotations

import dataclasses
import json
import keyword
import os
import re
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import microflight
from controllers.export import _templates as tpl
from controllers.export._codegen import GeneratedBody, generate
from controllers.export._layout import signal_layout
from controllers.export._sanity import check_near_hover
from controllers.export._single import single_precision
from microflight import InvalidInput
from plant import signals as sg

PRECISIONS = ("double", "float")
#: Build targets of the written Makefile.
TARGETS = ("host", "cortex-m4f")

#: C99 keywords and names the generated file defines itself: not usable as NAME.
_RESERVED = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double",
             "else", "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long",
             "register", "restrict", "return", "short", "signed", "sizeof", "static", "struct",
             "switch", "typedef", "union", "unsigned", "void", "volatile", "while", "main",
             "casadi"}


@dataclasses.dataclass(frozen=True)
class ExportedController:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    directory : Path
        The output directory.
    name : str
        The C prefix ``NAME`` of every entry point and macro.
    precision : str
        ``"double"`` or ``"float"``.
    n_state, rate : int, float
        ``NAME_N_STATE`` and ``NAME_RATE_HZ``.
    has_actuator_map : bool
        Whether ``NAME_actuator_map`` (the robot's drive-level map) is exported.
    files : dict[str, Path]
        ``"c"``, ``"h"``, ``"json"``, ``"example"``, ``"makefile"``.
    target : str
        ``"host"`` or ``"cortex-m4f"``: what the Makefile builds.
    """

    directory: Path
    name: str
    precision: str
    n_state: int
    rate: float
    has_actuator_map: bool
    files: dict[str, Path]
    target: str = "host"

    @property
    def source(self) -> Path:
        """``DIR/NAME.c``."""
        return self.files["c"]

    @property
    def header(self) -> Path:
        """``DIR/NAME.h``."""
        return self.files["h"]


def check_name(name: Any) -> str:
    """``name`` if it is a usable C prefix, else :class:`microflight.MicroflightError`."""
    if not isinstance(name, str) or re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name) is None:
        raise InvalidInput(f"name must be a C identifier (letters, digits, _; not starting "
                               f"with a digit; at most 41 characters), got {name!r}")
    if name.startswith("_"):
        raise InvalidInput(f"name {name!r} starts with '_': such names are reserved for the C "
                           "implementation; choose one starting with a letter")
    if name.lower() in _RESERVED or keyword.iskeyword(name):
        raise InvalidInput(f"name {name!r} is reserved in C; choose another")
    return name


def _jsonable(value: Any) -> Any:
    """Parameters (dataclasses, arrays, numbers) as plain JSON values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def _initial_state_function(controller) -> ca.Function:
    """The controller's CasADi initial state, checked against ``controller.initial_state``."""
    getter = getattr(controller, "initial_state_function", None)
    if getter is None:
        raise InvalidInput(f"controller: {type(controller).__name__} has no "
                               "initial_state_function() (a CasADi Function (y0, r0) -> xc0), "
                               "so its initial state cannot be exported")
    f = getter()
    n = int(controller.n_state)
    if (not isinstance(f, ca.Function) or f.n_in() != 2 or f.n_out() != 1
            or f.size1_in(0) != sg.MEAS_DIM or f.size1_in(1) != sg.REF_DIM
            or f.numel_out(0) != n):
        raise InvalidInput("controller.initial_state_function() must be a CasADi Function "
                               f"(y0 ({sg.MEAS_DIM}), r0 ({sg.REF_DIM})) -> xc0 ({n})")
    y0 = np.zeros(sg.MEAS_DIM)
    y0[sg.MEAS_QUAT.start] = 1.0
    y0[sg.MEAS_POS.stop - 1] = 0.1
    r0 = np.zeros(sg.REF_DIM)
    expect = np.asarray(controller.initial_state(y0, r0), float).ravel()
    got = np.asarray(f(y0, r0), float).ravel()
    if not np.allclose(expect, got, rtol=1e-12, atol=1e-14):
        raise InvalidInput("controller.initial_state_function() disagrees with "
                               "controller.initial_state() at hover; cannot export it")
    ins = [f.mx_in(0), f.mx_in(1)]
    return ca.Function("initial_state", ins, [ca.densify(ca.vec(f(*ins)))], ["y0", "r0"],
                       ["xc0"]).expand()


def _step_function(controller) -> ca.Function:
    f = controller.step_function()
    n = int(controller.n_state)
    if (not isinstance(f, ca.Function) or f.n_in() != 3 or f.n_out() != 2
            or f.size1_in(0) != n or f.size1_in(1) != sg.MEAS_DIM
            or f.size1_in(2) != sg.REF_DIM or f.size1_out(1) != sg.CMD_DIM):
        raise InvalidInput("controller.step_function() must be a CasADi Function (xc "
                               f"({n}), y ({sg.MEAS_DIM}), r ({sg.REF_DIM})) -> (xc_next, u "
                               f"({sg.CMD_DIM}))")
    ins = [f.mx_in(i) for i in range(3)]
    out = f(*ins)
    return ca.Function("step", ins, [ca.densify(o) for o in out], ["xc", "y", "r"],
                       ["xc_next", "u"]).expand()


def _actuator_map_function(robot) -> ca.Function | None:
    getter = getattr(robot, "drive_level_function", None)
    if getter is None:
        return None
    f = getter()
    ins = [f.mx_in(0)]
    return ca.Function("actuator_map", ins, [ca.densify(f(*ins)[0])], ["u"],
                       ["wing"]).expand()


def _call(body: GeneratedBody, real: str, args: list[str], results: list[str]) -> str:
    """C statements evaluating ``body`` on ``args`` into ``results`` (``rc`` gets its status)."""
    lines = [f"  const {real} *arg[{max(body.sz_arg, len(args))}];",
             f"  {real} *res[{max(body.sz_res, len(results))}];"]
    iw = w = "0"
    if body.uses_iw and body.sz_iw:
        lines.append(f"  int iw[{body.sz_iw}];")
        iw = "iw"
    if body.uses_w and body.sz_w:
        lines.append(f"  {real} w[{body.sz_w}];")
        w = "w"
    lines += [f"  arg[{i}] = {a};" for i, a in enumerate(args)]
    lines += [f"  res[{i}] = {r};" for i, r in enumerate(results)]
    lines.append(f"  rc = {body.symbol}(arg, res, {iw}, {w}, 0);")
    return "\n".join(lines)


def _is_ours(path: Path) -> bool:
    """Whether ``path`` is a regular file (not a link) carrying the export's marker line."""
    if path.is_symlink() or not path.is_file():
        return False
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return tpl.MARKER.encode() in head


def _check_overwrite(files: dict[str, Path], force: bool) -> None:
    """Refuse to replace a file the export did not write, unless ``force``."""
    if force:
        return
    for path in files.values():
        if os.path.lexists(path) and not _is_ours(path):
            raise InvalidInput(f"directory: {str(path)!r} exists and was not written by "
                               "microflight export; not overwriting it (move it, choose "
                               "another directory, or force=True / --force)")


def _write(path: Path, text: str) -> None:
    """``text`` into ``path`` through a temporary file renamed over it (a link is replaced,
    never followed; a half-written file is never left under the final name)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def export_c(controller, directory, *, name: str, precision: str = "double",
             target: str = "host", force: bool = False) -> ExportedController:
    """Write ``controller`` as self-contained C99 into ``directory``.

    Files: ``NAME.c`` / ``NAME.h`` (only ``<math.h>`` and ``<string.h>``; no allocation, no
    mutable globals; gains baked in as constants), ``NAME.json`` (layouts, rate, robot,
    controller, gains, toolkit version), ``example_main.c`` and a ``Makefile`` whose default
    target builds and runs the example (one step on a hover measurement).  Entry points::

        int NAME_step(const real *xc, const real *y, const real *r, real *xc_next, real *u);
        int NAME_initial_state(const real *y0, const real *r0, real *xc0);
        int NAME_actuator_map(const real *u, real *wing);   /* robots with a drive map */

    with ``real`` = ``double`` (or ``float``: then single precision throughout, see
    ``controllers.export._single.single_precision``).  Each returns 0 on success, 1 when
    an input or an output is not finite (the outputs are written but must not be used) and -1
    for a NULL pointer; ``xc_next`` may be ``xc`` (updated in place).  Every file written
    carries a marker line; a file of the same name without it (the user's own ``Makefile``)
    is never replaced unless ``force``.

    Parameters
    ----------
    controller : plant.protocol.Controller
        With ``step_function()``, ``initial_state_function()``, ``n_state``, ``rate`` and
        ``robot`` (whose ``drive_level_function()``, if it has one, becomes
        ``NAME_actuator_map``: for the Bee++, Bena et al. 2022 eqs. (9)-(11) with the
        prioritized saturation of :func:`plant.bee.prioritized_allocation`).
    directory : str or Path
        Output directory (created; files of a previous export are replaced, other files of
        the same names only with ``force``).
    name : str
        C identifier prefixed to every entry point and macro.
    precision : str
        ``"double"`` (default) or ``"float"`` (every real of the interface and the computation).
    target : str
        ``"host"`` (default: the Makefile builds and runs the example with ``cc``) or
        ``"cortex-m4f"`` (the Makefile cross-compiles ``NAME.o`` / ``libNAME.a`` with
        ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2``;
        ``make run-host`` still runs the example on the host).
    force : bool
        Replace files of the same names that the export did not write.

    Returns
    -------
    ExportedController
        The paths and facts of the export.
    """
    name = check_name(name)
    if precision not in PRECISIONS:
        raise InvalidInput(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if target not in TARGETS:
        raise InvalidInput(f"target must be one of {TARGETS}, got {target!r}")
    for attr in ("step_function", "n_state", "rate", "initial_state"):
        if not hasattr(controller, attr):
            raise InvalidInput(f"controller lacks {attr!r} (see plant.protocol.Controller)")
    robot = getattr(controller, "robot", None)
    step = _step_function(controller)
    init = _initial_state_function(controller)
    amap = _actuator_map_function(robot) if robot is not None else None
    check_near_hover(step, init, robot)
    n = int(controller.n_state)
    rate = float(controller.rate)
    # A stateless controller has nothing to initialize: no body (an unused static would warn).
    funcs = [step] + ([init] if n else []) + ([amap] if amap is not None else [])
    code = generate(funcs, prefix=name, precision=precision)
    b = code.bodies
    real = precision
    facts = dict(name=name, real=real, n=n, rate=rate, has_map=amap is not None,
                 meas=sg.MEAS_DIM, ref=sg.REF_DIM, cmd=sg.CMD_DIM)
    xc_in = "xc_in" if n else "0"
    step_call = _call(b["step"], real, [xc_in, "y", "r"], ["xc_next" if n else "0", "u"])
    init_call = _call(b["initial_state"], real, ["y0", "r0"], ["xc0"]) if n else ""
    map_call = _call(b["actuator_map"], real, ["u"], ["wing"]) if amap is not None else ""
    c_text = tpl.source(facts, code.source, step_call, init_call, map_call)
    if precision == "float":
        c_text = single_precision(c_text)
    h_text = tpl.header(facts, _layout_comment())
    if precision == "float":  # NAME_RATE_HZ a float constant too
        h_text = single_precision(h_text)
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInput(f"directory: cannot create {str(out)!r} ({exc})") from None
    files = {"c": out / f"{name}.c", "h": out / f"{name}.h", "json": out / f"{name}.json",
             "example": out / "example_main.c", "makefile": out / "Makefile"}
    meta = _metadata(controller, robot, facts, code.includes, target)
    texts = {"c": c_text, "h": h_text, "json": json.dumps(meta, indent=1) + "\n",
             "example": tpl.example(facts, _hover_indices()),
             "makefile": tpl.makefile(facts, target)}
    _check_overwrite(files, force)
    for key, path in files.items():
        try:
            _write(path, texts[key])
        except OSError as exc:
            raise InvalidInput(f"directory: cannot write {str(path)!r} ({exc})") from None
    return ExportedController(out, name, precision, n, rate, amap is not None, files, target)


def _hover_indices() -> dict[str, int]:
    return {"q_w": sg.MEAS_QUAT.start}


def _layout_comment() -> str:
    rows = []
    for layout, label in (("measurement", "y"), ("reference", "r"), ("command", "u")):
        entries = ", ".join(f"{e['index']} {e['name']} [{e['unit']}]"
                            for e in signal_layout(layout))
        rows += textwrap.wrap(f"{label} ({layout}): {entries}", 92, subsequent_indent="  ")
    return "\n".join(rows)


def _metadata(controller, robot, facts: dict, includes, target: str) -> dict:
    name = facts["name"]
    real = facts["real"]
    state_names = list(getattr(controller, "state_names", None) or
                       [f"xc_{i}" for i in range(facts["n"])])
    layout = {k: [{kk: e[kk] for kk in ("index", "name", "unit")} for e in signal_layout(k)]
              for k in ("measurement", "reference", "command")}
    layout["state"] = [{"index": i, "name": s, "unit": None} for i, s in enumerate(state_names)]
    entry = {
        "step": f"int {name}_step(const {real} *xc, const {real} *y, const {real} *r, "
                f"{real} *xc_next, {real} *u)",
        "initial_state": f"int {name}_initial_state(const {real} *y0, const {real} *r0, "
                         f"{real} *xc0)",
    }
    if facts["has_map"]:
        entry["actuator_map"] = f"int {name}_actuator_map(const {real} *u, {real} *wing)"
        layout["wing"] = [{"index": i, "name": f"gamma_{i + 1}", "unit": "1"}
                          for i in range(4)]
    return {
        "generated": tpl.MARKER,
        "name": name,
        "precision": real,
        "target": target,
        "rate_hz": facts["rate"],
        "n_state": facts["n"],
        "entry_points": entry,
        "returns": {"0": "success", "1": "an input or an output is not finite",
                    "-1": "a NULL pointer"},
        "layout": layout,
        "robot": {"name": getattr(robot, "name", None), "class": type(robot).__name__,
                  "parameters": _jsonable(robot)},
        "controller": {"name": getattr(controller, "name", type(controller).__name__),
                       "class": type(controller).__name__,
                       "options": {k: v for k, v in sorted(vars(controller).items())
                                   if not k.startswith("_")
                                   and isinstance(v, bool | int | float | str)},
                       "gains": _jsonable(getattr(controller, "gains", None))},
        "includes": list(includes),
        "toolkit": {"microflight": microflight.__version__, "casadi": ca.__version__},
    }
