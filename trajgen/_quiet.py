"""Keep QP backends from writing to the terminal: a library never prints.

Options come first (``verbose=False`` for every backend), but some backends print from C
(``printf``) whatever the options say (OSQP's ``ERROR in validate_data`` lines, its polish
messages).  :func:`silenced` therefore also points file descriptors 1 and 2 at a temporary file
for the duration of the call and hands anything caught to :mod:`logging` (logger
``trajgen.qp``, level DEBUG), where a user who wants it can see it.

File descriptors are process-wide: output written by *other threads* during a solve lands in
the log too (it is not lost); concurrent solves in several threads share one redirection.

Warnings of the backends (deprecations, conversions) are ignored for the same span, through one
``warnings.catch_warnings`` region shared the same way: a ``catch_warnings`` per solve is not
thread-safe (the filters are process-wide, so a thread leaving its region restored them while
another was still solving, and osqp's ``raise_error`` PendingDeprecationWarning escaped).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import logging
import os
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator

logger = logging.getLogger("trajgen.qp")


def _flush_c_stdio() -> None:
    """Flush the C library's stdio buffers (what ``printf`` wrote is still in them)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library reachable this way
        pass


def _flush_python() -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()


class _Redirect:
    """The one process-wide redirection, shared by nested and concurrent (threaded) solves:
    the first to enter redirects, the last to leave restores and logs (a lock keeps the
    saved descriptors and ``sys.stdout`` consistent between threads)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.depth = 0
        self.saved: tuple[int, int] | None = None
        self.tmp = None
        self.py_out: io.StringIO | None = None
        self.py_saved = None
        self.warnings: warnings.catch_warnings | None = None

    def enter(self) -> None:
        with self.lock:
            self.depth += 1
            if self.depth > 1:
                return
            self.warnings = warnings.catch_warnings()
            self.warnings.__enter__()
            warnings.simplefilter("ignore")
            _flush_python()
            self.py_out = io.StringIO()
            self.py_saved = (sys.stdout, sys.stderr)
            self.tmp = tempfile.TemporaryFile(mode="w+b")
            try:
                self.saved = (os.dup(1), os.dup(2))
                os.dup2(self.tmp.fileno(), 1)
                os.dup2(self.tmp.fileno(), 2)
            except OSError:  # no usable descriptors (embedded interpreter): Python level only
                self.saved = None
            sys.stdout = sys.stderr = self.py_out

    def leave(self, what: str) -> None:
        with self.lock:
            self.depth -= 1
            if self.depth > 0:
                return
            _flush_c_stdio()
            sys.stdout, sys.stderr = self.py_saved
            if self.saved is not None:
                os.dup2(self.saved[0], 1)
                os.dup2(self.saved[1], 2)
                os.close(self.saved[0])
                os.close(self.saved[1])
                self.saved = None
            self.tmp.seek(0)
            text = self.tmp.read().decode(errors="replace") + self.py_out.getvalue()
            self.tmp.close()
            self.tmp, self.py_out, self.py_saved = None, None, None
            self.warnings.__exit__(None, None, None)
            self.warnings = None
        if text.strip():
            logger.debug("%s output: %s", what, text.strip())


_REDIRECT = _Redirect()


@contextlib.contextmanager
def silenced(what: str = "QP solver") -> Iterator[None]:
    """Run the body with stdout/stderr (Python objects and file descriptors 1, 2) captured;
    what was captured goes to ``logging.getLogger("trajgen.qp").debug``."""
    _REDIRECT.enter()
    try:
        yield
    finally:
        _REDIRECT.leave(what)
