"""The MPC's weights: Bryson tolerances of its stage cost, and the tilt bound.

Each field is the *tolerance* of one error or input (SI units): the stage cost weights it by
``1 / tolerance^2`` (Bryson's rule), so an error of one tolerance costs as much in every
channel.  The defaults are chosen per robot from its own scales (:func:`default_weights`): the
input tolerances are fractions of the actuator limits, the state tolerances the errors the
papers report at hover (centimetres, a few degrees).  Every field is a number of the parametric
step (:meth:`controllers.ModelPredictive.parameter_vector`), so a weight grid compiles once.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from microflight import InvalidInput

#: Field -> number of entries.
SIZES = {"position": 3, "velocity": 3, "attitude": 3, "angular_velocity": 3, "integral": 4,
         "thrust": 1, "torque": 3, "tilt_max": 1}


@dataclasses.dataclass(frozen=True)
class MPCWeights:
    """Tolerances of the MPC's stage cost (module docstring).

    Attributes
    ----------
    position : tuple of 3 float
        Position error (m), inertial axes x, y, z (heading frame x, y).
    velocity : tuple of 3 float
        Velocity error (m/s).
    attitude : tuple of 3 float
        Roll, pitch (small rotation vector, rad) and yaw (rad) errors.
    angular_velocity : tuple of 3 float
        Body angular-velocity error (rad/s).
    integral : tuple of 4 float
        Integral of the position (m s) and yaw (rad s) errors: the integral action that removes
        constant offsets the model does not know (the RoboBee's torque and thrust offsets).
    thrust : float
        Thrust deviation from its reference (N).
    torque : tuple of 3 float
        Torque deviation from its reference (N m).
    tilt_max : float
        Bound on the predicted roll and pitch (rad), a soft constraint of the QP.
    """

    position: tuple = (0.01, 0.01, 0.01)
    velocity: tuple = (0.1, 0.1, 0.1)
    attitude: tuple = (0.2, 0.2, 0.2)
    angular_velocity: tuple = (5.0, 5.0, 5.0)
    integral: tuple = (0.004, 0.004, 0.004, 0.2)
    thrust: float = 3e-4
    torque: tuple = (3e-7, 3e-7, 3e-7)
    tilt_max: float = 0.7

    def __post_init__(self) -> None:
        for name, n in SIZES.items():
            v = np.asarray(getattr(self, name), dtype=float).ravel()
            if v.size == 1 and n > 1:
                v = np.full(n, float(v[0]))
            if v.size != n or not np.all(np.isfinite(v)) or not np.all(v > 0):
                raise InvalidInput(f"weights: {name} needs {n} positive finite number(s), got "
                                   f"{getattr(self, name)!r}")
            object.__setattr__(self, name, float(v[0]) if n == 1 else tuple(float(x) for x in v))
        if not self.tilt_max < math.pi / 2:
            raise InvalidInput(f"weights: tilt_max must be below pi/2 rad, got {self.tilt_max}")

    def replace(self, **changes) -> MPCWeights:
        """A copy with some fields changed (checked again).

        Parameters
        ----------
        **changes
            Field values.

        Returns
        -------
        MPCWeights
            The new weights.
        """
        unknown = sorted(set(changes) - set(SIZES))
        if unknown:
            raise InvalidInput(f"weights: no field(s) {unknown}; fields are {', '.join(SIZES)}")
        return dataclasses.replace(self, **changes)

    def state_weights(self, n_actuator: int) -> np.ndarray:
        """Diagonal of the state weight ``Q`` over ``[z (12 + n_actuator), xi (4)]``.

        Parameters
        ----------
        n_actuator : int
            Actuator states of the model (weighted 0: they follow the inputs).

        Returns
        -------
        numpy.ndarray
            ``1 / tolerance^2`` per entry.
        """
        tol = np.concatenate([self.position, self.velocity, self.attitude,
                              self.angular_velocity])
        return np.concatenate([tol**-2.0, np.zeros(n_actuator), np.asarray(self.integral)**-2.0])

    def input_weights(self) -> np.ndarray:
        """Diagonal of the input weight ``R`` over ``[f, tau]`` (SI), ``1 / tolerance^2``."""
        return np.concatenate([[self.thrust], self.torque]) ** -2.0


def default_weights(robot) -> MPCWeights:
    """Weights for ``robot`` from its own scales (module docstring).

    Thrust tolerance 30 % of the hover thrust, torque tolerance half the per-axis torque limit
    at hover (``robot.max_torque``); the state tolerances are the class defaults.

    Parameters
    ----------
    robot : plant.Robot
        The robot.

    Returns
    -------
    MPCWeights
    """
    tau = np.asarray(robot.max_torque, dtype=float).reshape(3)
    return MPCWeights(thrust=0.3 * float(robot.hover_thrust), torque=tuple(0.5 * tau))
