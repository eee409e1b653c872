"""Fast evaluation of built CasADi functions: compiled blocks cached on disk, zero-copy buffers.

The cache (:func:`cache_dir`) is a small database of entries ``microflight_<key>``:

- ``.so``: the shared library, written in a private ``.build_*`` folder, fsynced and moved into
  place with ``os.replace`` (a reader never sees a half-written file);
- ``.json``: its manifest (SHA-256 and size of the library, key, CasADi version, compiler, CPU),
  written the same way after the library; its modification time is the entry's last use;
- ``.lock``: the per-key lock (``fcntl.flock``): one process compiles a block, the others wait
  for it and load its library.

A library is verified against its manifest *before* ``casadi.external`` opens it (``dlopen`` of a
truncated file can kill the process with SIGBUS).  One that fails verification or loading is
deleted and rebuilt once, with a warning; a build that still fails raises :class:`CompileError`,
which ``plant.simulate`` turns into the interpreted fallback (``compile=None``, with one warning
per process saying why and that it costs about ten times the time) or an error (``compile=True``).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from microflight import CompileError, InvalidInput


def compiler_available() -> bool:
    """True when a C compiler (gcc or cc) is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


#: Flags of the cached shared libraries (part of the cache key).  ``-O2``: a flight runs 10-20 %
#: faster than at ``-O1`` (20-s Bee++ cascaded flight 0.13 -> 0.11 s) for a compile of 1-5 s
#: instead of 1-2 s, paid once per block and cache; no ``-ffast-math`` (it would change the
#: numbers and the NaN checks) and no ``-march=native`` (a cache folder may be shared by the
#: machines of a cluster).
CFLAGS = ("-O2", "-fPIC", "-shared")
#: Seconds a compiler call may take before it is killed (``$MICROFLIGHT_COMPILE_TIMEOUT``).
COMPILE_TIMEOUT = 300.0
#: ``.build_*`` folders older than this (s) belong to a killed compile and are removed.
STALE_BUILD_AGE = 3600.0
#: Number of C compilations this process ran (tests check that a warm cache compiles nothing).
COMPILES = [0]
PREFIX = "microflight_"
_LOADED: dict[str, ca.Function] = {}
_VERSIONS: dict[str, str] = {}
_FALLBACK_WARNED = [False]


def cache_dir() -> Path:
    """Directory of the compiled-function cache: ``$MICROFLIGHT_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/microflight``, else ``~/.cache/microflight``."""
    env = os.environ.get("MICROFLIGHT_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg) / "microflight" if xdg else Path.home() / ".cache" / "microflight"


def compile_timeout() -> float:
    """Compiler time limit (s): ``$MICROFLIGHT_COMPILE_TIMEOUT`` or :data:`COMPILE_TIMEOUT`."""
    text = os.environ.get("MICROFLIGHT_COMPILE_TIMEOUT")
    if not text:
        return COMPILE_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise InvalidInput(f"MICROFLIGHT_COMPILE_TIMEOUT must be a positive number of "
                               f"seconds, got {text!r}")
    return value


def warn_interpreted(reason: str) -> None:
    """Say once per process that flights run interpreted, why, and what it costs."""
    if _FALLBACK_WARNED[0]:
        return
    _FALLBACK_WARNED[0] = True
    warnings.warn(f"microflight: flights run interpreted (about 10x slower than compiled) "
                  f"because {reason}; pass compile=False to choose this and silence the warning",
                  RuntimeWarning, stacklevel=3)


def _compiler() -> str:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise CompileError("compile=True needs a C compiler (gcc or cc) on the PATH")
    return cc


def _run(cmd: list[str], what: str) -> subprocess.CompletedProcess:
    """Run a compiler command with :func:`compile_timeout`; on timeout its whole process group
    (the driver and its cc1/as/ld children) is killed and CompileError raised."""
    limit = compile_timeout()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise CompileError(f"{what} did not finish within {limit:g} s and was killed (raise "
                           f"MICROFLIGHT_COMPILE_TIMEOUT if the compiler is just slow)") from None
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def compiler_version(cc: str) -> str:
    """First line of ``cc --version`` (cached per process; part of the cache key)."""
    if cc not in _VERSIONS:
        proc = _run([cc, "--version"], f"'{cc} --version'")
        lines = (proc.stdout or proc.stderr).splitlines()
        _VERSIONS[cc] = lines[0].strip() if lines else os.path.basename(cc)
    return _VERSIONS[cc]


def _source(f: ca.Function, args, name: str) -> str:
    """The C source of ``f`` renamed ``name`` (CasADi's code generator, no header)."""
    g = ca.Function(name, args, f.call(args), f.name_in(), f.name_out())
    cg = ca.CodeGenerator(name + ".c", {"with_header": False})
    cg.add(g)
    return cg.dump()


def _source_key(f: ca.Function, args, name: str, cc: str) -> str:
    """Cache key: hash of the generated source, the CasADi version, the compiler and its
    version, the flags and the CPU architecture."""
    text = "\n".join([_source(f, args, name), ca.__version__, os.path.basename(cc),
                      compiler_version(cc), platform.machine(), *CFLAGS])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def entry_paths(directory: Path, name: str) -> tuple[Path, Path, Path]:
    """``(library, manifest, lock)`` of the cache entry ``name`` (``microflight_<key>``)."""
    return (directory / f"{name}.so", directory / f"{name}.json", directory / f"{name}.lock")


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verify(directory: Path, name: str, checksum: bool = True) -> str | None:
    """None when the entry's library matches its manifest (size, and SHA-256 when
    ``checksum``), else what is wrong (a missing library gives ``"missing"``)."""
    lib, manifest, _ = entry_paths(directory, name)
    if not lib.exists():
        return "missing"
    try:
        meta = json.loads(manifest.read_text())
        size, digest = int(meta["size"]), str(meta["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return "has no readable manifest"
    if meta.get("name") != name:
        return "has the manifest of another block"
    if lib.stat().st_size != size:
        return f"is {lib.stat().st_size} bytes, its manifest says {size} (truncated?)"
    if checksum and sha256_file(lib) != digest:
        return "does not match its checksum"
    return None


def remove_entry(directory: Path, name: str) -> None:
    """Delete an entry's library and manifest (the lock file stays: others may hold it)."""
    lib, manifest, _ = entry_paths(directory, name)
    for path in (lib, manifest):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


@contextlib.contextmanager
def entry_lock(directory: Path, name: str, blocking: bool = True):
    """Hold the entry's exclusive ``flock``; yields False (without waiting) when not
    ``blocking`` and another process holds it."""
    with open(entry_paths(directory, name)[2], "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        except OSError:  # a file system without locks: still correct (os.replace), maybe twice
            yield True
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def remove_stale_builds(directory: Path, age: float = STALE_BUILD_AGE) -> int:
    """Remove ``.build_*`` folders older than ``age`` seconds (left by killed compiles)."""
    n, now = 0, time.time()
    for p in directory.glob(".build_*"):
        with contextlib.suppress(OSError):
            if now - p.stat().st_mtime > age:
                shutil.rmtree(p, ignore_errors=True)
                n += 1
    return n


def _fsync_write(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def solver_flags(source: str) -> list[str]:
    """Compiler flags for the solver libraries a generated source calls.

    CasADi generates a call into DAQP (``#include <daqp/api.h>``) for a ``daqp`` conic solver
    inside a function (``controllers.ModelPredictive``); its headers and static library ship
    with CasADi (``casadi/include``, ``casadi/libdaqpstat.a``), so the flags point there.

    Parameters
    ----------
    source : str
        The generated C.

    Returns
    -------
    list of str
        Extra flags (empty for a source that calls no such library).
    """
    if "#include <daqp/" not in source:
        return []
    root = Path(ca.__file__).parent
    return [f"-I{root / 'include'}", str(root / "libdaqpstat.a")]


def _build(f: ca.Function, args, directory: Path, name: str, cc: str) -> None:
    """Compile ``f`` into the entry ``name``: library, then manifest, each fsynced and moved
    into place with ``os.replace``."""
    lib, manifest, _ = entry_paths(directory, name)
    remove_stale_builds(directory)
    with tempfile.TemporaryDirectory(dir=directory, prefix=".build_") as tmp:
        src = Path(tmp) / f"{name}.c"
        src.write_text(_source(f, args, name))
        out = Path(tmp) / f"{name}.so"
        proc = _run([cc, *CFLAGS, "-o", str(out), str(src), *solver_flags(src.read_text()),
                     "-lm"], f"compiling {src.name}")
        if proc.returncode != 0 or not out.exists():
            raise CompileError(f"compiling {src.name} failed:\n{proc.stderr[-2000:]}")
        COMPILES[0] += 1
        with open(out, "rb+") as fh:
            os.fsync(fh.fileno())
        meta = dict(name=name, sha256=sha256_file(out), size=out.stat().st_size,
                    casadi=ca.__version__, compiler=compiler_version(cc),
                    machine=platform.machine(), created=time.time())
        tmp_manifest = Path(tmp) / f"{name}.json"
        _fsync_write(tmp_manifest, json.dumps(meta, indent=1).encode())
        os.replace(out, lib)
        os.replace(tmp_manifest, manifest)
        _fsync_dir(directory)


def _load(f: ca.Function, directory: Path, name: str) -> ca.Function | str:
    """The verified library of entry ``name`` loaded with ``casadi.external``, or what is wrong
    with it.  The checksum is verified first: a truncated library is never ``dlopen``-ed."""
    problem = verify(directory, name)
    if problem is not None:
        return problem
    lib, manifest, _ = entry_paths(directory, name)
    try:
        ext = ca.external(name, str(lib))
    except RuntimeError as exc:
        return f"cannot be loaded ({str(exc).strip().splitlines()[-1][:200]})"
    shapes = [(ext.size_in(i), f.size_in(i)) for i in range(min(ext.n_in(), f.n_in()))]
    if ext.n_in() != f.n_in() or ext.n_out() != f.n_out() or any(a != b for a, b in shapes):
        return "has the inputs of another block"
    with contextlib.suppress(OSError):
        os.utime(manifest)  # last use, for least-recently-used pruning
    return ext


def _usable_dir() -> Path:
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=directory, prefix=".probe_")
        probe.close()
    except OSError as exc:
        raise CompileError(f"the compile cache {directory} is not a writable directory "
                           f"({exc.strerror or exc}); set MICROFLIGHT_CACHE_DIR to a writable "
                           f"directory, or pass compile=False") from None
    return directory


def cached_external(f: ca.Function) -> ca.Function:
    """``f`` as generated C compiled into a shared library in :func:`cache_dir`, loaded with
    ``casadi.external`` (module docstring: manifest, verification, repair, lock).

    The library is keyed by a hash of the generated source, the CasADi version, the compiler,
    its version and flags and the CPU architecture: a second build of the same function -- in
    this process or another -- loads the library without compiling.  Raises
    :class:`CompileError` when no library can be built or loaded.
    """
    cc = _compiler()
    args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    key = _source_key(f, args, "microflight_block", cc)
    name = f"{PREFIX}{key}"  # unique exported symbols: any number of blocks in one process
    if key in _LOADED:
        return _LOADED[key]
    directory = _usable_dir()
    built = False
    with entry_lock(directory, name):
        ext = _load(f, directory, name)
        if isinstance(ext, str):
            if ext != "missing":
                warnings.warn(f"microflight: the cached library {name}.so in {directory} {ext}; "
                              f"deleting and rebuilding it", RuntimeWarning, stacklevel=2)
            remove_entry(directory, name)
            _build(f, args, directory, name, cc)
            built = True
            ext = _load(f, directory, name)
            if isinstance(ext, str):
                remove_entry(directory, name)
                raise CompileError(f"the freshly built library {name}.so {ext}")
    _LOADED[key] = ext
    if built:
        from plant import cache  # noqa: PLC0415 (cache imports this module)

        with contextlib.suppress(OSError):  # pruning is housekeeping: never fail a flight
            cache.prune(keep=(name,))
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
            raise InvalidInput(f"argument {f.name_in(i)} has shape {a.shape}, expected "
                                   f"{(f.size1_in(i), f.size2_in(i))}")
        a = np.ascontiguousarray(a.T)  # C order of the transpose = CasADi's column-major
        keep.append(a)
        buf.set_arg(i, memoryview(a))
    outs = [np.zeros((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))
    trigger()
    return [o.T for o in outs]
