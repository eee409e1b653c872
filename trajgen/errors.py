"""Exceptions raised by trajgen."""

from __future__ import annotations


class InfeasibleError(RuntimeError):
    """A QP found no solution (infeasible bounds or a solver failure); names solver and status."""
