"""plant: the Bee++ and RoboBee models, sensing, disturbances and the closed-loop simulator."""

from plant import cache, flatness, parameters, rigid_body, signals, tether
from plant._builds import clear_caches
from plant._crash import Arena
from plant._disturbances import Disturbances
from plant._flight_inputs import closed_loop_parameters, flight_memory, initial_closed_loop_state
from plant._flightlog import FlightLog
from plant._gradient import FlightGradient, flight_gradient
from plant._robot import Robot
from plant._sensing import Sensing
from plant._sim_options import SimOptions
from plant._simulator import closed_loop_layout, closed_loop_step, simulate, simulate_batch
from plant.bee import BeePlusPlus, bee_plus_plus
from plant.protocol import Controller
from plant.robobee import RoboBee, robobee
from plant.signals import GRAVITY, wrap_angle
from plant.tether import Tether

__all__ = [
    "GRAVITY",
    "Arena",
    "Disturbances",
    "FlightGradient",
    "FlightLog",
    "SimOptions",
    "Tether",
    "clear_caches",
    "closed_loop_layout",
    "closed_loop_parameters",
    "closed_loop_step",
    "flight_gradient",
    "flight_memory",
    "initial_closed_loop_state",
    "simulate",
    "simulate_batch",
    "BeePlusPlus",
    "Controller",
    "RoboBee",
    "Robot",
    "Sensing",
    "bee_plus_plus",
    "cache",
    "flatness",
    "parameters",
    "rigid_body",
    "robobee",
    "signals",
    "tether",
    "wrap_angle",
]
