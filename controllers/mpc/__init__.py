"""A linear model-predictive controller for any robot (:class:`ModelPredictive`): the robot's own
dynamics linearized about hover, its actuator limits as QP constraints, the QP solved by a CasADi
conic solver inside the controller step."""

from controllers.mpc.controller import ModelPredictive
from controllers.mpc.weights import MPCWeights, default_weights

__all__ = ["ModelPredictive", "MPCWeights", "default_weights"]
