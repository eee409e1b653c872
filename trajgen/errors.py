"""Exceptions raised by trajgen."""

from __future__ import annotations

from microflight import InfeasibleError

__all__ = ["InfeasibleError"]
