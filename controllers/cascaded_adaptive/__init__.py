"""The cascaded adaptive controller of ref. [10] of Chirarattananon et al. 2014: laws, gains,
controller (the baseline of the RoboBee paper's claim)."""

from controllers.cascaded_adaptive.controller import CascadedAdaptive
from controllers.cascaded_adaptive.gains import CascadeFactors, cascade_factors, latency_margins

__all__ = ["CascadeFactors", "CascadedAdaptive", "cascade_factors", "latency_margins"]
