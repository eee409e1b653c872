"""plant: the Bee++ and RoboBee models, sensing, disturbances and the closed-loop simulator."""

from plant import flatness, parameters, rigid_body, signals
from plant.bee import BeePlusPlus, bee_plus_plus
from plant.crash import Arena
from plant.disturbances import Disturbances
from plant.flightlog import FlightLog
from plant.protocol import Controller
from plant.robobee import RoboBee, robobee
from plant.robot import Robot
from plant.sensing import Sensing
from plant.signals import GRAVITY
from plant.simulator import (
    SimOptions,
    closed_loop_layout,
    closed_loop_parameters,
    closed_loop_step,
    initial_closed_loop_state,
    simulate,
    simulate_batch,
)

__all__ = [
    "GRAVITY",
    "Arena",
    "Disturbances",
    "FlightLog",
    "SimOptions",
    "closed_loop_layout",
    "closed_loop_parameters",
    "closed_loop_step",
    "initial_closed_loop_state",
    "simulate",
    "simulate_batch",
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
