"""``experiments.tune``: tune a controller's gains on training paths, judge them on held-out
paths."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from experiments.conditions import FlightConditions
from experiments.paths import Path
from experiments.tuning.evaluate import TuneSetup, fly_candidate
from experiments.tuning.gate import check_gate, stability_verdict
from experiments.tuning.methods import METHODS, run_bayes, run_gradient
from experiments.tuning.objective import TuneObjective
from experiments.tuning.result import Scores, TuneResult
from experiments.tuning.space import check_budget, gain_space
from microflight import InvalidInput

__all__ = ["resolve_paths", "tune"]


def resolve_paths(paths: Any, what: str, tracks_yaw: bool) -> tuple[Path, ...]:
    """``paths`` as :class:`experiments.paths.Path` objects.

    Parameters
    ----------
    paths : sequence
        Each a :class:`experiments.paths.Path` or a ``(family, level)`` pair of
        :data:`experiments.paths.FAMILIES`.
    what : str
        The argument's name, for errors.
    tracks_yaw : bool
        Whether the controller tracks yaw (a yaw family is refused otherwise).

    Returns
    -------
    tuple of experiments.paths.Path
    """
    from experiments.paths import FAMILIES
    from experiments.pipeline.path import flight_path_of

    if isinstance(paths, Path | str) or (isinstance(paths, tuple) and len(paths) == 2
                                         and isinstance(paths[0], str)):
        paths = [paths]
    try:
        items = list(paths)
    except TypeError:
        raise InvalidInput(f"{what}: expected a sequence of paths, got {paths!r}") from None
    out = []
    for p in items:
        if isinstance(p, Path):
            out.append(p)
            continue
        if not (isinstance(p, tuple | list) and len(p) == 2 and isinstance(p[0], str)):
            raise InvalidInput(f"{what}: each path must be an experiments.paths.Path or a "
                               f"(family, level) pair, got {p!r}")
        name, level = p
        if name not in FAMILIES:
            raise InvalidInput(f"{what}: unknown path family {name!r}; choose one of "
                               f"{', '.join(FAMILIES)}")
        fam = FAMILIES[name]
        if fam.error == "yaw" and not tracks_yaw:
            raise InvalidInput(f"{what}: the {name} family measures yaw tracking, which this "
                               "controller leaves free by design")
        try:
            level = float(level)
        except (TypeError, ValueError):
            raise InvalidInput(f"{what}: level of {name} must be a number, got "
                               f"{level!r}") from None
        # the pipeline's path (built once per process; every candidate flies the same time
        # grid, so its reference samples once)
        out.append(flight_path_of(name, level))
    if not out and what == "paths":
        raise InvalidInput("paths: at least one training path is needed")
    return tuple(out)


def _start_fields(start: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    if start is None:
        return ()
    if not isinstance(start, Mapping):
        raise InvalidInput(f"start: expected a mapping of gain fields, got {start!r}")
    out = []
    for k, v in sorted(start.items()):
        arr = np.asarray(v, dtype=float)
        out.append((str(k), float(arr) if arr.ndim == 0 else tuple(arr.ravel().tolist())))
    return tuple(out)


def _seeds(seeds: Any) -> tuple[int, ...]:
    try:
        out = tuple(seeds)
    except TypeError:
        out = (seeds,)
    if not out or any(isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0
                      for s in out):
        raise InvalidInput(f"seeds: expected non-negative whole numbers, got {seeds!r}")
    return tuple(int(s) for s in out)


def _scores(setup: TuneSetup, start: dict, tuned: dict, paths, seeds) -> Scores:
    a = fly_candidate(setup, start, paths, seeds)
    b = a if tuned == start else fly_candidate(setup, tuned, paths, seeds)
    return Scores(start_value=a.value, value=b.value, start_rms=a.rms_position,
                  rms=b.rms_position, start_crashed=a.crashed, crashed=b.crashed,
                  flights=a.flights)


def tune(robot: str, controller: str, paths: Sequence[Any], *,
         parameters: Sequence[str] | None = None, method: str = "gradient", budget: int = 100,
         seeds: Sequence[int] = (0, 1), held_out: Sequence[Any] = (),
         objective: TuneObjective | None = None, bounds: Mapping[str, Any] | None = None,
         gate: str = "robust", conditions: FlightConditions | None = None,
         controller_options: Mapping[str, Any] | None = None, workers: int | None = None,
         scheduler: str | None = None, seed: int = 0,
         start: Mapping[str, Any] | None = None,
         iterations: int | None = None) -> TuneResult:
    """Tune ``controller``'s gains on ``robot`` along training ``paths``.

    The objective (:mod:`experiments.tuning.objective`) is the mean over the training paths and
    the fixed ``seeds`` (common random numbers) of each flight's RMS position (and, for a
    yaw-tracking controller, yaw) error, an effort term and smooth penalties before a crash.
    The gains are searched as log factors of the designed gains within ``bounds``; every
    candidate passes the stability gate (:mod:`experiments.tuning.gate`) before it flies, and the
    result is the best candidate it accepted, judged again on the ``held_out`` paths.

    Parameters
    ----------
    robot, controller : str
        Registry names (``"bee++"``, ``"cascaded"``, ...).
    paths : sequence
        Training paths: :class:`experiments.paths.Path` objects or ``(family, level)`` pairs.
    parameters : sequence of str, optional
        Gain fields to tune (default: every positive numeric field).
    method : {"gradient", "bayes"}
        Exact gradients with L-BFGS-B, or Optuna's TPE on the Dask engine (the baseline).
    budget : int
        Training flights the tuner may fly (an evaluation flies paths x seeds of them).
    seeds : sequence of int
        Noise seeds of every evaluation.
    held_out : sequence
        Paths the gains are judged on and never tuned on (same forms as ``paths``).
    objective : TuneObjective, optional
        The objective's weights (default :class:`TuneObjective`).
    bounds : mapping, optional
        ``{field: (low, high)}`` absolute bounds (default a tenth to ten times the start).
    gate : {"robust", "stable"}
        Reject unstable and fragile candidates, or only unstable ones.  When the designed
        gains are fragile themselves, the robust gate rejects candidates more fragile than
        the design (:mod:`experiments.tuning.gate`), a ``start`` of the user's included.
    conditions : FlightConditions, optional
        Sensing and disturbances (default realistic sensing, the lab arena).
    controller_options : mapping, optional
        Other options of the controller's factory (e.g. ``{"feedforward": "yaw"}``).
    workers : int, optional
        Local Dask workers of the black-box method (default the cores; 1: in this process).
    scheduler : str, optional
        An existing Dask scheduler for the black-box method.
    seed : int
        Seed of the black-box sampler.
    start : mapping, optional
        Gain fields replacing the designed gains at the start (e.g. a ``--gains`` file's
        object); the search is relative to them.
    iterations : int, optional
        Most iterations of the gradient method (default: as the budget allows).

    Returns
    -------
    TuneResult
    """
    from experiments.registry import controller as controller_entry
    from experiments.registry import robot as robot_entry

    robot_entry(robot)
    entry = controller_entry(controller)
    if method not in METHODS:
        raise InvalidInput(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
    check_gate(gate)
    options = dict(controller_options or {})
    if "gains" in options:
        raise InvalidInput("controller_options: pass the starting gains through the "
                           "registry's defaults, not 'gains'")
    setup = TuneSetup(robot=robot, controller=controller,
                      options=tuple(sorted(options.items())),
                      conditions=conditions or FlightConditions(),
                      objective=objective or TuneObjective(),
                      start=_start_fields(start))
    train = resolve_paths(paths, "paths", entry.tracks_yaw)
    test = resolve_paths(held_out, "held_out", entry.tracks_yaw)
    seeds = _seeds(seeds)
    try:
        nominal = setup.with_gains({})
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"start: {exc}") from None

    space = gain_space(nominal, setup.with_gains, parameters, bounds)
    evaluations = check_budget(budget, len(train) * len(seeds))
    start = space.gains(np.zeros(space.dim))
    robot_obj = setup.robot_object()
    start_verdict = stability_verdict(robot_obj, setup.with_gains(start))
    # the published design is the robust gate's reference when it is fragile itself (gate.py)
    design = (start_verdict if not setup.start else
              stability_verdict(robot_obj, dataclasses.replace(setup, start=()).with_gains({})))
    reference = design if (design.stable and design.fragile and gate == "robust") else None
    if not start_verdict.passes(gate, reference):
        raise InvalidInput(f"the starting gains fail the stability gate ({gate}): "
                           f"{start_verdict.describe()}; start from gains that pass it"
                           + (", or use gate='stable'" if start_verdict.stable else ""))
    if method == "gradient":
        if iterations is not None and (isinstance(iterations, bool) or not isinstance(
                iterations, int) or iterations < 1):
            raise InvalidInput(f"iterations: must be a whole number >= 1, got {iterations!r}")
        rec = run_gradient(setup, space, train, seeds, evaluations, gate, iterations,
                           reference=reference)
    else:
        rec = run_bayes(setup, space, train, seeds, evaluations, gate, workers=workers,
                        scheduler=scheduler, seed=seed, reference=reference)
    z = rec.best_z if rec.best_z is not None else np.zeros(space.dim)
    tuned = space.gains(z)
    verdict = stability_verdict(robot_obj, setup.with_gains(tuned))
    return TuneResult(
        robot=robot, controller=controller, method=method, gains=tuned, start=start,
        history=tuple(rec.points), train=_scores(setup, start, tuned, train, seeds),
        held_out=_scores(setup, start, tuned, test, seeds) if test else None,
        verdict=verdict, gate=gate, reference=reference, flights=rec.flights,
        seconds=rec.points[-1].seconds if rec.points else 0.0)
