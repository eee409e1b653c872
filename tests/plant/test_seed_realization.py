"""A seed fixes the realization: a longer flight starts exactly like a shorter one (issue 27, M1).

The noise (sensor noise, random torque, random vertical force) is drawn per fixed block of time,
each block from its own ``SeedSequence``; drawn whole per flight, the first 2 s of a 2-s and a 4-s
arena hover differed by centimetres.
"""

from __future__ import annotations

import numpy as np
import pytest

import controllers
import plant
from plant._flight_inputs import NOISE_BLOCK_SECONDS, flight_noise
from trajgen import references

BEE = plant.bee_plus_plus()
HOVER = references.hover((0.0, 0.0, 0.1))


def _same_start(short, long):
    n = short.t.size
    assert long.t.size > n
    for name in ("t", "position", "velocity", "quaternion", "angular_velocity", "command"):
        assert np.array_equal(getattr(short, name), getattr(long, name)[:n]), name


@pytest.mark.integration
def test_a_longer_flight_starts_exactly_like_the_shorter_one():
    ctrl = controllers.BeeCascaded(BEE)
    arena = BEE.arena
    assert max(arena.random_torque_std) > 0  # the random disturbance is part of the realization
    short = plant.simulate(BEE, ctrl, HOVER, 2.0, seed=0, disturbances=arena, compile=False)
    long = plant.simulate(BEE, ctrl, HOVER, 4.0, seed=0, disturbances=arena, compile=False)
    _same_start(short, long)
    other = plant.simulate(BEE, ctrl, HOVER, 2.0, seed=1, disturbances=arena, compile=False)
    assert not np.array_equal(other.position, short.position)  # the seed still matters


def test_simulate_batch_keeps_the_realization_of_each_seed():
    ctrl = controllers.BeeCascaded(BEE)
    short = plant.simulate_batch(BEE, ctrl, HOVER, 0.3, seeds=[3, 4], disturbances=BEE.arena,
                                 compile=False)
    long = plant.simulate_batch(BEE, ctrl, HOVER, 0.55, seeds=[3, 4], disturbances=BEE.arena,
                                compile=False)
    for a, b in zip(short, long, strict=True):
        _same_start(a, b)


@pytest.mark.parametrize("rate", [2000.0, 10000.0, 333.0])
def test_noise_columns_do_not_depend_on_the_number_of_steps(rate):
    per_block = round(rate * NOISE_BLOCK_SECONDS)
    steps = [1, per_block - 1, per_block, per_block + 1, 3 * per_block + 7]
    longest = flight_noise(5, rate, max(steps))
    for n in steps:
        assert np.array_equal(flight_noise(5, rate, n), longest[:, :n])
    # independent standard normals: blocks are not copies of one another
    assert not np.array_equal(longest[:, :per_block], longest[:, per_block:2 * per_block])
    assert abs(longest.mean()) < 0.05 and abs(longest.std() - 1) < 0.05
