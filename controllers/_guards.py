"""Input guards shared by the controllers' CasADi steps.

A controller given a non-finite measurement, reference or state must fail loudly: every output of
its step becomes NaN (which ``plant.simulate`` reports as a crash with a reason) instead of a
finite command computed from garbage -- CasADi's ``fmin``/``fmax`` would otherwise quietly turn a
NaN into a bound.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from microflight import InvalidInput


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


def finite_vector(name: str, value: Any, n: int) -> np.ndarray:
    """``value`` as a flat float array of ``n`` finite entries, else a named error.

    The checked NumPy entry points of the controllers (``initial_state``, ``step``) use it;
    inside the CasADi step :func:`all_finite` / :func:`nan_unless` do the same job.

    Parameters
    ----------
    name : str
        Argument name for the message (``"y0"``, ``"r"``, ...).
    value : array_like
        The input.
    n : int
        Entries expected.

    Returns
    -------
    (n,) ndarray
        The flattened input.

    Raises
    ------
    MicroflightError
        Wrong number of entries, or a non-finite entry.
    """
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size != n:
        raise InvalidInput(f"{name} must have {n} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{name} contains non-finite values: {arr}")
    return arr


def checked_initial_state(initial_state: Any, y0: Any, r0: Any) -> np.ndarray:
    """A controller's ``initial_state(y0, r0)`` from its CasADi ``Function('initial_state',
    [y0, r0], [xc0])``, with both inputs checked by :func:`finite_vector` first (the shared body
    of the controllers' ``initial_state`` methods).

    Parameters
    ----------
    initial_state : casadi.Function
        The controller's initial-state function.
    y0 : (16,) array_like
        First measurement (:mod:`plant.signals` layout).
    r0 : (22,) array_like
        First reference sample.

    Returns
    -------
    ndarray
        The flat initial controller state.
    """
    from plant.signals import MEAS_DIM, REF_DIM

    y0 = finite_vector("y0", y0, MEAS_DIM)
    r0 = finite_vector("r0", r0, REF_DIM)
    return np.asarray(initial_state(y0, r0), dtype=float).ravel()
