"""Private files of the compile cache: only the current user can have written what is loaded.

A compiled block is machine code run in the user's process, so its folder and files must be the
user's alone (Python's ``__pycache__``, pip's and ccache's caches do likewise): the folder is
created ``0o700`` and its files ``0o600`` (libraries ``0o700``) whatever the umask, and nothing
is read from the cache unless the folder and the file are

- not symbolic links (opened with ``O_NOFOLLOW``: a link is never followed),
- owned by the current (effective) user, and
- not writable by the group or others,

checked with ``fstat`` on the opened descriptor, so the file checked is the file used.  A
manifest proves a library's integrity (it is the file that was written), never its origin: the
owner and mode do.  See :func:`plant._compiled.cached_external` for what happens to a folder or
file that fails (the folder: an error / the interpreted fallback; a file: deleted and rebuilt).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from microflight import CompileError

#: Modes of what the cache creates.
DIR_MODE, FILE_MODE, LIBRARY_MODE = 0o700, 0o600, 0o700
#: Added to every open: never through a link, not inherited by a child program, and never
#: waiting (a FIFO planted as a manifest would block a read open forever).
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0) | os.O_NONBLOCK


def untrusted(st: os.stat_result) -> str | None:
    """What makes a file or folder untrustworthy, from its ``lstat``/``fstat``, or None.

    Parameters
    ----------
    st
        Its status (of the link itself for a symbolic link).

    Returns
    -------
    str or None
        ``"is a symbolic link"``, ``"is owned by uid N, not by you (uid M)"``, ``"is writable
        by its group/others (mode 775)"``, or None when it is the current user's alone.
    """
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    me = os.geteuid()
    if st.st_uid != me:
        return f"is owned by uid {st.st_uid}, not by you (uid {me})"
    loose = st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    if loose:
        who = " and ".join(w for w, bit in (("its group", stat.S_IWGRP), ("others", stat.S_IWOTH))
                           if loose & bit)
        return f"is writable by {who} (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def make_private_dir(directory: Path) -> None:
    """Create ``directory`` and its missing parents with mode ``0o700`` (whatever the umask);
    existing folders are left as they are.

    Parameters
    ----------
    directory
        The folder.
    """
    missing = []
    p = Path(os.path.abspath(directory))
    while not os.path.lexists(p):
        missing.append(p)
        p = p.parent
    for p in reversed(missing):
        with contextlib.suppress(FileExistsError):  # another process made it: checked on open
            os.mkdir(p, DIR_MODE)
            os.chmod(p, DIR_MODE, follow_symlinks=False)  # a umask may have removed owner bits


def dir_problem(directory: Path) -> str | None:
    """What makes ``directory`` unusable as a private cache folder (:func:`untrusted`, or not a
    folder), or None; a missing folder gives None (nothing can be loaded from it)."""
    try:
        st = os.lstat(directory)
    except FileNotFoundError:
        return None
    if not stat.S_ISDIR(st.st_mode) and not stat.S_ISLNK(st.st_mode):
        return "is not a directory"
    return untrusted(st)


def refusal(directory: Path, problem: str) -> str:
    """The message of a refused cache folder: what is wrong and the two ways out."""
    return (f"the compile cache {directory} {problem}: another user could plant a library "
            f"there, so it is not used; make it yours alone (chown, chmod 700), or set "
            f"MICROFLIGHT_CACHE_DIR to a folder only you can write, or pass compile=False")


@contextlib.contextmanager
def open_dir(directory: Path) -> Iterator[int]:
    """A descriptor of the cache folder, checked with ``fstat`` (:func:`untrusted`); raises
    :class:`CompileError` (:func:`refusal`) when it is not the user's alone."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | _NOFOLLOW)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENOTDIR) and os.path.islink(directory):
            raise CompileError(refusal(directory, "is a symbolic link")) from None
        raise CompileError(f"the compile cache {directory} is not a readable directory "
                           f"({exc.strerror or exc}); set MICROFLIGHT_CACHE_DIR to a "
                           f"directory only you can write, or pass compile=False") from None
    try:
        problem = untrusted(os.fstat(fd))
        if problem is not None:
            raise CompileError(refusal(directory, problem))
        yield fd
    finally:
        os.close(fd)


def open_file(dir_fd: int, name: str, flags: int = os.O_RDONLY,
              mode: int = FILE_MODE) -> int | str:
    """Open ``name`` in the folder ``dir_fd`` without following a symbolic link and check it
    (a regular file, :func:`untrusted`): its descriptor, or what is wrong (``"missing"`` when
    it does not exist and ``flags`` do not create it).

    Parameters
    ----------
    dir_fd
        Descriptor of the (checked) folder.
    name
        File name.
    flags
        ``os.open`` flags (``O_NOFOLLOW``, ``O_CLOEXEC`` and ``O_NONBLOCK`` are added).
    mode
        Mode of a file these flags create.

    Returns
    -------
    int or str
        The open descriptor (the caller closes it), or the problem.
    """
    try:
        fd = os.open(name, flags | _NOFOLLOW, mode, dir_fd=dir_fd)
    except FileNotFoundError:
        return "missing"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symbolic link"
        return f"cannot be opened ({exc.strerror or exc})"
    st = os.fstat(fd)
    problem = "is not a regular file" if not stat.S_ISREG(st.st_mode) else untrusted(st)
    if problem is not None:
        os.close(fd)
        return problem
    return fd


def load_path(fd: int, path: Path) -> str:
    """The name to ``dlopen`` the library open as ``fd``: the descriptor itself where the OS has
    ``/proc/self/fd`` (the checked file is the file loaded; the ``..`` keeps CasADi from
    appending ``.so``), else ``path`` (on such systems a window remains between the check and
    the load, in which only the folder's owner can change the file)."""
    if os.path.isdir("/proc/self/fd"):
        return f"/proc/self/fd/../fd/{fd}"
    return str(path)
