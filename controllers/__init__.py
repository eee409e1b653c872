"""controllers: the Bee++ cascaded controller, the single-loop adaptive controller, their gains."""

from controllers.cascaded import BeeCascaded
from controllers.cascaded.gains import BeeCascadedDesign, BeeCascadedGains, default_gains
from controllers.defaults import register_default_gains
from controllers.single_loop import SingleLoopAdaptive, SingleLoopGains

__all__ = ["BeeCascaded", "BeeCascadedDesign", "BeeCascadedGains", "default_gains",
           "register_default_gains", "SingleLoopAdaptive", "SingleLoopGains"]
