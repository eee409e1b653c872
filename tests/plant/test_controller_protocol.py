"""The controller protocol's derived parts (issue 27, M2): a controller written as README
"Bring your own controller" and notebook 05 say exports to C without an
``initial_state_function()`` when one can be derived (``n_state == 0``, or an ``initial_state``
that accepts CasADi symbols)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import controllers
import plant
from microflight import InvalidInput
from plant import signals as sg

ROBOT = plant.bee_plus_plus()


class _AltitudePD:
    """Notebook 05's shape: name, rate, n_state, initial_state, step_function -- nothing else."""

    name, n_state = "AltitudePD", 0

    def __init__(self, robot):
        self.robot, self.rate = robot, float(robot.controller_rate)

    def initial_state(self, y0, r0):
        return np.zeros(0)

    def step_function(self):
        xc, y, r = ca.SX.sym("xc", 0), ca.SX.sym("y", sg.MEAS_DIM), ca.SX.sym("r", sg.REF_DIM)
        e = r[sg.REF_POS] - y[sg.MEAS_POS]
        f = self.robot.mass * (sg.GRAVITY + 40.0 * e[2] - 9.0 * y[sg.MEAS_VEL][2])
        u = ca.vertcat(f, -1e-7 * y[sg.MEAS_OMEGA])
        return ca.Function("step", [xc, y, r], [xc, u], ["xc", "y", "r"], ["xc_next", "u"])


class _Integrating(_AltitudePD):
    """A state that starts at the initial position error (traceable: indexing and arithmetic)."""

    n_state = 3

    def initial_state(self, y0, r0):
        return 0.5 * (r0[0:3] - y0[0:3])

    def step_function(self):
        xc, y, r = ca.SX.sym("xc", 3), ca.SX.sym("y", sg.MEAS_DIM), ca.SX.sym("r", sg.REF_DIM)
        u = super().step_function()(ca.SX(0, 1), y, r)[1]
        return ca.Function("step", [xc, y, r], [xc + 1e-3 * (r[0:3] - y[0:3]), u])


class _Numeric(_Integrating):
    """Converts to numbers first: cannot be traced."""

    def initial_state(self, y0, r0):
        return 0.5 * (np.asarray(r0, float)[0:3] - np.asarray(y0, float)[0:3])


class _Lying(_Integrating):
    """Traces to a constant while its numbers depend on the measurement."""

    def initial_state(self, y0, r0):
        if isinstance(y0, ca.SX):
            return np.zeros(3)
        return np.asarray(y0, float)[0:3]


def test_a_stateless_controller_of_the_protocol_exports(tmp_path):
    ctrl = _AltitudePD(ROBOT)
    assert isinstance(ctrl, plant.Controller) and not hasattr(ctrl, "initial_state_function")
    exported = controllers.export_c(ctrl, tmp_path / "pd", name="alt_pd")
    assert exported.n_state == 0
    assert "alt_pd_initial_state" in exported.header.read_text()


def test_a_traceable_initial_state_is_derived_and_checked(tmp_path):
    ctrl = _Integrating(ROBOT)
    f = plant.initial_state_function(ctrl)
    rng = np.random.default_rng(1)
    for _ in range(5):
        y, r = rng.normal(size=sg.MEAS_DIM), rng.normal(size=sg.REF_DIM)
        np.testing.assert_allclose(np.asarray(f(y, r)).ravel(), 0.5 * (r[0:3] - y[0:3]),
                                   rtol=1e-14)
    assert controllers.export_c(ctrl, tmp_path / "i", name="integ").n_state == 3


@pytest.mark.parametrize("cls, why", [(_Numeric, "does not accept CasADi symbols"),
                                      (_Lying, "gives other numbers")])
def test_an_initial_state_that_cannot_be_derived_is_refused_in_one_line(tmp_path, cls, why):
    with pytest.raises(InvalidInput, match="initial_state_function") as err:
        controllers.export_c(cls(ROBOT), tmp_path / "x", name="x")
    assert why in str(err.value) and "\n" not in str(err.value)


def test_a_controller_own_initial_state_function_is_used():
    ctrl = controllers.BeeCascaded(ROBOT)
    assert plant.initial_state_function(ctrl) is not None
    y0 = np.zeros(sg.MEAS_DIM)
    y0[sg.MEAS_QUAT.start] = 1.0
    np.testing.assert_array_equal(
        np.asarray(plant.initial_state_function(ctrl)(y0, np.zeros(sg.REF_DIM))).ravel(),
        ctrl.initial_state(y0, np.zeros(sg.REF_DIM)))
