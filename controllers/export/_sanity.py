"""What the export refuses to bake into C: a step that is not finite, or absurd, next to hover.

Gains are constants of the exported code, so a gain file with ``kq: 1e300`` (or ``Infinity``,
which Python's JSON reader accepts) would otherwise compile into a flight computer.  Before
writing anything, :func:`check_near_hover` evaluates the CasADi step -- the one definition, in
double -- at hover and at hover with one small error at a time (1 mm of position, 1 cm/s of
velocity, 1 degree of attitude about each axis, 0.1 rad/s of body rate), the errors a
motion-capture loop sees every step.  It refuses the export when an output is not finite, or
when the command exceeds :data:`LIMIT_FACTOR` times the robot's actuator limits
(``max_thrust``, ``max_torque``): the paper gains command about 1 % of the torque limit for a
1-degree error, so a command 100 times the limit for such an error is a gain some five orders of
magnitude off, not a tuning choice.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import signals as sg
from plant.quaternion import quat_from_euler_zyx

#: Largest command, in multiples of the robot's actuator limit, accepted near hover.
LIMIT_FACTOR = 100.0
_HEIGHT = 0.1  # m, hover point (any point: the controllers are translation invariant)


def near_hover_samples() -> tuple[list[str], np.ndarray, np.ndarray]:
    """Hover and hover with one small error: names, measurements (K, 16), references (K, 22)."""
    names = ["hover"]
    errors = [("position", sg.MEAS_POS, 1e-3, "mm", 1e3), ("velocity", sg.MEAS_VEL, 1e-2,
                                                             "cm/s", 1e2)]
    rows = [np.zeros(sg.MEAS_DIM)]
    for label, sl, size, unit, scale in errors:
        for k, axis in enumerate("xyz"):
            y = np.zeros(sg.MEAS_DIM)
            y[sl.start + k] = size
            rows.append(y)
            names.append(f"a {size * scale:g} {unit} {label} error along {axis}")
    euler = ca.SX.sym("e", 3)
    quat = ca.Function("q", [euler], [quat_from_euler_zyx(euler[0], euler[1], euler[2])])
    for k, axis in enumerate(("roll", "pitch", "yaw")):
        e = np.zeros(3)
        e[k] = np.deg2rad(1.0)
        y = np.zeros(sg.MEAS_DIM)
        y[sg.MEAS_QUAT] = np.asarray(quat(e)).ravel()
        rows.append(y)
        names.append(f"a 1-degree {axis} error")
    for k in range(3):
        y = np.zeros(sg.MEAS_DIM)
        y[sg.MEAS_OMEGA.start + k] = 0.1
        rows.append(y)
        names.append(f"a 0.1 rad/s body rate about axis {k + 1}")
    y = np.array(rows)
    level = np.all(y[:, sg.MEAS_QUAT] == 0, axis=1)
    y[level, sg.MEAS_QUAT.start] = 1.0
    y[:, sg.MEAS_POS.stop - 1] += _HEIGHT
    r = np.zeros((len(rows), sg.REF_DIM))
    r[:, sg.REF_POS.stop - 1] = _HEIGHT
    return names, y, r


def check_near_hover(step: ca.Function, init: ca.Function, robot) -> None:
    """Refuse (:class:`microflight.InvalidInput`) a step that is not finite or absurd near hover.

    Parameters
    ----------
    step : casadi.Function
        ``(xc, y, r) -> (xc_next, u)``, the function to be exported.
    init : casadi.Function
        ``(y0, r0) -> xc0``.
    robot : object
        Its ``max_thrust`` and ``max_torque`` (3,), where it has them, bound the command.
    """
    names, y, r = near_hover_samples()
    k = len(names)
    xc = np.asarray(init.map(k)(y.T, r.T)).reshape(-1, k)
    xn, u = (np.asarray(a, float).reshape(-1, k).T for a in step.map(k)(xc, y.T, r.T))
    bad = ~(np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(xn), axis=1))
    if bad.any():
        raise InvalidInput(f"gains: the controller's step is not finite at {names[bad.argmax()]}"
                           " near hover; check the gains (a non-finite or absurd value)")
    try:
        limit = np.r_[float(robot.max_thrust), np.asarray(robot.max_torque, float).reshape(3)]
    except (AttributeError, TypeError, ValueError):
        return
    if not (np.all(np.isfinite(limit)) and np.all(limit > 0)):
        return
    ratio = np.abs(u) / limit
    worst = np.unravel_index(ratio.argmax(), ratio.shape)
    if ratio[worst] > LIMIT_FACTOR:
        what = "thrust" if worst[1] == 0 else f"torque tau_{worst[1]}"
        raise InvalidInput(f"gains: at {names[worst[0]]} from hover the controller commands a "
                           f"{what} of {u[worst]:.3g}, {ratio[worst]:.3g} times the robot's "
                           f"limit (more than {LIMIT_FACTOR:g} x is refused); check the gains")
