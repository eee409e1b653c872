"""Where a flight goes: the reference, duration and measuring window of a
:class:`~experiments.pipeline.spec.FlightSpec`, built once per process and path.

A worker process builds each path once and reuses it (:func:`flight_path_of`); every flight
of a campaign samples the same path on the same time grids, so the reference keeps its samples
(:class:`SampledReference`).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from microflight import InvalidInput

if TYPE_CHECKING:
    from experiments.pipeline.spec import FlightSpec


class SampledReference:
    """A reference that keeps its samples of the last ``keep`` time grids.

    Every flight of a campaign samples the same path on the same time grids (the simulator asks
    piece by piece, :func:`plant.simulate`); sampling a 20-s path at 2 kHz cost 7 % of a Bee++
    flight.  The key is the grid's exact bytes, so a hit is the samples the wrapped reference
    would return; the arrays returned are read-only.  Everything else is the wrapped
    reference's.

    Parameters
    ----------
    reference : object
        A reference accepted by :func:`plant.simulate`.
    keep : int
        Time grids kept (least recently used dropped first).
    """

    def __init__(self, reference, keep: int = 16) -> None:
        self.reference = reference
        self.keep = keep
        self._samples: OrderedDict = OrderedDict()

    def reference_samples(self, t) -> np.ndarray:
        """The wrapped reference's samples at ``t`` (read-only), computed once per grid.

        Parameters
        ----------
        t : (K,) array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
            (K, 22) samples (:mod:`plant.signals` layout).
        """
        t = np.ascontiguousarray(t, dtype=float)
        key = (t.shape, hashlib.blake2b(t.tobytes(), digest_size=16).digest())
        hit = self._samples.get(key)
        if hit is not None:
            self._samples.move_to_end(key)
            return hit
        hit = np.asarray(self.reference.reference_samples(t), dtype=float)
        hit = hit.copy() if hit.base is not None or not hit.flags.owndata else hit
        hit.setflags(write=False)
        self._samples[key] = hit
        while len(self._samples) > self.keep:
            self._samples.popitem(last=False)
        return hit

    def __getattr__(self, name: str):
        """The wrapped reference's attribute ``name`` (``initial_position``, ``yaw``, ...)."""
        if name.startswith("__") or name in ("reference", "keep", "_samples"):
            raise AttributeError(name)
        return getattr(self.reference, name)


@lru_cache(maxsize=64)
def flight_path_of(path: str, level: float | None):
    """The :class:`experiments.paths.Path` of a family at ``level`` or of a trajectory file,
    built once per process (its reference a :class:`SampledReference`).

    Parameters
    ----------
    path : str
        A family name or a trajectory file (``microflight trajectory --out``).
    level : float or None
        The family level; None for a file (measured from its first waypoint to 0.5 s after its
        last).

    Returns
    -------
    experiments.paths.Path
        Reference, duration and measuring window.
    """
    from experiments.paths import CAMPAIGN_FAMILIES, Path

    if level is not None:
        p = CAMPAIGN_FAMILIES[path].build(level)
        return Path(SampledReference(p.reference), p.duration, p.t0, p.t1)
    import trajgen

    traj = trajgen.PiecewisePolynomial.load(path)
    if traj.dim not in (3, 4):
        raise InvalidInput(f"path: {path} has dimension {traj.dim}; a flight needs 3 "
                               "(x, y, z) or 4 (x, y, z, yaw)")
    end = float(traj.times[-1])
    return Path(SampledReference(traj), end + 0.5, float(traj.times[0]), end + 0.5)


def flight_path(spec: FlightSpec):
    """``(reference, duration, t0, t1)`` of a spec: its path's, with ``spec.duration`` (when
    given) as the flight time; a periodic path (measured to its end) is then measured to the
    new end too.

    Parameters
    ----------
    spec : FlightSpec
        The flight.

    Returns
    -------
    tuple
        Reference, flight time (s), measuring window start and end (s).
    """
    p = (spec.family.build(spec.level) if spec.family is not None
         else flight_path_of(spec.path, spec.level))
    if spec.duration is None:
        return p.reference, p.duration, p.t0, p.t1
    t1 = spec.duration if p.t1 >= p.duration else min(p.t1, spec.duration)
    return p.reference, spec.duration, p.t0, t1
