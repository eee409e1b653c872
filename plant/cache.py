"""The on-disk cache of compiled flight blocks: where it is, what it holds, clearing and pruning.

Every compiled block (``plant.simulate``'s default when a C compiler is present) is one entry of
:func:`plant._compiled.cache_dir`: a shared library, its manifest and a lock file.  The cache is
capped at :func:`max_size` bytes (default :data:`DEFAULT_MAX_SIZE`, 500 MB, or
``$MICROFLIGHT_CACHE_MAX_SIZE`` such as ``"2G"``): after each new compile the least recently used
entries are deleted until it fits.  ``microflight cache info|clear|prune`` is the command line.
A folder that is not the user's alone (:mod:`plant._private`) is reported by :func:`info` and
left untouched by :func:`clear` and :func:`prune` (CompileError).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import os
import re
from pathlib import Path

from microflight import CompileError, InvalidInput
from plant import _entries as entries
from plant import _private as private

#: Default size cap of the cache (bytes).
DEFAULT_MAX_SIZE = 500 * 10**6
_UNITS = {"": 1, "B": 1, "K": 10**3, "M": 10**6, "G": 10**9, "T": 10**12,
          "KI": 2**10, "MI": 2**20, "GI": 2**30, "TI": 2**40}


def parse_size(text: str | int | float) -> int:
    """Bytes of a size such as ``1000``, ``"500M"``, ``"2G"``, ``"1.5GiB"``.

    Parameters
    ----------
    text
        A number of bytes, or a string with an optional unit: SI K/M/G/T or binary Ki/Mi/Gi/Ti,
        an optional trailing ``B``.

    Returns
    -------
    int
        The size in bytes.
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value, unit = float(text), ""
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGT]i?)?B?\s*",
                         str(text), re.IGNORECASE)
        if m is None:
            raise InvalidInput(f"size must be a number of bytes with an optional unit "
                                   f"K, M, G, T (e.g. 500M), got {text!r}")
        value, unit = float(m.group(1)), (m.group(2) or "").upper()
    if not value >= 0:
        raise InvalidInput(f"size must be >= 0, got {text!r}")
    return int(value * _UNITS[unit])


def max_size() -> int:
    """The size cap (bytes): ``$MICROFLIGHT_CACHE_MAX_SIZE`` or :data:`DEFAULT_MAX_SIZE`."""
    env = os.environ.get("MICROFLIGHT_CACHE_MAX_SIZE")
    return DEFAULT_MAX_SIZE if not env else parse_size(env)


@dataclasses.dataclass(frozen=True)
class CacheEntry:
    """One compiled block of the cache.

    Parameters
    ----------
    name
        ``microflight_<key>``.
    size
        Bytes of library and manifest.
    last_used
        Time of the last load (UTC).
    valid
        Whether the library is the user's alone and matches its manifest.
    robot, controller, latency
        What the block flies, from its manifest (``"unknown"`` for an entry written before
        manifests said): the robot it was built for (robots of one class share blocks), the
        controller, and the sensing latency (``"ideal sensing"``, ``"4 ms"``).
    """

    name: str
    size: int
    last_used: datetime.datetime
    valid: bool
    robot: str = "unknown"
    controller: str = "unknown"
    latency: str = "unknown"


@dataclasses.dataclass(frozen=True)
class CacheInfo:
    """What the cache holds.

    Parameters
    ----------
    location
        The cache directory.
    size
        Total bytes.
    max_size
        The size cap (bytes).
    entries
        The entries, most recently used first.
    problem
        Why the folder is not used (a symbolic link, another owner, writable by others), or
        None.
    """

    location: Path
    size: int
    max_size: int
    entries: tuple[CacheEntry, ...]
    problem: str | None = None


def _names(directory: Path) -> list[str]:
    found = {p.stem for pat in ("*.so", "*.json") for p in directory.glob(entries.PREFIX + pat)}
    return sorted(found)


def _label(directory: Path, name: str) -> dict:
    """What the entry's manifest says it flies (empty when unreadable or not the user's)."""
    with contextlib.suppress(CompileError):
        with private.open_dir(directory) as dir_fd:
            meta = entries.read_manifest(dir_fd, name)
            if isinstance(meta, dict):
                return {k: str(meta[k]) for k in ("robot", "controller", "latency") if k in meta}
    return {}


def _entry(directory: Path, name: str, checksum: bool = True) -> CacheEntry:
    lib, manifest, _ = entries.entry_paths(directory, name)
    size, stamps = 0, {}
    for p in (lib, manifest):
        with contextlib.suppress(OSError):
            st = p.lstat()
            size += st.st_size
            stamps[p] = st.st_mtime
    stamp = stamps.get(manifest, stamps.get(lib, 0.0))  # the manifest is touched on each load
    used = datetime.datetime.fromtimestamp(stamp, tz=datetime.UTC)
    return CacheEntry(name, size, used, entries.verify(directory, name, checksum) is None,
                      **_label(directory, name))


def info() -> CacheInfo:
    """What the cache holds (an empty or missing directory gives no entries; a folder that is
    not the user's alone is listed with its ``problem``, every entry invalid)."""
    directory = entries.cache_dir()
    found = [_entry(directory, n) for n in _names(directory)] if directory.is_dir() else []
    found.sort(key=lambda e: e.last_used, reverse=True)
    return CacheInfo(directory, sum(e.size for e in found), max_size(), tuple(found),
                     private.dir_problem(directory))


def _private_dir() -> Path | None:
    """The cache folder when it exists, None when it does not; CompileError when it is not the
    user's alone (nothing is deleted from a folder others write)."""
    directory = entries.cache_dir()
    problem = private.dir_problem(directory)
    if problem is not None:
        raise CompileError(private.refusal(directory, problem))
    return directory if directory.is_dir() else None


def _delete(directory: Path, name: str, wait: bool) -> bool:
    with entries.entry_lock(directory, name, blocking=wait) as held:
        if not held:
            return False  # another process is building or loading it
        entries.remove_entry(directory, name)
    return True


def clear() -> int:
    """Delete every entry, lock file and leftover build folder (one older than the compile
    timeout: no compile in progress); returns the number of entries deleted.  Libraries already
    loaded by running processes stay usable by them.  Raises CompileError for a folder that is
    not the user's alone."""
    directory = _private_dir()
    if directory is None:
        return 0
    n = sum(_delete(directory, name, wait=True) for name in _names(directory))
    for p in directory.glob(entries.PREFIX + "*.lock"):
        with contextlib.suppress(OSError):
            p.unlink()
    entries.remove_stale_builds(directory, age=entries.compile_timeout() + 60)
    return n


def prune(max_bytes: int | str | None = None, keep: tuple[str, ...] = ()) -> int:
    """Delete broken entries (no manifest, or a library of another size), build folders older
    than an hour, and then least recently used entries until the cache is at most ``max_bytes``
    (default :func:`max_size`); entries in ``keep`` and entries another process holds locked
    are never deleted.

    Parameters
    ----------
    max_bytes
        Size cap (bytes, or a size string such as ``"200M"``); default :func:`max_size`.
    keep
        Entry names never deleted.

    Returns
    -------
    int
        The number of entries deleted.

    Raises
    ------
    CompileError
        When the folder is not the user's alone.
    """
    limit = max_size() if max_bytes is None else parse_size(max_bytes)
    directory = _private_dir()
    if directory is None:
        return 0
    entries.remove_stale_builds(directory)
    found = sorted((_entry(directory, n, checksum=False) for n in _names(directory)),
                   key=lambda e: e.last_used)  # sizes only: a load verifies the checksum
    n, total = 0, sum(e.size for e in found)
    for e in found:  # oldest first
        if e.name in keep or (e.valid and total <= limit):
            continue
        if _delete(directory, e.name, wait=False):
            n, total = n + 1, total - e.size
    return n


__all__ = ["DEFAULT_MAX_SIZE", "CacheEntry", "CacheInfo", "clear", "info", "max_size",
           "parse_size", "prune"]
