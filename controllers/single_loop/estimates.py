"""The parameter estimates in the single-loop controller's state (a mixin of the controller).

:class:`controllers.SingleLoopAdaptive` (and :class:`controllers.CascadedAdaptive`) hold the
estimates ``a^ = (T^_o, eps^_x, eps^_y)`` and ``tau^_o`` in entries 1-6 of their state (the layout
is in :mod:`controllers.single_loop.controller`); without adaptation they are fixed at
``gains.a0``, ``gains.tau_o0``.  :class:`StateEstimates` reads them out of a state or a whole
flight's states, and starts a new controller from them, as the paper carried its estimates over
several flights (Sec. V-B).
"""

from __future__ import annotations

from typing import Self

import numpy as np

from microflight import InvalidInput

__all__ = ["StateEstimates"]


class StateEstimates:
    """Reading and carrying over the estimates of :class:`controllers.SingleLoopAdaptive`.

    The controller provides ``n_state``, ``adaptive``, ``gains`` (with ``a0``, ``tau_o0`` and
    ``replace``), ``robot`` and ``rate``, and is built by ``type(self)(robot, gains=, adaptive=,
    rate=)``.
    """

    def estimates(self, xc: np.ndarray) -> dict[str, np.ndarray]:
        """Parameter estimates in state(s) ``xc`` ((n_state,) or (K, n_state)).

        Returns ``{"thrust_offset": T^_o, "misalignment": (eps^_x, eps^_y), "torque_offset":
        tau^_o}`` with leading sample axis for a (K, n_state) input.

        Parameters
        ----------
        xc : (n_state,) or (K, n_state) array
            Controller state(s).
        """
        xc = np.asarray(xc, dtype=float)
        if xc.shape[-1] != self.n_state:
            raise InvalidInput(f"xc must have {self.n_state} entries on its last axis, "
                                   f"got shape {xc.shape}")
        if self.adaptive:
            a, tau = xc[..., 1:4], xc[..., 4:7]
        else:
            a = np.broadcast_to(self.gains.a0, xc.shape[:-1] + (3,))
            tau = np.broadcast_to(self.gains.tau_o0, xc.shape[:-1] + (3,))
        return {"thrust_offset": a[..., 0], "misalignment": a[..., 1:3], "torque_offset": tau}

    def with_estimates(self, estimates: dict) -> Self:
        """A controller like this one whose estimates start at ``estimates`` (the dict of
        :meth:`estimates`, e.g. from the last state of a previous flight's log), as the paper
        carried its estimates over "several 5-second flights" (Sec. V-B).

        Parameters
        ----------
        estimates : dict
            As returned by :meth:`estimates`.
        """
        try:
            a0 = np.concatenate([np.atleast_1d(estimates["thrust_offset"]),
                                 np.asarray(estimates["misalignment"]).ravel()])
            tau0 = np.asarray(estimates["torque_offset"], dtype=float).ravel()
        except (KeyError, TypeError) as err:
            raise InvalidInput("estimates must be a dict with thrust_offset, misalignment and "
                                   f"torque_offset, got {estimates!r}") from err
        gains = self.gains.replace(a0=a0, tau_o0=tau0)
        return type(self)(self.robot, gains=gains, adaptive=self.adaptive, rate=self.rate)
