"""plant: the Bee++ and RoboBee models, sensing, disturbances and the closed-loop simulator."""

from plant import signals
from plant.protocol import Controller

__all__ = ["Controller", "signals"]
