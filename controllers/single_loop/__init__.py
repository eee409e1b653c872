"""The single-loop adaptive controller (Chirarattananon et al. 2014): laws, gains, controller."""

from controllers.single_loop.controller import (
    SingleLoopAdaptive,
    SingleLoopGains,
    lyapunov_function,
    sliding_variables,
)

__all__ = ["SingleLoopAdaptive", "SingleLoopGains", "lyapunov_function", "sliding_variables"]
