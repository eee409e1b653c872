"""Lyapunov function of the single-loop adaptive controller, checked numerically.

Chirarattananon et al. 2014, Sec. III-D: ``V`` of eq. 24 (the controller's own
``SingleLoopAdaptive.lyapunov_function()``, evaluated with the plant's *true* thrust offset,
misalignment and torque offset) should decrease along the closed loop as eq. 28,
``V̇ = -K_Γ S_Γ² - Ŝ_τ^T K_τ Ŝ_τ - ã^T Δ ã``.

``V̇`` here is CasADi's directional derivative ``∇V · ẋ`` along the closed loop of the *plant*
(rigid body and thrust lag with misalignment and offsets, ``plant.rigid_body`` and the robot's
actuator model) and the controller.  The measurement is ideal (true state; acceleration from the
dynamics), the setting of the paper's proof.  The controller is a discrete step; its state's rate
is that of the step, ``(xc+ - xc) f_c`` (exact for the Euler-integrated estimates, first order in
the controller period for the filters).  The proof's idealizations (exact predictor ``ε = W ã``,
neglected ``O(ε T_o)`` terms, ``K_τ`` on the estimated sliding variable) mean eq. 28 is not
expected to hold to rounding: the check reports how far it is off and where ``V̇ > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant import signals as sg

#: Only the thrust-lag model (RoboBee) gives an acceleration that does not depend on the command
#: being computed (no algebraic loop in the ideal measurement).


@dataclass(frozen=True)
class AdaptiveLyapunovCheck:
    """Result of :func:`adaptive_lyapunov_check` (see the module docstring).

    ``max_vdot`` (V per second) over sampled states and ``max_vdot_flights`` along flights;
    ``fraction_positive`` of all evaluated states with ``V̇ > tol``; ``max_eq28_error`` the largest
    ``|V̇ - V̇_28|`` relative to ``|V̇_28| + tol``; ``counterexample`` the state with the largest
    ``V̇`` (``None`` when ``V̇ <= tol`` everywhere).

    Attributes
    ----------
    holds : bool
        ``V̇ <= tol`` on every sampled and logged state.
    eq28_holds : bool
        ``V̇`` equals eq. 28 to ``tol`` everywhere.
    max_vdot, max_vdot_flights : float
        Largest ``V̇`` (V per second) over the sampled states and along the flights.
    fraction_positive : float
        Fraction of evaluated states with ``V̇ > tol``.
    max_eq28_error : float
        Largest relative ``|V̇ - V̇_28|``.
    counterexample : dict or None
        State with the largest ``V̇``.
    n_samples, n_flight_samples : int
        Sampled and logged states evaluated.
    notes : list of str
        What the check assumed or skipped.
    """

    holds: bool
    eq28_holds: bool
    max_vdot: float
    max_vdot_flights: float
    fraction_positive: float
    max_eq28_error: float
    counterexample: dict | None
    n_samples: int = 0
    n_flight_samples: int = 0
    notes: list[str] = field(default_factory=list)


def adaptive_lyapunov_rate_function(robot, controller) -> ca.Function:
    """``(x_rb, xa, xc, r) -> (V, V̇, V̇_eq28)`` along plant + controller with ideal sensing.

    ``x_rb`` (13) rigid-body state, ``xa`` the actuator state (thrust ``Γ`` for the RoboBee),
    ``xc`` the controller state, ``r`` the reference sample (held constant: hover or a
    reference at one instant; ``∂V/∂r · ṙ`` is not included).

    Parameters
    ----------
    robot : plant.Robot
        The robot.
    controller : controllers.SingleLoopAdaptive
        The controller.
    """
    from plant import rigid_body as rb

    if robot.n_actuator_state == 0:
        raise InvalidInput(
            "robot: the single-loop Lyapunov check needs an actuator state (thrust "
            "lag); with a direct thrust the ideal acceleration depends on the "
            "command being computed"
        )
    if not getattr(controller, "adaptive", False):
        raise InvalidInput(
            "controller: eq. 24 is defined for SingleLoopAdaptive(adaptive=True)"
        )
    x_rb = ca.SX.sym("x_rb", rb.STATE_DIM)
    xa = ca.SX.sym("xa", robot.n_actuator_state)
    xc = ca.SX.sym("xc", controller.n_state)
    r = ca.SX.sym("r", sg.REF_DIM)
    th_a = ca.DM(robot.actuator_parameters())
    p_rb = ca.DM(robot.rigid_body_parameters())
    mass = float(robot.mass)

    def wrench(u):
        force, torque, dxa, _ = robot.actuator_wrench(u, xa, th_a, mass, False)
        return ca.vertcat(force, torque, ca.DM.zeros(3)), dxa

    w0, _ = wrench(ca.DM.zeros(sg.CMD_DIM))  # the force depends on xa only (thrust lag)
    acc = rb.rigid_body_rhs(x_rb, w0, p_rb)[rb.X_VEL]
    y = ca.vertcat(x_rb[rb.X_POS], x_rb[rb.X_VEL], acc, x_rb[rb.X_QUAT], x_rb[rb.X_OMEGA])
    step = controller.step_function()
    xc_next, u = step(xc, y, r)
    w, dxa = wrench(u)
    dx_rb = rb.rigid_body_rhs(x_rb, w, p_rb)
    dxc = (xc_next - xc) * float(controller.rate)

    a_true = ca.DM([robot.thrust_offset, *robot.misalignment])
    tau_true = ca.DM(robot.torque_offset)
    V = controller.lyapunov_function()(xc, y, r, a_true, tau_true)
    x = ca.vertcat(x_rb, xa, xc)
    Vdot = ca.jtimes(V, x, ca.vertcat(dx_rb, dxa, dxc))
    s_g, s_t = controller.sliding_function()(xc, y, r)
    g = controller.gains
    est = xc[1:4]  # [T^_o, eps^_x, eps^_y] (SingleLoopAdaptive.state_names)
    a_tilde = est - a_true
    claim = (-g.k_gamma * s_g**2 - ca.dot(s_t, ca.DM(g.k_tau) * s_t)
             - ca.dot(a_tilde, ca.DM(g.delta) * a_tilde))
    return ca.Function("adaptive_lyapunov_rate", [x_rb, xa, xc, r], [V, Vdot, claim],
                       ["x_rb", "xa", "xc", "r"], ["V", "Vdot", "Vdot_eq28"])


def _states_from_log(log, controller):
    """(K, ...) closed-loop states of a FlightLog (controller state logged after each step)."""
    x_rb = np.hstack([log.position, log.velocity, log.quaternion, log.angular_velocity])
    return x_rb, log.actuator_state, log.controller_state, log.reference


def adaptive_lyapunov_check(robot, controller, *, rng: np.random.Generator, logs=(),
                            n_samples: int = 2000, position_scale: float = 0.02,
                            tol: float = 1e-9) -> AdaptiveLyapunovCheck:
    """Check eqs. 24-28 of Chirarattananon et al. 2014 on sampled states and along flights.

    Parameters
    ----------
    robot, controller
        A robot with a thrust-lag actuator (``plant.robobee()``) and
        ``controllers.SingleLoopAdaptive(robot)``.
    rng
        Seeded generator.
    logs
        ``plant.FlightLog`` s flown with this robot and controller: ``V`` and ``V̇`` are evaluated
        on every logged state (ideal-sensing ``V̇`` at the true state; the controller state is
        the logged one, one controller step later than the rigid-body state).
    n_samples
        Sampled states around hover: position error ``N(0, position_scale^2)`` per axis, velocity
        ``N(0, (5 position_scale /s)^2)``, attitude tilt ``N(0, 0.1^2)`` rad, rate ``N(0, 2^2)``
        rad/s, thrust ``g (1 + N(0, 0.05^2))``, estimates ``N(0, (2 x true)^2)``, predictor
        filters from a logged state when one is given (else the controller's initial state).
    position_scale : float
        Spread of the sampled position errors (m).
    tol : float
        Tolerance on ``V̇ <= 0`` and on eq. 28.
    """
    from controllers.stability._inputs import axis_angle_quaternions
    from plant.signals import GRAVITY

    F = adaptive_lyapunov_rate_function(robot, controller)
    p0 = np.array([0.0, 0.0, 0.15])
    r0 = np.zeros(sg.REF_DIM)
    r0[sg.REF_POS] = p0
    r0[sg.REF_POINT] = p0 + [1.0, 0.0, 0.0]
    y0 = np.concatenate([p0, np.zeros(6), [1, 0, 0, 0], np.zeros(3)])
    base_xc = controller.initial_state(y0, r0)
    logs = list(logs)
    if logs and len(logs[0].controller_state):
        base_xc = logs[0].controller_state[-1]
    K = int(n_samples)
    if K < 1:
        raise InvalidInput(f"n_samples must be >= 1, got {n_samples}")
    axis = rng.normal(size=(K, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.normal(scale=0.1, size=K)
    q = axis_angle_quaternions(axis, ang)
    x_rb = np.hstack([p0 + rng.normal(scale=position_scale, size=(K, 3)),
                      rng.normal(scale=5 * position_scale, size=(K, 3)), q,
                      rng.normal(scale=2.0, size=(K, 3))])
    xa = GRAVITY * (1 + rng.normal(scale=0.05, size=(K, robot.n_actuator_state)))
    xc = np.tile(base_xc, (K, 1))
    truth = np.array([robot.thrust_offset, *robot.misalignment, *robot.torque_offset])
    xc[:, 1:7] = rng.normal(size=(K, 6)) * 2 * np.abs(truth)
    R = np.tile(r0, (K, 1))
    V, Vd, Vc = (np.array(o.full()).ravel() for o in F.map(K)(x_rb.T, xa.T, xc.T, R.T))

    Vf = Vdf = Vcf = np.zeros(0)
    flight_states = None
    for log in logs:
        xs = _states_from_log(log, controller)
        n = xs[0].shape[0]
        outs = [np.array(o.full()).ravel() for o in F.map(n)(*(a.T for a in xs))]
        Vf, Vdf, Vcf = (np.concatenate([a, b]) for a, b in zip((Vf, Vdf, Vcf), outs,
                                                                strict=True))
        flight_states = xs if flight_states is None else flight_states
    allV = np.concatenate([Vd, Vdf])
    allC = np.concatenate([Vc, Vcf])
    pos = allV > tol * (1 + np.abs(np.concatenate([V, Vf])))
    err = np.abs(allV - allC) / (np.abs(allC) + tol)
    counter = None
    if np.any(pos):
        k = int(np.argmax(Vd)) if Vd.max() >= (Vdf.max() if Vdf.size else -np.inf) else None
        if k is not None:
            counter = {"x_rb": x_rb[k], "xa": xa[k], "xc": xc[k], "V": float(V[k]),
                       "Vdot": float(Vd[k]), "Vdot_eq28": float(Vc[k]), "source": "sampled"}
        else:
            j = int(np.argmax(Vdf))
            counter = {"V": float(Vf[j]), "Vdot": float(Vdf[j]), "Vdot_eq28": float(Vcf[j]),
                       "source": f"flight sample {j}"}
    notes = ["ideal sensing; reference held constant",
             "controller-state rate from the discrete step (xc+ - xc) * rate"]
    return AdaptiveLyapunovCheck(
        holds=not bool(np.any(pos)), eq28_holds=bool(err.max() <= 1e-6),
        max_vdot=float(Vd.max()), max_vdot_flights=float(Vdf.max()) if Vdf.size else np.nan,
        fraction_positive=float(pos.mean()), max_eq28_error=float(err.max()),
        counterexample=counter, n_samples=K, n_flight_samples=int(Vdf.size), notes=notes)
