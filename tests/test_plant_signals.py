"""plant.signals.resolve_yaw: eq. (20) values, and finite derivatives when not pointing."""

from __future__ import annotations

import casadi as ca
import numpy as np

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
