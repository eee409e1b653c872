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
    from scipy.linalg import schur, solve_triangular

    T, Z = schur(sys.A.astype(complex), output="complex")
    ZB = Z.conj().T @ sys.B
    CZ = sys.C @ Z
    z = np.exp(1j * omega * sys.dt)
    eye = np.eye(sys.nstates)
    out = np.empty((omega.size, sys.noutputs, sys.ninputs), complex)
    for k, zk in enumerate(z):
        out[k] = CZ @ solve_triangular(zk * eye - T, ZB) + sys.D
    return out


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


__all__ = ["AXES", "INNER_LOOPS", "LoopMargins", "loop_gain", "loop_margins",
           "sensitivity_response"]
