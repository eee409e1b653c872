"""plant.signals.resolve_yaw: eq. (20) values, and finite derivatives when not pointing."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from plant.signals import REF_DIM, resolve_yaw


def test_resolve_yaw_values_and_derivatives():
    r = ca.SX.sym("r", REF_DIM)
    p = ca.SX.sym("p", 3)
    psi = ca.vertcat(*resolve_yaw(r, p))
    f = ca.Function("f", [r, p], [psi, ca.jacobian(psi, p)])
    ref = np.zeros(REF_DIM)
    ref[15:18] = [0.4, 0.1, -0.2]
    ref[19:22] = [0.1, 0.0, 0.15]
    val, _ = f(ref, [0.1, 0.0, 0.15])  # robot exactly above the point, not pointing
    assert np.allclose(np.array(val).ravel(), [0.4, 0.1, -0.2])
    fwd = f.forward(1)  # numeric forward mode: 0 * (0/0) used to give NaN here
    out = fwd(ref, [0.1, 0.0, 0.15], *f(ref, [0.1, 0.0, 0.15]), np.zeros(REF_DIM), [1.0, 1, 0])
    assert np.all(np.isfinite(np.array(out[0])))
    ref[18] = 1.0  # pointing: eq. (20) with atan2, zero derivatives
    val, jac = f(ref, [0.0, -0.1, 0.15])
    assert np.allclose(np.array(val).ravel(), [np.arctan2(0.1, 0.1), 0, 0])
    assert np.allclose(np.array(val).ravel()[0], np.pi / 4)
    assert np.allclose(np.array(jac)[0, :2], [0.1 / 0.02, -0.1 / 0.02])


def test_one_wrap_angle_with_one_convention():
    """Regression: two wrap_angle existed, into (-pi, pi] and [-pi, pi)."""
    import math

    import plant
    from experiments import metrics
    from plant import _flightlog

    assert metrics.wrap_angle is plant.wrap_angle is _flightlog.wrap_angle
    w = plant.wrap_angle([math.pi, -math.pi, 1.5 * math.pi, 2 * math.pi + 0.1, 1e-20])
    assert w[0] == w[1] == math.pi  # (-pi, pi]: -pi maps to +pi
    assert w[2] == pytest.approx(-0.5 * math.pi) and w[3] == pytest.approx(0.1)
    assert w[4] == 1e-20  # small angles keep every bit
