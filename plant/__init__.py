"""plant: the Bee++ and RoboBee models, sensing, disturbances and the closed-loop simulator."""

from plant import flatness, parameters, rigid_body, signals
from plant.bee import BeePlusPlus, bee_plus_plus
from plant.protocol import Controller
from plant.robobee import RoboBee, robobee
from plant.robot import Robot
from plant.sensing import Sensing
from plant.signals import GRAVITY

__all__ = [
    "GRAVITY",
    "BeePlusPlus",
    "Controller",
    "RoboBee",
    "Robot",
    "Sensing",
    "bee_plus_plus",
    "flatness",
    "parameters",
    "rigid_body",
    "robobee",
    "signals",
]
