"""Fast evaluation of built CasADi functions: compiled blocks cached on disk, zero-copy buffers."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from microflight import MicroflightError


def compiler_available() -> bool:
    """True when a C compiler (gcc or cc) is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


#: Flags of the cached shared libraries (part of the cache key).
CFLAGS = ("-O1", "-fPIC", "-shared")
#: Number of C compilations this process ran (tests check that a warm cache compiles nothing).
COMPILES = [0]
_LOADED: dict[str, ca.Function] = {}


def cache_dir() -> Path:
    """Directory of the compiled-function cache: ``$MICROFLIGHT_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/microflight``, else ``~/.cache/microflight``."""
    env = os.environ.get("MICROFLIGHT_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg) / "microflight" if xdg else Path.home() / ".cache" / "microflight"


def _compiler() -> str:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise MicroflightError("compile=True needs a C compiler (gcc or cc) on the PATH")
    return cc


def _source(f: ca.Function, args, name: str) -> str:
    """The C source of ``f`` renamed ``name`` (CasADi's code generator, no header)."""
    g = ca.Function(name, args, f.call(args), f.name_in(), f.name_out())
    cg = ca.CodeGenerator(name + ".c", {"with_header": False})
    cg.add(g)
    return cg.dump()


def _source_key(f: ca.Function, args, name: str, cc: str) -> str:
    """Cache key: hash of the generated source, the CasADi version, compiler and flags."""
    text = "\n".join([_source(f, args, name), ca.__version__, os.path.basename(cc), *CFLAGS])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def cached_external(f: ca.Function) -> ca.Function:
    """``f`` as generated C compiled into a shared library in :func:`cache_dir`, loaded with
    ``casadi.external``.

    The library is keyed by a hash of the generated source, the CasADi version, the compiler and
    its flags: a second build of the same function -- in this process or another -- loads the
    library without compiling.  Libraries are written under a temporary name and moved into place
    with ``os.replace``, so concurrent processes never load a half-written file.
    """
    cc = _compiler()
    args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    key = _source_key(f, args, "microflight_block", cc)
    name = f"microflight_{key}"  # unique exported symbols: any number of blocks in one process
    if key in _LOADED:
        return _LOADED[key]
    directory = cache_dir()
    lib = directory / f"{name}.so"
    if not lib.exists():
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory, prefix=".build_") as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(_source(f, args, name))
            out = Path(tmp) / f"{name}.so"
            proc = subprocess.run([cc, *CFLAGS, "-o", str(out), str(src), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"compiling {src} failed:\n{proc.stderr[-2000:]}")
            COMPILES[0] += 1
            os.replace(out, lib)
    ext = ca.external(name, str(lib))
    _LOADED[key] = ext
    return ext


def clear_loaded() -> None:
    """Forget the libraries loaded by this process (the next build reads the disk cache)."""
    _LOADED.clear()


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
            raise MicroflightError(f"argument {f.name_in(i)} has shape {a.shape}, expected "
                                   f"{(f.size1_in(i), f.size2_in(i))}")
        a = np.ascontiguousarray(a.T)  # C order of the transpose = CasADi's column-major
        keep.append(a)
        buf.set_arg(i, memoryview(a))
    outs = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))
    trigger()
    return [o.T for o in outs]
