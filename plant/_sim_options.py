"""Options of ``plant.simulate`` and their validation (each error names the option)."""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np

from microflight import InvalidInput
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
        is writable), interpreted otherwise, with one warning per process saying why.
        ``True``: compiled (MicroflightError without a compiler or a usable cache, naming the
        remedy); ``False``: interpreted.  Results equal the interpreted function's up to
        floating-point round-off.  ``plant.cache`` lists, clears and prunes the cache.
    memory_limit : float | None
        Largest memory (bytes) a flight, or one chunk of ``simulate_batch``, may need; it is
        estimated before anything is allocated (``plant.flight_memory``) and a larger flight is
        refused with the estimate and the way out.  Default: ``$MICROFLIGHT_MEMORY_LIMIT``
        (bytes, or with a unit such as ``8G``), else :data:`MEMORY_FRACTION` of the memory
        available now (``/proc/meminfo``, bounded by the process's ``RLIMIT_AS``), divided
        among the Dask workers of the host (``$MICROFLIGHT_MEMORY_SHARE``, which the engine
        sets in its workers).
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
    memory_limit: float | None = None


def make_options(options: dict) -> SimOptions:
    """Validate keyword options into :class:`SimOptions` (unknown names raise ValueError)."""
    names = {f.name for f in dataclasses.fields(SimOptions)}
    bad = sorted(set(options) - names)
    if bad:
        raise InvalidInput(f"unknown simulate option(s) {bad}; known: {sorted(names)}")
    opts = SimOptions(**options)
    if not isinstance(opts.disturbances, Disturbances):
        raise InvalidInput("disturbances must be a plant.Disturbances")
    if not (isinstance(opts.plant_substeps, int) and opts.plant_substeps >= 1):
        raise InvalidInput(
            f"plant_substeps must be an integer >= 1, got {opts.plant_substeps!r}"
        )
    try:
        log_rate = math.nan if isinstance(opts.log_rate, str | bool) else float(opts.log_rate)
    except (TypeError, ValueError):
        log_rate = math.nan
    if not (log_rate > 0 and math.isfinite(log_rate)):
        raise InvalidInput(f"log_rate must be a positive, finite number of Hz, got "
                               f"{opts.log_rate!r}")
    if opts.memory_limit is not None and not (isinstance(opts.memory_limit, int | float)
                                              and opts.memory_limit > 0):
        raise InvalidInput(f"memory_limit must be a positive number of bytes, got "
                               f"{opts.memory_limit!r}")
    resolve_arena(opts.arena)
    return opts


#: Default share of the available memory one flight (or batch chunk) may use.
MEMORY_FRACTION = 0.5


def available_memory() -> int:
    """Bytes of memory available now: ``MemAvailable`` of ``/proc/meminfo`` (else
    ``os.sysconf``), bounded by the address-space limit (``RLIMIT_AS``) of this process."""
    avail = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = 1 << 62
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            avail = min(avail, soft)
    except (ImportError, OSError, ValueError):
        pass
    return int(avail)


def memory_limit(option: float | None = None) -> tuple[float, str]:
    """The limit (bytes) of a flight's memory and where it comes from (SimOptions.memory_limit)."""
    if option is not None:
        return float(option), "the memory_limit option"
    env = os.environ.get("MICROFLIGHT_MEMORY_LIMIT")
    if env:
        from plant.cache import parse_size

        return float(parse_size(env)), "MICROFLIGHT_MEMORY_LIMIT"
    share = memory_share()
    shared = f", shared by {share} worker processes of this host" if share > 1 else ""
    return MEMORY_FRACTION * available_memory() / share, (
        f"{MEMORY_FRACTION:.0%} of the available memory{shared}; raise it with the "
        "memory_limit option or MICROFLIGHT_MEMORY_LIMIT")


def memory_share() -> int:
    """How many processes of this host share the default memory limit:
    ``$MICROFLIGHT_MEMORY_SHARE`` (a whole number >= 1, set by ``experiments``' engine in its
    Dask workers: N workers starting long flights together would otherwise each take
    :data:`MEMORY_FRACTION` of the same memory), else 1."""
    env = os.environ.get("MICROFLIGHT_MEMORY_SHARE")
    if not env:
        return 1
    try:
        share = int(env)
    except ValueError:
        share = 0
    if share < 1:
        raise InvalidInput(f"MICROFLIGHT_MEMORY_SHARE: expected a whole number >= 1, got {env!r}")
    return share


def check_memory(need: float, what: str, ways: str, option: float | None = None) -> None:
    """MicroflightError when ``need`` bytes exceed :func:`memory_limit`; the message is
    ``what``, the limit and ``ways`` out."""
    limit, source = memory_limit(option)
    if need > limit:
        raise InvalidInput(f"{what}, above the limit of {limit / 1e9:.3g} GB ({source}): "
                               f"{ways}")


def resolve_arena(value: object) -> Arena:
    """The crash box of the ``arena`` option (an Arena or a cube edge in m)."""
    if isinstance(value, Arena):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInput(f"arena must be a plant.Arena or a cube edge (m), got {value!r}")
    return Arena.cube(float(value))


def seeded_generator(seed: object) -> np.random.Generator:
    """``numpy.random.default_rng(seed)`` for a non-negative integer seed; ValueError else."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInput(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(int(seed))


def check_duration(value: object) -> float:
    """``duration`` (s) as a positive finite float; ValueError naming ``duration`` else."""
    try:
        d = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"duration must be a number of seconds, got {value!r}") from None
    if not (d > 0 and math.isfinite(d)):
        raise InvalidInput(f"duration must be positive and finite, got {value!r}")
    return d


def option_vector(name: str, value: object, size: int) -> np.ndarray:
    """A finite (size,) float vector from a simulate option; ValueError naming the option."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise InvalidInput(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InvalidInput(f"{name} contains non-finite values: {value!r}")
    return v


__all__ = ["SimOptions", "make_options"]
