"""Full closed-loop linearization about hover: plant + sensing + controller, with margins.

The closed loop is the plant's one-step CasADi map (``plant._closed_loop``: rigid body, actuator
model, motion capture with its delay line and filters, the controller's step).  The controller
runs ``n = controller.rate / sensing.rate`` times per motion-capture period, so the loop is
periodic; composing ``n`` steps (capture tick on the first) gives the exact *lifted* map
``x+ = Φ(x, d)`` at the capture rate, linear time invariant after linearization.  Its Jacobians
are products of the per-step Jacobians CasADi takes symbolically of the tick and the in-between
step (chain rule), never finite differences.

Where the loops are broken.  At the *measurement*: ``d`` (6) is an additive error on the pose the
motion capture samples (position, m; attitude, small body rotation, rad) -- it enters the delay
line, so the latency is inside the loop.  With ``e = C x + d`` the sampled pose (``C`` picks the
true position and attitude rotation vector ``2 vec(q)``), the closed loop gives the sensitivity
``S = T_{d->e} = I + C (zI - A)^-1 B`` exactly, and the loop gain of axis ``i`` with the other
loops closed is ``L_i = 1/S_ii - 1``, in state space ``(A - B_i C_i, B_i, -C_i, 0)`` (exact, since
``D = 1``).  ``control.margin`` of ``L_i`` gives the gain and phase margins; the delay margin is
``(PM mod 360°) / ω_c`` (smallest over the gain crossovers).  Breaking roll/pitch with the
position loops closed leaves an open loop with unstable poles (``open_loop_unstable``; its
phase margin is then not a stability margin), so the inner attitude loops are also reported
with the lateral position loops open (``L = [S_sub^-1 - I]_00`` over the broken channels).
For the Bee++ that inner delay margin plus the nominal latency equals the latency at which the
whole loop loses stability (:func:`latency_limit`; checked in the tests).

The margins live in :mod:`controllers.stability.margins` and the latency sweep and limit in
:mod:`controllers.stability.latency`; import them from :mod:`controllers.stability`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np

from controllers.stability.margins import LoopMargins, loop_margins
from microflight import InvalidInput
from plant import signals as sg

#: Default hover point (m): Bena et al. 2022 hover at [0, 0, 15] cm.
HOVER_POSITION = (0.0, 0.0, 0.15)


@dataclass(frozen=True)
class ClosedLoopLinearization:
    """Linearized closed loop at hover, sampled at the motion-capture rate.

    Attributes
    ----------
    system
        ``control.StateSpace`` (discrete, ``dt`` = capture period): input the measurement error
        ``d`` (6: x, y, z, roll, pitch, yaw), output the sampled pose ``e = C x + d`` (the
        sensitivity ``S``).
    poles
        (n,) eigenvalues of ``A`` (z-plane); ``stable`` when all are inside the unit circle by
        more than 1e-9; ``verdict`` says ``"asymptotically stable"``, ``"marginal (...)"`` (a pole
        on the circle: e.g. adaptive estimates hover does not excite, a continuum of hover
        states) or ``"unstable"``.
    spectral_radius
        ``max |z|``.
    dominant
        The slowest poles as continuous equivalents ``ln(z)/dt`` (rad/s) with damping ratios,
        rows ``(real, imag, wn, zeta)``.
    margins
        Per axis :class:`LoopMargins`; empty for an unstable loop (a margin is a distance from
        instability, and an unstable loop has none).
    fixed_point_residual
        ``|Φ(x*) - x*|`` of the hover state used (relative).
    robot, controller : str
        Names.
    latency : float
        Sensing latency of the loop (s).
    dt : float
        Sampling period (s).
    stable : bool
        All poles inside the unit circle.
    x_hover : array
        Closed-loop hover state linearized about.
    verdict : str
        ``"asymptotically stable"``, ``"marginal (...)"`` or ``"unstable"``.
    torque_input : (n, 3) array or None
        ``∂Φ/∂τ``: how a body disturbance torque ``τ`` (N m, held over a capture period) enters
        the lifted loop, for the disturbance-to-attitude gain
        (:func:`controllers.stability.margins.torque_to_attitude`).
    """

    robot: str
    controller: str
    latency: float
    dt: float
    system: control.StateSpace
    poles: np.ndarray
    spectral_radius: float
    stable: bool
    dominant: np.ndarray
    margins: dict[str, LoopMargins]
    x_hover: np.ndarray
    fixed_point_residual: float
    verdict: str = ""
    torque_input: np.ndarray | None = None


def hover_reference(position=HOVER_POSITION) -> np.ndarray:
    """Reference sample (``plant.signals`` layout) for hover at ``position``, yaw 0.

    Parameters
    ----------
    position : (3,) array_like
        Hover position (m).
    """
    r = np.zeros(sg.REF_DIM)
    r[sg.REF_POS] = position
    # Pointing is off (flag 0), but eq. 20's atan2 is still differentiated: a look-at point equal
    # to the position would give 0 * NaN in the Jacobian.  Any other point leaves r unchanged.
    r[sg.REF_POINT] = np.asarray(position, float) + np.array([1.0, 0.0, 0.0])
    return r


@dataclass(frozen=True)
class _LiftedLoop:
    """The closed-loop step split into its capture-tick and in-between versions (SX)."""

    tick: ca.Function  # (x, d) -> (x+, ∂x+/∂x, ∂x+/∂d)
    free: ca.Function  # (x) -> (x+, ∂x+/∂x)
    lifted: ca.Function  # (x) -> Φ(x, 0): n steps, tick on the first
    n: int
    layout: object
    sensing: object


def _lifted_loop(robot, controller, sensing, substeps: int) -> _LiftedLoop:
    from plant import _disturbances as dist
    from plant._closed_loop import NOISE_DIM, build_closed_loop_step

    if not sensing.ideal:
        ratio = controller.rate / sensing.rate
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise InvalidInput(
                f"controller rate {controller.rate} Hz must be a whole multiple of "
                f"the capture rate {sensing.rate} Hz"
            )
        n = int(round(ratio))
    else:
        n = 1
    # Unit noise scales: the noise inputs become the additive measurement error d.
    sens = dataclasses.replace(sensing, position_noise=1.0, attitude_noise=1.0)
    step, layout = build_closed_loop_step(robot, controller, sens, True, substeps)
    theta = np.concatenate([robot.rigid_body_parameters(), robot.actuator_parameters()])
    delta = dist.Disturbances().vector(1.0 / controller.rate)
    r = ca.DM(hover_reference())
    X = ca.SX.sym("x", layout.n_state)
    d = ca.SX.sym("d", 6)
    xt = step(X, r, 1.0, ca.vertcat(d, ca.DM.zeros(NOISE_DIM - 6)), theta, delta)[0]
    xf = step(X, r, 0.0, ca.DM.zeros(NOISE_DIM), theta, delta)[0]
    tick = ca.Function("tick_step", [X, d], [xt, ca.jacobian(xt, X), ca.jacobian(xt, d)])
    free = ca.Function("free_step", [X], [xf, ca.jacobian(xf, X)])
    f_tick = ca.Function("tick_only", [X], [ca.substitute(xt, d, ca.DM.zeros(6))])
    f_free = ca.Function("free_only", [X], [xf])
    Xm = ca.MX.sym("x", layout.n_state)
    xm = f_tick(Xm)
    if n > 1:
        xm = f_free.fold(n - 1)(xm)
    lifted = ca.Function("lifted", [Xm], [xm])
    return _LiftedLoop(tick, free, lifted, n, layout, sens)


def _torque_column(loop: _LiftedLoop, Ak: np.ndarray) -> np.ndarray:
    """``∂x+/∂τ`` of one step for a body disturbance torque ``τ``: the torque is
    ``delta[0:3] + d`` (``plant._disturbances.disturbance_torque``) with ``d`` the random-torque
    state, so it is ``∂x+/∂d`` without ``d``'s own update ``d+ = a d``."""
    S = loop.layout.state_slices()["random_torque"]
    B = Ak[:, S].copy()
    B[S, :] = 0.0
    return B


def _lifted_jacobians(loop: _LiftedLoop, x: np.ndarray, torque: bool = False):
    """``Φ(x)``, ``∂Φ/∂x`` and ``∂Φ/∂d`` by the chain rule over the ``n`` steps of one capture
    period (each factor CasADi's symbolic Jacobian of one step; ``n`` <= 20 matrix products);
    with ``torque``, also ``∂Φ/∂τ`` for a body disturbance torque held over the period."""
    xk, A, B = (np.array(m.full()) for m in loop.tick(x, np.zeros(6)))
    xk = xk.ravel()
    T = _torque_column(loop, A)
    with np.errstate(invalid="ignore", over="ignore"):  # checked by _check_finite after it
        for _ in range(loop.n - 1):
            xk, Ak = (np.array(m.full()) for m in loop.free(xk))
            xk = xk.ravel()
            A, B, T = Ak @ A, Ak @ B, Ak @ T + _torque_column(loop, Ak)
    return (xk, A, B, T) if torque else (xk, A, B)


def _hover_guess(robot, controller, sensing, layout) -> np.ndarray:
    from plant._sensing import initial_sensor_state
    from plant.rigid_body import state_vector

    p0 = np.asarray(HOVER_POSITION)
    q0 = np.array([1.0, 0, 0, 0])
    S = layout.state_slices()
    x = np.zeros(layout.n_state)
    x[S["rigid_body"]] = state_vector(position=p0)
    x[S["actuator"]] = robot.hover_actuator_state()
    x[S["u_prev"]] = [robot.hover_thrust, 0, 0, 0]
    if layout.n_sensor:
        x[S["sensor"]] = initial_sensor_state(sensing, p0, q0)
    y0 = np.concatenate([p0, np.zeros(6), q0, np.zeros(3)])
    x[S["controller"]] = controller.initial_state(y0, hover_reference())
    return x


def _check_finite(*arrays) -> None:
    """Refuse a hover map or Jacobian with non-finite entries (the least-squares and
    eigenvalue steps after it would meet NaN): a settle that diverged, or extreme gains that
    overflow the lifted loop."""
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise InvalidInput("controller: the hover map or its Jacobian is not finite at the hover "
                           "(the loop diverged or overflowed), so there is no linearization "
                           "(the loop is unstable)")


def _without_bookkeeping(controller, offset: int, A, B, C, B_torque=None):
    """``(A, B, C, B_torque)`` without the controller's bookkeeping states (``B_torque``, the
    disturbance-torque input, may be None).

    A controller may name states that only count (``controller.bookkeeping_states``, e.g. the
    MPC's QP-fallback counter): carried unchanged and read by nothing, each is a decoupled mode
    with its pole at 1, which says nothing about stability.  They are removed after checking
    that they are decoupled (their row and column of ``A`` the unit vector, no input).
    """
    names = list(getattr(controller, "bookkeeping_states", ()) or ())
    if not names:
        return A, B, C, B_torque
    all_names = list(controller.state_names)
    idx = [offset + all_names.index(n) for n in names]
    for j in idx:
        e = np.zeros(A.shape[0])
        e[j] = 1.0
        if not (np.allclose(A[:, j], e, rtol=0, atol=1e-12)
                and np.allclose(A[j, :], e, rtol=0, atol=1e-12)
                and np.allclose(B[j], 0, rtol=0, atol=1e-12)):
            raise InvalidInput(f"controller: its bookkeeping state {all_names[j - offset]!r} is "
                               "not decoupled from the loop")
    keep = np.setdiff1d(np.arange(A.shape[0]), idx)
    return (A[np.ix_(keep, keep)], B[keep], C[:, keep],
            None if B_torque is None else B_torque[keep])


def linearize_hover(robot, controller, *, sensing=None, substeps: int = 1,
                    settle_time: float = 3.0, margins: bool = True) -> ClosedLoopLinearization:
    """Linearize the full closed loop (plant + sensing + controller) about hover.

    Parameters
    ----------
    robot
        A ``plant.Robot`` (``plant.bee_plus_plus()``, ``plant.robobee()``).
    controller
        Anything satisfying ``plant.Controller`` (``controllers.BeeCascaded(robot)``, ...).
    sensing
        A ``plant.Sensing``; default the robot's (realistic: 500 Hz, its latency, filters).
    substeps
        RK4 steps per controller step in the plant.
    settle_time
        Noise-free hover flown first (s) to reach the hover state from the nominal guess
        (integrators and adaptive estimates settle), then polished by Newton's method on
        ``Φ(x) = x`` (least-squares steps where ``I - ∂Φ/∂x`` is singular).
    margins
        Compute the six loops' margins (:func:`loop_margins`); ``False`` leaves ``margins``
        empty (poles only, faster).

    Returns
    -------
    ClosedLoopLinearization
    """
    sensing = robot.sensing if sensing is None else sensing
    loop = _lifted_loop(robot, controller, sensing, substeps)
    layout, sens, n = loop.layout, loop.sensing, loop.n
    dt = n / controller.rate
    x = _hover_guess(robot, controller, sens, layout)
    n_settle = max(1, int(round(settle_time / dt)))
    x = np.array(loop.lifted.fold(n_settle)(x).full()).ravel()
    # Newton on Φ(x) = x; least squares when I - ∂Φ/∂x is singular (a continuum of hover
    # states, e.g. adaptive estimates that hover does not excite): the minimum-norm step.
    S = layout.state_slices()
    keep = np.ones(layout.n_state, dtype=bool)
    for name in ("random_torque", "random_force"):
        keep[S[name]] = False
    last, best = np.inf, x
    for _ in range(8):
        fx, A, _ = _lifted_jacobians(loop, x)
        _check_finite(fx, A)
        r = np.linalg.norm(fx - x)
        if r < last:
            best = x
        # Converged, or stalled at the rounding level of the map.
        if r <= 1e-13 * max(1.0, np.linalg.norm(x)) or r > 0.1 * last:
            break
        last = r
        # The disturbance states are exogenous and stay at zero (the noise-free settle keeps
        # them there): a minimum-norm step over them could trade the slow (a ~ 1 - h / T_c)
        # random vertical force against the thrust-offset estimate.
        step = np.zeros(x.size)
        step[keep] = np.linalg.lstsq((A - np.eye(x.size))[:, keep], fx - x, rcond=1e-12)[0]
        x = x - step
    x = best
    fx, A, B, B_torque = _lifted_jacobians(loop, x, torque=True)
    _check_finite(fx, A, B)
    res = float(np.linalg.norm(fx - x) / max(1.0, np.linalg.norm(x)))
    rb0 = S["rigid_body"].start
    C = np.zeros((6, layout.n_state))
    C[0:3, rb0:rb0 + 3] = np.eye(3)
    # Attitude rotation vector 2 vec(q) about the hover attitude (q ≈ [1, 0, 0, 0]).
    C[3:6, rb0 + 7:rb0 + 10] = 2 * np.eye(3)
    # the disturbance-torque input loses the same rows (a (n+1)-row input against an n-state A
    # broke the torque-to-attitude gain of the MPC)
    A, B, C, B_torque = _without_bookkeeping(controller, S["controller"].start, A, B, C,
                                             B_torque)
    sys = control.StateSpace(A, B, C, np.eye(6), dt)
    poles = np.linalg.eigvals(A)
    nz = poles[np.abs(poles) > 1e-12]
    s = np.log(nz.astype(complex)) / dt
    order = np.argsort(np.abs(s.real))
    s = s[order][:8]
    wn = np.abs(s)
    zeta = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1), 1.0)
    dominant = np.column_stack([s.real, s.imag, wn, zeta])
    rho = float(np.abs(poles).max())
    # A margin is a distance from instability: an unstable loop has none (not -42 deg, not inf).
    margins = loop_margins(sys) if margins and rho <= 1 + 1e-9 else {}
    if rho < 1 - 1e-9:
        verdict = "asymptotically stable"
    elif rho <= 1 + 1e-9:
        n_marg = int(np.sum(np.abs(np.abs(poles) - 1) <= 1e-9))
        verdict = f"marginal ({n_marg} pole(s) on the unit circle)"
    else:
        verdict = "unstable"
    return ClosedLoopLinearization(
        robot=robot.name, controller=getattr(controller, "name", type(controller).__name__),
        latency=0.0 if sensing.ideal else sens.delay_samples / sens.rate, dt=dt, system=sys,
        poles=poles, spectral_radius=rho, stable=verdict == "asymptotically stable",
        dominant=dominant, margins=margins, x_hover=x, fixed_point_residual=res, verdict=verdict,
        torque_input=B_torque)
