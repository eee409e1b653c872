"""A linear model-predictive controller for any robot of the toolkit, solved inside the step.

The step is one CasADi SX function like every controller's; its QP solver is a CasADi conic
function (``daqp`` by default, a dense dual active-set method; ``qrqp`` on request) called from
inside the SX graph, so the whole flight stays one compiled call; the step's C links the DAQP
library shipped with CasADi (:mod:`controllers.mpc.export`: ``export_c`` refuses it and says so).

Rate.  The controller steps at ``rate`` (default ``robot.controller_rate``: 2 kHz Bee++,
10 kHz RoboBee) and solves its QP at ``mpc_rate`` (default the motion-capture rate, 500 Hz), on
the steps a fresh capture arrives (the capture ticks are the steps ``k = 0 mod n``), holding the
first move in between: the measurement is sampled and held at the capture rate, so solving at
every 2-kHz step would re-solve the same data, and the prediction model is the exact zero-order
hold at the MPC period, which is what the hold does.  The QP's budget is therefore the MPC
period, 2 ms, where the solve runs beside the 2-kHz loop; a single-threaded loop must fit a solve
step in one controller period (benchmarks/mpc.py gives both ratios).  The in-between steps do
not call the solver (:mod:`controllers.mpc.solver`: only the branch taken runs).

Each solve (:mod:`controllers.mpc.qp` for the problem):

1. heading frame of the measured yaw; error of the measured state to the reference sample; the
   reference's jet (velocity to snap, yaw rate and acceleration) in that frame;
2. delay compensation: the measurement is ``round(latency * rate)`` steps old (the robot's
   nominal ``sensing.latency``); the model predicts it forward with the moves applied since,
   which the controller state keeps;
3. the condensed QP (moves within the robot's ``actuator_limit_signals``, tightened by
   ``BACKOFF``; soft tilt bound), at most ``max_iter`` iterations.  The previous plan
   shifted by one step is handed to the solver as ``x0``; DAQP, a dual active-set method,
   starts from the unconstrained optimum and does not use it (CasADi's daqp interface takes no
   warm start), so the shifted plan serves as the fallback;
4. acceptance: the solution is used when it is finite, primal feasible to ``1e-6`` and
   stationary (``|H v + g + A' lam_a + lam_x|_inf <= 1e-6 (1 + |g|_inf)``); otherwise the
   previous plan shifted by one step (feasible for the same move limits) is applied and the
   fallback counter in the controller state (``n_fallback``, in the flight log) goes up.

Terminal ingredients and what is claimed.  The terminal cost is the DARE solution ``P`` of the
linearized error dynamics with the stage weights, so with no constraint active the first move is
the infinite-horizon LQR move, for every horizon (tested to 1e-6), and the local law around hover
is that LQR law (the stability tools linearize it).  Recursive feasibility is not an issue for the
QP itself: the move limits are the same at every step and contain the hover move, and the only
state constraint (tilt) is soft, so every QP is feasible.  What is *not* claimed: the
closed-loop constraint satisfaction of the tilt bound (soft) and stability under active
constraints; no terminal set is imposed (its recursive-feasibility argument needs a positively
invariant set of the LQR law within the limits, which the noisy, delayed loop of a nonlinear robot
would not honour anyway).  The actuator limits hold on every step by construction: the applied
move is either an accepted QP solution or a previously accepted one.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from controllers._guards import all_finite, checked_initial_state, nan_unless
from controllers.mpc import qp as _qp
from controllers.mpc import solver as _solver
from controllers.mpc.model import N_BODY, N_JET, hover_model
from controllers.mpc.weights import MPCWeights, default_weights
from microflight import InvalidInput
from plant import signals as sg
from plant.quaternion import euler_zyx, quat_conjugate, quat_multiply

__all__ = ["ModelPredictive"]

#: Conic solvers accepted for ``solver``: ``daqp`` (dense dual active set; CasADi generates its
#: call and links the DAQP library shipped with CasADi) and ``qrqp`` (CasADi's own active set,
#: generated into the C, which then needs <stdio.h>; not benchmarked).
SOLVERS = ("daqp", "qrqp")
#: Acceptance tolerances of a QP solution (scaled units, module docstring).
PRIMAL_TOL = 1e-6
DUAL_TOL = 1e-6
#: Back-off of every actuator-limit bound (scaled units: rows of unit largest coefficient, moves
#: in units of ``D``), ten times ``PRIMAL_TOL``: an accepted solution, primal feasible to
#: ``PRIMAL_TOL`` for the tightened bounds, holds the robot's limits exactly.  Without it the
#: moves the QP puts on a bound overshoot it by rounding (1e-13) and the plant's exact
#: feasibility test reports them saturated (measured: 66 % of a fast Bee++ infinity).
BACKOFF = 1e-5
#: Clamp of the integral states (m s, rad s): anti-windup.
INTEGRAL_LIMIT = (0.05, 0.05, 0.05, 0.5)
_PARAMETRIC: dict[tuple, ca.Function] = {}


class ModelPredictive:
    """Linear MPC on the robot's own dynamics linearized about hover (module docstring).

    Parameters
    ----------
    robot : plant.Robot
        The robot it is designed for (dynamics, ``actuator_limit_signals``, nominal latency).
    horizon : int
        Prediction steps N (default 10: 20 ms at 500 Hz; the DARE terminal cost stands for the
        rest).
    rate : float, optional
        Controller step rate (Hz); default ``robot.controller_rate``.
    mpc_rate : float, optional
        Rate the QP is solved at (Hz), the prediction sample ``1 / mpc_rate``; default the
        robot's motion-capture rate (``rate`` for ideal sensing).  It must divide ``rate``.
    weights : MPCWeights or dict, optional
        Stage-cost tolerances (:class:`~controllers.mpc.weights.MPCWeights`); a dict overrides
        fields of the robot's defaults (:func:`~controllers.mpc.weights.default_weights`).
    gains : MPCWeights or dict, optional
        The same as ``weights`` (the name the experiments' gain grids use); give one of them.
    solver : str
        CasADi conic plugin: ``"daqp"`` (default) or ``"qrqp"`` (``SOLVERS``).
    max_iter : int
        Iteration bound of the solver (bounded step time): active-set changes.
    delay_compensation : bool
        Predict the delayed measurement forward over ``robot.sensing.latency``.
    """

    name = "ModelPredictive"

    def __init__(self, robot: Any, *, horizon: int = 10, rate: float | None = None,
                 mpc_rate: float | None = None, weights: MPCWeights | dict | None = None,
                 gains: MPCWeights | dict | None = None, solver: str = "daqp",
                 max_iter: int = 100, delay_compensation: bool = True) -> None:
        if weights is not None and gains is not None:
            raise InvalidInput("weights: give weights or gains, not both")
        weights = gains if weights is None else weights
        if not (isinstance(horizon, int | np.integer) and 1 <= horizon <= 200):
            raise InvalidInput(f"horizon: an integer in [1, 200], got {horizon!r}")
        if solver not in SOLVERS:
            raise InvalidInput(f"solver: one of {SOLVERS}, got {solver!r}")
        if not (isinstance(max_iter, int | np.integer) and max_iter >= 1):
            raise InvalidInput(f"max_iter: a positive integer, got {max_iter!r}")
        sensing = getattr(robot, "sensing", None)
        rate = float(robot.controller_rate if rate is None else rate)
        if mpc_rate is None:
            mpc_rate = sensing.rate if sensing is not None and not sensing.ideal else rate
        mpc_rate = float(mpc_rate)
        if not (math.isfinite(rate) and rate > 0 and math.isfinite(mpc_rate) and mpc_rate > 0):
            raise InvalidInput(f"rate, mpc_rate: positive numbers (Hz), got {rate}, {mpc_rate}")
        ratio = rate / mpc_rate
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise InvalidInput(f"mpc_rate: {mpc_rate} Hz must divide the controller rate "
                               f"{rate} Hz a whole number of times")
        if weights is None:
            weights = default_weights(robot)
        elif isinstance(weights, dict):
            weights = default_weights(robot).replace(**weights)
        elif not isinstance(weights, MPCWeights):
            raise InvalidInput(f"weights: an MPCWeights, a dict or None, got "
                               f"{type(weights).__name__}")
        latency = 0.0 if sensing is None or sensing.ideal else float(sensing.latency)
        self.robot = robot
        self.horizon = int(horizon)
        self.rate = rate
        self.mpc_rate = mpc_rate
        self.ratio = int(round(ratio))
        self.weights = weights
        self.solver = solver
        self.max_iter = int(max_iter)
        self.delay_steps = int(round(latency * mpc_rate)) if delay_compensation else 0
        self.model = hover_model(robot)
        self.structure = _qp.structure(robot, self.model, 1.0 / mpc_rate, self.horizon)
        self._cost: _qp.CostData | None = None
        self._step: ca.Function | None = None

    # -- the experiments' gain machinery sees the weights as ``gains`` -----------------------
    @property
    def gains(self) -> MPCWeights:
        """The weights (:class:`~controllers.mpc.weights.MPCWeights`), under the name the
        experiments' gain grids use."""
        return self.weights

    def __repr__(self) -> str:
        return (f"ModelPredictive(robot={getattr(self.robot, 'name', '?')!r}, "
                f"horizon={self.horizon}, mpc_rate={self.mpc_rate:g}, solver={self.solver!r})")

    @property
    def cost(self) -> _qp.CostData:
        """The QP's weight-dependent numbers (:func:`controllers.mpc.qp.cost_data`)."""
        if self._cost is None:
            self._cost = _qp.cost_data(self.structure,
                                       self.weights.state_weights(self.model.n_actuator),
                                       self.weights.input_weights())
        return self._cost

    # -- controller state ------------------------------------------------------------------
    def _sizes(self) -> list[tuple[str, int]]:
        st = self.structure
        return [("count", 1), ("xi", 4), ("xa", self.model.n_actuator),
                ("history", 4 * self.delay_steps), ("plan", st.n_v), ("u_hold", 4),
                ("n_fallback", 1)]

    def _slices(self) -> dict[str, slice]:
        out, k = {}, 0
        for name, n in self._sizes():
            out[name] = slice(k, k + n)
            k += n
        return out

    @property
    def n_state(self) -> int:
        """Step counter, integrals, actuator estimate, move history, plan, held command and the
        fallback counter (:attr:`state_names`)."""
        return sum(n for _, n in self._sizes())

    #: States that only count (the stability tools leave their decoupled pole at 1 out).
    bookkeeping_states = ("n_fallback",)

    @property
    def state_names(self) -> list[str]:
        """Names of the controller-state entries (``n_fallback`` last)."""
        out = []
        for name, n in self._sizes():
            out += [name] if n == 1 else [f"{name}_{i}" for i in range(n)]
        return out

    def initial_state(self, y0: np.ndarray, r0: np.ndarray) -> np.ndarray:
        """Zero counter, integrals, history and plan, hover command held
        (:meth:`initial_state_function`).

        Parameters
        ----------
        y0 : (16,) array_like
            First measurement.
        r0 : (22,) array_like
            First reference sample.
        """
        return checked_initial_state(self.initial_state_function(), y0, r0)

    def initial_state_function(self) -> ca.Function:
        """``Function('initial_state', [y0, r0], [xc0])``."""
        y0, r0 = ca.SX.sym("y0", sg.MEAS_DIM), ca.SX.sym("r0", sg.REF_DIM)
        xc0 = np.zeros(self.n_state)
        xc0[self._slices()["u_hold"]] = self.model.u_hover
        return ca.Function("initial_state", [y0, r0], [ca.DM(xc0)], ["y0", "r0"], ["xc0"])

    # -- parameters --------------------------------------------------------------------------
    def parameter_vector(self) -> np.ndarray:
        """The step's numbers: ``[tilt_max, H (n_v^2), F_eps, F_rho]`` (row-major), the QP data
        that depend on the weights (the DARE terminal cost is folded into them).

        Returns
        -------
        numpy.ndarray
        """
        c = self.cost
        return np.concatenate([[self.weights.tilt_max], c.H.ravel(), c.F_eps.ravel(),
                               c.F_rho.ravel()])

    def structure_key(self) -> tuple:
        """What the parametric step depends on besides :meth:`parameter_vector`."""
        return (type(self).__name__, self.robot.key(), self.horizon, self.rate, self.mpc_rate,
                self.solver, self.max_iter, self.delay_steps)

    def _unpack(self, pc):
        st = self.structure
        nv, ne = st.n_v, st.n_eps
        k = 1
        H = ca.reshape(pc[k:k + nv * nv], nv, nv).T
        k += nv * nv
        Fe = ca.reshape(pc[k:k + nv * ne], ne, nv).T
        k += nv * ne
        Fr = ca.reshape(pc[k:k + nv * N_JET], N_JET, nv).T
        return pc[0], H, Fe, Fr

    # -- the QP ------------------------------------------------------------------------------
    def conic(self) -> ca.Function:
        """The CasADi conic solver of the QP (:func:`controllers.mpc.solver.conic`)."""
        return _solver.conic(self.structure, self.solver, self.max_iter)

    def solve_or_hold(self) -> ca.Function:
        """The solver call of the step (:func:`controllers.mpc.solver.solve_or_hold`)."""
        return _solver.solve_or_hold(self.structure, self.solver, self.max_iter)

    def qp_data(self, eps0, rho, pc) -> dict:
        """The QP of one solve as CasADi expressions: ``h, g, a, lba, uba, lbx, ubx``.

        Parameters
        ----------
        eps0 : (n_eps,) casadi vector
            Error state at the solve (after delay compensation).
        rho : (14,) casadi vector
            Reference jet (heading frame).
        pc : casadi vector
            :meth:`parameter_vector`.

        Returns
        -------
        dict
            The conic solver's problem arguments.
        """
        st = self.structure
        N = st.horizon
        tilt, H, Fe, Fr = self._unpack(pc)
        g = ca.mtimes(Fe, eps0) + ca.mtimes(Fr, rho)
        c = ca.mtimes(ca.DM(st.tilt_eps), eps0) + ca.mtimes(ca.DM(st.tilt_rho), rho)
        inf, b = ca.inf, BACKOFF  # limits tightened: an accepted move lies strictly within
        lba = ca.vertcat(ca.DM(np.tile(st.lower_w + b, N)), -inf * ca.DM.ones(2 * N), -tilt - c)
        uba = ca.vertcat(ca.DM(np.tile(st.upper_w - b, N)), tilt - c, inf * ca.DM.ones(2 * N))
        lbx = ca.DM(np.concatenate([np.tile(st.box_lower + b, N), [0.0]]))
        ubx = ca.DM(np.concatenate([np.tile(st.box_upper - b, N), [np.inf]]))
        return {"h": H, "g": g, "a": ca.DM(st.A_qp), "lba": lba, "uba": uba, "lbx": lbx,
                "ubx": ubx}

    def qp_function(self) -> ca.Function:
        """``Function('mpc_qp_solve', [eps0, rho], [v, h, g, lba, uba, lbx, ubx])`` with this
        controller's weights, solved cold (for checks against other solvers; ``a`` is
        ``structure.A_qp``).

        Returns
        -------
        casadi.Function
        """
        st = self.structure
        eps0, rho = ca.SX.sym("eps0", st.n_eps), ca.SX.sym("rho", N_JET)
        d = self.qp_data(eps0, rho, ca.DM(self.parameter_vector()))
        sol = self.conic()(**d)
        return ca.Function("mpc_qp_solve", [eps0, rho],
                           [sol["x"], d["h"], d["g"], d["lba"], d["uba"], d["lbx"], d["ubx"]],
                           ["eps0", "rho"], ["v", "h", "g", "lba", "uba", "lbx", "ubx"])

    # -- the step ----------------------------------------------------------------------------
    def step_qp_function(self) -> ca.Function:
        """``Function('step_qp', [xc, y, r], [h, g, lba, uba, lbx, ubx, x0])``: the QP a solve
        step hands its solver (``a`` is ``structure.A_qp``; ``x0`` the shifted previous plan,
        the fallback), for checks and for other solvers on the same problem
        (benchmarks/mpc.py).

        Returns
        -------
        casadi.Function
        """
        xc, y, r = (ca.SX.sym("xc", self.n_state), ca.SX.sym("y", sg.MEAS_DIM),
                    ca.SX.sym("r", sg.REF_DIM))
        d, shifted = self._solve_branch(xc, y, r, None)
        keys = ["h", "g", "lba", "uba", "lbx", "ubx"]
        return ca.Function("step_qp", [xc, y, r], [d[k] for k in keys] + [shifted],
                           ["xc", "y", "r"], [*keys, "x0"])

    def _solve_branch(self, xc, y, r, pc):
        """``(xc_next, u)`` of a solve step (module docstring, steps 1-4); with ``pc=None`` the
        QP data and the shifted plan instead (:meth:`step_qp_function`)."""
        st, S, mdl = self.structure, self._slices(), self.model
        qp_only = pc is None
        if qp_only:
            pc = ca.DM(self.parameter_vector())
        nz, N, dly = mdl.n_state, st.horizon, self.delay_steps
        Ad, BD = st.A[:nz, :nz], st.B[:nz]
        p, v = y[sg.MEAS_POS], y[sg.MEAS_VEL]
        q = y[sg.MEAS_QUAT] / ca.norm_2(y[sg.MEAS_QUAT])
        psi = euler_zyx(q)[2]
        psi_d, dpsi_d, ddpsi_d = sg.resolve_yaw(r, p)
        c, s = ca.cos(psi), ca.sin(psi)
        Rt = ca.vertcat(ca.horzcat(c, s, 0), ca.horzcat(-s, c, 0), ca.horzcat(0, 0, 1))
        q_rel = quat_multiply(quat_conjugate(ca.vertcat(ca.cos(psi / 2), 0, 0, ca.sin(psi / 2))),
                              q)
        q_rel = ca.if_else(q_rel[0] < 0, -q_rel, q_rel)
        e_psi = ca.atan2(ca.sin(psi - psi_d), ca.cos(psi - psi_d))
        z = ca.vertcat(ca.mtimes(Rt, p - r[sg.REF_POS]), ca.mtimes(Rt, v), 2 * q_rel[1:3], e_psi,
                       y[sg.MEAS_OMEGA], xc[S["xa"]])
        hist = xc[S["history"]]
        w_old = hist[0:4] if dly else None
        z_meas = z
        for i in range(dly):  # the measurement is dly solves old: predict it forward
            z = ca.mtimes(ca.DM(Ad), z) + ca.mtimes(ca.DM(BD), hist[4 * i:4 * i + 4])
        rho = ca.vertcat(*[ca.mtimes(Rt, r[sl]) for sl in (sg.REF_VEL, sg.REF_ACC, sg.REF_JERK,
                                                            sg.REF_SNAP)], dpsi_d, ddpsi_d)
        e0 = z - ca.mtimes(ca.DM(st.Z[0]), rho)
        xi = xc[S["xi"]]
        eps0 = ca.vertcat(e0, ca.mtimes(Rt, xi[0:3]), xi[3])
        d = self.qp_data(eps0, rho, pc)
        plan = xc[S["plan"]]
        shifted = ca.vertcat(plan[4:4 * N], plan[4 * N - 4:4 * N], plan[4 * N])
        if qp_only:
            return d, shifted
        # half-step thresholds: a counter perturbed by rounding (the stability tools' Newton
        # polish of the hover state) still ticks (regression: RoboBee hover, 83 held modes)
        tick = xc[S["count"]][0] < 0.5
        x, lam_a, lam_x = self.solve_or_hold()(tick, d["h"], d["g"], d["lba"], d["uba"],
                                               d["lbx"], d["ubx"], shifted)
        A = ca.DM(st.A_qp)
        ax = ca.mtimes(A, x)
        viol = ca.mmax(ca.vertcat(ax - d["uba"], d["lba"] - ax, x - d["ubx"], d["lbx"] - x, 0))
        grad = d["g"]
        res = ca.mmax(ca.fabs(ca.mtimes(d["h"], x) + grad + ca.mtimes(A.T, lam_a) + lam_x))
        ok = ca.logic_and(ca.logic_and(viol <= PRIMAL_TOL,
                                       res <= DUAL_TOL * (1 + ca.mmax(ca.fabs(grad)))),
                          all_finite(x, lam_a, lam_x))
        v_new = ca.if_else(ok, x, shifted)
        w0 = v_new[0:4]
        u = ca.DM(mdl.u_hover) + ca.DM(st.D) * w0
        # integral of the position and yaw errors, inertial frame (Rt' rotates back)
        err = ca.vertcat(ca.mtimes(Rt.T, e0[0:3]), e0[8])
        lim = ca.DM(INTEGRAL_LIMIT)
        xi_next = ca.fmin(ca.fmax(xi + err / self.mpc_rate, -lim), lim)
        w_first = w_old if dly else w0
        xa_next = (ca.mtimes(ca.DM(Ad), z_meas) + ca.mtimes(ca.DM(BD), w_first))[N_BODY:]
        hist_next = ca.vertcat(hist[4:], w0) if dly else hist
        count = xc[S["count"]][0]
        solved = ca.vertcat(xi_next, xa_next, hist_next, v_new, u,
                            xc[S["n_fallback"]] + ca.if_else(ok, 0, 1))
        xc_next = ca.vertcat(ca.if_else(count + 1 > self.ratio - 0.5, 0, count + 1),
                             ca.if_else(tick, solved, xc[1:]))
        return xc_next, ca.if_else(tick, u, xc[S["u_hold"]])

    def _build(self, pc) -> ca.Function:
        """The step with the numbers ``pc``: a ``DM`` gives ``step(xc, y, r)``, an ``SX``
        symbol the parametric ``step(xc, y, r, pc)``."""
        xc, y, r = (ca.SX.sym("xc", self.n_state), ca.SX.sym("y", sg.MEAS_DIM),
                    ca.SX.sym("r", sg.REF_DIM))
        xc_next, u = self._solve_branch(xc, y, r, pc)
        ok = all_finite(xc, y, r)
        xc_next, u = nan_unless(ok, xc_next), nan_unless(ok, u)
        if isinstance(pc, ca.SX):
            return ca.Function("step", [xc, y, r, pc], [xc_next, u], ["xc", "y", "r", "pc"],
                               ["xc_next", "u"])
        return ca.Function("step", [xc, y, r], [xc_next, u], ["xc", "y", "r"],
                           ["xc_next", "u"])

    def parametric_step_function(self) -> ca.Function:
        """``Function('step', [xc, y, r, pc], [xc_next, u])``: :meth:`step_function` with the
        numbers of :meth:`parameter_vector` as the input ``pc``; one per
        :meth:`structure_key` and process."""
        key = self.structure_key()
        if key not in _PARAMETRIC:
            _PARAMETRIC[key] = self._build(ca.SX.sym("pc", self.parameter_vector().size))
        return _PARAMETRIC[key]

    def step_function(self) -> ca.Function:
        """``Function('step', [xc, y, r], [xc_next, u])``, built once and cached."""
        if self._step is None:
            self._step = self._build(ca.DM(self.parameter_vector()))
        return self._step

