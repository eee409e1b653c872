"""Families of paths made more aggressive step by step, for the controller comparison.

A family maps one number, its *level*, to a reference, a flight duration and the window the
errors are measured over; and measures the aggressiveness of that reference as the peak of its
acceleration (position families, m/s^2) or yaw angular acceleration (yaw family, rad/s^2),
computed from the reference samples themselves.

Every flight lasts :data:`FLIGHT_TIME` (4 s) so that one built simulation serves every level:

* ``waypoints``: the three waypoints of Chirarattananon et al. 2014 (Sec. V-C, see
  :data:`experiments.papers.chirarattananon.WAYPOINTS`) flown by a minimum-snap trajectory in less
  and
  less time after 1 s of hover; level = maneuver duration (s), smaller is harder; errors over the
  maneuver ± 0.5 s as in their Table I.
* ``infinity``: the infinity path of Bena et al. 2022 (eq. 21) at frequency ``omega`` (rad/s,
  1 in the paper); level = omega, larger is harder; errors from t = 0.5 s on.
* ``yaw_sine``: hover at the first waypoint while tracking psi_d = (pi/4) sin(omega t) (Bena et al.
  2022, eq. 19 at omega = 4); level = omega; errors from t = 0.5 s on.

Campaigns and sweeps (:func:`experiments.campaign`, ``microflight sweep``) also fly
:data:`HOVER`, in :data:`CAMPAIGN_FAMILIES`: a hover at the first waypoint, level = hover time
(s), errors from t = 0.5 s on.  It is the first campaign most users run (how often does the robot
crash while hovering, against latency or a mass error?), but it is no family of the comparison:
its reference does not move, so every level has the same aggressiveness (zero).

:func:`trajectory_family` makes a family of one's own trajectory: level = speed factor, the path
flown faster and faster by time scaling (``traj.scaled(1 / speed)``: the r-th derivative grows
as ``speed**r``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from microflight import InvalidInput
from plant.signals import REF_ACC, REF_YAW_ACC

#: Length of every comparison flight (s).
FLIGHT_TIME = 4.0
#: Errors are measured from this time on (s) where the family does not say otherwise.
SETTLE = 0.5


@dataclass(frozen=True)
class Path:
    """One flight of a family: its reference, duration (s) and measuring window [t0, t1] (s).

    Attributes
    ----------
    reference : object
        Reference accepted by :func:`plant.simulate`.
    duration : float
        Flight time (s).
    t0, t1 : float
        Window the errors are measured over (s).
    """

    reference: Any
    duration: float
    t0: float
    t1: float


@dataclass(frozen=True)
class PathFamily:
    """A family of paths indexed by one aggressiveness parameter.

    Attributes
    ----------
    name : str
        Key in :data:`FAMILIES`.
    level_name : str
        What the level is, with unit, e.g. ``"maneuver time (s)"``.
    harder : str
        ``"lower"`` if smaller levels are more aggressive, ``"higher"`` otherwise.
    default_levels : tuple of float
        Levels of the built-in comparison, from gentle to aggressive.
    error : str
        ``"position"`` or ``"yaw"``: the error that matters for this family.
    builder : callable
        ``level -> Path``.
    """

    name: str
    level_name: str
    harder: str
    default_levels: tuple[float, ...]
    error: str
    builder: Callable[[float], Path]

    def build(self, level: float) -> Path:
        """The path at ``level``.

        Parameters
        ----------
        level : float
            The family's level (maneuver time or frequency).
        """
        if not (math.isfinite(level) and level > 0):
            raise InvalidInput(f"level: {self.name} levels must be positive, got {level}")
        return self.builder(float(level))

    def aggressiveness(self, level: float, samples: int = 2000) -> float:
        """Peak reference acceleration (m/s^2), or yaw acceleration (rad/s^2) for yaw families.

        Parameters
        ----------
        level : float
            The family's level.
        samples : int
            Samples of the reference the peak is taken over.
        """
        path = self.build(level)
        t = np.linspace(0.0, path.duration, samples)
        ref = path.reference
        if hasattr(ref, "reference_samples"):
            r = np.asarray(ref.reference_samples(t))
            acc = r[:, REF_YAW_ACC] if self.error == "yaw" else r[:, REF_ACC]
        else:  # a PiecewisePolynomial: x, y, z (and yaw)
            d2 = np.asarray(ref(t, derivative=2))
            acc = d2[:, 3] if self.error == "yaw" else d2[:, :3]
        if self.error == "yaw":
            return float(np.max(np.abs(acc)))
        return float(np.max(np.linalg.norm(acc, axis=1)))

    @property
    def aggressiveness_name(self) -> str:
        """Axis label of :meth:`aggressiveness`."""
        if self.error == "yaw":
            return "peak yaw acceleration (rad/s²)"
        return "peak reference acceleration (m/s²)"


def _waypoints(level: float) -> Path:
    from experiments.papers.chirarattananon import MARGIN, PAD, min_snap_trajectory

    traj = min_snap_trajectory(level)
    duration = max(FLIGHT_TIME, PAD + level + MARGIN)
    return Path(traj, duration, PAD - MARGIN, PAD + level + MARGIN)


def _infinity(level: float) -> Path:
    from trajgen import references

    return Path(references.infinity(yaw=0.0, omega=level), FLIGHT_TIME, SETTLE, FLIGHT_TIME)


def _yaw_sine(level: float) -> Path:
    from experiments.papers.chirarattananon import HOVER_POSITION
    from trajgen import references

    ref = references.hover(
        HOVER_POSITION, yaw=references.yaw_sine(amplitude=math.pi / 4, omega=level)
    )
    return Path(ref, FLIGHT_TIME, SETTLE, FLIGHT_TIME)


#: The built-in families.
FAMILIES: dict[str, PathFamily] = {
    "waypoints": PathFamily(
        "waypoints", "maneuver time (s)", "lower", (2.0, 1.0, 0.5, 0.35, 0.25), "position",
        _waypoints,
    ),
    "infinity": PathFamily(
        "infinity", "infinity frequency omega (rad/s)", "higher", (1.0, 2.0, 4.0, 6.0, 8.0),
        "position", _infinity,
    ),
    "yaw_sine": PathFamily(
        "yaw_sine", "yaw sine frequency omega (rad/s)", "higher", (4.0, 8.0, 16.0, 24.0),
        "yaw", _yaw_sine,
    ),
}


def _hover(level: float) -> Path:
    from experiments.papers.chirarattananon import HOVER_POSITION
    from trajgen import references

    if level <= SETTLE:
        raise InvalidInput(f"level: a hover is measured from t = {SETTLE:g} s on, so it must "
                           f"last longer than that, got {level:g} s")
    return Path(references.hover(HOVER_POSITION), level, SETTLE, level)


#: Hover at the first waypoint (Chirarattananon et al. 2014, Sec. V-C) for ``level`` seconds:
#: a campaign family, not one of the comparison (module docstring).
HOVER = PathFamily("hover", "hover time (s)", "higher", (FLIGHT_TIME, 10.0, 20.0), "position",
                   _hover)
#: Every family a campaign or a sweep can fly: :data:`FAMILIES` and :data:`HOVER`.
CAMPAIGN_FAMILIES: dict[str, PathFamily] = {**FAMILIES, HOVER.name: HOVER}


#: Speed factors of :func:`trajectory_family` when none are given.
DEFAULT_SPEEDS = (1.0, 1.5, 2.0, 3.0)
#: Hover before a user trajectory starts, and after it ends (s).
TRAJECTORY_PAD = 1.0


@dataclass(frozen=True)
class _SpedUp:
    """``speed -> Path``: ``traj`` time-scaled by ``1 / speed``, started after a hover of
    :data:`TRAJECTORY_PAD`; every level lasts ``duration`` (one built simulation for all)."""

    traj: Any
    duration: float

    def __call__(self, speed: float) -> Path:
        t = self.traj.scaled(1.0 / speed)
        t = t.shifted(TRAJECTORY_PAD - float(t.times[0]))
        end = TRAJECTORY_PAD + t.duration
        if end > self.duration + 1e-9:
            raise InvalidInput(f"level: speed {speed:g} is slower than the slowest speed this "
                                   "family was made for")
        return Path(t, self.duration, TRAJECTORY_PAD - 0.5, min(end + 0.5, self.duration))


def trajectory_family(traj, name: str = "trajectory",
                      speeds: tuple[float, ...] = DEFAULT_SPEEDS) -> PathFamily:
    """A family of one's own path: ``traj`` flown faster and faster by time scaling.

    Parameters
    ----------
    traj : trajgen.PiecewisePolynomial
        Dimension 3 (x, y, z) or 4 (x, y, z, yaw), as written by ``microflight trajectory --out``.
    name : str
        The family's name in tables and figures.
    speeds : tuple of float
        Speed factors (level 1 is the file's timing, 2 twice as fast), the default levels; the
        flights last as long as the slowest needs (hover pads of :data:`TRAJECTORY_PAD` s).
    """
    from trajgen import PiecewisePolynomial

    if not isinstance(traj, PiecewisePolynomial):
        raise InvalidInput(f"trajectory: expected a trajgen.PiecewisePolynomial, got "
                               f"{type(traj).__name__}")
    if traj.dim not in (3, 4):
        raise InvalidInput(f"trajectory: dimension {traj.dim}; a flight needs 3 (x, y, z) or "
                               "4 (x, y, z, yaw)")
    speeds = tuple(float(v) for v in speeds)
    if not speeds or not all(math.isfinite(v) and v > 0 for v in speeds):
        raise InvalidInput(f"speeds: must be positive numbers, got {speeds}")
    duration = 2 * TRAJECTORY_PAD + traj.duration / min(speeds)
    return PathFamily(name, "speed factor (x the file's timing)", "higher",
                      tuple(sorted(speeds)), "position", _SpedUp(traj, duration))


def family(name: str, families: dict[str, PathFamily] = FAMILIES) -> PathFamily:
    """The family called ``name``, or a ValueError listing the families.

    Parameters
    ----------
    name : str
        A key of ``families``.
    families : dict
        Where to look: :data:`FAMILIES` (the comparison's) or :data:`CAMPAIGN_FAMILIES`.
    """
    if name not in families:
        raise InvalidInput(f"family: unknown path family {name!r}; choose one of "
                               f"{', '.join(families)}")
    return families[name]
