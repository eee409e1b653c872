"""heavybee: a third-party microflight plugin (the test suite's proof that no package edit is
needed to bring a robot and a controller).

* :class:`HeavyBee`: a Bee++ variant 30 % heavier, with its own inertia (the mass scaled by 1.3
  at the same geometry scales the inertia by 1.3), its own actuator limits (wings 30 % stronger,
  so the thrust-to-weight ratio is the Bee++'s) and its own arena model.
* :class:`HoverPD`: a small hover-and-track PD controller written as one CasADi step to the
  :class:`plant.Controller` protocol (no integrator: ``n_state = 0``).

Both are declared as entry points (``microflight.robots`` / ``microflight.controllers``) in
``heavybee-0.1.dist-info/entry_points.txt``, so putting this folder on ``sys.path`` is the same as
``pip install heavybee``.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

import plant
from controllers import BeeCascaded, BeeCascadedDesign, register_default_gains
from experiments.registry import ControllerEntry, RobotEntry
from plant import parameters as P
from plant.quaternion import (
    quat_conjugate,
    quat_from_rotation_matrix,
    quat_multiply,
    rotation_matrix,
)
from plant.signals import GRAVITY, MEAS_DIM, REF_DIM, resolve_yaw

SCALE = 1.3


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class HeavyBee(plant.BeePlusPlus):
    """A Bee++ 30 % heavier (same actuator model, its own parameters)."""


def heavy_bee() -> HeavyBee:
    """The 30 %-heavier Bee++ (124 mg)."""
    bee = plant.bee_plus_plus()
    fields = {f.name: getattr(bee, f.name) for f in dataclasses.fields(bee)}
    fields.update(
        name="HeavyBee",
        short_name="heavybee",
        mass=SCALE * bee.mass,
        inertia=SCALE * bee.inertia,
        wing_force_max=SCALE * bee.wing_force_max,
        arena=plant.Disturbances(random_torque_std=SCALE * np.array(P.BEE_ARENA_TORQUE_STD)),
    )
    return HeavyBee(**fields)


#: Softer loops than the Bee++'s for the heavier body (designed for its mass and inertia).
HEAVY_DESIGN = BeeCascadedDesign(position_bandwidth=5.0, altitude_bandwidth=7.0,
                                 attitude_bandwidth=26.0, yaw_bandwidth=20.0)
register_default_gains(BeeCascaded, HeavyBee, HEAVY_DESIGN)


class HoverPD:
    """Position PD -> desired attitude (thrust axis along the desired force) -> quaternion PD."""

    name = "HoverPD"
    n_state = 0

    def __init__(self, robot, *, position_bandwidth: float = 8.0,
                 attitude_bandwidth: float = 35.0, rate: float | None = None) -> None:
        self.robot = robot
        self.rate = float(rate or robot.controller_rate)
        self.w_pos, self.w_att = float(position_bandwidth), float(attitude_bandwidth)
        self._step = None

    def initial_state(self, y0, r0):
        return np.zeros(0)

    def step_function(self) -> ca.Function:
        if self._step is None:
            m, J = self.robot.mass, ca.DM(np.diag(np.diag(self.robot.inertia)))
            xc, y, r = ca.SX.sym("xc", 0), ca.SX.sym("y", MEAS_DIM), ca.SX.sym("r", REF_DIM)
            p, v, q, w = y[0:3], y[3:6], y[9:13], y[13:16]
            wp, wa = self.w_pos, self.w_att
            f_d = m * (wp**2 * (r[0:3] - p) + 1.6 * wp * (r[3:6] - v) + r[6:9]
                       + ca.vertcat(0, 0, GRAVITY))
            b3 = f_d / ca.norm_2(f_d)
            psi = resolve_yaw(r, p)[0]
            b1 = ca.cross(ca.vertcat(-ca.sin(psi), ca.cos(psi), 0), b3)
            b1 = b1 / ca.norm_2(b1)
            q_d = quat_from_rotation_matrix(ca.horzcat(b1, ca.cross(b3, b1), b3))
            q_e = quat_multiply(quat_conjugate(q), q_d)
            n_e = ca.if_else(q_e[0] < 0, -q_e[1:4], q_e[1:4])
            tau = 2 * wa**2 * (J @ n_e) - 1.6 * wa * (J @ w) + ca.cross(w, J @ w)
            thrust = ca.dot(f_d, rotation_matrix(q)[:, 2])
            self._step = ca.Function("step", [xc, y, r], [xc, ca.vertcat(thrust, tau)],
                                     ["xc", "y", "r"], ["xc_next", "u"])
        return self._step


ROBOT = RobotEntry("heavybee", heavy_bee, display_name="Heavy Bee++",
                   description="a Bee++ 30 % heavier (test plugin)")
CONTROLLER = ControllerEntry("hover-pd", HoverPD, display_name="hover PD", tracks_yaw=True,
                             description="position PD + quaternion PD (test plugin)")
