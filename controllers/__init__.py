"""controllers: the Bee++ cascaded controller, the single-loop adaptive controller, their gains."""

from controllers.bee_cascaded import BeeCascaded
from controllers.bee_gains import BeeCascadedDesign, BeeCascadedGains, default_gains
from controllers.single_loop import SingleLoopAdaptive, SingleLoopGains

__all__ = ["BeeCascaded", "BeeCascadedDesign", "BeeCascadedGains", "default_gains",
           "SingleLoopAdaptive", "SingleLoopGains"]
