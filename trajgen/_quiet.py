"""Keep QP backends from writing to the terminal: a library never prints.

Options come first (``verbose=False`` for every backend), but some backends print from C
(``printf``) whatever the options say (OSQP's ``ERROR in validate_data`` lines, its polish
messages).  :func:`silenced` therefore also points file descriptors 1 and 2 at a temporary file
for the duration of the call and hands anything caught to :mod:`logging` (logger
``trajgen.qp``, level DEBUG), where a user who wants it can see it.

File descriptors are process-wide: output written by *other threads* during a solve lands in
the log too (it is not lost).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import logging
import os
import sys
import tempfile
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


@contextlib.contextmanager
def silenced(what: str = "QP solver") -> Iterator[None]:
    """Run the body with stdout/stderr (Python objects and file descriptors 1, 2) captured;
    what was captured goes to ``logging.getLogger("trajgen.qp").debug``."""
    _flush_python()
    py_out = io.StringIO()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no usable file descriptors (embedded interpreter): Python level only
        saved = None
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        if saved is not None:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_out):
                yield
        finally:
            _flush_c_stdio()
            if saved is not None:
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                os.close(saved[0])
                os.close(saved[1])
            tmp.seek(0)
            text = tmp.read().decode(errors="replace") + py_out.getvalue()
            if text.strip():
                logger.debug("%s output: %s", what, text.strip())
