"""Cascaded adaptive controller: the ref. [10] baseline of Chirarattananon et al. 2014 (Fig. 3).

:class:`CascadedAdaptive` is the controller the RoboBee paper was written to beat: a lateral
controller outputs an attitude set-point (the desired thrust direction) to an attitude controller
that realizes it while regulating the rotational rate toward zero; altitude is controlled
separately; the same six unknowns ``T_o, eps_x, eps_y, tau_o`` are estimated with the same
predictor and adaptive laws.

What is shared with :class:`controllers.SingleLoopAdaptive` (imported, not copied): the altitude
law (eqs. 6, 14), the sliding variable and torque law (eqs. 10/17 and after 19, used for the
attitude loop), the predictor (21)-(23), the composite adaptive law (26)-(27) and the torque-offset
law, the thrust-lag model, discretization, guards and controller state (31 entries, same
layout).  The class derives from ``SingleLoopAdaptive`` and replaces only the three hooks that
define the rate demand ``rho``, its rate ``rho'`` and the regressor ``Y_tau``, with the cascade
laws of :mod:`controllers.cascaded_adaptive.laws`:

* ``rho = Gamma Lambda_R (z_d - d^)``, ``z_d`` from ``a_cmd = r''_d - k_d e' - k_p e``,
* ``rho' = -Lambda_R d/dt(Gamma d^)`` with ``z_d`` held constant (no rate feedforward),
* ``Y_tau = 0`` (the inner loop uses the estimated thrust direction only).

Consequences (checked in ``tests/controllers/test_cascaded_adaptive.py``): with the set-point
held constant,
``J S' = -K S - S x J w - B tau~_o`` and the Lyapunov function of eq. (24) has
``V' = -K_G S_G^2 - S^T K S - a~^T Delta a~`` (eq. 28) along the model; in hover both controllers
are the same linear loop up to the outer loop's derivative terms.  Yaw: rate driven to zero, angle
not regulated (``tracks_yaw=False``), as in the single-loop controller.
"""

from __future__ import annotations

import casadi as ca

from controllers.cascaded_adaptive import laws as cascade_laws
from controllers.cascaded_adaptive.gains import cascade_factors, default_gains
from controllers.single_loop.controller import SingleLoopAdaptive
from controllers.single_loop.gains import SingleLoopGains

__all__ = ["CascadedAdaptive"]


class CascadedAdaptive(SingleLoopAdaptive):
    """Cascaded (lateral -> attitude set-point -> attitude) adaptive controller, ref. [10].

    Parameters
    ----------
    robot : plant.Robot
        Robot flown (mass, inertia, limits; ``thrust_lag`` if it has one).
    gains : SingleLoopGains, optional
        Default :func:`controllers.cascaded_adaptive.gains.default_gains`: the single-loop
        controller's gains, factored into the two loops
        (:func:`~controllers.cascaded_adaptive.gains.cascade_factors`).
    adaptive : bool
        True: estimate ``T_o, eps_x, eps_y, tau_o``.  False: fixed estimates ``gains.a0``,
        ``gains.tau_o0``.
    rate : float, optional
        Controller rate (Hz); default ``robot.controller_rate``.

    Notes
    -----
    Command ``u = [m T_c, tau_c]``, sign conventions and guards as
    :class:`controllers.SingleLoopAdaptive`; choices where the paper is silent are listed in
    :mod:`controllers.cascaded_adaptive.laws`.  Its parameter vector
    (:meth:`~controllers.single_loop.parametric.ParametricStep.parameter_vector`) is the
    single-loop one followed by the cascade factors ``[tilt_rate, k_d, k_p]`` (40 entries).
    """

    #: The single-loop layout and the cascade factors
    #: (:class:`~controllers.cascaded_adaptive.gains.CascadeFactors`).
    PARAMETERS = SingleLoopAdaptive.PARAMETERS + (("tilt_rate", 1), ("k_d", 1), ("k_p", 1))

    def __init__(self, robot, *, gains: SingleLoopGains | None = None, adaptive: bool = True,
                 rate: float | None = None) -> None:
        if gains is None and hasattr(robot, "inertia"):
            gains = default_gains(robot)
        super().__init__(robot, gains=gains, adaptive=adaptive, rate=rate)
        self.name = "CascadedAdaptive" if adaptive else "Cascaded"
        self.factors = cascade_factors(self.gains)

    def _parameter_values(self) -> dict:
        """The single-loop numbers and the cascade factors ``tilt_rate, k_d, k_p``."""
        f = self.factors
        return {**super()._parameter_values(), "tilt_rate": f.tilt_rate, "k_d": f.k_d,
                "k_p": f.k_p}

    # The hooks of SingleLoopAdaptive; ``k``: the step's numbers (PARAMETERS, unpacked).
    def _set_point(self, k, p, v, r):
        a_cmd = cascade_laws.lateral_acceleration_command(p, v, r, k["k_d"], k["k_p"])
        return cascade_laws.attitude_set_point(a_cmd, k["min_thrust"])

    def _rate_demand(self, k, p, v, acc, r, R, gam, eps):
        """``rho = Gamma Lambda_R (z_d - d^)`` (:func:`~.laws.tilt_rate_demand`)."""
        z_d = self._set_point(k, p, v, r)
        return cascade_laws.tilt_rate_demand(gam, k["tilt_rate"], z_d, R, eps)

    def _rate_demand_rate(self, k, v, acc, r, R, w, gam, eps, eps_dot):
        """``rho'`` with the set-point held constant (:func:`~.laws.tilt_rate_demand_rate`)."""
        return cascade_laws.tilt_rate_demand_rate(gam, k["tilt_rate"], R, w, eps, eps_dot)

    def _lateral_regressor(self, k, w):
        """``Y_tau = 0``: no true ``eps`` in the inner loop (module docstring)."""
        return ca.DM.zeros(3, 3)
