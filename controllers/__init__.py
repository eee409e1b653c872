"""controllers: the Bee++ cascaded controller, the single-loop adaptive controller, the cascaded
adaptive baseline (ref. [10] of Chirarattananon et al. 2014), a linear model-predictive controller
(:class:`ModelPredictive`), their gains, and the C export of any controller (:func:`export_c`)."""

from controllers.cascaded import BeeCascaded
from controllers.cascaded.gains import BeeCascadedDesign, BeeCascadedGains, default_gains
from controllers.cascaded_adaptive import CascadedAdaptive
from controllers.defaults import register_default_gains
from controllers.export import ExportedController, export_c
from controllers.mpc import ModelPredictive, MPCWeights
from controllers.single_loop import SingleLoopAdaptive, SingleLoopGains

__all__ = ["BeeCascaded", "BeeCascadedDesign", "BeeCascadedGains", "CascadedAdaptive",
           "default_gains", "ExportedController", "export_c", "ModelPredictive", "MPCWeights",
           "register_default_gains",
           "SingleLoopAdaptive", "SingleLoopGains"]
