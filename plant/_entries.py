"""The entries of the compile cache on disk: paths, manifest, checked library, lock, old builds.

An entry ``microflight_<key>`` is a library ``.so``, its manifest ``.json`` and a lock ``.lock``
(:mod:`plant._compiled` writes and loads them).  Everything here opens the cache's files through
:mod:`plant._private`: never through a symbolic link, and only when the folder and the file are
the user's alone.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import stat
import time
import warnings
from pathlib import Path

from microflight import CompileError, InvalidInput
from plant import _private as private

#: Seconds a compiler call may take before it is killed (``$MICROFLIGHT_COMPILE_TIMEOUT``).
COMPILE_TIMEOUT = 300.0
PREFIX = "microflight_"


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


#: ``.build_*`` folders older than this (s) belong to a killed compile and are removed.
STALE_BUILD_AGE = 3600.0


def entry_paths(directory: Path, name: str) -> tuple[Path, Path, Path]:
    """``(library, manifest, lock)`` of the cache entry ``name`` (``microflight_<key>``)."""
    return (directory / f"{name}.so", directory / f"{name}.json", directory / f"{name}.lock")


def sha256_file(path: Path | int) -> str:
    """SHA-256 of a file's bytes (a path, or an open descriptor read from its start)."""
    h = hashlib.sha256()
    fd = path if isinstance(path, int) else os.open(path, os.O_RDONLY)
    try:
        offset = 0
        while chunk := os.pread(fd, 1 << 20, offset):
            h.update(chunk)
            offset += len(chunk)
    finally:
        if not isinstance(path, int):
            os.close(fd)
    return h.hexdigest()


def read_manifest(dir_fd: int, name: str) -> dict | str:
    """The manifest of entry ``name`` read through a checked descriptor
    (:func:`plant._private.open_file`), or what is wrong with it."""
    fd = private.open_file(dir_fd, f"{name}.json")
    if isinstance(fd, str):
        return "has no manifest" if fd == "missing" else f"has a manifest that {fd}"
    try:
        meta = json.loads(os.pread(fd, 1 << 20, 0))
        if not isinstance(meta, dict):
            raise TypeError
        int(meta["size"]), str(meta["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return "has no readable manifest"
    finally:
        os.close(fd)
    return meta


def checked_library(dir_fd: int, name: str, checksum: bool = True) -> int | str:
    """The entry's library open as a checked descriptor that matches its manifest (size, and
    SHA-256 when ``checksum``; the name), or what is wrong (``"missing"``)."""
    fd = private.open_file(dir_fd, f"{name}.so")
    if isinstance(fd, str):
        return fd
    meta = read_manifest(dir_fd, name)
    problem = meta if isinstance(meta, str) else None
    if problem is None and meta.get("name") != name:
        problem = "has the manifest of another block"
    size = os.fstat(fd).st_size
    if problem is None and size != int(meta["size"]):
        problem = f"is {size} bytes, its manifest says {meta['size']} (truncated?)"
    if problem is None and checksum and sha256_file(fd) != str(meta["sha256"]):
        problem = "does not match its checksum"
    if problem is not None:
        os.close(fd)
        return problem
    return fd


def verify(directory: Path, name: str, checksum: bool = True) -> str | None:
    """None when the entry's library is the user's alone (:mod:`plant._private`) and matches
    its manifest (size, and SHA-256 when ``checksum``), else what is wrong (a missing library
    gives ``"missing"``)."""
    try:
        with private.open_dir(directory) as dir_fd:
            fd = checked_library(dir_fd, name, checksum)
    except CompileError:
        return "is in a folder that is not yours alone"
    if isinstance(fd, str):
        return fd
    os.close(fd)
    return None


def remove_entry(directory: Path, name: str) -> None:
    """Delete an entry's library and manifest (the lock file stays: others may hold it)."""
    lib, manifest, _ = entry_paths(directory, name)
    for path in (lib, manifest):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _open_lock(directory: Path, name: str) -> int:
    """The entry's lock file, opened (created ``0o600``) without following a link; one that is
    a link or not the user's alone is deleted, with a warning, and made anew."""
    lock = entry_paths(directory, name)[2]
    with private.open_dir(directory) as dir_fd:
        fd = private.open_file(dir_fd, lock.name, os.O_RDWR | os.O_CREAT)
        if isinstance(fd, str):
            warnings.warn(f"microflight: the lock file {lock} {fd}; deleting it",
                          RuntimeWarning, stacklevel=4)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lock.name, dir_fd=dir_fd)
            fd = private.open_file(dir_fd, lock.name, os.O_RDWR | os.O_CREAT | os.O_EXCL)
        if isinstance(fd, str):
            raise CompileError(f"the lock file {lock} {fd}")
    return fd


@contextlib.contextmanager
def entry_lock(directory: Path, name: str, blocking: bool = True):
    """Hold the entry's exclusive ``flock``; yields False (without waiting) when not
    ``blocking`` and another process holds it."""
    with os.fdopen(_open_lock(directory, name), "rb") as fh:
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
            st = p.lstat()
            if stat.S_ISDIR(st.st_mode) and now - st.st_mtime > age:
                shutil.rmtree(p, ignore_errors=True)
                n += 1
    return n


def fsync_write(path: Path, data: bytes) -> None:
    """Create ``path`` (mode ``0o600`` whatever the umask; never through a link) with ``data``,
    fsynced."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, private.FILE_MODE)
    with os.fdopen(fd, "wb") as fh:
        os.fchmod(fd, private.FILE_MODE)  # whatever the umask
        fh.write(data)
        fh.flush()
        os.fsync(fd)


def fsync_dir(directory: Path) -> None:
    """fsync a folder (its new names are on disk); a file system that cannot is let be."""
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
