"""An export on an emulated 32-bit ARM core: cross-compiled, run under ``qemu-arm``, counted.

:func:`build_emulated` links the exported ``NAME.c`` with a small harness into a static 32-bit
ARM Linux program (``arm-linux-gnueabihf-gcc -static``); :func:`run_emulated` feeds it
``(xc, y, r)`` samples under ``qemu-arm`` (user-mode emulation) and returns what the three entry
points computed for each; :func:`instructions_per_call` counts the ARM instructions one call
executes (``qemu-arm -singlestep -d exec,nochain``: one logged block per instruction), the cost
figure of ``benchmarks/export_arm.py``.  The toolchain is Debian's (:data:`APT_PACKAGES`).
"""

from __future__ import annotations

import atexit
import functools
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from microflight import CompileError, InvalidInput
from plant.signals import CMD_DIM, MEAS_DIM, REF_DIM

#: Debian/Ubuntu packages: the Cortex-M toolchain, the ARM Linux cross compiler, the emulator.
APT_PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "gcc-arm-linux-gnueabihf",
                "libc6-dev-armhf-cross", "qemu-user")
APT_LINE = "apt-get install --no-install-recommends " + " ".join(APT_PACKAGES)
CROSS_CC = "arm-linux-gnueabihf-gcc"
EMULATOR = "qemu-arm"
WING_DIM = 4

_HARNESS = r"""/* Reads records (xc, y, r) of real from argv[1]; for each writes (rc_step, xc_next,
 * u, rc_init, xc0, rc_map, wing) to argv[2].  With argv[3] = K > 0: K calls of one entry point
 * (argv[4]: step or map) on the first record, nothing written (instruction counts). */
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include "NAME.h"

#define NS NAME_N_STATE
#define M (NS > 0 ? NS : 1)

int main(int argc, char **argv)
{
  real rec[M + NAME_MEAS_DIM + NAME_REF_DIM], out[3 + 2 * M + NAME_CMD_DIM + 4];
  real *xc = rec, *y = rec + NS, *r = rec + NS + NAME_MEAS_DIM;
  real *xn = out + 1, *u = out + 1 + M, *xc0 = u + NAME_CMD_DIM + 1, *wing = xc0 + M + 1;
  size_t len = NS + NAME_MEAS_DIM + NAME_REF_DIM;
  long calls = argc > 3 ? atol(argv[3]) : 0, k;
  FILE *in, *res;
  if (argc < 3 || !(in = fopen(argv[1], "rb"))) return 2;
  if (calls > 0 || (argc > 4 && argv[3][0] == '0')) {
    int map = argc > 4 && strcmp(argv[4], "map") == 0;
    volatile int sink = 0;
    if (fread(rec, sizeof(real), len, in) != len) return 3;
    for (k = 0; k < calls; ++k) {
#if HAS_MAP
      if (map) { sink += NAME_actuator_map(y, wing); continue; }
#endif
      sink += NAME_step(xc, y, r, xn, u);
    }
    (void)map;
    return sink == 0 ? 0 : 4;
  }
  if (!(res = fopen(argv[2], "wb"))) return 2;
  memset(out, 0, sizeof out);
  while (fread(rec, sizeof(real), len, in) == len) {
    out[0] = (real)NAME_step(xc, y, r, xn, u);
    u[NAME_CMD_DIM] = (real)NAME_initial_state(y, r, xc0);
#if HAS_MAP
    xc0[M] = (real)NAME_actuator_map(u, wing);
#endif
    if (fwrite(out, sizeof out, 1, res) != 1) return 5;
  }
  return fclose(res) == 0 ? 0 : 5;
}
"""


def missing_tools(*tools: str) -> list[str]:
    """Which of ``tools`` (default: the cross compiler and the emulator) are not on PATH."""
    return [t for t in (tools or (CROSS_CC, EMULATOR)) if shutil.which(t) is None]


#: Compiler flags of a Cortex-M4F (single-precision FPU, hard-float calling convention).
CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
M_CC = "arm-none-eabi-gcc"
_ERRNO_SHIM = "#include <errno.h>\nint *__errno(void) { return &errno; }\n"


def _run(cmd: list[str], what: str) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise CompileError(f"{what} failed: {done.stderr.strip()[:2000]}")


@functools.lru_cache(maxsize=1)
def _m4f_libraries() -> tuple[str, ...]:
    """newlib's libm and the M4F libgcc with their ARM build attributes removed (once per
    process, in a temporary directory removed at exit)."""
    d = tempfile.mkdtemp(prefix="mf-m4f-libs-")
    atexit.register(shutil.rmtree, d, True)
    out = []
    for k, query in enumerate(("-print-file-name=libm.a", "-print-libgcc-file-name")):
        lib = subprocess.run([M_CC, *CORTEX_M4F, query], capture_output=True,
                             text=True).stdout.strip()
        out.append(os.path.join(d, f"m4f_lib{k}.a"))
        _run(["arm-linux-gnueabihf-objcopy", "-R", ".ARM.attributes", lib, out[-1]], "objcopy")
    return tuple(out)


def _m4f_objects(exported, d: Path, cflags, obj) -> list[str]:
    """``NAME.o`` as ``arm-none-eabi-gcc`` builds it for the Cortex-M4F, with newlib's libm and
    the M4F libgcc (the routines the firmware would link), their ARM build attributes removed
    so the ARM Linux linker accepts M-profile code (the instructions are unchanged)."""
    if missing_tools(M_CC, "arm-linux-gnueabihf-objcopy"):
        raise CompileError(f"{M_CC} not found (Debian: {APT_LINE})")
    if obj is None:
        obj = d / f"{exported.name}_m4f.o"
        _run([M_CC, *CORTEX_M4F, *cflags, "-c", str(exported.source), "-o", str(obj)], M_CC)
    stripped = d / f"{exported.name}_m4f_na.o"
    _run(["arm-linux-gnueabihf-objcopy", "-R", ".ARM.attributes", str(obj), str(stripped)],
         "objcopy")
    shim = d / "errno_shim.c"
    shim.write_text(_ERRNO_SHIM)
    return [str(stripped), *_m4f_libraries(), str(shim)]


def build_emulated(exported, build_dir=None, *, core: str = "armhf",
                   cflags=("-std=c99", "-O2"), m4f_object=None) -> Path:
    """A static 32-bit ARM Linux program of ``exported`` and the record harness.

    Parameters
    ----------
    exported : ExportedController
        What :func:`controllers.export_c` wrote.
    build_dir : str or Path, optional
        Where the harness and the program go; default a new temporary directory.
    core : str
        ``"armhf"``: everything built by ``arm-linux-gnueabihf-gcc -static`` (ARMv7-A, VFP with
        double precision).  ``"cortex-m4f"``: ``NAME.c`` compiled by ``arm-none-eabi-gcc`` for
        the Cortex-M4F (Thumb-2, single-precision FPU; doubles in software) and linked with
        newlib's ``libm`` and the M4F ``libgcc``, so the emulator runs the firmware's own
        instructions for every entry point and library routine (the harness around them is
        ARM Linux code).  ``"host"``: the same harness built by ``cc`` for this machine (run
        it with ``emulator=None``), the reference the emulated runs are compared with.
    cflags : tuple of str
        Flags of both compilers (besides ``-static`` and the core's).
    m4f_object : str or Path, optional
        For ``"cortex-m4f"``: an ``arm-none-eabi-gcc`` object of ``NAME.c`` already built (the
        export's ``make``) instead of compiling one.

    Returns
    -------
    Path
        The program.
    """
    if core not in ("armhf", "cortex-m4f", "host"):
        raise InvalidInput(f"core must be 'armhf', 'cortex-m4f' or 'host', got {core!r}")
    cc = "cc" if core == "host" else CROSS_CC
    if missing_tools(cc):
        raise CompileError(f"{cc} not found (Debian: {APT_LINE})")
    d = Path(tempfile.mkdtemp(prefix="mf-arm-") if build_dir is None else build_dir)
    d.mkdir(parents=True, exist_ok=True)
    name = exported.name
    harness = d / f"{name}_harness.c"
    harness.write_text(re.sub(r"\breal\b", exported.precision, _HARNESS.replace("NAME", name)))
    prog = d / f"{name}_{core}"
    if core == "cortex-m4f":
        code = _m4f_objects(exported, d, cflags, m4f_object)
        link = ["-static", "-Wl,--no-warn-execstack"]
    else:
        code, link = [str(exported.source)], ([] if core == "host" else ["-static"])
    _run([cc, *cflags, *link, f"-DHAS_MAP={int(exported.has_actuator_map)}",
          f"-I{exported.directory}", str(harness), *code, "-o", str(prog), "-lm"], cc)
    return prog


def _records(exported, xc, y, r) -> np.ndarray:
    dtype = np.float32 if exported.precision == "float" else np.float64
    y = np.atleast_2d(np.asarray(y, float))
    r = np.atleast_2d(np.asarray(r, float))
    xc = np.asarray(xc, float).reshape(len(y), exported.n_state)
    if y.shape[1] != MEAS_DIM or r.shape != (len(y), REF_DIM):
        raise InvalidInput(f"y (K, {MEAS_DIM}) and r (K, {REF_DIM}) must have the same K")
    return np.hstack([xc, y, r]).astype(dtype)


def run_emulated(program, exported, xc, y, r, *, emulator: str | None = EMULATOR,
                 timeout: float = 120.0) -> dict:
    """Every entry point of ``program`` on each sample ``(xc[k], y[k], r[k])``, under qemu-arm.

    Parameters
    ----------
    program : Path
        From :func:`build_emulated`.
    exported : ExportedController
        The export it was built from.
    xc, y, r : array_like
        (K, n_state), (K, 16), (K, 22).
    emulator : str or None
        ``qemu-arm``; None runs a ``core="host"`` program directly.
    timeout : float
        Seconds.

    Returns
    -------
    dict
        ``"rc_step"`` (K,), ``"xc_next"`` (K, n), ``"u"`` (K, 4), ``"rc_init"``, ``"xc0"``
        (K, n) (from ``(y, r)``) and, with an actuator map, ``"rc_map"``, ``"wing"`` (K, 4)
        (from the step's ``u``); float64 arrays.
    """
    rec = _records(exported, xc, y, r)
    n, m = exported.n_state, max(exported.n_state, 1)
    with tempfile.TemporaryDirectory(prefix="mf-qemu-") as tmp:
        src, dst = os.path.join(tmp, "in.bin"), os.path.join(tmp, "out.bin")
        rec.tofile(src)
        cmd = [str(program), src, dst]
        done = subprocess.run(([emulator] if emulator else []) + cmd, capture_output=True,
                              text=True, timeout=timeout)
        if done.returncode != 0:
            raise CompileError(f"{program} under {emulator} exited {done.returncode}: "
                               f"{done.stderr.strip()[:500]}")
        out = np.fromfile(dst, dtype=rec.dtype).astype(float)
    out = out.reshape(len(rec), 3 + 2 * m + CMD_DIM + WING_DIM)
    cols = np.cumsum([0, 1, m, CMD_DIM, 1, m, 1, WING_DIM])
    part = [out[:, a:b] for a, b in zip(cols[:-1], cols[1:], strict=True)]
    res = {"rc_step": part[0][:, 0], "xc_next": part[1][:, :n], "u": part[2],
           "rc_init": part[3][:, 0], "xc0": part[4][:, :n]}
    if exported.has_actuator_map:
        res.update(rc_map=part[5][:, 0], wing=part[6])
    return res


def instructions_per_call(program, exported, xc, y, r, *, u=None, calls: int = 20,
                          timeout: float = 600.0) -> float:
    """ARM instructions one call of ``NAME_step`` (or ``NAME_actuator_map``) executes.

    The harness is run under ``qemu-arm -singlestep -d exec,nochain`` (every executed
    instruction logged as its own translation block) with 0 and with ``calls`` calls on the
    first sample; the difference of the logged counts over ``calls`` is the figure.  Library
    routines called (``sqrtf``, ``__aeabi_dmul`` ...) are counted as the ARM Linux C library and
    libgcc of the cross toolchain implement them.

    Parameters
    ----------
    program, exported
        As for :func:`run_emulated`.
    xc, y, r : array_like
        One sample (the first row is used).
    u : array_like, optional
        A command (4,): then ``NAME_actuator_map`` on it is counted instead of the step.
    calls : int
        Calls counted.
    timeout : float
        Seconds per run.

    Returns
    -------
    float
        Instructions per call.
    """
    y = np.atleast_2d(np.asarray(y, float))[:1].copy()
    entry = "step"
    if u is not None:
        entry = "map"
        y[0, :CMD_DIM] = np.asarray(u, float).ravel()  # the harness reads the command there
    rec = _records(exported, np.asarray(xc, float).reshape(-1, exported.n_state)[:1], y,
                   np.atleast_2d(np.asarray(r, float))[:1])
    counts = []
    with tempfile.TemporaryDirectory(prefix="mf-qemu-") as tmp:
        src, log = os.path.join(tmp, "in.bin"), os.path.join(tmp, "exec.log")
        rec.tofile(src)
        for k in (0, calls):
            done = subprocess.run([EMULATOR, "-singlestep", "-d", "exec,nochain", "-D", log,
                                   str(program), src, "-", str(k), entry],
                                  capture_output=True, text=True, timeout=timeout)
            if done.returncode != 0:
                raise CompileError(f"{program} under {EMULATOR} exited {done.returncode}")
            with open(log, "rb") as fh:
                counts.append(sum(1 for line in fh if line.startswith(b"Trace")))
    return (counts[1] - counts[0]) / calls
