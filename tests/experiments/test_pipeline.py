"""The one flight pipeline (:mod:`experiments.pipeline`): the spec travels, the robot changes in
one place, the campaign table's columns are the summary's fields, and the library (not the CLI)
holds the campaign's rules and its text."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from experiments.conditions import FlightConditions
from experiments.pipeline import FlightSpec, FlightSummary, apply_parameters
from experiments.registry import make_robot
from microflight import InvalidInput


def test_apply_parameters_sets_then_scales_each_kind_of_field():
    bee = make_robot("bee++")
    changed = apply_parameters(bee, (("mass", 2e-4), ("latency", 0.007)),
                               (("mass", 1.5), ("inertia", 1.1), ("position_noise", 2.0)))
    assert changed.mass == pytest.approx(3e-4, rel=1e-15)  # set, then the factor on the set value
    np.testing.assert_allclose(changed.inertia, 1.1 * np.asarray(bee.inertia), rtol=1e-15)
    assert changed.sensing.latency == 0.007  # a set value is the very number given
    assert changed.sensing.position_noise == pytest.approx(2.0 * bee.sensing.position_noise)
    assert bee.mass != changed.mass and bee.sensing.latency != 0.007  # the nominal one is kept
    assert apply_parameters(bee) is bee


@pytest.mark.parametrize("parameters, perturbation, named", [
    ((("nonsense", 1.0),), (), "nonsense"),
    ((("inertia", 1e-9),), (), "inertia"),          # an array is scaled, not set
    ((), (("disturbance", 2.0),), "disturbance"),  # the arena's, not the robot's
])
def test_apply_parameters_refuses_what_is_no_robot_parameter(parameters, perturbation, named):
    with pytest.raises(InvalidInput, match=named):
        apply_parameters(make_robot("bee++"), parameters, perturbation)


def test_flight_spec_is_frozen_and_travels_whole():
    spec = FlightSpec("bee++", "cascaded", "infinity", 1.0, seed=7,
                      conditions=FlightConditions("ideal", "none"), duration=2.0,
                      parameters=(("mass", 1e-4),), perturbation=(("inertia", 1.05),),
                      gains=(("kq", (1.0, 2.0, 3.0)),), wind=(0.1, 0.0, 0.0))
    back = pickle.loads(pickle.dumps(spec))
    assert back == spec and hash(back) == hash(spec)
    assert back.conditions == FlightConditions("ideal", "none")  # no string round trip
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.seed = 8  # type: ignore[misc]


def test_campaign_table_columns_are_the_summarys_fields():
    from experiments.campaigns.spec import make_spec
    from experiments.campaigns.table import schema

    spec = make_spec(robot="bee++", controller="cascaded", path="hover", level=1.0,
                     duration=None, grid={"mass": [1e-4]}, vary={"inertia": 0.1}, samples=1,
                     seed=0)
    names = schema(spec).names
    summary_fields = [f.name for f in dataclasses.fields(FlightSummary)][1:]
    assert names[-len(summary_fields):] == summary_fields
    assert "mass" in names and "inertia_factor" in names
    flight = spec.flights()[0]
    row = FlightSummary(flight, rms_position=0.01, crashed=True, crash_reason="r",
                        rms_position_until_crash=0.02, flight_time=0.7).row()
    assert list(row) == names  # one row has exactly the table's columns, in order
    back = FlightSummary.from_row(row, flight)
    assert back.as_dict() == FlightSummary(flight, rms_position=0.01, crashed=True,
                                           crash_reason="r", rms_position_until_crash=0.02,
                                           flight_time=0.7).as_dict()


def test_campaign_refuses_a_yaw_family_with_a_yaw_free_controller():
    """The rule is the library's: ``campaign()`` refuses before flying, naming the controller."""
    from experiments.campaigns import campaign

    with pytest.raises(InvalidInput, match="controller adaptive"):
        campaign("yaw_sine", robot="robobee", controller="adaptive", samples=1, workers=1)


def test_point_table_gives_each_grid_points_median_from_its_rows():
    """``SweepResult.point_table()`` (what ``microflight sweep --grid`` prints) against the
    campaign's own rows grouped by grid point (pandas, a second route to the same numbers)."""
    from experiments.campaigns import campaign
    from experiments.sweep import SweepResult

    masses = [0.9 * make_robot("bee++").mass, 1.1 * make_robot("bee++").mass]
    frame = campaign("hover", level=1.0, grid={"mass": masses}, samples=3, seed=1, workers=1,
                     conditions=FlightConditions("ideal", "lab"))
    text = SweepResult.of_campaign(frame).point_table().splitlines()
    assert "mass (mg)" in text[0] and "flights" in text[0]
    assert len(text) == 1 + len(masses)
    for line, mass in zip(text[1:], masses, strict=True):
        part = frame[np.isclose(frame["mass"], mass, rtol=0, atol=1e-15)]
        assert len(part) == 3
        cells = line.split()
        assert float(cells[0]) == pytest.approx(mass * 1e6, rel=1e-5)  # shown in mg
        assert int(cells[1]) == 3
        assert float(cells[2]) == pytest.approx(100 * part["crashed"].mean(), abs=0.05)
        flown = part.loc[~part["crashed"], "rms_position"]
        p50 = 100 * float(np.median(flown)) if len(flown) else math.nan
        assert float(cells[3]) == pytest.approx(p50, abs=5e-4)  # cm, 3 decimals
