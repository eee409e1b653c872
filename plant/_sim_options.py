"""Options of ``plant.simulate`` and their validation (each error names the option)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from microflight import MicroflightError
from plant._crash import Arena
from plant._disturbances import Disturbances


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimOptions:
    """Options of :func:`simulate` (all keyword arguments after ``seed``).

    Attributes
    ----------
    sensing : "realistic" | "ideal" | Sensing
        ``"realistic"``: the robot's default motion capture; ``"ideal"``: the true state.
    disturbances : Disturbances
        Default: none except the Bee++'s parasitic ISP force.
    position_offset : (3,)
        Added to the reference's initial position (m).
    initial_attitude : None | (3,) | (4,)
        Z-Y-X Euler angles ``[roll, pitch, yaw]`` (rad) or a quaternion; default: level at the
        reference's initial yaw.
    initial_velocity, initial_angular_velocity : (3,)
        Inertial velocity (m/s), body angular velocity (rad/s); default at rest.
    log_rate : float
        Log sample rate (Hz), a divisor of the controller rate; default 1 kHz.
    arena : Arena | float
        Crash box; a number is the edge of a cube centred above the origin on the floor.
    plant_substeps : int
        RK4 steps per controller period.
    compile : bool | None
        Evaluate the flight through a compiled block: the duration-independent function that
        advances one log sample (sensing, controller and plant over the steps between two log
        samples) is generated as C, compiled once with the system C compiler (``gcc``/``cc``,
        -O1) into an on-disk cache (``$MICROFLIGHT_CACHE_DIR``, else
        ``$XDG_CACHE_HOME/microflight``, else ``~/.cache/microflight``) keyed by a hash of the
        source, and loaded from there by every later build in any process; CasADi's outer
        ``mapaccum`` over the log samples wraps it, so one compile serves every duration.  About
        ten times faster per flight than interpreted; a cold-cache compile costs ~1-2 s once.
        ``None`` (default): compiled when a C compiler is on the PATH (and the cache directory
        is writable), interpreted otherwise, silently.
        ``True``: compiled (ValueError without a compiler); ``False``: interpreted.  Results equal
        the interpreted function's up to floating-point round-off.
    """

    sensing: Any = "realistic"
    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    position_offset: tuple = (0.0, 0.0, 0.0)
    initial_attitude: Any = None
    initial_velocity: tuple = (0.0, 0.0, 0.0)
    initial_angular_velocity: tuple = (0.0, 0.0, 0.0)
    log_rate: float = 1000.0
    arena: Any = dataclasses.field(default_factory=Arena)
    plant_substeps: int = 1
    compile: bool | None = None


def make_options(options: dict) -> SimOptions:
    """Validate keyword options into :class:`SimOptions` (unknown names raise ValueError)."""
    names = {f.name for f in dataclasses.fields(SimOptions)}
    bad = sorted(set(options) - names)
    if bad:
        raise MicroflightError(f"unknown simulate option(s) {bad}; known: {sorted(names)}")
    opts = SimOptions(**options)
    if not isinstance(opts.disturbances, Disturbances):
        raise MicroflightError("disturbances must be a plant.Disturbances")
    if not (isinstance(opts.plant_substeps, int) and opts.plant_substeps >= 1):
        raise MicroflightError(
            f"plant_substeps must be an integer >= 1, got {opts.plant_substeps!r}"
        )
    if not opts.log_rate > 0:
        raise MicroflightError(f"log_rate must be positive, got {opts.log_rate}")
    resolve_arena(opts.arena)
    return opts


def resolve_arena(value: object) -> Arena:
    """The crash box of the ``arena`` option (an Arena or a cube edge in m)."""
    if isinstance(value, Arena):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise MicroflightError(f"arena must be a plant.Arena or a cube edge (m), got {value!r}")
    return Arena.cube(float(value))


def seeded_generator(seed: object) -> np.random.Generator:
    """``numpy.random.default_rng(seed)`` for a non-negative integer seed; ValueError else."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise MicroflightError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(int(seed))


def check_duration(value: object) -> float:
    """``duration`` (s) as a positive finite float; ValueError naming ``duration`` else."""
    try:
        d = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MicroflightError(f"duration must be a number of seconds, got {value!r}") from None
    if not (d > 0 and math.isfinite(d)):
        raise MicroflightError(f"duration must be positive and finite, got {value!r}")
    return d


def option_vector(name: str, value: object, size: int) -> np.ndarray:
    """A finite (size,) float vector from a simulate option; ValueError naming the option."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise MicroflightError(f"{name} must be {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise MicroflightError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise MicroflightError(f"{name} contains non-finite values: {value!r}")
    return v


__all__ = ["SimOptions", "make_options"]
