"""The numbers of the single-loop controller's step as one vector (the parametric step).

:class:`controllers.SingleLoopAdaptive` builds its step from a parameter vector ``pc``
(:mod:`plant.protocol`): a ``casadi.DM`` of its own numbers gives ``step_function`` (constants
baked in, what the C export and the stability tools use), an ``SX`` symbol the parametric step
that a campaign compiles once for every gain point.  The layout is a fixed tuple of
``(name, size)`` pairs, :data:`LAYOUT`: the nominal model the controller takes from its robot,
then every numeric field of :class:`~controllers.single_loop.gains.SingleLoopGains` in the order
the dataclass declares them (``method``, a text, is not a number of the step)::

    mass (1)        kg
    inertia (9)     kg m^2, row-major (the full matrix the laws use)
    max_thrust (1)  N, the actuator's limit the thrust-lag model saturates at
    lam (3), Lam (2), k_gamma (1), k_tau (3), thrust_lag (1), upsilon (3), delta (3), psi (3),
    a0 (3), tau_o0 (3), min_thrust (1)

37 numbers.  A subclass appends its own (:class:`controllers.CascadedAdaptive`: the cascade
factors ``tilt_rate, k_d, k_p``).  No gain is used in a Python branch: the guards
(``min_thrust``, the actuator limit) are ``fmax``/``fmin`` of the step, so every number can be a
runtime input; what does change the structure (``adaptive``, the rate) is the controller's
``structure_key``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from microflight import InvalidInput

__all__ = ["LAYOUT", "ParametricStep", "pack", "unpack"]

#: ``(name, size)`` of the entries of the single-loop controller's parameter vector, in order.
LAYOUT: tuple[tuple[str, int], ...] = (
    ("mass", 1), ("inertia", 9), ("max_thrust", 1),
    ("lam", 3), ("Lam", 2), ("k_gamma", 1), ("k_tau", 3), ("thrust_lag", 1), ("upsilon", 3),
    ("delta", 3), ("psi", 3), ("a0", 3), ("tau_o0", 3), ("min_thrust", 1),
)


def pack(values: dict, layout: tuple[tuple[str, int], ...]) -> np.ndarray:
    """The parameter vector of ``values`` in the order of ``layout``.

    Parameters
    ----------
    values : dict
        ``{name: number or array}``; each flattened (row-major) to its ``layout`` size.
    layout : tuple of (str, int)
        :data:`LAYOUT` or a subclass's extension of it.

    Returns
    -------
    ndarray
        ``(sum of sizes,)`` float vector.
    """
    parts = []
    for name, size in layout:
        arr = np.asarray(values[name], dtype=float).ravel()
        if arr.size != size:
            raise InvalidInput(f"{name}: the parameter vector holds {size} numbers, got "
                                   f"{arr.size}")
        parts.append(arr)
    return np.concatenate(parts)


def unpack(pc, layout: tuple[tuple[str, int], ...]) -> dict:
    """Named slices of the parameter vector ``pc`` (inverse of :func:`pack`).

    Parameters
    ----------
    pc : casadi.DM or casadi.SX
        ``(n,)`` column vector in the order of ``layout``.
    layout : tuple of (str, int)
        The layout ``pc`` was packed with.

    Returns
    -------
    dict
        ``{name: slice}`` of the same CasADi type; ``"inertia"`` as its (3, 3) matrix.
    """
    n = sum(size for _, size in layout)
    if pc.shape != (n, 1):
        raise InvalidInput(f"pc: the parameter vector must be ({n}, 1), got {pc.shape}")
    out, i = {}, 0
    for name, size in layout:
        out[name] = pc[i:i + size]
        i += size
    out["inertia"] = ca.reshape(out["inertia"], 3, 3).T  # row-major
    return out


#: Parametric steps built in this process, one per (class, ``structure_key()``).
_PARAMETRIC: dict[tuple, ca.Function] = {}


class ParametricStep:
    """The parametric-step protocol (:mod:`plant.protocol`) of
    :class:`controllers.SingleLoopAdaptive` and its subclasses.

    The controller provides ``PARAMETERS`` (its layout), ``_parameter_values()`` (``{name:
    value}`` of every entry) and ``_build(pc)`` (its step from the numbers ``pc``: a ``DM`` bakes
    them in, an ``SX`` symbol makes them the input ``pc``), and has ``adaptive`` and ``rate``.
    """

    #: Layout ``(name, size)`` of the parameter vector (``LAYOUT``; a subclass extends it).
    PARAMETERS: tuple[tuple[str, int], ...] = LAYOUT

    def parameter_vector(self) -> np.ndarray:
        """The step's numbers in the order of ``PARAMETERS``: mass, inertia (row-major), max
        thrust, then every numeric gain field (module docstring; 37 entries for the single-loop
        controller, 40 for the cascaded one).  The parametric step takes them as an input."""
        return pack(self._parameter_values(), self.PARAMETERS)

    def structure_key(self) -> tuple:
        """What the parametric step depends on besides :meth:`parameter_vector`: the class,
        ``adaptive`` (the controller state and the laws) and the rate (the discretization)."""
        return (type(self).__module__, type(self).__qualname__, self.adaptive, self.rate)

    def parametric_step_function(self) -> ca.Function:
        """``Function('step', [xc, y, r, pc], [xc_next, u])``: ``step_function`` with the numbers
        of :meth:`parameter_vector` as the input ``pc``; one per class, :meth:`structure_key` and
        process."""
        key = (type(self), self.structure_key())
        if key not in _PARAMETRIC:
            _PARAMETRIC[key] = self._build(ca.SX.sym("pc", sum(n for _, n in self.PARAMETERS)))
        return _PARAMETRIC[key]

    def _numbers(self) -> dict:
        """This controller's numbers as ``DM``, unpacked (:func:`unpack`)."""
        return unpack(ca.DM(self.parameter_vector()), self.PARAMETERS)

    def _parameter_values(self) -> dict:
        """``{name: value}`` of every entry of ``PARAMETERS`` (a subclass adds its own)."""
        values = {"mass": self.mass, "inertia": self.inertia, "max_thrust": self.max_thrust}
        values.update({name: getattr(self.gains, name) for name, _ in LAYOUT[3:]})
        return values
