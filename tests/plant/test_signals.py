"""plant.signals: eq. 20 pointing yaw and the yaw resolution used by every controller."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from plant import signals


def _ref(pointing: float, point=(0.0, 0.0, 0.0), yaw=(0.3, 0.1, -0.2)) -> np.ndarray:
    r = np.zeros(signals.REF_DIM)
    r[signals.REF_YAW], r[signals.REF_YAW_RATE], r[signals.REF_YAW_ACC] = yaw
    r[signals.REF_POINTING] = pointing
    r[signals.REF_POINT] = point
    return r


@pytest.mark.parametrize(
    ("point", "expected"),
    [((1.0, 0.0), 0.0), ((0.0, 1.0), np.pi / 2), ((-1.0, 0.0), np.pi), ((0.0, -1.0), -np.pi / 2)],
)
def test_pointing_yaw_four_quadrants(point, expected):
    psi = float(signals.pointing_yaw(ca.DM([0.0, 0.0, 0.15]), ca.DM([*point, 0.15])))
    assert psi == pytest.approx(expected)


def test_resolve_yaw_switches_between_reference_and_pointing():
    pos = ca.DM([0.0, 0.0, 0.15])
    off = [float(v) for v in signals.resolve_yaw(ca.DM(_ref(0.0)), pos)]
    assert off == pytest.approx([0.3, 0.1, -0.2])
    on = [float(v) for v in signals.resolve_yaw(ca.DM(_ref(1.0, point=(0.1, 0.1, 0.15))), pos)]
    assert on == pytest.approx([np.pi / 4, 0.0, 0.0])


def test_resolve_yaw_jacobian_finite_when_point_equals_position():
    """Regression: with pointing off and r_p at the robot, d(psi)/d(position) was 0 * NaN."""
    p = ca.SX.sym("p", 3)
    psi, _, _ = signals.resolve_yaw(ca.DM(_ref(0.0, point=(0.0, 0.0, 0.15))), p)
    jac = ca.Function("j", [p], [ca.jacobian(psi, p)])(ca.DM([0.0, 0.0, 0.15]))
    assert np.all(np.isfinite(np.array(jac)))
    assert np.allclose(np.array(jac), 0.0)
