"""controllers: the Bee++ cascaded controller, the single-loop adaptive controller, their gains."""

from controllers.bee_cascaded import BeeCascaded
from controllers.bee_gains import BeeCascadedDesign, BeeCascadedGains, default_gains

__all__ = ["BeeCascaded", "BeeCascadedDesign", "BeeCascadedGains", "default_gains"]
