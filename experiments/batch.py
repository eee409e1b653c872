"""Many flights on the local cores: a flight is described by a picklable :class:`FlightSpec`
and summarized by a :class:`FlightSummary` (numbers only, no logs), so that specs can be sent to
worker processes and summaries collected back. Used by the comparison and the Monte Carlo sweep.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics as M
from experiments.conditions import FlightConditions
from experiments.flights import nominal_controller
from experiments.registry import make_robot
from microflight import MicroflightError


@dataclass(frozen=True)
class FlightSpec:
    """Everything needed to fly one flight in another process.

    Attributes
    ----------
    robot, controller : str
        Short names registered in :mod:`experiments.registry`.
    family : str
        Path family (a key of :data:`experiments.paths.FAMILIES`).
    level : float
        The family's aggressiveness parameter (duration or frequency).
    seed : int
        Random seed of the flight.
    conditions : FlightConditions
        Sensing and the robot's arena disturbances.
    perturbation : tuple of (name, factor)
        Robot dataclass fields multiplied by a factor (``"latency"`` scales the sensing latency).
    tag : int
        Free index, e.g. the Monte Carlo sample number.
    path : PathFamily, optional
        A family not in :data:`experiments.paths.FAMILIES` (one's own trajectory,
        :func:`experiments.paths.trajectory_family`), flown instead of ``FAMILIES[family]``.
    """

    robot: str
    controller: str
    family: str
    level: float
    seed: int = 0
    conditions: FlightConditions = FlightConditions()
    perturbation: tuple[tuple[str, float], ...] = ()
    tag: int = 0
    path: Any = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class FlightSummary:
    """Numbers of one flight (SI; fractions in [0, 1]).

    ``rms_position`` / ``max_position`` are norms of the 3-D error (m), ``rms_yaw`` /
    ``max_yaw`` in rad, ``saturation`` the fraction of samples the actuators saturated,
    ``effort`` the RMS torque command normalized by the robot's torque limit,
    ``crashed``/``crash_reason`` from the log.
    """

    spec: FlightSpec
    rms_position: float
    max_position: float
    rms_yaw: float
    max_yaw: float
    saturation: float
    effort: float
    crashed: bool
    crash_reason: str | None
    wall_time: float
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Flat JSON-friendly dictionary."""
        d = {f.name: getattr(self.spec, f.name) for f in dataclasses.fields(self.spec)
             if f.name != "path"}
        d.update(dataclasses.asdict(d.pop("conditions")))  # flat: "sensing", "disturbances"
        d["perturbation"] = dict(self.spec.perturbation)
        d.update({k: v for k, v in dataclasses.asdict(self).items() if k not in ("spec",)})
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


def perturbed_robot(name: str, perturbation: Sequence[tuple[str, float]] = ()):
    """The robot ``name`` with the named fields multiplied by their factors."""
    robot = make_robot(name)
    changes = {}
    for field_name, factor in perturbation:
        if field_name == "latency":
            changes["sensing"] = dataclasses.replace(
                robot.sensing, latency=robot.sensing.latency * factor
            )
            continue
        if field_name not in {f.name for f in dataclasses.fields(robot)}:
            raise MicroflightError(f"perturbation: robot {name!r} has no parameter {field_name!r}")
        changes[field_name] = np.asarray(getattr(robot, field_name)) * factor
        if np.ndim(changes[field_name]) == 0:
            changes[field_name] = float(changes[field_name])
    return dataclasses.replace(robot, **changes) if changes else robot


def normalized_effort(log, robot, t0=None, t1=None) -> float:
    """RMS torque command over ``[t0, t1]``, each axis divided by ``robot``'s torque limit at
    hover, then the norm over the axes divided by sqrt(3): 1 means every axis at its limit."""
    rms_tau = np.asarray(log.control_effort(t0, t1))[1:4]
    return float(np.linalg.norm(rms_tau / robot.max_torque) / math.sqrt(3.0))


def summarize(
    log, spec: FlightSpec, robot, t0=None, t1=None, wall_time: float = 0.0
) -> FlightSummary:
    """A :class:`FlightSummary` of ``log`` (flown by ``robot``) over ``[t0, t1]``.

    A flight that crashed before ``t0`` has no errors to measure: they are ``nan`` and the crash
    is what counts.
    """
    t_end = float(log.t[-1])
    if t0 is not None and t_end < t0:
        nan = math.nan
        return FlightSummary(spec, nan, nan, nan, nan, log.saturation_fraction(), nan,
                             bool(log.crashed), log.crash_reason, wall_time)
    t1 = None if t1 is None else min(t1, t_end)
    return FlightSummary(
        spec=spec,
        rms_position=M.rms_position_norm(log, t0, t1),
        max_position=M.max_position_error(log, t0, t1),
        rms_yaw=float(log.rms_yaw_error(t0, t1)),
        max_yaw=M.max_yaw_error(log, t0, t1),
        saturation=log.saturation_fraction(t0, t1),
        effort=normalized_effort(log, robot, t0, t1),
        crashed=bool(log.crashed),
        crash_reason=log.crash_reason,
        wall_time=wall_time,
    )


def fly_spec(spec: FlightSpec) -> FlightSummary:
    """Fly one spec (in this process) and summarize it."""
    import plant
    from experiments.paths import FAMILIES

    start = time.perf_counter()
    robot = perturbed_robot(spec.robot, spec.perturbation)
    ctrl = nominal_controller(spec.robot, spec.controller)
    path = (spec.path or FAMILIES[spec.family]).build(spec.level)
    log = plant.simulate(
        robot, ctrl, path.reference, path.duration, seed=spec.seed,
        **spec.conditions.simulate_options(robot),
    )
    return summarize(log, spec, robot, path.t0, path.t1, time.perf_counter() - start)


def run_specs(
    specs: Iterable[FlightSpec],
    *,
    workers: int | None = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[FlightSummary]:
    """Fly every spec, on ``workers`` processes (``None``: all local cores), in order."""
    specs = list(specs)
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise MicroflightError(f"workers: must be at least 1, got {workers}")
    out: list[FlightSummary] = []
    if workers == 1 or len(specs) <= 1:
        for k, s in enumerate(specs):
            out.append(fly_spec(s))
            if progress:
                progress(k + 1, len(specs))
        return out
    # Chunks keep neighbouring specs (same robot, controller, family) in one worker, so each
    # worker builds each simulation once.
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        for k, summary in enumerate(pool.map(fly_spec, specs, chunksize=_chunk(len(specs),
                                                                               workers))):
            out.append(summary)
            if progress:
                progress(k + 1, len(specs))
    except BaseException:  # Ctrl-C or a failed flight: stop now, not after the running ones
        stop_pool(pool)
        raise
    pool.shutdown()
    return out


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the pending work of ``pool`` and end its worker processes at once.

    ``shutdown(cancel_futures=True)`` drops what has not started; the running flights are in
    compiled code that does not see Ctrl-C, so their processes are terminated rather than
    awaited (a flight takes seconds; an interrupted ``reproduce`` must not).

    Parameters
    ----------
    pool : concurrent.futures.ProcessPoolExecutor
        The pool to stop.
    """
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)


def _chunk(n: int, workers: int) -> int:
    return max(1, n // (4 * workers))


def stderr_progress(label: str) -> Callable[[int, int], None]:
    """A one-line progress bar on stderr: ``label [#####     ] 12/40 3.1 s``."""
    start = time.perf_counter()

    def show(done: int, total: int) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + " " * (width - filled)
        end = "\n" if done >= total else ""
        sys.stderr.write(
            f"\r{label} [{bar}] {done}/{total} {time.perf_counter() - start:.1f} s{end}"
        )
        sys.stderr.flush()

    return show
