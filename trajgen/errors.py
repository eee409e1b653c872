"""Exceptions raised by trajgen."""

from __future__ import annotations

from microflight import MicroflightError


class InfeasibleError(MicroflightError, RuntimeError):
    """A QP found no solution (infeasible bounds or a solver failure); names solver and status.

    A :class:`microflight.MicroflightError` (so a ``ValueError``), and a ``RuntimeError`` as it
    was before the common error base existed.
    """
