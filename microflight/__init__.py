"""microflight: the toolkit's version and its one error base.

The four packages (``trajgen``, ``plant``, ``controllers``, ``experiments``) hold the work; this
small package is what they share: :class:`MicroflightError`, the base of every error the toolkit
raises on purpose (the CLI reports exactly these as one line), its kinds, and ``__version__``.
"""

from __future__ import annotations

from importlib import metadata as _metadata

from microflight.errors import (
    ClusterLost,
    CompileError,
    FlightTimeout,
    InfeasibleError,
    InvalidInput,
    MicroflightError,
)

try:
    __version__: str = _metadata.version("microflight")
except _metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree, not installed
    __version__ = "0+unknown"

__all__ = [
    "ClusterLost",
    "CompileError",
    "FlightTimeout",
    "InfeasibleError",
    "InvalidInput",
    "MicroflightError",
    "__version__",
]
