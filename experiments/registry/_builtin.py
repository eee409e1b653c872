"""The package's own robots and controllers, registered when :mod:`experiments.registry` loads.

One line each; the factories import their classes only when a robot or controller is made.
"""

from __future__ import annotations

from typing import Any

from experiments.registry.table import register_controller, register_robot


def _bee_plus_plus() -> Any:
    from plant import bee_plus_plus

    return bee_plus_plus()


def _robobee() -> Any:
    from plant import robobee

    return robobee()


def _bee_cascaded(robot_obj: Any, **options: Any) -> Any:
    from controllers import BeeCascaded

    return BeeCascaded(robot_obj, **options)


def _cascaded_adaptive(robot_obj: Any, **options: Any) -> Any:
    from controllers import CascadedAdaptive

    return CascadedAdaptive(robot_obj, **options)


def _model_predictive(robot_obj: Any, **options: Any) -> Any:
    from controllers import ModelPredictive

    return ModelPredictive(robot_obj, **options)


def _single_loop_adaptive(robot_obj: Any, **options: Any) -> Any:
    from controllers import SingleLoopAdaptive

    return SingleLoopAdaptive(robot_obj, **options)


register_robot("bee++", _bee_plus_plus, display_name="Bee++",
               description="95-mg four-wing Bee++ (Bena et al. 2022)")
register_robot("robobee", _robobee, display_name="RoboBee",
               description="80-mg two-wing RoboBee (Chirarattananon et al. 2014)")
register_controller("cascaded", _bee_cascaded, display_name="cascaded PID + quaternion",
                    tracks_yaw=True, description="Bena et al. 2022, eqs. 4-8 and 18")
register_controller("adaptive", _single_loop_adaptive, display_name="single-loop adaptive",
                    tracks_yaw=False, description="Chirarattananon et al. 2014, Sec. III")
register_controller("cascaded-adaptive", _cascaded_adaptive, display_name="cascaded adaptive",
                    tracks_yaw=False, description="Chirarattananon et al. 2014, ref. [10], Fig. 3")
register_controller("mpc", _model_predictive, display_name="model-predictive (linear MPC)",
                    tracks_yaw=True, description="linear MPC on the hover linearization, "
                    "actuator limits as QP constraints")
