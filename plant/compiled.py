"""Fast evaluation of built CasADi functions: JIT compilation and zero-copy NumPy buffers."""

from __future__ import annotations

import shutil
import tempfile

import casadi as ca
import numpy as np


def compiler_available() -> bool:
    """True when a C compiler for CasADi's JIT (gcc or cc) is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


_JIT_DIR: list[str] = []


def jit(f: ca.Function) -> ca.Function:
    """``f`` compiled by CasADi's JIT (generated C, system compiler, -O1)."""
    if not compiler_available():
        raise ValueError("compile=True needs a C compiler (gcc or cc) on the PATH")
    if not _JIT_DIR:
        _JIT_DIR.append(tempfile.mkdtemp(prefix="microflight_jit_"))
    compiler = "gcc" if shutil.which("gcc") else "cc"
    opts = {"jit": True, "compiler": "shell",
            "jit_options": {"flags": ["-O1"], "verbose": False, "compiler": compiler,
                            "directory": _JIT_DIR[0]}}
    return ca.Function(f.name() + "_jit", f.mx_in(), f.call(f.mx_in()), f.name_in(),
                       f.name_out(), opts)


def evaluate(f: ca.Function, args) -> list[np.ndarray]:
    """Evaluate ``f`` on NumPy arrays through a CasADi ``FunctionBuffer``: the arguments and
    results are shared with NumPy memory, no conversion to and from ``DM`` (which costs more
    than the flight itself for long flights).  Returns the results as (rows, cols) arrays."""
    buf, trigger = f.buffer()
    keep = []
    for i, a in enumerate(args):
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.shape != (f.size1_in(i), f.size2_in(i)):
            raise ValueError(f"argument {f.name_in(i)} has shape {a.shape}, expected "
                             f"{(f.size1_in(i), f.size2_in(i))}")
        a = np.ascontiguousarray(a.T)  # C order of the transpose = CasADi's column-major
        keep.append(a)
        buf.set_arg(i, memoryview(a))
    outs = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))
    trigger()
    return [o.T for o in outs]
