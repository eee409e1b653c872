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

The C export also needs the initial state as a CasADi function,
``initial_state_function() -> Function('initial_state', [y0, r0], [xc0])``;
:func:`initial_state_function` derives it when the controller has none (``n_state == 0``, or an
``initial_state`` that accepts CasADi symbols).  The other attributes the tools read, all
optional: ``gains`` (a dataclass with ``replace(**fields)``: what ``--gains FILE`` changes, and
recorded by the export), ``robot`` (the export's actuator map), ``state_names`` (the export's
layout of ``xc``).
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


def _trace_initial_state(controller, n: int) -> ca.Function | None:
    """``controller.initial_state`` called on CasADi symbols, as a Function; ``None`` when it
    does not accept symbols (it converts its arguments to numbers, branches on them, ...)."""
    from plant.signals import MEAS_DIM, REF_DIM

    y0, r0 = ca.SX.sym("y0", MEAS_DIM), ca.SX.sym("r0", REF_DIM)
    try:  # probing: any failure on symbols only means "not traceable"
        out = controller.initial_state(y0, r0)
        if isinstance(out, ca.SX | ca.DM | ca.MX):
            expr = ca.vec(ca.SX(out))
        else:
            items = np.asarray(out, dtype=object).ravel()
            expr = ca.vertcat(*[ca.SX(v) for v in items]) if items.size else ca.SX(0, 1)
        if expr.numel() != n:
            return None
        return ca.Function("initial_state", [y0, r0], [expr], ["y0", "r0"], ["xc0"])
    except Exception:  # noqa: BLE001 - see above
        return None


def initial_state_function(controller) -> ca.Function:
    """The controller's initial state as one CasADi ``Function('initial_state', [y0, r0],
    [xc0])`` (what the C export needs): the controller's own ``initial_state_function()`` when
    it has one, else derived from ``initial_state``.

    Derived: for ``n_state == 0``, the empty state; otherwise ``initial_state`` traced with
    CasADi symbols for ``y0`` and ``r0`` -- it works when ``initial_state`` builds its result
    from its arguments with operations CasADi accepts (indexing, arithmetic, ``np.zeros``,
    ``casadi`` functions).  A traced function is checked against ``initial_state`` on hover and
    on random measurements and references (to 1e-12).

    Parameters
    ----------
    controller : Controller
        Any controller of this protocol.

    Returns
    -------
    casadi.Function
        ``(y0 (MEAS_DIM), r0 (REF_DIM)) -> xc0 (n_state)``.

    Raises
    ------
    microflight.InvalidInput
        When the controller has no ``initial_state_function()`` and its ``initial_state``
        cannot be traced (or the trace disagrees with it).
    """
    from microflight import InvalidInput
    from plant.signals import MEAS_DIM, MEAS_POS, MEAS_QUAT, REF_DIM

    getter = getattr(controller, "initial_state_function", None)
    if getter is not None:
        return getter()
    n = int(controller.n_state)
    if n == 0:
        y0, r0 = ca.SX.sym("y0", MEAS_DIM), ca.SX.sym("r0", REF_DIM)
        return ca.Function("initial_state", [y0, r0], [ca.SX(0, 1)], ["y0", "r0"], ["xc0"])
    f = _trace_initial_state(controller, n)
    why = ("its initial_state(y0, r0) does not accept CasADi symbols" if f is None else
           "tracing its initial_state(y0, r0) with CasADi symbols gives other numbers")
    if f is not None:
        rng = np.random.default_rng(0)
        hover = np.zeros(MEAS_DIM)
        hover[MEAS_QUAT.start], hover[MEAS_POS.stop - 1] = 1.0, 0.1
        points = [(hover, np.zeros(REF_DIM))] + [(rng.normal(size=MEAS_DIM),
                                                  rng.normal(size=REF_DIM)) for _ in range(3)]
        for y, r in points:
            want = np.asarray(controller.initial_state(y, r), float).ravel()
            got = np.asarray(f(y, r), float).ravel()
            if want.shape != got.shape or not np.allclose(want, got, rtol=1e-12, atol=1e-14):
                f = None
                break
        else:
            return f
    raise InvalidInput(f"controller: {type(controller).__name__} has no "
                       "initial_state_function() (a CasADi Function (y0, r0) -> xc0) and "
                       f"{why}, so its initial state cannot be exported; give it an "
                       "initial_state_function()")
