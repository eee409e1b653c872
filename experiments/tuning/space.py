"""The tuned gains as a box of log factors, and how they enter the controller's numbers.

A candidate is ``z`` (one entry per tuned gain element): the gains are ``g = g0 exp(z)``, so
they stay positive and a bound ``[lo, hi]`` on a gain is the box ``[log(lo/g0), log(hi/g0)]``.
The gradient of the flight's cost with respect to the controller's parameter vector ``p``
(exact, :func:`plant.flight_gradient`) maps onto ``z`` by the chain rule ``dJ/dz = (dp/dz)^T
dJ/dp``.  Most gains are plain entries of ``p`` (``dp_i/dz_j = g_j`` where entry ``i`` holds
element ``j``, found once by setting every element to a distinct value and reading it back);
where a gain enters ``p`` through an algebraic map (the cascaded adaptive baseline's cascade
factors ``k_d = lambda_2 / lambda_1``, ...), that column of ``dp/dz`` is the central difference
of ``parameter_vector()`` with a step of 1e-6 in ``z``: the map is a few arithmetic operations,
so the difference is exact to about 1e-12 relative.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from microflight import InvalidInput

__all__ = ["DEFAULT_RANGE", "GainSpace", "check_budget", "gain_space"]

#: Default box of each tuned gain around its start: from a tenth to ten times.
DEFAULT_RANGE = (0.1, 10.0)


@dataclass(frozen=True)
class GainSpace:
    """The tuned gain elements of one controller.

    Attributes
    ----------
    fields : tuple of str
        The tuned gain fields, in order.
    sizes : tuple of int
        Elements of each field.
    start : numpy.ndarray
        ``g0``: the starting value of every element (fields concatenated).
    index : numpy.ndarray
        Position of every element in the controller's ``parameter_vector()``, or -1 where the
        element enters it through a map (module docstring).
    lower, upper : numpy.ndarray
        The box of ``z`` (log factors against ``start``).
    make : callable or None
        ``make(gains) -> controller``: what the mapped columns are differenced with.
    """

    fields: tuple[str, ...]
    sizes: tuple[int, ...]
    start: np.ndarray
    index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    make: Callable[[dict], Any] | None = None

    @property
    def dim(self) -> int:
        """Number of tuned elements."""
        return int(self.start.size)

    def gains(self, z: np.ndarray) -> dict[str, list[float]]:
        """``{field: values}`` of the candidate ``z``.

        Parameters
        ----------
        z : numpy.ndarray
            (dim,) log factors.
        """
        g = self.start * np.exp(np.asarray(z, dtype=float))
        out, i = {}, 0
        for name, n in zip(self.fields, self.sizes, strict=True):
            out[name] = [float(v) for v in g[i:i + n]]
            i += n
        return out

    def gradient(self, z: np.ndarray, d_parameters: np.ndarray) -> np.ndarray:
        """``dJ/dz`` from ``dJ/d parameter_vector``.

        Parameters
        ----------
        z : numpy.ndarray
            (dim,) the candidate.
        d_parameters : numpy.ndarray
            The gradient with respect to the whole parameter vector.
        """
        z = np.asarray(z, dtype=float)
        d_parameters = np.asarray(d_parameters, dtype=float).ravel()
        out = self.start * np.exp(z) * d_parameters[np.maximum(self.index, 0)]
        h = 1e-6
        for j in np.flatnonzero(self.index < 0):
            e = np.zeros(self.dim)
            e[j] = h
            up, down = (np.asarray(self.make(self.gains(z + s * e)).parameter_vector(),
                                   dtype=float).ravel() for s in (1, -1))
            out[j] = float((up - down) @ d_parameters) / (2 * h)
        return out


def _field_values(gains: Any, name: str) -> np.ndarray:
    return np.atleast_1d(np.asarray(getattr(gains, name), dtype=float)).ravel()


def gain_space(controller: Any, make: Callable[[Any], Any],
               parameters: Sequence[str] | None = None,
               bounds: Mapping[str, Any] | None = None) -> GainSpace:
    """The box of the tuned gains of ``controller``.

    Parameters
    ----------
    controller
        The starting controller: a parametric step and a gains dataclass.
    make : callable
        ``make(values) -> controller`` with the tuned fields set to ``values`` (``{field:
        list}``; same robot, options and other gains).
    parameters : sequence of str, optional
        Gain fields to tune; default every numeric field whose start is positive in every
        element.
    bounds : mapping, optional
        ``{field: (low, high)}``, each a number or one per element (absolute gain values);
        default :data:`DEFAULT_RANGE` times the start.

    Returns
    -------
    GainSpace
    """
    g0 = getattr(controller, "gains", None)
    if g0 is None or not dataclasses.is_dataclass(g0):
        raise InvalidInput(f"controller: {type(controller).__name__} has no gains dataclass "
                           "to tune")
    if not hasattr(controller, "parameter_vector"):
        raise InvalidInput(f"controller: {type(controller).__name__} has no parametric step: "
                           "its gains are not inputs of the flight")
    numeric = []
    for f in dataclasses.fields(g0):
        try:
            v = _field_values(g0, f.name)
        except (TypeError, ValueError):
            continue
        if v.size:
            numeric.append(f.name)
    if parameters is None:
        names = [n for n in numeric if np.all(_field_values(g0, n) > 0)]
    else:
        if isinstance(parameters, str):
            parameters = [parameters]
        names = list(dict.fromkeys(parameters))
        unknown = [n for n in names if n not in numeric]
        if unknown:
            raise InvalidInput(f"parameters: {type(controller).__name__} has no numeric gain "
                               f"{unknown[0]!r}; it has {', '.join(numeric)}")
        bad = [n for n in names if not np.all(_field_values(g0, n) > 0)]
        if bad:
            raise InvalidInput(f"parameters: gain {bad[0]!r} starts at "
                               f"{_field_values(g0, bad[0]).tolist()}; only positive gains "
                               "are tuned (as log factors)")
    if not names:
        raise InvalidInput("parameters: no gain to tune")
    unknown = sorted(set(bounds or {}) - set(names))
    if unknown:
        raise InvalidInput(f"bounds: {unknown[0]!r} is not a tuned gain ({', '.join(names)})")
    p0 = np.asarray(controller.parameter_vector(), dtype=float).ravel()
    start, index, lo, hi, sizes = [], [], [], [], []
    for k, name in enumerate(names):
        v = _field_values(g0, name)
        # distinct values no other entry of the vector holds: read back where they land
        probe = v * (1.0 + 1e-3 * (np.arange(v.size) + 1) + 1e-4 * k)
        p1 = np.asarray(make({name: probe.tolist()}).parameter_vector(),
                        dtype=float).ravel()
        plain = np.count_nonzero(p1 != p0) == v.size
        idx = []
        for j in range(v.size):
            hit = np.flatnonzero((p1 == probe[j]) & (p0 == v[j]))
            idx.append(int(hit[0]) if plain and hit.size == 1 else -1)
        b = (bounds or {}).get(name)
        if b is None:
            blo, bhi = v * DEFAULT_RANGE[0], v * DEFAULT_RANGE[1]
        else:
            try:
                blo, bhi = (np.broadcast_to(np.asarray(x, dtype=float), v.shape) for x in b)
            except (TypeError, ValueError):
                raise InvalidInput(f"bounds.{name}: expected (low, high), each a number or "
                                   f"{v.size} numbers, got {b!r}") from None
            if not (np.all(blo > 0) and np.all(np.isfinite(bhi))):
                raise InvalidInput(f"bounds.{name}: must be positive and finite, got {b!r}")
            if np.any(blo > v) or np.any(bhi < v):
                raise InvalidInput(f"bounds.{name}: {b!r} excludes the start {v.tolist()}")
        start.append(v)
        index.extend(idx)
        lo.append(np.log(blo / v))
        hi.append(np.log(bhi / v))
        sizes.append(v.size)
    return GainSpace(fields=tuple(names), sizes=tuple(sizes), start=np.concatenate(start),
                     index=np.asarray(index), lower=np.concatenate(lo),
                     upper=np.concatenate(hi), make=make)


def check_budget(budget: Any, per_evaluation: int) -> int:
    """Evaluations a budget of flights allows.

    Parameters
    ----------
    budget : int
        Flights, at least 1.
    per_evaluation : int
        Flights one evaluation of the objective takes (paths x seeds).
    """
    if isinstance(budget, bool) or not isinstance(budget, int | np.integer) or budget < 1:
        raise InvalidInput(f"budget: must be a whole number of flights >= 1, got {budget!r}")
    n = int(budget) // per_evaluation
    if n < 1:
        raise InvalidInput(f"budget: {budget} flights do not pay one evaluation of the "
                           f"objective ({per_evaluation} flights: paths x seeds)")
    return n
