"""The MPC's condensed quadratic program, built once per controller from its model and weights.

Error state ``eps = [e, xi]``: ``e = z - z_ref`` (the reduced state of
:mod:`controllers.mpc.model` minus the reference state) and ``xi`` the integral of the position
and yaw errors.  Decision variables ``v = [w_0 .. w_{N-1}, s]``: the moves in scaled units,
``u_k = u_hover + D w_k`` with ``D = diag(m g, max_torque)``, and one slack ``s >= 0`` of the
soft tilt bound.  Over the horizon (sample ``dt``, ``N`` steps)::

    e_{k+1}  = A e_k + B D w_k + (A Z_k - Z_{k+1}) rho        (exact for the linear model)
    xi_{k+1} = xi_k + dt C e_k                                (C picks position and yaw)
    min  sum_{k=1}^{N-1} |eps_k|_Q^2 + |eps_N|_P^2 + sum_{k=0}^{N-1} |D w_k - U_k rho|_R^2
         + mu s^2 + mu_1 s
    s.t. lower <= L (u_hover + D w_k) <= upper          (the robot's actuator_limit_signals)
         |theta_{1,2}(k)| <= tilt_max + s,  k = 1..N    (predicted absolute roll and pitch)

with ``rho`` the reference jet (:func:`controllers.mpc.model.reference_maps`) and ``P`` the
solution of the discrete algebraic Riccati equation of ``(A_eps, B_eps, Q, R)`` (SciPy): without
active constraints the first move is the infinite-horizon LQR move for every horizon.  Condensed:
``0.5 v' H v + (F_e eps_0 + F_r rho)' v``, ``H`` and ``F`` normalized by the mean diagonal of the
move block (the solution is unchanged, the solver's tolerances meet numbers of order one).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import scipy.linalg

from controllers.mpc.model import N_JET, HoverModel, reference_maps, zero_order_hold
from microflight import InvalidInput

#: Quadratic and linear penalty of the tilt slack, relative to the normalized cost.
SLACK_QUADRATIC = 1e4
SLACK_LINEAR = 1e2
#: Integral states: position (3) and yaw (1).
N_INTEGRAL = 4


@dataclasses.dataclass(frozen=True)
class Structure:
    """Weight-independent data of the QP (prediction, constraints).

    Attributes
    ----------
    A, B : numpy.ndarray
        Augmented error dynamics ``eps+ = A eps + B w + c rho`` (scaled moves).
    C_rho : numpy.ndarray
        ``(N, n_eps, N_JET)``: ``c_k`` of each step.
    Phi, G, Psi : numpy.ndarray
        Stacked prediction ``eps_{1..N} = Phi eps_0 + G w + Psi rho``.
    Z, U : numpy.ndarray
        Reference maps (``N + 1`` steps) of :func:`reference_maps`.
    D : numpy.ndarray
        (4,) move scales.
    L : numpy.ndarray
        ``(m, 4)`` limit rows in scaled moves (one step), ``lower_w <= L w <= upper_w``.
    lower_w, upper_w : numpy.ndarray
        Their bounds.
    box_lower, box_upper : numpy.ndarray
        (4,) simple bounds on each scaled move.
    tilt_eps, tilt_rho, tilt_w : numpy.ndarray
        Predicted absolute roll and pitch ``(2N,)`` = ``tilt_eps eps_0 + tilt_rho rho + tilt_w w``.
    A_qp : numpy.ndarray
        Constraint matrix over ``v``: ``N m`` limit rows, then ``2N`` upper and ``2N`` lower
        tilt rows.
    names : tuple of str
        The limited signals' names.
    """

    A: np.ndarray
    B: np.ndarray
    C_rho: np.ndarray
    Phi: np.ndarray
    G: np.ndarray
    Psi: np.ndarray
    Z: np.ndarray
    U: np.ndarray
    D: np.ndarray
    L: np.ndarray
    lower_w: np.ndarray
    upper_w: np.ndarray
    box_lower: np.ndarray
    box_upper: np.ndarray
    tilt_eps: np.ndarray
    tilt_rho: np.ndarray
    tilt_w: np.ndarray
    A_qp: np.ndarray
    names: tuple

    @property
    def horizon(self) -> int:
        """N."""
        return self.C_rho.shape[0]

    @property
    def n_eps(self) -> int:
        """Size of the error state."""
        return self.A.shape[0]

    @property
    def n_v(self) -> int:
        """Decision variables ``4 N + 1``."""
        return 4 * self.horizon + 1


def limit_rows(robot, u_hover: np.ndarray):
    """The robot's actuator limits as linear rows in the command (``robot.actuator_limit_signals``).

    Parameters
    ----------
    robot : plant.Robot
        The robot.
    u_hover : numpy.ndarray
        (4,) hover command.

    Returns
    -------
    tuple
        ``(L (m, 4), lower (m,), upper (m,), names)`` with ``lower <= L du <= upper`` for
        the deviation ``du = u - u_hover``.

    Raises
    ------
    MicroflightError
        Limits that are not linear in ``[f, tau]`` (a linear MPC cannot hold them exactly).
    """
    f, tau = ca.SX.sym("f"), ca.SX.sym("tau", 3)
    sig = robot.actuator_limit_signals(f, tau)
    u = ca.vertcat(f, tau)
    jac = ca.jacobian(sig.values, u)
    if ca.depends_on(jac, u):
        raise InvalidInput("robot: its actuator_limit_signals are not linear in [f, tau]; the "
                           "linear MPC needs linear limits")
    fun = ca.Function("limit_rows", [u], [sig.values, jac])
    val0, L = (np.array(m.full()) for m in fun(np.asarray(u_hover, dtype=float)))
    offset = val0.ravel()  # the signals at hover: the rows bound the deviation L du
    return L, sig.lower - offset, sig.upper - offset, sig.names


def structure(robot, model: HoverModel, dt: float, horizon: int) -> Structure:
    """The weight-independent part of the QP (module docstring).

    Parameters
    ----------
    robot : plant.Robot
        The robot (limits, scales).
    model : HoverModel
        Its hover linearization.
    dt : float
        MPC sample period (s).
    horizon : int
        N.

    Returns
    -------
    Structure
    """
    N, nz = int(horizon), model.n_state
    Ad, Bd = zero_order_hold(model.A, model.B, dt)
    D = np.concatenate([[model.u_hover[0]], np.asarray(robot.max_torque, float).reshape(3)])
    ne = nz + N_INTEGRAL
    A = np.zeros((ne, ne))
    A[:nz, :nz] = Ad
    A[nz:, nz:] = np.eye(N_INTEGRAL)
    A[nz:nz + 3, 0:3] = dt * np.eye(3)
    A[nz + 3, 8] = dt
    B = np.zeros((ne, 4))
    B[:nz] = Bd * D
    Z, U = reference_maps(robot, model, dt, N + 1)
    C_rho = np.zeros((N, ne, N_JET))
    for k in range(N):
        C_rho[k, :nz] = Ad @ Z[k] + Bd @ U[k] - Z[k + 1]
    # stacked prediction eps_{k+1} for k = 0..N-1
    Phi = np.zeros((N * ne, ne))
    G = np.zeros((N * ne, 4 * N))
    Psi = np.zeros((N * ne, N_JET))
    Ak, Gk, Pk = np.eye(ne), np.zeros((ne, 4 * N)), np.zeros((ne, N_JET))
    for k in range(N):
        Ak, Gk, Pk = A @ Ak, A @ Gk, A @ Pk + C_rho[k]
        Gk[:, 4 * k:4 * k + 4] += B
        Phi[k * ne:(k + 1) * ne], G[k * ne:(k + 1) * ne], Psi[k * ne:(k + 1) * ne] = Ak, Gk, Pk
    L, lo, hi, names = limit_rows(robot, model.u_hover)
    Lw = L * D
    # rows with one non-zero are simple bounds on a move; keep the others as rows
    box_lo, box_hi = np.full(4, -np.inf), np.full(4, np.inf)
    keep = []
    for i in range(Lw.shape[0]):
        nzs = np.flatnonzero(np.abs(Lw[i]) > 1e-14 * np.abs(Lw[i]).max())
        if nzs.size == 1:
            j, a = nzs[0], Lw[i, nzs[0]]
            b1, b2 = sorted((lo[i] / a, hi[i] / a))
            box_lo[j], box_hi[j] = max(box_lo[j], b1), min(box_hi[j], b2)
        else:
            keep.append(i)
    scale = np.abs(Lw[keep]).max(axis=1) if keep else np.zeros(0)
    Lk = Lw[keep] / scale[:, None] if keep else np.zeros((0, 4))
    lo_k = lo[keep] / scale if keep else np.zeros(0)
    hi_k = hi[keep] / scale if keep else np.zeros(0)
    # predicted absolute roll/pitch at k = 1..N: e + z_ref
    rows = [k * ne + i for k in range(N) for i in (6, 7)]
    Zt = np.concatenate([Z[k + 1][[6, 7]] for k in range(N)])
    tilt_eps, tilt_w, tilt_rho = Phi[rows], G[rows], Psi[rows] + Zt
    m = Lk.shape[0]
    A_qp = np.zeros((N * m + 4 * N, 4 * N + 1))
    for k in range(N):
        A_qp[k * m:(k + 1) * m, 4 * k:4 * k + 4] = Lk
    A_qp[N * m:N * m + 2 * N, :4 * N] = tilt_w
    A_qp[N * m:N * m + 2 * N, -1] = -1.0
    A_qp[N * m + 2 * N:, :4 * N] = tilt_w
    A_qp[N * m + 2 * N:, -1] = 1.0
    return Structure(A=A, B=B, C_rho=C_rho, Phi=Phi, G=G, Psi=Psi, Z=Z, U=U, D=D, L=Lk,
                     lower_w=lo_k, upper_w=hi_k, box_lower=box_lo, box_upper=box_hi,
                     tilt_eps=tilt_eps, tilt_rho=tilt_rho, tilt_w=tilt_w, A_qp=A_qp,
                     names=tuple(names))


@dataclasses.dataclass(frozen=True)
class CostData:
    """Weight-dependent numbers of the QP.

    Attributes
    ----------
    H : numpy.ndarray
        ``(n_v, n_v)`` normalized Hessian.
    F_eps, F_rho : numpy.ndarray
        Gradient maps ``g = F_eps eps_0 + F_rho rho``.
    P : numpy.ndarray
        Terminal weight (DARE solution, unnormalized).
    K : numpy.ndarray
        ``(4, n_eps)`` the LQR gain ``w = -K eps`` of the same weights.
    Q, R : numpy.ndarray
        Stage weights (scaled moves for ``R``).
    """

    H: np.ndarray
    F_eps: np.ndarray
    F_rho: np.ndarray
    P: np.ndarray
    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray


def cost_data(st: Structure, q_diag: np.ndarray, r_diag_si: np.ndarray) -> CostData:
    """Condensed Hessian and gradient maps for the stage weights (module docstring).

    Parameters
    ----------
    st : Structure
        The QP's structure.
    q_diag : numpy.ndarray
        ``(n_eps,)`` state weights.
    r_diag_si : numpy.ndarray
        (4,) input weights in SI units.

    Returns
    -------
    CostData
    """
    N, ne = st.horizon, st.n_eps
    Q = np.diag(q_diag)
    R = np.diag(r_diag_si * st.D**2)
    try:
        P = scipy.linalg.solve_discrete_are(st.A, st.B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InvalidInput(f"weights: no stabilizing Riccati solution ({exc})") from None
    K = np.linalg.solve(R + st.B.T @ P @ st.B, st.B.T @ P @ st.A)
    Qbar = scipy.linalg.block_diag(*([Q] * (N - 1) + [P]))
    Rbar = scipy.linalg.block_diag(*([R] * N))
    Ubar = np.concatenate([np.diag(1 / st.D) @ st.U[k] for k in range(N)])  # scaled u_ref
    Hw = 2 * (st.G.T @ Qbar @ st.G + Rbar)
    Fe = 2 * st.G.T @ Qbar @ st.Phi
    Fr = 2 * (st.G.T @ Qbar @ st.Psi - Rbar @ Ubar)
    c = float(np.mean(np.diag(Hw)))
    H = np.zeros((st.n_v, st.n_v))
    H[:4 * N, :4 * N] = (Hw + Hw.T) / (2 * c)
    H[-1, -1] = 2 * SLACK_QUADRATIC
    Fe_v = np.vstack([Fe / c, np.zeros((1, ne))])
    Fr_v = np.vstack([Fr / c, np.zeros((1, N_JET))])
    return CostData(H=H, F_eps=Fe_v, F_rho=Fr_v, P=P, K=K, Q=Q, R=R)


def error_state_names(n_actuator: int) -> list[str]:
    """Names of the error-state entries ``eps``.

    Parameters
    ----------
    n_actuator : int
        Actuator states.

    Returns
    -------
    list of str
    """
    body = ["e_px", "e_py", "e_pz", "e_vx", "e_vy", "e_vz", "e_roll", "e_pitch", "e_yaw",
            "e_wx", "e_wy", "e_wz"]
    return body + [f"e_xa{i}" for i in range(n_actuator)] + ["xi_x", "xi_y", "xi_z", "xi_yaw"]

