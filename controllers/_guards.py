"""Input guards shared by the controllers' CasADi steps.

A controller given a non-finite measurement, reference or state must fail loudly: every output of
its step becomes NaN (which ``plant.simulate`` reports as a crash with a reason) instead of a
finite command computed from garbage -- CasADi's ``fmin``/``fmax`` would otherwise quietly turn a
NaN into a bound.
"""

from __future__ import annotations

from typing import Any

import casadi as ca


def all_finite(*xs: Any) -> Any:
    """1 when every entry of every argument is finite (``|x| < inf`` is false for NaN and inf)."""
    v = ca.vertcat(*[ca.vec(x) for x in xs])
    ok = 1
    for i in range(v.shape[0]):
        ok = ca.logic_and(ok, ca.fabs(v[i]) < ca.inf)
    return ok


def nan_unless(ok: Any, expr: Any) -> Any:
    """``expr`` where ``ok`` is 1, all-NaN (same shape) where it is 0."""
    return ca.if_else(ok, expr, float("nan") * ca.DM.ones(expr.shape))
