"""The stability gate: a candidate's linearized loop about hover, with the mocap delay.

Every candidate is linearized with the existing tools
(:func:`controllers.stability.linearize_hover`:
plant, sensing with its latency, controller) before it flies.  It is

* **unstable** when the discrete closed loop has a pole outside the unit circle (a pole *on* it,
  as the adaptive controllers' estimates that hover does not excite give, is marginal: accepted,
  as :func:`controllers.stability.linearize_hover` reports it);
* **fragile** when a loop that is stable when broken has a phase margin below
  :data:`MIN_PHASE_MARGIN`, or when some loop's delay margin is below
  :data:`MIN_DELAY_FRACTION` of the robot's own mocap latency (half as much latency again would
  destabilize it).

Gate ``"robust"`` (the default) rejects both; gate ``"stable"`` rejects only the unstable and
flags the fragile.  A published design that is itself fragile by these bounds (the RoboBee
adaptive designs at the 12-ms mocap latency keep a 4-5 ms delay margin) is the robust gate's
*reference*: its candidates may be no more fragile than the design (each margin at least the
smaller of the bound and the design's own), so the gate never rejects what the paper flew and
tuning cannot buy accuracy with robustness the design did not give up.  A rejected candidate
is not flown: its flights would count against the budget for gains the result may never
return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from microflight import InvalidInput

__all__ = ["GATES", "MIN_DELAY_FRACTION", "MIN_PHASE_MARGIN", "StabilityVerdict",
           "stability_verdict"]

#: The gate's modes.
GATES = ("robust", "stable")
#: Smallest phase margin (deg) of an open-loop-stable loop that is not fragile.
MIN_PHASE_MARGIN = 20.0
#: Smallest delay margin, as a fraction of the nominal latency, that is not fragile.
MIN_DELAY_FRACTION = 0.5


@dataclass(frozen=True)
class StabilityVerdict:
    """The gate's view of one candidate.

    Attributes
    ----------
    stable : bool
        No closed-loop pole outside the unit circle (marginal poles accepted).
    fragile : bool
        A margin below the gate's bounds (module docstring).
    spectral_radius : float
        Largest closed-loop pole magnitude.
    phase_margin : float
        Smallest phase margin of the loops that are stable when broken (deg).
    delay_margin : float
        Smallest delay margin over the loops (s).
    latency : float
        The mocap latency the loop was linearized with (s).
    marginal : bool
        Poles on the unit circle (e.g. unexcited adaptive estimates).
    """

    stable: bool
    fragile: bool
    spectral_radius: float
    phase_margin: float
    delay_margin: float
    latency: float
    marginal: bool = False

    def passes(self, gate: str, reference: StabilityVerdict | None = None) -> bool:
        """Whether the candidate passes ``gate`` (``"robust"`` or ``"stable"``).

        Parameters
        ----------
        gate : {"robust", "stable"}
            The gate.
        reference : StabilityVerdict, optional
            A fragile design's verdict that the robust gate's bounds relax to (module
            docstring); ignored when it is not fragile.
        """
        if not self.stable:
            return False
        if gate == "stable" or not self.fragile:
            return True
        if reference is None or not reference.fragile:
            return False
        return (self.phase_margin >= min(MIN_PHASE_MARGIN, reference.phase_margin)
                and self.delay_margin >= min(MIN_DELAY_FRACTION * self.latency,
                                             reference.delay_margin))

    def describe(self) -> str:
        """One line: the verdict and the margins behind it."""
        if not self.stable:
            return f"unstable (spectral radius {self.spectral_radius:.4f})"
        word = "marginally stable" if self.marginal else "stable"
        word += ", fragile margins" if self.fragile else ""
        return (f"{word}: phase margin {self.phase_margin:.1f} deg, delay margin "
                f"{1e3 * self.delay_margin:.1f} ms at {1e3 * self.latency:.0f} ms latency")


def check_gate(gate: str) -> str:
    """``gate`` checked against :data:`GATES`.

    Parameters
    ----------
    gate : str
        The stability gate's name.
    """
    if gate not in GATES:
        raise InvalidInput(f"gate: must be one of {', '.join(GATES)}, got {gate!r}")
    return gate


def stability_verdict(robot, controller) -> StabilityVerdict:
    """Linearize ``controller`` on ``robot`` about hover and judge it (module docstring).

    Parameters
    ----------
    robot : plant.Robot
        The robot (its sensing, with its latency).
    controller
        The candidate.

    Returns
    -------
    StabilityVerdict
    """
    from controllers.stability import linearize_hover

    try:
        lin = linearize_hover(robot, controller)
    except InvalidInput:  # too slow to analyse (nearly undamped), or its hover diverged
        return StabilityVerdict(False, True, math.inf, -math.inf, 0.0,
                                float(robot.sensing.latency))
    latency = float(getattr(lin, "latency", robot.sensing.latency))
    if lin.verdict == "unstable":
        return StabilityVerdict(False, True, float(lin.spectral_radius), -math.inf, 0.0,
                                latency)
    margins = list(lin.margins.values())
    pm = min((m.phase_margin for m in margins if m.open_loop_unstable == 0), default=math.inf)
    dm = min((m.delay_margin for m in margins), default=math.inf)
    fragile = pm < MIN_PHASE_MARGIN or dm < MIN_DELAY_FRACTION * latency
    return StabilityVerdict(True, bool(fragile), float(lin.spectral_radius), float(pm),
                            float(dm), latency, marginal=not lin.stable)
