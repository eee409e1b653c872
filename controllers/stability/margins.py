"""Loop margins of a linearized closed loop broken at its measurements.

With ``e = C x + d`` the sampled pose and ``d`` an additive measurement error, the closed loop
of :func:`controllers.stability.linearize_hover` gives the sensitivity
``S = T_{d->e} = I + C (zI - A)^-1 B`` exactly, and the loop gain of axis ``i`` with the other
loops closed is ``L_i = 1/S_ii - 1``, in state space ``(A - B_i C_i, B_i, -C_i, 0)`` (exact, since
``D = 1``).  ``control.margin`` of ``L_i`` gives the gain and phase margins; the delay margin is
``(PM mod 360°) / ω_c`` (smallest over the gain crossovers).  The inner attitude loops are also
reported with the lateral position loops open (``L = [S_sub^-1 - I]_00`` over the broken
channels); see :mod:`controllers.stability.linear` for why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop broken at its measurement (see module docstring).

    ``gain_margin`` is ``control.margin``'s (the crossing nearest 0 dB; inf when the phase never
    crosses -180°); ``gain_margin_up`` / ``gain_margin_down`` the smallest increase and decrease
    factors (a conditionally stable loop has both), ``phase_margin`` in degrees at the gain
    crossover ``crossover`` (rad/s), ``delay_margin`` (s) the extra latency in this loop alone
    that destabilizes it (``(PM mod 360°) / ω_c``, smallest over all gain crossovers),
    ``stability_margin`` the smallest
    distance of ``L`` to -1 (``1 / max |S|``).  ``open_loop_unstable`` counts the poles of ``L``
    outside the unit circle: when it is not 0 (roll/pitch with the position loop closed: the
    broken attitude loop leaves the position loop unstable), the Nyquist criterion needs that
    many encirclements and a negative phase margin does not mean instability.

    Attributes
    ----------
    axis : str
        Loop name (``"x"``, ..., ``"roll|xy open"``).
    gain_margin, gain_margin_up, gain_margin_down : float
        See above (factors).
    phase_margin : float
        Degrees.
    crossover, phase_crossover : float
        Gain and phase crossover frequencies (rad/s).
    delay_margin : float
        Seconds.
    stability_margin : float
        ``1 / max |S|``.
    open_loop_unstable : int
        Unstable poles of ``L``.
    """

    axis: str
    gain_margin: float
    gain_margin_up: float
    gain_margin_down: float
    phase_margin: float
    crossover: float
    phase_crossover: float
    delay_margin: float
    stability_margin: float
    open_loop_unstable: int = 0

    @property
    def gain_margin_db(self) -> float:
        """``gain_margin`` in dB."""
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    @property
    def sensitivity_peak(self) -> float:
        """``Ms = max |S|`` of this loop (``1 / stability_margin``): the worst amplification of
        a disturbance at the measurement; Ms <= 2 guarantees GM >= 2 and PM >= 29°."""
        return 1.0 / self.stability_margin if self.stability_margin > 0 else math.inf

    @property
    def gain_margin_min(self) -> float:
        """The smallest factor by which the loop gain may change, up or down, before the loop
        goes unstable: ``min(gain_margin_up, 1 / gain_margin_down)``."""
        down = 1.0 / self.gain_margin_down if self.gain_margin_down > 0 else math.inf
        return min(self.gain_margin_up, down)


def loop_gain(sys: control.StateSpace, i: int) -> control.StateSpace:
    """``L_i = 1/S_ii - 1`` of loop ``i`` broken at its measurement, as a ``control.StateSpace``
    (exact since ``D = 1``: ``(A - B_i C_i, B_i, -C_i, 0)``, module docstring).

    Parameters
    ----------
    sys : control.StateSpace
        A :func:`linearize_hover` system.
    i : int
        Loop (measurement channel) index.
    """
    A, B, C = sys.A, sys.B[:, [i]], sys.C[[i], :]
    return control.StateSpace(A - B @ C, B, -C, 0, sys.dt)


def sensitivity_response(sys: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """``S(e^{jωT})`` (F, 6, 6) of the closed loop on a frequency grid.

    One complex Schur form ``A = Z T Z^H`` (backward stable even for the delay line's Jordan
    blocks at z = 0), then one triangular solve per frequency for all six inputs.

    Parameters
    ----------
    sys : control.StateSpace
        A :func:`linearize_hover` system.
    omega : (F,) array
        Frequencies (rad/s).
    """
    return _frequency_response(sys.A, sys.B, sys.C, sys.D, sys.dt, omega)


def _frequency_response(A, B, C, D, dt: float, omega: np.ndarray) -> np.ndarray:
    """``C (e^{jωT} I - A)^-1 B + D`` (F, p, m) through one complex Schur form of ``A``."""
    from scipy.linalg import schur, solve_triangular

    T, Z = schur(np.asarray(A).astype(complex), output="complex")
    ZB = Z.conj().T @ B
    CZ = C @ Z
    z = np.exp(1j * omega * dt)
    eye = np.eye(T.shape[0])
    out = np.empty((omega.size, C.shape[0], B.shape[1]), complex)
    for k, zk in enumerate(z):
        out[k] = CZ @ solve_triangular(zk * eye - T, ZB) + D
    return out


@dataclass(frozen=True)
class TorqueToAttitude:
    """The disturbance-to-attitude gain of a linearized hover loop: body disturbance torque
    ``τ`` (N m) to attitude (rotation vector, rad), from :func:`torque_to_attitude`.

    Attributes
    ----------
    peak : float
        ``max_ω σ_max(G(e^{jωT}))`` (rad per N m): the largest attitude amplitude per unit
        torque amplitude at any frequency.
    peak_frequency : float
        Where it is reached (rad/s).
    static : float
        ``σ_max(G(1))`` (rad per N m): the steady tilt per unit constant torque.
    rms : (3,) array or None
        Stationary RMS roll, pitch, yaw (rad) under a Gauss-Markov random torque (``std``,
        ``correlation_time``), from the discrete Lyapunov equation of the loop driven by it;
        ``None`` when none was given.
    """

    peak: float
    peak_frequency: float
    static: float
    rms: np.ndarray | None = None


def torque_to_attitude(lin, std=None, correlation_time: float | None = None,
                       n_freq: int = 400) -> TorqueToAttitude:
    """Disturbance-to-attitude gain of a stable :func:`linearize_hover` result.

    ``G(z) = C_att (zI - A)^-1 B_τ`` with ``B_τ = lin.torque_input`` (the torque held over each
    capture period) and ``C_att`` the attitude rows of the sensitivity output.  With ``std``
    (3,) and ``correlation_time``, the torque is the arena's Gauss-Markov process sampled at the
    capture period ``T`` (``τ+ = α τ + sqrt(1 - α²) σ w``, ``α = exp(-T / T_c)``, the exact
    discretization of ``plant._disturbances``) and ``rms`` is the stationary attitude RMS of the
    loop driven by it: ``P = A_a P A_a^T + Q`` on the loop augmented with ``τ``.

    Parameters
    ----------
    lin : ClosedLoopLinearization
        An asymptotically stable hover linearization (with ``torque_input``).
    std : (3,) array_like, optional
        Standard deviation of the random torque per axis (N m).
    correlation_time : float, optional
        Its correlation time (s).
    n_freq : int
        Frequency grid size.
    """
    from scipy.linalg import solve_discrete_lyapunov

    sys = lin.system
    B = np.asarray(lin.torque_input, float)
    C = np.asarray(sys.C, float)[3:6]
    omega = np.logspace(-2, np.log10(0.999 * np.pi / sys.dt), n_freq)
    G = _frequency_response(sys.A, B, C, np.zeros((3, 3)), sys.dt, omega)
    sv = np.linalg.svd(G, compute_uv=False)[:, 0]
    k = int(np.argmax(sv))
    static = float(np.linalg.svd(C @ np.linalg.solve(np.eye(sys.nstates) - sys.A, B),
                                 compute_uv=False)[0])
    rms = None
    if std is not None and correlation_time is not None:
        sigma = np.broadcast_to(np.asarray(std, float), (3,))
        alpha = math.exp(-sys.dt / float(correlation_time))
        n = sys.nstates
        Aa = np.block([[sys.A, B], [np.zeros((3, n)), alpha * np.eye(3)]])
        Q = np.zeros((n + 3, n + 3))
        Q[n:, n:] = np.diag((1 - alpha**2) * sigma**2)
        P = solve_discrete_lyapunov(Aa, Q)
        Ca = np.hstack([C, np.zeros((3, 3))])
        rms = np.sqrt(np.clip(np.diag(Ca @ P @ Ca.T), 0.0, None))
    return TorqueToAttitude(float(sv[k]), float(omega[k]), static, rms)


def _margins(axis: str, i: int, sys: control.StateSpace, omega: np.ndarray, S: np.ndarray,
             opened: tuple[int, ...] = ()) -> LoopMargins:
    idx = [i, *opened]
    if opened:
        # Loops ``opened`` broken too (their measurement frozen): L = S_sub^-1 - I, entry (0, 0).
        Sub = S[:, idx][:, :, idx]
        resp = np.linalg.inv(Sub)[:, 0, 0] - 1.0
    else:
        resp = 1.0 / S[:, i, i] - 1.0  # L_i on the grid (= the frequency response of loop_gain)
    # Frequency-response margins: the polynomial method is ill-conditioned for these loops
    # (most poles at z = 0: the delay line); a dense grid up to Nyquist is not.
    data = (np.abs(resp), np.degrees(np.unwrap(np.angle(resp))), omega)
    gm, pm, wg, wp = control.margin(data)
    gms, pms, _, wgs, wps, _ = control.stability_margins(data, returnall=True)
    gms, pms, wps = (np.atleast_1d(np.asarray(v, float)) for v in (gms, pms, wps))
    up = gms[gms > 1].min() if np.any(gms > 1) else math.inf
    down = gms[gms < 1].max() if np.any(gms < 1) else 0.0
    ok = (wps > 0) & np.isfinite(pms)
    # Extra delay that first drags a gain crossover through -1: (PM mod 360°) / ω_c, smallest
    # over all crossovers (valid for open-loop unstable loops too, given a stable closed loop).
    dm = float(np.min(np.radians(np.mod(pms[ok], 360.0)) / wps[ok])) if np.any(ok) else math.inf
    sm = float(np.min(np.abs(1 + resp)))
    A_open = sys.A - sys.B[:, idx] @ sys.C[idx, :]
    unstable = int(np.sum(np.abs(np.linalg.eigvals(A_open)) > 1 + 1e-9))
    return LoopMargins(axis, float(gm) if np.isfinite(gm) else math.inf, float(up), float(down),
                       float(pm), float(wp), float(wg), dm, sm, unstable)


#: Inner attitude loops: roll and pitch broken with the position loops (x, y) open as well.
INNER_LOOPS = {"roll|xy open": (3, (0, 1)), "pitch|xy open": (4, (0, 1))}


def loop_margins(sys: control.StateSpace, n_freq: int = 400) -> dict[str, LoopMargins]:
    """Margins of the six loops of a :func:`linearize_hover` system (module docstring), each
    with the other five closed, and of the inner roll/pitch loops with the lateral position loops
    open (``"roll|xy open"``, ``"pitch|xy open"``: the attitude loop's own margins).

    Parameters
    ----------
    sys : control.StateSpace
        A :func:`linearize_hover` system.
    n_freq : int
        Frequency grid size.
    """
    omega = np.logspace(-2, np.log10(0.999 * np.pi / sys.dt), n_freq)
    S = sensitivity_response(sys, omega)
    out = {a: _margins(a, i, sys, omega, S) for i, a in enumerate(AXES)}
    for name, (i, opened) in INNER_LOOPS.items():
        out[name] = _margins(name, i, sys, omega, S, opened)
    return out


#: Fragility thresholds of :func:`fragility`: a phase margin under 30°, a gain margin (up or
#: down) under a factor 2 (6 dB), a sensitivity peak over 2.5.  Ms <= 2 is the usual design
#: target (Skogestad & Postlethwaite 2005, Sec. 2.4.3; Astrom & Murray 2008, Sec. 12.5: 1.2-2),
#: which the summary notes (``TARGET_SENSITIVITY_PEAK``); the flag is half a unit past it
#: (Ms 2.5 still guarantees GM >= 1.67 and PM >= 23°) because the designed Bee++ defaults sit
#: at Ms 2.15 on x and y and fly the arena without a crash, while halving their kq (Ms 5.6,
#: PM 10.6°) crashes it.
FRAGILE_PHASE_MARGIN = 30.0
FRAGILE_GAIN_MARGIN = 2.0
FRAGILE_SENSITIVITY_PEAK = 2.5
TARGET_SENSITIVITY_PEAK = 2.0


@dataclass(frozen=True)
class Fragility:
    """How close a stable hover loop is to instability, from its loop margins.

    Attributes
    ----------
    phase_margin : LoopMargins
        The loop with the smallest phase margin (among those open-loop stable when broken,
        where a phase margin means what it says).
    gain_margin : LoopMargins
        The loop with the smallest :attr:`LoopMargins.gain_margin_min` (same loops).
    sensitivity_peak : LoopMargins
        The loop with the largest :attr:`LoopMargins.sensitivity_peak` (every loop: the distance
        of ``L`` to -1 means the same for open-loop unstable ones).
    flags : tuple of str
        One line per threshold crossed (``FRAGILE_*``); empty when none is.
    notes : tuple of str
        Below a threshold but past a design target (``TARGET_SENSITIVITY_PEAK``).
    """

    phase_margin: LoopMargins
    gain_margin: LoopMargins
    sensitivity_peak: LoopMargins
    flags: tuple[str, ...]
    notes: tuple[str, ...] = ()

    @property
    def fragile(self) -> bool:
        """A threshold is crossed."""
        return bool(self.flags)


def fragility(margins: dict[str, LoopMargins]) -> Fragility | None:
    """The smallest margins of :func:`loop_margins` against the ``FRAGILE_*`` thresholds;
    ``None`` when no loop is open-loop stable when broken.

    Parameters
    ----------
    margins : dict
        Loop name -> :class:`LoopMargins` (of a stable loop).
    """
    ms = [m for m in margins.values() if not m.open_loop_unstable]
    if not ms:
        return None
    pm = min(ms, key=lambda m: m.phase_margin)
    gm = min(ms, key=lambda m: m.gain_margin_min)
    sp = max(margins.values(), key=lambda m: m.sensitivity_peak)
    flags, notes = [], []
    if pm.phase_margin < FRAGILE_PHASE_MARGIN:
        flags.append(f"phase margin {pm.phase_margin:.1f} deg < {FRAGILE_PHASE_MARGIN:g} deg "
                     f"({pm.axis})")
    if gm.gain_margin_min < FRAGILE_GAIN_MARGIN:
        flags.append(f"gain margin x{gm.gain_margin_min:.2f} < x{FRAGILE_GAIN_MARGIN:g} "
                     f"(6 dB) ({gm.axis})")
    if sp.sensitivity_peak > FRAGILE_SENSITIVITY_PEAK:
        flags.append(f"sensitivity peak Ms {sp.sensitivity_peak:.2f} > "
                     f"{FRAGILE_SENSITIVITY_PEAK:g} ({sp.axis})")
    elif sp.sensitivity_peak > TARGET_SENSITIVITY_PEAK:
        notes.append(f"Ms {sp.sensitivity_peak:.2f} ({sp.axis}) is above the usual design "
                     f"target {TARGET_SENSITIVITY_PEAK:g}")
    return Fragility(pm, gm, sp, tuple(flags), tuple(notes))


__all__ = ["AXES", "FRAGILE_GAIN_MARGIN", "FRAGILE_PHASE_MARGIN", "FRAGILE_SENSITIVITY_PEAK",
           "INNER_LOOPS", "TARGET_SENSITIVITY_PEAK", "Fragility", "LoopMargins",
           "TorqueToAttitude", "fragility", "loop_gain", "loop_margins", "sensitivity_response",
           "torque_to_attitude"]
