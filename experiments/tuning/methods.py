"""The two tuners, on the same objective, box and budget (counted in flights).

* ``"gradient"``: L-BFGS-B (SciPy) on the log factors of the gains, with their box as its
  bounds, fed the objective's exact gradient (reverse mode through every flight,
  :func:`plant.flight_gradient`).  A candidate the stability gate rejects is not flown; it gets
  a value far above the start's and a zero gradient, so the line search backs off towards the
  gains it came from (the gate's region acts as a barrier).
* ``"bayes"``: Optuna's tree-structured Parzen estimator (multivariate, seeded) on the same box,
  the start enqueued as its first trial, trials asked in batches of one per worker and flown as
  Dask tasks on :func:`experiments.engine.run_tasks` (a local cluster by default, an existing
  scheduler to go further); the gate runs in the task, before the flights.

Both record every candidate in the same history and stop when the next evaluation would exceed
the budget.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from experiments.paths import Path
from experiments.tuning.evaluate import Evaluation, TuneSetup, fly_candidate
from experiments.tuning.gate import StabilityVerdict, stability_verdict
from experiments.tuning.space import GainSpace

__all__ = ["HistoryPoint", "METHODS", "run_bayes", "run_gradient"]

#: The tuning methods.
METHODS = ("gradient", "bayes")


@dataclass(frozen=True)
class HistoryPoint:
    """One candidate a tuner tried.

    Attributes
    ----------
    flights : int
        Flights flown so far, this candidate's included.
    value : float
        Its training objective (NaN if the gate rejected it).
    rms_position : float
        Its mean training RMS position error (m; NaN if rejected or all crashed).
    best : float
        The best objective among accepted candidates so far.
    verdict : str
        The gate's one-line verdict.
    accepted : bool
        Whether the gate let it fly.
    z : tuple of float
        The candidate (log factors).
    seconds : float
        Wall time since the tuner started.
    """

    flights: int
    value: float
    rms_position: float
    best: float
    verdict: str
    accepted: bool
    z: tuple[float, ...]
    seconds: float


class _Recorder:
    def __init__(self) -> None:
        self.points: list[HistoryPoint] = []
        self.flights = 0
        self.best = math.inf
        self.best_z: np.ndarray | None = None
        self.t0 = time.perf_counter()

    def add(self, z, verdict: StabilityVerdict, accepted: bool, ev: Evaluation | None) -> None:
        if ev is not None:
            self.flights += ev.flights
            if ev.value < self.best:
                self.best, self.best_z = ev.value, np.asarray(z, dtype=float).copy()
        self.points.append(HistoryPoint(
            flights=self.flights, value=ev.value if ev else math.nan,
            rms_position=ev.rms_position if ev else math.nan, best=self.best,
            verdict=verdict.describe(), accepted=accepted,
            z=tuple(float(v) for v in np.ravel(z)), seconds=time.perf_counter() - self.t0))


def run_gradient(setup: TuneSetup, space: GainSpace, paths: Sequence[Path],
                 seeds: Sequence[int], evaluations: int, gate: str,
                 iterations: int | None = None, *,
                 reference: StabilityVerdict | None = None) -> _Recorder:
    """L-BFGS-B with exact gradients (module docstring).

    Parameters
    ----------
    setup : TuneSetup
        What is tuned.
    space : GainSpace
        The tuned gains and their bounds.
    paths : sequence of experiments.paths.Path
        The training paths.
    seeds : sequence of int
        The seeds (the same for every candidate).
    evaluations : int
        Most candidates flown.
    gate : str
        ``"robust"`` or ``"stable"`` (:data:`~experiments.tuning.gate.GATES`).
    iterations : int or None
        Most iterations (default as many as evaluations).
    reference : StabilityVerdict or None
        As for :meth:`StabilityVerdict.passes`.
    """
    from scipy.optimize import minimize

    rec = _Recorder()
    robot = setup.robot_object()
    seen: dict[bytes, tuple[float, np.ndarray]] = {}
    penalty = [math.inf]

    class _Spent(Exception):
        pass

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        z = np.clip(np.asarray(z, dtype=float), space.lower, space.upper)
        key = z.tobytes()
        if key in seen:
            return seen[key]
        gains = space.gains(z)
        verdict = stability_verdict(robot, setup.with_gains(gains))
        if not verdict.passes(gate, reference):
            rec.add(z, verdict, False, None)
            seen[key] = (penalty[0], np.zeros_like(z))
            return seen[key]
        if sum(p.accepted for p in rec.points) >= evaluations:
            raise _Spent
        ev = fly_candidate(setup, gains, paths, seeds, gradient=True)
        rec.add(z, verdict, True, ev)
        if not math.isfinite(penalty[0]):
            penalty[0] = 10.0 * abs(ev.value) + 100.0
        seen[key] = (ev.value, space.gradient(z, ev.gradient))
        return seen[key]

    z0 = np.zeros(space.dim)
    try:
        minimize(fun, z0, jac=True, method="L-BFGS-B",
                 bounds=list(zip(space.lower, space.upper, strict=True)),
                 options=dict(maxfun=10 * evaluations, maxiter=iterations or evaluations,
                              ftol=1e-9,
                              gtol=1e-9))
    except _Spent:
        pass
    return rec


def _bayes_task(item: tuple) -> tuple[StabilityVerdict, Evaluation | None]:
    """A Dask task: gate, then fly one trial on every path and seed."""
    setup, gains, paths, seeds, gate, reference = item
    verdict = stability_verdict(setup.robot_object(), setup.with_gains(gains))
    if not verdict.passes(gate, reference):
        return verdict, None
    return verdict, fly_candidate(setup, gains, paths, seeds)


def run_bayes(setup: TuneSetup, space: GainSpace, paths: Sequence[Path], seeds: Sequence[int],
              evaluations: int, gate: str, *, workers: int | None = None,
              scheduler: str | None = None, seed: int = 0,
              reference: StabilityVerdict | None = None) -> _Recorder:
    """Optuna TPE with trials flown on the Dask engine (module docstring).

    Parameters
    ----------
    setup : TuneSetup
        What is tuned.
    space : GainSpace
        The tuned gains and their bounds.
    paths : sequence of experiments.paths.Path
        The training paths.
    seeds : sequence of int
        The seeds (the same for every candidate).
    evaluations : int
        Most candidates flown.
    gate : str
        ``"robust"`` or ``"stable"`` (:data:`~experiments.tuning.gate.GATES`).
    workers : int or None
        Local worker processes (``None``: the local cores).
    scheduler : str or None
        A Dask scheduler's address instead of local workers.
    seed : int
        The sampler's seed.
    reference : StabilityVerdict or None
        As for :meth:`StabilityVerdict.passes`.
    """
    import logging

    import optuna

    from experiments.engine import check_workers, client_for, run_tasks

    optuna.logging.set_verbosity(logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    names = [f"z{i}" for i in range(space.dim)]
    study.enqueue_trial(dict.fromkeys(names, 0.0))
    rec = _Recorder()
    penalty = [math.inf]
    local = 1 if scheduler is not None else check_workers(workers)

    def ask_batch(k: int):
        trials = [study.ask() for _ in range(k)]
        zs = [np.array([t.suggest_float(nm, lo, hi) for nm, lo, hi in
                        zip(names, space.lower, space.upper, strict=True)]) for t in trials]
        return trials, zs

    def tell(trial, z, verdict, ev) -> None:
        accepted = ev is not None
        rec.add(z, verdict, accepted, ev)
        if accepted:
            if not math.isfinite(penalty[0]):
                penalty[0] = 10.0 * abs(ev.value) + 100.0
            study.tell(trial, ev.value)
        else:
            study.tell(trial, penalty[0] if math.isfinite(penalty[0]) else 1e6)

    def flown() -> int:
        return sum(p.accepted for p in rec.points)

    batch = 1

    def loop(run) -> None:
        while flown() < evaluations:
            trials, zs = ask_batch(min(batch, evaluations - flown()))
            items = [(setup, space.gains(z), tuple(paths), tuple(seeds), gate, reference)
                     for z in zs]
            results = run(items)
            for trial, z, (verdict, ev) in zip(trials, zs, results, strict=True):
                tell(trial, z, verdict, ev)

    if scheduler is None and local == 1:
        loop(lambda items: [_bayes_task(it) for it in items])
        return rec
    with client_for(local, scheduler) as client:
        batch = max(1, len(client.scheduler_info().get("workers", {})))

        def on_cluster(items):
            out: list = [None] * len(items)
            for i, res, err in run_tasks(_bayes_task, items, client=client, label="trials",
                                         key_prefix="microflight-tune"):
                if err is not None:
                    raise err
                out[i] = res
            return out

        loop(on_cluster)
    return rec
