"""The Bee++ cascaded controller (Bena et al. 2022): attitude laws, gains and the controller."""

from controllers.cascaded.controller import BeeCascaded, position_force
from controllers.cascaded.gains import BeeCascadedDesign, BeeCascadedGains, default_gains

__all__ = [
    "BeeCascaded",
    "BeeCascadedDesign",
    "BeeCascadedGains",
    "default_gains",
    "position_force",
]
