"""Fast evaluation of built CasADi functions: compiled blocks cached on disk, zero-copy buffers.

The cache (:func:`cache_dir`) is a small database of entries ``microflight_<key>``
(:mod:`plant._entries`):

- ``.so``: the shared library, written in a private ``.build_*`` folder, fsynced and moved into
  place with ``os.replace`` (a reader never sees a half-written file);
- ``.json``: its manifest (SHA-256 and size of the library, key, CasADi version, compiler, CPU,
  and what the block flies: robot, controller, latency), written the same way after the library;
  its modification time is the entry's last use;
- ``.lock``: the per-key lock (``fcntl.flock``): one process compiles a block, the others wait
  for it and load its library.

The cache is the user's alone (:mod:`plant._private`): the folder is created ``0o700``, the files
``0o600`` (libraries ``0o700``) whatever the umask, and a folder that is a symbolic link, owned
by another user or writable by its group or others is not used at all (not even written to):
:class:`CompileError`.  Inside the folder, files are opened with ``O_NOFOLLOW`` and checked with
``fstat``; a library is verified against its manifest on that descriptor *before* it is
``dlopen``-ed (a truncated file can kill the process with SIGBUS), and then loaded through the
same descriptor (``/proc/self/fd``), so the file checked is the file loaded.  An entry that fails
(a link, another owner, a loose mode, a wrong checksum, a load error) is deleted and rebuilt once,
with a warning; a build that still fails raises :class:`CompileError`, which ``plant.simulate``
turns into the interpreted fallback (``compile=None``, with one warning per process saying why
and that it costs about ten times the time) or an error (``compile=True``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import platform
import re
import shutil
import signal
import stat
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from microflight import CompileError, InvalidInput
from plant import _entries as entries
from plant import _private as private
from plant._entries import PREFIX, cache_dir, compile_timeout


def compiler_available() -> bool:
    """True when a C compiler (gcc or cc) is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


#: Flags of the cached shared libraries (part of the cache key).  ``-O2``: a flight runs 10-20 %
#: faster than at ``-O1`` (20-s Bee++ cascaded flight 0.13 -> 0.11 s) for a compile of 1-5 s
#: instead of 1-2 s, paid once per block and cache; no ``-ffast-math`` (it would change the
#: numbers and the NaN checks) and no ``-march=native`` (a cache folder may be shared by the
#: machines of a cluster).
CFLAGS = ("-O2", "-fPIC", "-shared")
#: Number of C compilations this process ran (tests check that a warm cache compiles nothing).
COMPILES = [0]
_LOADED: dict[str, ca.Function] = {}
#: Libraries this process opened: (device, inode) -> (dlopen name, descriptor, handle).
_OPENED: dict[tuple[int, int], tuple[str, int, ctypes.CDLL]] = {}
_VERSIONS: dict[str, str] = {}
_FALLBACK_WARNED = [False]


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


def _source(f: ca.Function, args, name: str, reverse: bool = False) -> str:
    """The C source of ``f`` renamed ``name`` (CasADi's code generator, no header); with
    ``reverse`` also its first-order reverse derivative ``adj1_<name>``, which
    ``casadi.external`` then uses for reverse mode (gradients through a compiled flight)."""
    g = ca.Function(name, args, f.call(args), f.name_in(), f.name_out())
    cg = ca.CodeGenerator(name + ".c", {"with_header": False})
    cg.add(g)
    if reverse:
        cg.add(g.reverse(1))
    return solver_source_fix(cg.dump())


#: CasADi 3.8's generated DAQP call ends ``if (!d_qp.success) { return -1; }`` whatever the
#: conic's ``error_on_fail`` says (its interpreted call honours it and returns the iterate).
_DAQP_FAIL_RETURN = re.compile(r"if \(!d_qp\.success\) \{\s*return -1;\s*\}")


def solver_source_fix(source: str) -> str:
    """The generated C with a failed DAQP solve returning its iterate, as the interpreted
    conic does with ``error_on_fail=False``.

    CasADi 3.8 generates a failure return into the DAQP call regardless of ``error_on_fail``:
    a failed solve (iteration limit) then aborts the whole generated function, its outputs
    left unwritten, so a compiled flight went on with garbage where the interpreted one applied
    its fallback (measured: ``ModelPredictive(max_iter=1)`` fell back on 500 of 500 solves
    interpreted, 0 compiled).  Removing the return leaves the decision to the caller's own
    test of the solution (the MPC's acceptance test), the same in C as in Python.

    Parameters
    ----------
    source : str
        Generated C.

    Returns
    -------
    str
        The source with each such return removed (unchanged when it calls no DAQP).
    """
    if "daqp" not in source:
        return source
    return _DAQP_FAIL_RETURN.sub("/* failure left to the caller (microflight) */", source)


def _source_key(f: ca.Function, args, name: str, cc: str, reverse: bool = False) -> str:
    """Cache key: hash of the generated source, the CasADi version, the compiler and its
    version, the flags and the CPU architecture."""
    text = "\n".join([_source(f, args, name, reverse), ca.__version__, os.path.basename(cc),
                      compiler_version(cc), platform.machine(), *CFLAGS])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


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


def _build(f: ca.Function, args, directory: Path, name: str, cc: str,
           label: dict | None = None, reverse: bool = False) -> None:
    """Compile ``f`` into the entry ``name``: library (mode ``0o700``), then manifest
    (``0o600``, with ``label``: what the block flies, for ``cache info``), each fsynced and
    moved into place with ``os.replace``."""
    lib, manifest, _ = entries.entry_paths(directory, name)
    entries.remove_stale_builds(directory)
    with tempfile.TemporaryDirectory(dir=directory, prefix=".build_") as tmp:
        src = Path(tmp) / f"{name}.c"
        src.write_text(_source(f, args, name, reverse))
        out = Path(tmp) / f"{name}.so"
        proc = _run([cc, *CFLAGS, "-o", str(out), str(src), *solver_flags(src.read_text()),
                     "-lm"], f"compiling {src.name}")
        if proc.returncode != 0 or not out.exists():
            raise CompileError(f"compiling {src.name} failed:\n{proc.stderr[-2000:]}")
        COMPILES[0] += 1
        fd = os.open(out, os.O_RDONLY | os.O_NOFOLLOW)
        try:
            os.fchmod(fd, private.LIBRARY_MODE)  # gcc made it 0o777 & ~umask
            os.fsync(fd)
            meta = dict(name=name, sha256=entries.sha256_file(fd), size=os.fstat(fd).st_size,
                        casadi=ca.__version__, compiler=compiler_version(cc),
                        machine=platform.machine(), created=time.time(), **(label or {}))
        finally:
            os.close(fd)
        tmp_manifest = Path(tmp) / f"{name}.json"
        entries.fsync_write(tmp_manifest, json.dumps(meta, indent=1).encode())
        os.replace(out, lib)
        os.replace(tmp_manifest, manifest)
        entries.fsync_dir(directory)


def _dlopen(fd: int, lib: Path) -> str:
    """``dlopen`` the checked library open as ``fd`` ourselves and give the name it is loaded
    under (:func:`plant._private.load_path`).  The descriptor stays open for the process (and a
    second descriptor of a file already loaded is closed): a ``/proc/self/fd`` name must never
    be reused for another library, as ``dlopen`` of a name already loaded returns the old one.
    Our own ``dlopen`` first makes an error ours to report, and CasADi's ``dlopen`` of the name
    then finds it loaded instead of searching other folders (the working directory among them).
    Raises OSError when it cannot be loaded."""
    st = os.fstat(fd)
    ident = (st.st_dev, st.st_ino)
    if ident in _OPENED:
        os.close(fd)
        return _OPENED[ident][0]
    path = private.load_path(fd, lib)
    try:
        handle = ctypes.CDLL(path)
    except OSError:
        os.close(fd)
        raise
    _OPENED[ident] = (path, fd, handle)
    return path


def _load(f: ca.Function, directory: Path, name: str) -> ca.Function | str:
    """The verified library of entry ``name`` loaded with ``casadi.external``, or what is wrong
    with it.  Folder and files are checked (:mod:`plant._private`) and the checksum verified on
    the open descriptor, which is the file then loaded (``/proc/self/fd``): a truncated or
    foreign library is never ``dlopen``-ed."""
    with private.open_dir(directory) as dir_fd:
        fd = entries.checked_library(dir_fd, name)
        if isinstance(fd, str):
            return fd
        try:
            ext = ca.external(name, _dlopen(fd, entries.entry_paths(directory, name)[0]))
        except (OSError, RuntimeError) as exc:
            return f"cannot be loaded ({str(exc).strip().splitlines()[-1][:200]})"
        shapes = [(ext.size_in(i), f.size_in(i)) for i in range(min(ext.n_in(), f.n_in()))]
        if ext.n_in() != f.n_in() or ext.n_out() != f.n_out() or any(a != b for a, b in shapes):
            return "has the inputs of another block"
        manifest = private.open_file(dir_fd, f"{name}.json")
        if isinstance(manifest, int):
            with contextlib.suppress(OSError):
                os.utime(manifest)  # last use (LRU pruning); on the descriptor: no link followed
            os.close(manifest)
    return ext


def _usable_dir() -> Path:
    """The cache folder, created ``0o700`` where missing; CompileError when it is not a
    writable folder, or not the user's alone (:mod:`plant._private`: nothing is written to,
    let alone loaded from, a folder another user could write)."""
    directory = cache_dir()
    try:
        private.make_private_dir(directory)
        st = os.lstat(directory)
        if not stat.S_ISDIR(st.st_mode) and not stat.S_ISLNK(st.st_mode):
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR))
        problem = private.untrusted(st)
        if problem is not None:
            raise CompileError(private.refusal(directory, problem))
        probe = tempfile.NamedTemporaryFile(dir=directory, prefix=".probe_")
        probe.close()
    except OSError as exc:
        raise CompileError(f"the compile cache {directory} is not a writable directory "
                           f"({exc.strerror or exc}); set MICROFLIGHT_CACHE_DIR to a writable "
                           f"directory, or pass compile=False") from None
    return directory


def cached_external(f: ca.Function, label: dict | None = None,
                    reverse: bool = False) -> ca.Function:
    """``f`` as generated C compiled into a shared library in :func:`cache_dir`, loaded with
    ``casadi.external`` (module docstring: manifest, verification, ownership, repair, lock).
    With ``reverse`` the library also holds ``f``'s reverse derivative, so that gradients
    through the loaded function are exact and compiled (another cache entry).

    The library is keyed by a hash of the generated source, the CasADi version, the compiler,
    its version and flags and the CPU architecture: a second build of the same function -- in
    this process or another -- loads the library without compiling.  Raises
    :class:`CompileError` when no library can be built or loaded, or the cache folder is not
    the user's alone.  ``label`` (JSON-able; e.g. robot, controller, latency) goes into the
    manifest of a new build, for ``microflight cache info``.
    """
    cc = _compiler()
    args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    key = _source_key(f, args, "microflight_block", cc, reverse)
    name = f"{PREFIX}{key}"  # unique exported symbols: any number of blocks in one process
    if key in _LOADED:
        return _LOADED[key]
    directory = _usable_dir()
    built = False
    with entries.entry_lock(directory, name):
        ext = _load(f, directory, name)
        if isinstance(ext, str):
            if ext != "missing":
                warnings.warn(f"microflight: the cached library {name}.so in {directory} {ext}; "
                              f"deleting and rebuilding it", RuntimeWarning, stacklevel=2)
            entries.remove_entry(directory, name)
            _build(f, args, directory, name, cc, label, reverse)
            built = True
            ext = _load(f, directory, name)
            if isinstance(ext, str):
                entries.remove_entry(directory, name)
                raise CompileError(f"the freshly built library {name}.so {ext}")
    _LOADED[key] = ext
    if built:
        from plant import cache

        with contextlib.suppress(OSError, CompileError):  # housekeeping: never fail a flight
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
