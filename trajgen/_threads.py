"""One BLAS thread inside the closed-form solves.

Their BLAS calls are many small ones (banded triangular sweeps, (B*D, 2m) x (2m, 2m) products)
that threads only slow down (measured: ``benchmarks/trajgen_scaling.py`` with and without
``OPENBLAS_NUM_THREADS=1``), and a user's own Python sets no such variable, so the library
limits BLAS to one thread for the duration of the call (threadpoolctl) and restores it after.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from functools import lru_cache


@lru_cache(maxsize=1)
def _controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # inspects the loaded libraries once, not per call


#: Below this many segments BLAS does not start threads for these calls anyway, and asking
#: threadpoolctl costs more than it saves.
MIN_SEGMENTS = 4096


@contextlib.contextmanager
def blas_single_thread(segments: int) -> Iterator[None]:
    """BLAS limited to one thread in the body for problems of at least :data:`MIN_SEGMENTS`
    segments (nested use is cheap and harmless)."""
    if segments < MIN_SEGMENTS:
        yield
        return
    ctl = _controller()
    if all(info.get("num_threads", 1) == 1 for info in ctl.select(user_api="blas").info()):
        yield
        return
    with ctl.limit(limits=1, user_api="blas"):
        yield
