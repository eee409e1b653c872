"""Transcription of the minimum-torque problem into a scaled CasADi NLP.

Decision variables
    The free directions of the equality constraints of the minimum-derivative problem
    (:func:`trajgen.constraints.equality_constraints`: waypoints, zero end derivatives,
    continuity): ``c = c_p + Z z`` with ``Z`` an orthonormal basis of the null space of ``A``
    and ``c_p`` a particular solution, one column per axis.  The equalities then hold exactly
    for every ``z`` and IPOPT only sees the limits as inequalities.

Scaling (the torques are ~1e-7 N m, so nothing is left in SI inside the solver)
    time by the total duration ``T`` (segment ``i`` covers the fraction ``r_i``), positions by the
    largest waypoint span ``L`` about the first waypoint (yaw in rad, unscaled), torques by
    ``robot.max_torque`` and thrust by ``robot.max_thrust``; the objective is divided by its value
    at the minimum-snap start, so IPOPT starts at f = 1.

Objective
    ``(1/T) int sum_i w_i (tau_i / tau_max_i)^2 dt`` (+ ``w_f (1/T) int (T df/dt / f_max)^2 dt``)
    by Gauss-Legendre quadrature on every segment; ``tau`` and ``f`` come from the robot's flat
    map (:func:`plant.flatness.flat_function`) called symbolically on the node values, all nodes
    in one mapped call.

The total duration ``T`` is an NLP parameter, so one built solver serves a bisection on ``T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg as sla

from trajgen._basis import derivative_factors
from trajgen.constraints import equality_constraints
from trajgen.feedforward import actuator_limits, flat_map
from trajgen.polynomial import PiecewisePolynomial

_IPOPT_DEFAULTS = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-9,
    "acceptable_tol": 1e-6,
    "constr_viol_tol": 1e-9,
    "max_iter": 400,
    "mu_strategy": "adaptive",
}


def _node_matrix(degree: int, r: int, s: np.ndarray) -> np.ndarray:
    """Rows ``d^r s^k / ds^r`` at the points ``s``: (len(s), degree+1)."""
    f = derivative_factors(degree, r)
    k = np.arange(degree + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        pw = np.where(k[None, :] >= r, s[:, None] ** np.maximum(k - r, 0)[None, :], 0.0)
    return f[None, :] * pw


@dataclass(frozen=True)
class NodeSet:
    """Points (segment index, normalized time) with their quadrature weights (fraction of T)."""

    segment: np.ndarray
    s: np.ndarray
    weight: np.ndarray

    @property
    def size(self) -> int:
        return int(self.s.size)


def gauss_nodes(fractions: np.ndarray, n: int) -> NodeSet:
    """``n`` Gauss-Legendre nodes per segment; weights sum to 1 over the trajectory."""
    x, w = np.polynomial.legendre.leggauss(n)
    seg = np.repeat(np.arange(fractions.size), n)
    return NodeSet(seg, np.tile((x + 1) / 2, fractions.size), (fractions[:, None] * w / 2).ravel())


def uniform_nodes(num_segments: int, n: int) -> NodeSet:
    """``n + 1`` equally spaced points per segment, end points included (knots once)."""
    segs, ss = [], []
    for i in range(num_segments):
        s = np.linspace(0.0, 1.0, n + 1)
        s = s if i == 0 else s[1:]
        segs.append(np.full(s.size, i))
        ss.append(s)
    seg, s = np.concatenate(segs), np.concatenate(ss)
    return NodeSet(seg, s, np.zeros(s.size))


class TorqueTranscription:
    """The minimum-torque problem of fixed waypoints, time split and degree (see module doc).

    Parameters
    ----------
    waypoints : (N+1, D) with D = 3 (yaw held at ``yaw_const``) or D = 4 (yaw optimized too).
    times : (N+1,) strictly increasing; only the split ``r_i = h_i / T`` is built in, the total
        duration is a parameter of every function below.
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        times: np.ndarray,
        robot: object,
        *,
        degree: int,
        continuity: int,
        end_derivatives: int,
        yaw_const: float = 0.0,
        torque_weights: np.ndarray,
        thrust_rate_weight: float,
        limits: bool = True,
        min_thrust: float = 0.0,
    ) -> None:
        self.robot = robot
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.dim = self.waypoints.shape[1]
        self.degree, self.continuity, self.end_derivatives = degree, continuity, end_derivatives
        self.yaw_const = float(yaw_const)
        self.duration = float(self.times[-1] - self.times[0])
        self.fractions = np.diff(self.times) / self.duration
        self.num_segments = self.fractions.size
        span = np.ptp(self.waypoints[:, :3], axis=0).max()
        self.offset = self.waypoints[0].copy()
        self.scale = np.ones(self.dim)
        self.scale[:3] = span if span > 0 else 1.0
        wn = (self.waypoints - self.offset) / self.scale
        tn = np.concatenate([[0.0], np.cumsum(self.fractions)])
        A, B = equality_constraints(
            wn, tn, order=4, degree=degree, continuity=continuity, end_derivatives=end_derivatives
        )
        A = A.toarray()
        self.Z = sla.null_space(A)
        self.Cp = np.linalg.lstsq(A, B, rcond=None)[0]
        self.nfree = self.Z.shape[1]
        self.limits = actuator_limits(robot)
        self.fmap = flat_map(robot)
        x, y = ca.SX.sym("flat", 15), ca.SX.sym("yaw", 3)
        out = self.fmap(x, y)
        #: thrust and torque only (the attitude output is not needed inside the NLP)
        self.wrench = ca.Function("flat_wrench", [x, y], [out[3], out[4]])
        self.torque_weights = np.asarray(torque_weights, dtype=float)
        self.thrust_rate_weight = float(thrust_rate_weight)
        self._taumax = self.limits.upper[1:4]
        self._fmax = self.limits.upper[0]
        self.with_limits = bool(limits)
        m = self.limits.size
        self.lbn = np.zeros(m) if limits else np.full(m, -np.inf)
        self.ubn = np.ones(m) if limits else np.full(m, np.inf)
        self.lbn[0] = float(min_thrust) / self._fmax  # thrust floor (regularity of the flat map)

    def margins(self, g: np.ndarray) -> np.ndarray:
        """Normalized margins (K, m) of normalized signals ``g`` (m*K node-major or (K, m))."""
        g = np.asarray(g, dtype=float).reshape(-1, self.limits.size)
        with np.errstate(invalid="ignore"):
            return np.minimum(g - self.lbn, self.ubn - g)

    def bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lbg, ubg)`` of the normalized signals at ``k`` nodes (node-major)."""
        return np.tile(self.lbn, k), np.tile(self.ubn, k)

    # ----------------------------------------------------------------- coefficients
    def coefficients(self, z: np.ndarray) -> np.ndarray:
        """Physical coefficients (N, degree+1, D) of the free variables ``z`` (nfree, D)."""
        c = (self.Cp + self.Z @ np.asarray(z).reshape(self.nfree, self.dim)) * self.scale
        c = c.reshape(self.num_segments, self.degree + 1, self.dim)
        c[:, 0, :] += self.offset
        return c

    def trajectory(self, z: np.ndarray, duration: float) -> PiecewisePolynomial:
        """PiecewisePolynomial of ``z`` flown in ``duration`` (3-D or 4-D as the waypoints)."""
        times = self.times[0] + duration * np.concatenate([[0.0], np.cumsum(self.fractions)])
        return PiecewisePolynomial(times, self.coefficients(z))

    def free_from(self, traj: PiecewisePolynomial) -> np.ndarray:
        """Free variables (nfree, D) of a trajectory satisfying the same equalities."""
        c = np.array(traj.coefficients[:, :, : self.dim], dtype=float)
        c[:, 0, :] -= self.offset
        cn = (c / self.scale).reshape(-1, self.dim)
        return self.Z.T @ (cn - self.Cp)

    # ----------------------------------------------------------------- symbolic maps
    def _derivatives(self, z: ca.MX, T: ca.MX, nodes: NodeSet, count: int) -> list[ca.MX]:
        """Physical derivatives 0..count-1 at the nodes, each (K, D)."""
        C = ca.DM(self.Cp) + ca.DM(self.Z) @ z
        nc = self.degree + 1
        out = []
        for r in range(count):
            V = np.zeros((nodes.size, self.num_segments * nc))
            for i in range(self.num_segments):
                m = nodes.segment == i
                V[np.ix_(m, np.arange(i * nc, (i + 1) * nc))] = (
                    _node_matrix(self.degree, r, nodes.s[m]) / self.fractions[i] ** r
                )
            P = ca.mtimes(ca.DM(V), C) @ ca.diag(ca.DM(self.scale)) / T**r
            if r == 0:
                P = P + ca.repmat(ca.DM(self.offset).T, nodes.size, 1)
            out.append(P)
        return out

    def _flat_inputs(self, d: list[ca.MX], k: int, first: int = 0) -> tuple[ca.MX, ca.MX]:
        """Flat (15, K) and yaw (3, K) inputs from derivatives ``first..first+4``."""
        flat = ca.vertcat(*[d[first + r][:, :3].T for r in range(5)])
        if self.dim == 4:
            yaw = ca.vertcat(*[d[first + r][:, 3].T for r in range(3)])
        else:
            yaw = ca.repmat(ca.DM([self.yaw_const if first == 0 else 0.0, 0.0, 0.0]), 1, k)
        return flat, yaw

    def objective(self, z: ca.MX, T: ca.MX, nodes: NodeSet) -> ca.MX:
        """Scaled objective (see module doc) at the quadrature ``nodes``."""
        k = nodes.size
        with_rate = self.thrust_rate_weight > 0
        d = self._derivatives(z, T, nodes, 6 if with_rate else 5)
        flat, yaw = self._flat_inputs(d, k)
        out = self.wrench.map(k)(flat, yaw)
        tau = out[1] / ca.repmat(ca.DM(self._taumax), 1, k)
        w = ca.DM(nodes.weight).T
        J = ca.sum2(w * ca.mtimes(ca.DM(self.torque_weights).T, tau**2))
        if with_rate:
            dflat, dyaw = self._flat_inputs(d, k, first=1)
            rate = self._thrust_rate().map(k)(flat, yaw, dflat, dyaw) * T / self._fmax
            J = J + self.thrust_rate_weight * ca.sum2(w * rate**2)
        return J

    def _thrust_rate(self) -> ca.Function:
        """``df/dt`` from the flat map by forward AD along the flat-output derivatives."""
        x, y = ca.SX.sym("flat", 15), ca.SX.sym("yaw", 3)
        dx, dy = ca.SX.sym("dflat", 15), ca.SX.sym("dyaw", 3)
        f = self.fmap(x, y)[3]
        df = ca.jtimes(f, ca.vertcat(x, y), ca.vertcat(dx, dy))
        return ca.Function("thrust_rate", [x, y, dx, dy], [df])

    def normalized_limits(self, z: ca.MX, T: ca.MX, nodes: NodeSet) -> ca.MX:
        """Limited signals mapped to [0, 1] at ``nodes``: (m * K,) column, node-major."""
        k = nodes.size
        flat, yaw = self._flat_inputs(self._derivatives(z, T, nodes, 5), k)
        out = self.wrench.map(k)(flat, yaw)
        vals = self.limits.function.map(k)(out[0], out[1])
        lo = ca.repmat(ca.DM(self.limits.lower), 1, k)
        wd = ca.repmat(ca.DM(self.limits.width), 1, k)
        return ca.vec((vals - lo) / wd)

    # ----------------------------------------------------------------- solvers
    def evaluator(self, quad: NodeSet, cons: NodeSet) -> ca.Function:
        """Numeric ``(z, T) -> (objective (unscaled), normalized limits)``."""
        z = ca.MX.sym("z", self.nfree, self.dim)
        T = ca.MX.sym("T")
        return ca.Function(
            "evaluate", [z, T], [self.objective(z, T, quad), self.normalized_limits(z, T, cons)]
        )

    def solver(self, quad: NodeSet, cons: NodeSet | None, options: dict | None) -> ca.Function:
        """IPOPT solver; parameters ``[T, 1/J_scale]``, ``x = vec(z)``."""
        z = ca.MX.sym("z", self.nfree, self.dim)
        p = ca.MX.sym("p", 2)
        f = self.objective(z, p[0], quad) * p[1]
        g = self.normalized_limits(z, p[0], cons) if cons is not None else ca.MX(0, 1)
        return ca.nlpsol(
            "minimum_torque",
            "ipopt",
            {"x": ca.vec(z), "p": p, "f": f, "g": g},
            _ipopt_options(options),
        )

    def margin_solver(self, cons: NodeSet, options: dict | None) -> ca.Function:
        """Phase 1: maximize the smallest normalized margin ``t``; ``x = [vec(z), t]``, p = T.

        Constraints ``g - t >= lb`` and ``g + t <= ub`` (bounds from :meth:`phase_one_bounds`):
        every limit holds iff ``t* >= 0``.
        """
        z = ca.MX.sym("z", self.nfree, self.dim)
        t = ca.MX.sym("t")
        T = ca.MX.sym("T")
        gn = self.normalized_limits(z, T, cons)
        g = ca.vertcat(gn - t, gn + t)
        return ca.nlpsol(
            "max_margin",
            "ipopt",
            {"x": ca.vertcat(ca.vec(z), t), "p": T, "f": -t, "g": g},
            _ipopt_options(options),
        )

    def phase_one_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lbg, ubg)`` of :meth:`margin_solver` at ``k`` nodes."""
        lb, ub = self.bounds(k)
        inf = np.full(lb.size, np.inf)
        return np.concatenate([lb, -inf]), np.concatenate([inf, ub])


def _ipopt_options(options: dict | None) -> dict:
    ipopt = dict(_IPOPT_DEFAULTS)
    ipopt.update(options or {})
    return {"ipopt": ipopt, "print_time": False, "expand": False, "error_on_fail": False}
