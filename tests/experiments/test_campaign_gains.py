"""A campaign flies the gains it is given (``campaign(gains=...)``, ``sweep --gains``): set
values and ``gain.<field>`` factors are two routes to the same controller, and a resumed
campaign refuses other gains."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.campaigns import campaign
from experiments.flights import nominal_controller
from microflight import InvalidInput

COMMON = dict(robot="bee++", controller="cascaded", level=0.8, samples=2, seed=4, workers=1,
              figure=False)


def test_set_gains_fly_as_the_same_factor_on_the_designed_gains(tmp_path):
    kp = np.asarray(nominal_controller("bee++", "cascaded").gains.kp, dtype=float)
    by_value = campaign("hover", gains={"kp": (1.7 * kp).tolist()}, **COMMON)
    by_factor = campaign("hover", grid={"gain.kp": [1.7]}, **COMMON)
    designed = campaign("hover", **COMMON)
    cols = ["rms_position", "max_position", "crashed"]
    assert np.allclose(by_value[cols].to_numpy(float), by_factor[cols].to_numpy(float),
                       rtol=1e-9, atol=0.0)
    assert not np.allclose(by_value["rms_position"], designed["rms_position"], rtol=1e-6)


def test_the_gains_are_recorded_and_resume_refuses_others(tmp_path):
    out = tmp_path / "c"
    campaign("hover", gains={"kq": [2.0, 2.0, 1.0]}, out=out, **COMMON)
    record = json.loads((out / "campaign.json").read_text())
    assert record["gains"] == {"kq": [2.0, 2.0, 1.0]}
    with pytest.raises(InvalidInput):
        campaign("hover", gains={"kq": [3.0, 3.0, 1.0]}, out=out, resume=True, **COMMON)
    again = campaign("hover", gains={"kq": [2.0, 2.0, 1.0]}, out=out, resume=True, **COMMON)
    assert len(again) == COMMON["samples"]


def test_a_gain_the_controller_does_not_have_is_named():
    with pytest.raises(InvalidInput, match="k_nope"):
        campaign("hover", gains={"k_nope": 1.0}, **COMMON)
