"""The Bee++'s trim offsets: the wrench they add, that zero offsets change nothing, and
that the cascaded controller's integral action holds position against them."""

from __future__ import annotations

import numpy as np
import pytest

import plant
from microflight import MicroflightError
from trajgen import references

TAU_O = (2.0e-7, -1.5e-7, 8e-8)
EPS = (0.03, -0.02)


def test_offsets_add_tau_o_and_tilt_the_thrust_as_eq_13():
    bare = plant.bee_plus_plus()
    trimmed = plant.bee_plus_plus(torque_offset=TAU_O, misalignment=EPS)
    u = np.array([bare.hover_thrust, 1e-7, -2e-7, 5e-8])
    f0, t0, *_ = bare.actuator_function()(u, np.zeros(0))
    f1, t1, *_ = trimmed.actuator_function()(u, np.zeros(0))
    f0, t0, f1, t1 = (np.array(v).ravel() for v in (f0, t0, f1, t1))
    assert t1 - t0 == pytest.approx(TAU_O, rel=1e-9)
    # eq. (13): the thrust along b3 + eps_x b1 - eps_y b2
    assert f1 - f0 == pytest.approx([EPS[0] * f0[2], -EPS[1] * f0[2], 0.0], rel=1e-9)


def test_ranges_of_the_offsets_are_ordered_and_positive():
    for lo, hi in (*plant.parameters.BEE_TORQUE_OFFSET_RANGE,
                   *plant.parameters.BEE_MISALIGNMENT_RANGE):
        assert 0 < lo < hi


def test_bad_offsets_name_the_field():
    with pytest.raises(MicroflightError, match="misalignment"):
        plant.bee_plus_plus(misalignment=(0.1,))


@pytest.mark.integration
def test_integral_action_holds_the_set_point_against_the_offsets():
    from experiments.flights import nominal_controller

    ctrl = nominal_controller("bee++", "cascaded")
    bee = plant.bee_plus_plus(torque_offset=TAU_O, misalignment=EPS)
    log = plant.simulate(bee, ctrl, references.hover((0, 0, 0.15)), 4.0, sensing="ideal",
                         disturbances=plant.Disturbances(), seed=0, compile=False)
    assert not log.crashed, log.crash_reason
    late = log.t > 3.0
    err = np.abs(log.position_error[late])
    assert np.max(err) < 2e-3  # m
    # the thrust is held vertical, so the body leans against the misalignment: the lateral
    # part m g [eps_x, -eps_y] (body) is cancelled by a pitch of -eps_x and a roll of -eps_y
    roll, pitch = np.mean(log.euler[late, 0]), np.mean(log.euler[late, 1])
    assert pitch == pytest.approx(-EPS[0], abs=3e-3)
    assert roll == pytest.approx(-EPS[1], abs=3e-3)


def test_clipped_allocation_clips_eq_11_wing_by_wing_and_loses_thrust():
    from plant.bee import direct_actuator_mapping

    pri = plant.bee_plus_plus()
    clip = plant.bee_plus_plus(allocation="clipped")
    inside = np.array([pri.hover_thrust, 2e-7, -1e-7, 1e-7])
    assert np.allclose(pri.wing_forces(inside)[0], clip.wing_forces(inside)[0], rtol=1e-12)
    big_yaw = np.array([pri.hover_thrust, 0.0, 0.0, 3e-6])
    g11 = np.array(direct_actuator_mapping(big_yaw, pri.k_f, pri.beta, pri.d1, pri.d2,
                                           pri.d3)).ravel()
    F_clip, sat = clip.wing_forces(big_yaw)
    assert sat
    assert F_clip == pytest.approx(np.clip(g11, 0, 1) * clip.wing_force_max, rel=1e-12)
    # prioritized keeps the thrust (yaw last); clipping does not
    thrust = [float(np.sum(r.wing_forces(big_yaw)[0]) * np.cos(r.beta)) for r in (pri, clip)]
    assert thrust[0] == pytest.approx(pri.hover_thrust, rel=1e-9)
    assert abs(thrust[1] - pri.hover_thrust) > 0.05 * pri.hover_thrust
    with pytest.raises(MicroflightError, match="allocation"):
        plant.bee_plus_plus(allocation="best")
