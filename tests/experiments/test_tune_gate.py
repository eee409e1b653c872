"""The robust gate relative to a fragile published design: the RoboBee adaptive designs keep a
delay margin under half the 12-ms mocap latency, so the gate's own bounds would refuse the very
gains the paper flew; their candidates may instead be no more fragile than the design."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.conditions import FlightConditions
from experiments.paths import Path as FlightPath
from experiments.tuning import TuneSetup, tune
from experiments.tuning.gate import (
    MIN_DELAY_FRACTION,
    MIN_PHASE_MARGIN,
    StabilityVerdict,
    stability_verdict,
)
from microflight import InvalidInput
from trajgen import references

LATENCY = 0.012


def _verdict(pm: float, dm: float, stable: bool = True) -> StabilityVerdict:
    fragile = pm < MIN_PHASE_MARGIN or dm < MIN_DELAY_FRACTION * LATENCY
    return StabilityVerdict(stable, fragile, 0.99, pm, dm, LATENCY)


def test_a_fragile_reference_relaxes_each_bound_to_the_designs_own_margin():
    design = _verdict(26.9, 0.005)                      # delay margin 5 ms < 6 ms: fragile
    assert design.fragile and not design.passes("robust")
    assert design.passes("robust", design)
    assert _verdict(30.0, 0.0055).passes("robust", design)     # no worse than the design
    assert not _verdict(30.0, 0.0045).passes("robust", design)  # less delay margin
    assert not _verdict(15.0, 0.007).passes("robust", design)   # PM under both 20 and 26.9
    assert not _verdict(40.0, 0.007, stable=False).passes("robust", design)
    # a reference that is not fragile relaxes nothing; the stable gate ignores margins
    assert not _verdict(30.0, 0.0055).passes("robust", _verdict(40.0, 0.01))
    assert _verdict(5.0, 0.001).passes("stable")


@pytest.mark.integration
def test_robobee_adaptive_design_tunes_under_the_robust_gate_no_more_fragile_than_it():
    setup = TuneSetup("robobee", "adaptive", conditions=FlightConditions(disturbances="none"))
    design = stability_verdict(setup.robot_object(), setup.with_gains({}))
    assert design.stable and design.fragile  # the premise: the published design is fragile
    path = FlightPath(references.infinity(), 0.3, 0.0, 0.3)
    res = tune("robobee", "adaptive", [path], parameters=["lam"], budget=3, seeds=(0,),
               conditions=FlightConditions(disturbances="none"))
    assert res.reference == design
    assert res.verdict.delay_margin >= min(MIN_DELAY_FRACTION * LATENCY,
                                           design.delay_margin) - 1e-12
    assert res.verdict.phase_margin >= min(MIN_PHASE_MARGIN, design.phase_margin) - 1e-9
    assert "no more fragile than the design" in res.table()
    assert math.isfinite(res.train.value)


@pytest.mark.integration
def test_a_users_start_is_judged_against_the_design_not_against_itself():
    design = TuneSetup("robobee", "adaptive").make().gains
    path = FlightPath(references.infinity(), 0.2, 0.0, 0.2)
    quiet = FlightConditions(disturbances="none")
    # the design itself, given as a start, passes; doubling lam (delay margin 5.0 -> 2.2 ms)
    # is more fragile than the design and is refused
    same = tune("robobee", "adaptive", [path], parameters=["k_tau"], budget=1, seeds=(0,),
                start={"lam": np.asarray(design.lam).tolist()}, conditions=quiet)
    assert same.reference is not None
    with pytest.raises(InvalidInput, match="fail the stability gate"):
        tune("robobee", "adaptive", [path], parameters=["k_tau"], budget=1, seeds=(0,),
             start={"lam": (2.0 * np.asarray(design.lam)).tolist()}, conditions=quiet)
