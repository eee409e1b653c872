"""The on-disk cache of compiled flight blocks: where it is, what it holds, clearing and pruning.

Every compiled block (``plant.simulate``'s default when a C compiler is present) is one entry of
:func:`plant._compiled.cache_dir`: a shared library, its manifest and a lock file.  The cache is
capped at :func:`max_size` bytes (default :data:`DEFAULT_MAX_SIZE`, 500 MB, or
``$MICROFLIGHT_CACHE_MAX_SIZE`` such as ``"2G"``): after each new compile the least recently used
entries are deleted until it fits.  ``microflight cache info|clear|prune`` is the command line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import os
import re
from pathlib import Path

from microflight import InvalidInput
from plant import _compiled as cc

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
        Whether the library matches its manifest.
    """

    name: str
    size: int
    last_used: datetime.datetime
    valid: bool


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
    """

    location: Path
    size: int
    max_size: int
    entries: tuple[CacheEntry, ...]


def _names(directory: Path) -> list[str]:
    found = {p.stem for pat in ("*.so", "*.json") for p in directory.glob(cc.PREFIX + pat)}
    return sorted(found)


def _entry(directory: Path, name: str, checksum: bool = True) -> CacheEntry:
    lib, manifest, _ = cc.entry_paths(directory, name)
    size, stamps = 0, {}
    for p in (lib, manifest):
        with contextlib.suppress(OSError):
            st = p.stat()
            size += st.st_size
            stamps[p] = st.st_mtime
    stamp = stamps.get(manifest, stamps.get(lib, 0.0))  # the manifest is touched on each load
    used = datetime.datetime.fromtimestamp(stamp, tz=datetime.UTC)
    return CacheEntry(name, size, used, cc.verify(directory, name, checksum) is None)


def info() -> CacheInfo:
    """What the cache holds (an empty or missing directory gives no entries)."""
    directory = cc.cache_dir()
    entries = [_entry(directory, n) for n in _names(directory)] if directory.is_dir() else []
    entries.sort(key=lambda e: e.last_used, reverse=True)
    return CacheInfo(directory, sum(e.size for e in entries), max_size(), tuple(entries))


def _delete(directory: Path, name: str, wait: bool) -> bool:
    with cc.entry_lock(directory, name, blocking=wait) as held:
        if not held:
            return False  # another process is building or loading it
        cc.remove_entry(directory, name)
    return True


def clear() -> int:
    """Delete every entry, lock file and leftover build folder (one older than the compile
    timeout: no compile in progress); returns the number of entries deleted.  Libraries already
    loaded by running processes stay usable by them."""
    directory = cc.cache_dir()
    if not directory.is_dir():
        return 0
    n = sum(_delete(directory, name, wait=True) for name in _names(directory))
    for p in directory.glob(cc.PREFIX + "*.lock"):
        with contextlib.suppress(OSError):
            p.unlink()
    cc.remove_stale_builds(directory, age=cc.compile_timeout() + 60)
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
    """
    limit = max_size() if max_bytes is None else parse_size(max_bytes)
    directory = cc.cache_dir()
    if not directory.is_dir():
        return 0
    cc.remove_stale_builds(directory)
    entries = sorted((_entry(directory, n, checksum=False) for n in _names(directory)),
                     key=lambda e: e.last_used)  # sizes only: a load verifies the checksum
    n, total = 0, sum(e.size for e in entries)
    for e in entries:  # oldest first
        if e.name in keep or (e.valid and total <= limit):
            continue
        if _delete(directory, e.name, wait=False):
            n, total = n + 1, total - e.size
    return n


__all__ = ["DEFAULT_MAX_SIZE", "CacheEntry", "CacheInfo", "clear", "info", "max_size",
           "parse_size", "prune"]
