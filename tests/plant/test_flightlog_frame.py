"""``FlightLog.to_frame()``: one row per sample, named columns with units (issue 27, L17)."""

from __future__ import annotations

import numpy as np
import pandas as pd

import controllers
import plant
from trajgen import references

BEE = plant.bee_plus_plus()


def test_to_frame_is_one_row_per_sample_with_named_columns_and_units(tmp_path):
    log = plant.simulate(BEE, controllers.BeeCascaded(BEE), references.hover((0, 0, 0.1)), 0.05,
                         seed=1, compile=False)
    frame = log.to_frame()
    assert isinstance(frame, pd.DataFrame) and len(frame) == log.t.size
    np.testing.assert_array_equal(frame["t"], log.t)
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(frame[f"p_{axis}"], log.position[:, k])
        np.testing.assert_array_equal(frame[f"v_{axis}"], log.velocity[:, k])
        np.testing.assert_array_equal(frame[f"p_ref_{axis}"], log.reference_position[:, k])
    np.testing.assert_array_equal(frame[["q_w", "q_x", "q_y", "q_z"]], log.quaternion)
    np.testing.assert_array_equal(frame["euler_yaw"], log.euler[:, 2])
    np.testing.assert_array_equal(frame["u_f"], log.command[:, 0])
    units = frame.attrs["units"]
    assert set(units) == set(frame.columns)
    assert (units["t"], units["p_x"], units["v_z"], units["omega_1"], units["euler_roll"],
            units["u_f"], units["u_tau2"], units["torque_3"]) == ("s", "m", "m/s", "rad/s", "rad",
                                                                  "N", "N m", "N m")
    assert frame.attrs["crashed"] is False and frame.attrs["robot"] == log.robot_name
    # the CSV is the same table
    csv = pd.read_csv(log.to_csv(tmp_path / "f.csv"))
    assert list(csv.columns) == list(frame.columns)
    np.testing.assert_allclose(csv.to_numpy(), frame.to_numpy(), rtol=1e-15, atol=0)
