"""The random vertical force of ``plant.Disturbances``: its statistics against the
Gauss-Markov process it is defined as, and that with it off every flight is unchanged."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import plant
from microflight import MicroflightError
from plant.signals import REF_DIM
from trajgen import references

BEE = plant.bee_plus_plus()


class _Hold:
    """Open loop: the hover thrust, no torque."""

    n_state = 0
    rate = 2000.0
    name = "Hold"

    def __init__(self):
        y, r, xc = ca.SX.sym("y", 16), ca.SX.sym("r", REF_DIM), ca.SX.sym("xc", 0)
        self._f = ca.Function("step", [xc, y, r], [xc, ca.DM([BEE.hover_thrust, 0, 0, 0])])

    def step_function(self):
        return self._f

    def initial_state(self, y0, r0):
        return np.zeros(0)


@pytest.mark.integration
def test_vertical_force_is_a_gauss_markov_process_on_n3_only():
    # Pooled over 4 seeds x 200 correlation times: the estimates' spread is a few times under
    # the tolerances whatever the realization (one 20-correlation-time flight was not).
    sd, tc = 2e-4, 0.005  # N, s
    d = plant.Disturbances(random_vertical_force_std=sd, random_torque_time=tc, parasitic=False)
    logs = plant.simulate_batch(BEE, _Hold(), references.hover((0, 0, 0.5)), 1.0,
                                seeds=[5, 6, 7, 8], sensing="ideal", disturbances=d, arena=1e6,
                                compile=False, initial_attitude=(0, 0, 0))
    lag = int(round(tc / (logs[0].t[1] - logs[0].t[0])))
    forces, pairs = [], []
    for log in logs:
        assert not log.crashed, log.crash_reason
        # Level, hover thrust = weight: the vertical acceleration is f_z / m, sample by sample.
        f = BEE.mass * np.diff(log.velocity[:, 2]) / np.diff(log.t)
        assert np.all(np.abs(log.velocity[:, 0:2]) < 1e-12)
        f = f[100:]  # the force starts at zero: 20 correlation times to become stationary
        forces.append(f)
        pairs.append(np.column_stack([f[:-lag], f[lag:]]))
    assert np.std(np.concatenate(forces)) == pytest.approx(sd, rel=0.15)
    pair = np.vstack(pairs)
    assert np.corrcoef(pair[:, 0], pair[:, 1])[0, 1] == pytest.approx(np.exp(-1), abs=0.12)


def test_off_by_default_and_zero_equals_off_bit_for_bit():
    from controllers import BeeCascaded

    ctrl = BeeCascaded(BEE)
    ref = references.hover((0, 0, 0.15))
    torque = plant.Disturbances(random_torque_std=(3e-7, 3e-7, 1e-7))
    a = plant.simulate(BEE, ctrl, ref, 0.5, seed=2, disturbances=torque, compile=False)
    b = plant.simulate(BEE, ctrl, ref, 0.5, seed=2, compile=False,
                       disturbances=plant.Disturbances(random_torque_std=(3e-7, 3e-7, 1e-7),
                                                       random_vertical_force_std=0.0))
    c = plant.simulate(BEE, ctrl, ref, 0.5, seed=2, compile=False,
                       disturbances=plant.Disturbances(random_torque_std=(3e-7, 3e-7, 1e-7),
                                                       random_vertical_force_std=2e-4))
    assert plant.Disturbances().random_vertical_force_std == 0.0
    assert np.array_equal(a.position, b.position)
    # the vertical force moves the altitude, and leaves the random torque's stream alone
    assert np.array_equal(a.disturbance_torque, c.disturbance_torque)
    assert np.std(c.position[:, 2] - a.position[:, 2]) > 1e-5


@pytest.mark.parametrize("bad", [-1e-4, float("nan"), "x"])
def test_bad_vertical_std_names_the_field(bad):
    with pytest.raises(MicroflightError, match="random_vertical_force_std"):
        plant.Disturbances(random_vertical_force_std=bad)
