"""The controller protocol: what ``plant.simulate`` needs from a controller.

A controller is a discrete-time CasADi step run at its own rate ``rate`` (Hz)::

    step(xc, y, r) -> (xc_next, u)

with ``xc`` the controller's own state (``n_state`` entries: integrators, filters, adaptive
estimates), ``y`` the measurement (``plant.signals.MEAS_DIM``), ``r`` the reference sample
(``plant.signals.REF_DIM``) and ``u`` the command ``[f, tau_1, tau_2, tau_3]``
(``plant.signals.CMD_DIM``: thrust in N along b3 and body torque in N m).  The command is held
between controller updates.  The step is the controller's one definition: the simulator composes
it with the plant into a single CasADi function for a whole flight, and the stability tools take
its Jacobians.

A controller may also offer a *parametric* step, so that its numbers (gains, nominal model) are
runtime inputs of the built flight instead of constants baked into it -- then a campaign over
gains builds and compiles one flight for all of them.  ``plant.simulate`` uses it when the
controller has all three of::

    parameter_vector() -> (n_p,) array            # the numbers of this controller
    parametric_step_function() -> Function('step', [xc, y, r, pc], [xc_next, u])
    structure_key() -> hashable                   # equal keys: the same parametric step

with ``step(xc, y, r) == parametric_step(xc, y, r, parameter_vector())``.  ``step_function``
stays the definition the stability tools and the C export use.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np


@runtime_checkable
class Controller(Protocol):
    """Structural type of a controller usable by ``plant.simulate``."""

    #: Short name for logs and tables, e.g. ``"BeeCascaded"``.
    name: str
    #: Update rate in Hz (Bena et al.: 2 kHz; Chirarattananon et al.: 10 kHz).
    rate: float

    @property
    def n_state(self) -> int:
        """Number of controller state entries (0 allowed)."""
        ...

    def step_function(self) -> ca.Function:
        """CasADi ``Function('step', [xc, y, r], [xc_next, u])`` (built once and cached)."""
        ...

    def initial_state(self, y0: np.ndarray, r0: np.ndarray) -> np.ndarray:
        """Controller state at t = 0 given the first measurement and reference sample.

        Parameters
        ----------
        y0 : (16,) ndarray
            First measurement (``plant.signals`` layout).
        r0 : (22,) ndarray
            First reference sample.
        """
        ...
