"""Single-loop adaptive controller of Chirarattananon, Ma, Wood (IEEE ICRA 2014, Sec. III).

:class:`SingleLoopAdaptive` composes the laws of :mod:`controllers.single_loop.laws` (one function
per paper equation, deviations from the printed text listed there) into the discrete controller
step of :mod:`plant.protocol`.  Thrust (eq. 14) and torque (law after eq. 19) run in parallel: the
lateral sliding surface is built on the third derivative of position (eqs. 8-10, 16-17), so the
torque tracks ``r_d`` up to snap, and there is no attitude set-point.

Yaw: the third entry of ``S_tau`` is ``w_z``, so the controller drives the yaw *rate* to zero; it
does **not** regulate the yaw angle (the paper's choice, Sec. III: the exact yaw "is dispensable
in controlling ... the lateral position").  ``psi_d`` of the reference is ignored.

Controller state ``xc`` (``adaptive=True``, 31 entries)::

    [T_f, a^ = (T^_o, eps^_x, eps^_y), tau^_o (3), f1 (12), f2 (12)]

* ``T_f = f_gamma(T_c)``: the thrust-lag model driven by the (saturated) command, eq. (21);
  the thrust estimate is ``Gamma^ = T_f - T^_o`` ("Gamma = f_gamma(T_c - T_o) = T_f - T_o").
  Because the same ``T_f`` enters ``T_c = T^_o + Gamma^ - ...``, the thrust law is in effect
  ``T_c = T_f - (mu + K_G S_G)/(gamma c^)``: a thrust *rate* command, insensitive to ``T_o``.
* ``f1, f2``: the two stages of ``f_gamma^2`` applied to the 12 predictor signals
  ``[q (3), vec(M) (9)]`` of eq. (22) (:func:`~controllers.single_loop.laws.predictor_signals`),
  with ``Gamma^`` instead of ``T_f`` in ``M`` (removes the paper's ``O(eps T_o)`` bias).
* With ``adaptive=False`` the state is ``[T_f]`` alone and the estimates are fixed at
  ``gains.a0``, ``gains.tau_o0`` (zero by default): the non-adaptive laws of Sec. III-A/B.

Discretization at ``dt = 1/rate``: ``T_f`` and each filter stage are first-order lags updated
exactly for an input held over the step (``x+ = x + (1 - exp(-gamma dt)) (u - x)``); the
estimates ``a^``, ``tau^_o`` by forward Euler of eqs. (26) and the offset law.

Guards (documented deviations needed for a real loop, inactive in normal flight): ``Gamma^`` is
bounded below by ``gains.min_thrust`` and ``c^`` by 0.1 before dividing.  The command is sent
unclipped (the robot's actuator model clips it and flags saturation in the log), while ``T_f`` is
driven by the thrust the actuator will produce, ``clip(T_c - T^_o, 0, T_max / m) + T^_o``, so the
thrust model stays the actuator's in saturation.  A non-finite measurement or reference makes
the whole command and next state NaN (never silently clipped to a finite value);
:meth:`SingleLoopAdaptive.step` and :meth:`SingleLoopAdaptive.initial_state` raise ``ValueError``
instead.
"""

from __future__ import annotations

import math
from functools import cached_property

import casadi as ca
import numpy as np

from controllers._guards import all_finite, checked_initial_state, finite_vector, nan_unless
from controllers.single_loop import estimates, laws, parametric
from controllers.single_loop import gains as _gains
from controllers.single_loop.gains import SingleLoopGains, default_gains
from controllers.single_loop.laws import lyapunov_function
from microflight import InvalidInput
from plant.quaternion import rotation_matrix
from plant.signals import (
    GRAVITY,
    MEAS_ACC,
    MEAS_DIM,
    MEAS_OMEGA,
    MEAS_POS,
    MEAS_QUAT,
    MEAS_VEL,
    REF_DIM,
)

__all__ = ["SingleLoopAdaptive", "SingleLoopGains", "lyapunov_function", "sliding_variables"]

_N_PRED = 12


class SingleLoopAdaptive(parametric.ParametricStep, estimates.StateEstimates):
    """Single-loop (adaptive) sliding-mode controller, Chirarattananon et al. 2014, Sec. III.

    Parameters
    ----------
    robot : plant.Robot
        Robot flown (mass, inertia, limits; ``thrust_lag`` if it has one).
    gains : SingleLoopGains, optional
        Default: :func:`controllers.single_loop.gains.default_gains` for the robot.
    adaptive : bool
        True: estimate ``T_o, eps_x, eps_y, tau_o`` (eqs. 13-27).  False: Sec. III-A/B laws.
    rate : float, optional
        Controller rate (Hz); default ``robot.controller_rate`` (10 kHz for the RoboBee).

    Notes
    -----
    Command ``u = [m T_c, tau_c]``.  The robot's torque offset is modelled as
    ``tau = tau_c + tau_o`` (as ``plant.robobee``) and the thrust as ``Gamma' = gamma (T_c - T_o -
    Gamma)`` (the paper's sign conventions made consistent; see
    :mod:`controllers.single_loop.laws`).  Numbers of the step (baked in, or the input of the
    parametric step): :meth:`~controllers.single_loop.parametric.ParametricStep.parameter_vector`,
    :mod:`controllers.single_loop.parametric`.  The estimates in a state, and a controller that
    starts from them: :meth:`~controllers.single_loop.estimates.StateEstimates.estimates`,
    :meth:`~controllers.single_loop.estimates.StateEstimates.with_estimates`.
    """

    @classmethod
    def register_default_gains(cls, robot_class: type, gains) -> None:
        """Default gains for robots of ``robot_class``
        (:func:`controllers.single_loop.gains.register_default_gains`).

        Parameters
        ----------
        robot_class : type
            The robot class.
        gains : SingleLoopGains or callable
            Fixed gains, or ``gains(robot)``.
        """
        _gains.register_default_gains(robot_class, gains)

    def __init__(self, robot, *, gains: SingleLoopGains | None = None, adaptive: bool = True,
                 rate: float | None = None) -> None:
        for attr in ("mass", "inertia", "controller_rate"):
            if not hasattr(robot, attr):
                raise InvalidInput(
                    f"robot must be a plant.Robot (missing .{attr}), got {robot!r}"
                )
        if gains is None:
            gains = default_gains(robot)
        if not isinstance(gains, SingleLoopGains):
            raise InvalidInput(f"gains must be a SingleLoopGains, got {type(gains).__name__}")
        if not isinstance(adaptive, bool):
            raise InvalidInput(f"adaptive must be True or False, got {adaptive!r}")
        rate = robot.controller_rate if rate is None else rate
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
            raise InvalidInput(f"rate must be a positive number of Hz, got {rate!r}")
        J = np.asarray(robot.inertia, dtype=float)
        if not np.allclose(J, np.diag(np.diag(J))):
            raise InvalidInput("robot.inertia must be diagonal for this controller (Sec. II-B)")
        self.robot = robot
        self.gains = gains
        self.adaptive = adaptive
        self.rate = float(rate)
        self.name = "SingleLoopAdaptive" if adaptive else "SingleLoop"
        self.mass = float(robot.mass)
        self.inertia = J
        self.max_thrust = float(getattr(robot, "max_thrust", 2.0 * self.mass * GRAVITY))

    # -- protocol --------------------------------------------------------------------------------
    @property
    def n_state(self) -> int:
        """31 with adaptation (``T_f``, 6 estimates, 24 filter states), else 1 (``T_f``)."""
        return 7 + 2 * _N_PRED if self.adaptive else 1

    @property
    def state_names(self) -> list[str]:
        """Names of the state entries, in order."""
        names = ["T_f"]
        if self.adaptive:
            names += ["T_o_hat", "eps_x_hat", "eps_y_hat", "tau_ox_hat", "tau_oy_hat",
                      "tau_oz_hat"]
            names += [f"f1_{i}" for i in range(_N_PRED)] + [f"f2_{i}" for i in range(_N_PRED)]
        return names

    def initial_state(self, y0: np.ndarray, r0: np.ndarray) -> np.ndarray:
        """As :meth:`plant.Controller.initial_state`: :meth:`initial_state_function` with input
        validation.

        Raises :class:`microflight.MicroflightError` for a malformed or non-finite ``y0`` or
        ``r0``.
        """
        return checked_initial_state(self._initial_state, y0, r0)

    def initial_state_function(self) -> ca.Function:
        """``Function('initial_state', [y0, r0], [xc0])``: ``T_f`` at the thrust of the measured
        acceleration (``|a + g n3|``, plus ``T^_o``), estimates at ``gains.a0, tau_o0``, filters
        at their steady values (the predictor signals of eq. (22) at ``y0``)."""
        return self._initial_state

    @cached_property
    def _initial_state(self) -> ca.Function:
        g = self.gains
        y0, r0 = ca.SX.sym("y0", MEAS_DIM), ca.SX.sym("r0", REF_DIM)
        t_f = ca.norm_2(y0[MEAS_ACC] + ca.DM([0.0, 0.0, GRAVITY])) + g.a0[0]
        if self.adaptive:
            R = rotation_matrix(self._unit(y0[MEAS_QUAT]))
            q, M = laws.predictor_signals(y0[MEAS_ACC], t_f, R, t_f - g.a0[0])
            s = ca.vertcat(q, ca.reshape(M, 9, 1))
            xc0 = ca.vertcat(t_f, ca.DM(g.a0), ca.DM(g.tau_o0), s, s)
        else:
            xc0 = ca.vertcat(t_f)
        return ca.Function("initial_state", [y0, r0], [xc0], ["y0", "r0"], ["xc0"])

    def step_function(self) -> ca.Function:
        """``Function('step', [xc, y, r], [xc_next, u])`` (built once and cached)."""
        return self._step

    def step(self, xc: np.ndarray, y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One numeric step of :meth:`step_function` with input validation (ValueError).

        Parameters
        ----------
        xc : (n_state,) array
            Controller state.
        y : (16,) array
            Measurement.
        r : (22,) array
            Reference sample.
        """
        xc = finite_vector("xc", xc, self.n_state)
        y = finite_vector("y", y, MEAS_DIM)
        r = finite_vector("r", r, REF_DIM)
        xn, u = self._step(xc, y, r)
        return np.asarray(xn).ravel(), np.asarray(u).ravel()

    def sliding_function(self) -> ca.Function:
        """``Function('sliding', [xc, y, r], [S_Gamma, S_tau_hat])`` (eqs. 6 and 17)."""
        return self._sliding

    def lyapunov_function(self) -> ca.Function:
        """``Function('V', [xc, y, r, a, tau_o], [V])``: eq. (24) for true parameters ``a =
        [T_o, eps_x, eps_y]`` and ``tau_o`` (adaptive controller only)."""
        if not self.adaptive:
            raise InvalidInput("adaptive: the Lyapunov function (24) is for adaptive=True")
        return self._lyapunov

    # -- construction ----------------------------------------------------------------------------
    @staticmethod
    def _unit(q):
        return q / ca.norm_2(q)

    def _laws(self, xc, y, r, k: dict | None = None) -> dict:
        """Every intermediate quantity of one controller step, as SX expressions, with the
        numbers ``k`` (:func:`~.single_loop.parametric.unpack`; default this controller's)."""
        k = self._numbers() if k is None else k
        J = k["inertia"]
        p, v, acc = y[MEAS_POS], y[MEAS_VEL], y[MEAS_ACC]
        R = rotation_matrix(self._unit(y[MEAS_QUAT]))
        w = y[MEAS_OMEGA]
        t_f = xc[0]
        if self.adaptive:
            a_hat, tau_hat = xc[1:4], xc[4:7]
            f1, f2 = xc[7:7 + _N_PRED], xc[7 + _N_PRED:7 + 2 * _N_PRED]
        else:
            a_hat, tau_hat = k["a0"], k["tau_o0"]
        eps = a_hat[1:3]
        gam = ca.fmax(t_f - a_hat[0], k["min_thrust"])
        lag = k["thrust_lag"]
        # Altitude, eqs. (6), (14).
        zr, dzr = laws.altitude_reference(p, v, acc, r, k["Lam"][0], k["Lam"][1])
        s_g = laws.altitude_sliding_variable(acc, zr)
        c_hat = ca.fmax(laws.thrust_axis_gain(R, eps), 0.1)
        mu = laws.altitude_feedforward(gam, R, w, eps, dzr)
        t_c = laws.thrust_command(gam, a_hat[0], lag, c_hat, mu, k["k_gamma"], s_g)
        # Lateral, eqs. (8), (16)-(17): the rate demand rho (r_r^(3) here; the hooks below are
        # what controllers.cascaded_adaptive replaces).
        rho = self._rate_demand(k, p, v, acc, r, R, gam, eps)
        s_t = laws.lateral_sliding_variable(R, w, gam, rho, eps)
        out = {"S_gamma": s_g, "S_tau": s_t, "a_hat": a_hat, "tau_hat": tau_hat, "R": R,
               "rho": rho}
        if self.adaptive:
            # Predictor (21)-(23) and adaptive laws (26), (27), tau_o law.
            qv, M = laws.predictor_signals(acc, t_f, R, gam)
            W = ca.reshape(f2[3:], 3, 3)
            epsilon = laws.prediction_error(W, f2[0:3], a_hat)
            y_g = laws.altitude_regressor(gam, R, w, lag, c_hat, mu, k["k_gamma"], s_g)
            y_t = self._lateral_regressor(k, w)
            sigma = laws.composite_cross_term_matrix(lag, s_g, R)
            a_dot = laws.parameter_rate(k["upsilon"], k["delta"], y_g, s_g, y_t, s_t,
                                        sigma, W, epsilon, reg=1e-9)
            B = laws.torque_offset_input_matrix(J, eps)
            tau_dot = laws.torque_offset_rate(k["psi"], B, s_t)
            out.update(pred_signal=ca.vertcat(qv, ca.reshape(M, 9, 1)), f1=f1, f2=f2,
                       a_dot=a_dot, tau_dot=tau_dot, epsilon=epsilon)
            eps_dot = a_dot[1:3]
        else:
            eps_dot = ca.DM.zeros(2)
        rho_dot = self._rate_demand_rate(k, v, acc, r, R, w, gam, eps, eps_dot)
        tau_c = laws.torque_command(R, w, gam, rho, rho_dot, eps, eps_dot, tau_hat, J, k["k_tau"])
        out.update(T_c=t_c, tau_c=tau_c, t_f=t_f)
        return out

    # The hooks take the numbers ``k`` (:func:`~.single_loop.parametric.unpack`) first.
    def _rate_demand(self, k, p, v, acc, r, R, gam, eps):
        """``rho = r_r^(3)``, eq. (8): the jerk the lateral surface asks for."""
        return laws.lateral_reference_jerk(p, v, acc, r, k["lam"])

    def _rate_demand_rate(self, k, v, acc, r, R, w, gam, eps, eps_dot):
        """Estimated ``rho'``, eq. (18) with the jerk estimate of eqs. (9), (16)."""
        r3 = laws.jerk_estimate(gam, R, w, eps)
        return laws.lateral_reference_jerk_rate(r3, v, acc, r, k["lam"])

    def _lateral_regressor(self, k, w):
        """``Y_tau`` of eq. (20)."""
        return laws.lateral_regressor(k["lam"][0], k["inertia"], w)

    @cached_property
    def _symbols(self):
        return (ca.SX.sym("xc", self.n_state), ca.SX.sym("y", MEAS_DIM), ca.SX.sym("r", REF_DIM))

    @cached_property
    def _step(self) -> ca.Function:
        return self._build(ca.DM(self.parameter_vector()))

    def _build(self, pc) -> ca.Function:
        """The step with the numbers ``pc`` (:meth:`parameter_vector`): a ``DM`` gives
        ``step(xc, y, r)``, an ``SX`` symbol the parametric ``step(xc, y, r, pc)``."""
        k = parametric.unpack(pc, self.PARAMETERS)
        xc, y, r = self._symbols
        d = self._laws(xc, y, r, k)
        dt = 1.0 / self.rate
        alpha = 1.0 - ca.exp(-k["thrust_lag"] * dt)
        # The actuator produces clip(T_c - T_o, 0, T_max): T_f follows the predicted produced
        # thrust (plus T^_o), so Gamma^ = T_f - T^_o stays the actuator's even in saturation.
        t_o = d["a_hat"][0]
        t_prod = ca.fmin(ca.fmax(d["T_c"] - t_o, 0.0), k["max_thrust"] / k["mass"]) + t_o
        u = ca.vertcat(k["mass"] * d["T_c"], d["tau_c"])
        t_f_next = d["t_f"] + alpha * (t_prod - d["t_f"])
        if self.adaptive:
            f1n = d["f1"] + alpha * (d["pred_signal"] - d["f1"])
            f2n = d["f2"] + alpha * (d["f1"] - d["f2"])
            xn = ca.vertcat(t_f_next, d["a_hat"] + dt * d["a_dot"],
                            d["tau_hat"] + dt * d["tau_dot"], f1n, f2n)
        else:
            xn = ca.vertcat(t_f_next)
        ok = all_finite(xc, y, r)
        u = nan_unless(ok, u)
        xn = nan_unless(ok, xn)
        if isinstance(pc, ca.SX):
            return ca.Function("step", [xc, y, r, pc], [xn, u], ["xc", "y", "r", "pc"],
                               ["xc_next", "u"])
        return ca.Function("step", [xc, y, r], [xn, u], ["xc", "y", "r"], ["xc_next", "u"])

    @cached_property
    def _sliding(self) -> ca.Function:
        xc, y, r = self._symbols
        d = self._laws(xc, y, r)
        return ca.Function("sliding", [xc, y, r], [d["S_gamma"], d["S_tau"]],
                           ["xc", "y", "r"], ["S_gamma", "S_tau"])

    @cached_property
    def _lyapunov(self) -> ca.Function:
        xc, y, r = self._symbols
        a, tau = ca.SX.sym("a", 3), ca.SX.sym("tau_o", 3)
        k = self._numbers()
        d = self._laws(xc, y, r, k)
        V = lyapunov_function(d["S_gamma"], d["S_tau"], d["a_hat"] - a, d["tau_hat"] - tau,
                              k["inertia"], k["upsilon"], k["psi"])
        return ca.Function("V", [xc, y, r, a, tau], [V], ["xc", "y", "r", "a", "tau_o"], ["V"])


def sliding_variables(controller: SingleLoopAdaptive, xc, y, r):
    """Sliding variables ``(S_Gamma, S^_tau)`` (eqs. 6, 17) of ``controller`` at ``(xc, y, r)``.

    ``xc`` is the controller state (it holds ``Gamma^`` and the estimates), ``y`` the measurement
    (``plant.signals`` layout: the true state with ``sensing="ideal"``) and ``r`` the reference
    sample.  Numeric inputs give ``(float, (3,) array)``; CasADi symbols give expressions.
    For (K, .) arrays (e.g. a FlightLog's states) the result is ``((K,), (K, 3))``.

    Parameters
    ----------
    controller : SingleLoopAdaptive
        The controller.
    xc : casadi vector or array
        Its state.
    y : casadi vector or array
        Measurement.
    r : casadi vector or array
        Reference sample.
    """
    if not isinstance(controller, SingleLoopAdaptive):
        raise InvalidInput("controller must be a SingleLoopAdaptive")
    f = controller.sliding_function()
    if any(isinstance(a, ca.SX | ca.MX) for a in (xc, y, r)):
        return f(xc, y, r)
    single = all(np.ndim(a) == 1 for a in (xc, y, r))
    xc, y, r = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (xc, y, r))
    K = max(xc.shape[0], y.shape[0], r.shape[0])
    fm = f.map(K)
    sg, st = fm(np.broadcast_to(xc, (K, xc.shape[1])).T, np.broadcast_to(y, (K, y.shape[1])).T,
                np.broadcast_to(r, (K, r.shape[1])).T)
    sg, st = np.asarray(sg).ravel(), np.asarray(st).T
    if single:
        return float(sg[0]), st[0]
    return sg, st
