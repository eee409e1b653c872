"""Piecewise polynomials stored per segment in normalized time.

Segment ``i`` covers ``[t_i, t_{i+1}]`` with duration ``h_i`` and is stored as monomial
coefficients in the normalized time ``s = (t - t_i) / h_i`` in [0, 1]:

``p_i(t) = sum_k coefficients[i, k, :] * s^k``,  ``d^r p_i / dt^r = h_i^{-r} d^r p_i / ds^r``.

Values keep their physical unit (m, rad); only time is normalized, so a long and a short segment
are equally well conditioned and a uniform change of the time unit leaves the coefficients
untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from microflight import InvalidInput
from trajgen import _polynomial_io
from trajgen._basis import cost_matrix, derivative_factors
from trajgen._validate import as_times


class PiecewisePolynomial:
    """A piecewise polynomial trajectory ``R -> R^D``.

    Parameters
    ----------
    times : (N+1,) array
        Strictly increasing knot times (s).
    coefficients : (N, degree+1, D) array
        Monomial coefficients of each segment in normalized time ``s`` in [0, 1]
        (a (N, degree+1) array means D = 1).

    Notes
    -----
    Evaluation outside ``[times[0], times[-1]]`` holds the first (last) point with all
    derivatives zero, which is how a trajectory is used as a flight reference.
    """

    def __init__(self, times: np.ndarray, coefficients: np.ndarray) -> None:
        t = as_times(times, "times")
        c = np.array(coefficients, dtype=float)
        if c.ndim == 2:
            c = c[:, :, None]
        if c.ndim != 3:
            raise InvalidInput(
                f"coefficients: expected shape (N, degree+1, D), got shape {np.shape(coefficients)}"
            )
        if c.shape[0] != t.size - 1:
            raise InvalidInput(
                f"coefficients: {c.shape[0]} segments but times has {t.size} entries "
                f"(need N+1 = {c.shape[0] + 1})"
            )
        if c.shape[1] < 1 or c.shape[2] < 1:
            raise InvalidInput(f"coefficients: empty degree or dimension axis, shape {c.shape}")
        if not np.all(np.isfinite(c)):
            raise InvalidInput("coefficients: contains non-finite values")
        self._times = t
        self._c = c
        self._times.setflags(write=False)
        self._c.setflags(write=False)

    @classmethod
    def _from_solver(cls, times: np.ndarray, coefficients: np.ndarray) -> PiecewisePolynomial:
        """Wrap arrays a solver has already checked (no copy, no validation; internal)."""
        obj = cls.__new__(cls)
        obj._times = np.array(times, dtype=float)
        obj._c = coefficients
        obj._times.setflags(write=False)
        obj._c.setflags(write=False)
        return obj

    # ------------------------------------------------------------------ properties
    @property
    def times(self) -> np.ndarray:
        """Knot times (N+1,)."""
        return self._times

    @property
    def coefficients(self) -> np.ndarray:
        """Normalized-time monomial coefficients (N, degree+1, D), read-only."""
        return self._c

    @property
    def durations(self) -> np.ndarray:
        """Segment durations ``h_i`` (N,)."""
        return np.diff(self._times)

    @property
    def duration(self) -> float:
        """Total duration ``times[-1] - times[0]``."""
        return float(self._times[-1] - self._times[0])

    @property
    def dim(self) -> int:
        """Dimension D of the values."""
        return int(self._c.shape[2])

    @property
    def degree(self) -> int:
        """Polynomial degree of every segment."""
        return int(self._c.shape[1] - 1)

    @property
    def num_segments(self) -> int:
        """Number of segments N."""
        return int(self._c.shape[0])

    def __repr__(self) -> str:
        return (
            f"PiecewisePolynomial(segments={self.num_segments}, degree={self.degree}, "
            f"dim={self.dim}, t=[{self._times[0]:g}, {self._times[-1]:g}])"
        )

    # ------------------------------------------------------------------ evaluation
    def __call__(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value or ``derivative``-th time derivative of the trajectory.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s); outside ``[times[0], times[-1]]`` the end points are held at rest.
        derivative : int
            Order of the time derivative (0: position).

        Returns
        -------
        ndarray
            (D,) for a scalar ``t``, (K, D) for K times.
        """
        if isinstance(derivative, bool) or int(derivative) != derivative or derivative < 0:
            raise InvalidInput(f"derivative: must be an integer >= 0, got {derivative!r}")
        derivative = int(derivative)
        scalar = np.ndim(t) == 0
        try:
            tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        except (TypeError, ValueError):
            raise InvalidInput(f"t: must be a number or an array of times, got {t!r}") from None
        if not np.all(np.isfinite(tt)):
            raise InvalidInput("t: contains non-finite values")
        out = self._evaluate(tt, derivative)
        return out[0] if scalar else out

    def _evaluate(self, tt: np.ndarray, r: int) -> np.ndarray:
        times, c = self._times, self._c
        n = self.num_segments
        d = self.degree
        before = tt < times[0]
        after = tt > times[-1]
        idx = np.clip(np.searchsorted(times, tt, side="right") - 1, 0, n - 1)
        h = times[idx + 1] - times[idx]
        s = np.where(before, 0.0, np.where(after, 1.0, (tt - times[idx]) / h))
        out = np.zeros((tt.size, self.dim))
        if r <= d:
            f = derivative_factors(d, r)
            ci = c[idx]  # (K, d+1, D)
            acc = ci[:, d, :] * f[d]
            for k in range(d - 1, r - 1, -1):
                acc = acc * s[:, None] + ci[:, k, :] * f[k]
            out = acc / h[:, None] ** r
        if r > 0:
            out[before | after] = 0.0
        return out

    def derivative_samples(self, t: np.ndarray, count: int) -> np.ndarray:
        """Derivatives ``0..count-1`` at times ``t``: shape (count, K, D).

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        count : int
            Number of derivatives (0 is the position).
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        return np.stack([self(tt, r) for r in range(count)])

    def sample(self, dt: float, max_derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Uniform samples for plotting.

        Returns ``(t, values)`` with ``t`` (K,) from ``times[0]`` to ``times[-1]`` (both
        included) and ``values`` (max_derivative+1, K, D).

        Parameters
        ----------
        dt : float
            Sample step (s).
        max_derivative : int
            Highest derivative sampled.
        """
        if not np.isfinite(dt) or dt <= 0:
            raise InvalidInput(f"dt: must be a positive finite number, got {dt!r}")
        k = max(int(np.ceil(self.duration / dt - 1e-9)), 1)
        if k > 10_000_000:
            raise InvalidInput(f"dt: {dt} gives {k} samples (more than 1e7); use a larger dt")
        t = np.linspace(self._times[0], self._times[-1], k + 1)
        return t, self.derivative_samples(t, max_derivative + 1)

    # ------------------------------------------------------------------ cost
    def cost(self, order: int) -> float:
        """Exact sum over axes of ``int (d^order p/dt^order)^2 dt`` over the whole trajectory.

        Parameters
        ----------
        order : int
            Derivative order (2 acceleration, 3 jerk, 4 snap).

        Returns
        -------
        float
            Computed from the coefficients (no quadrature).
        """
        if isinstance(order, bool) or int(order) != order or order < 0:
            raise InvalidInput(f"order: must be an integer >= 0, got {order!r}")
        return float(np.sum(self.segment_costs(int(order))))

    def segment_costs(self, order: int) -> np.ndarray:
        """Per-segment cost (N,) summed over axes: ``h_i^(1-2 order) c_i^T Q c_i``.

        Parameters
        ----------
        order : int
            Derivative order of the cost.
        """
        q = cost_matrix(self.degree, order)
        quad = np.einsum("nkd,kl,nld->n", self._c, q, self._c)
        return quad * self.durations ** (1.0 - 2.0 * order)

    # ------------------------------------------------------------------ transforms
    def scaled(self, factor: float) -> PiecewisePolynomial:
        """Uniformly retimed copy: durations times ``factor`` (> 1 slower), same start time.

        The r-th derivative scales by ``factor**-r``; the coefficients do not change.

        Parameters
        ----------
        factor : float
            Time scale, positive.
        """
        if not np.isfinite(factor) or factor <= 0:
            raise InvalidInput(f"factor: must be a positive finite number, got {factor!r}")
        t0 = self._times[0]
        return PiecewisePolynomial(t0 + factor * (self._times - t0), self._c)

    def shifted(self, offset: float) -> PiecewisePolynomial:
        """Copy starting ``offset`` seconds later.

        Parameters
        ----------
        offset : float
            Time shift (s).
        """
        if not np.isfinite(offset):
            raise InvalidInput(f"offset: must be finite, got {offset!r}")
        return PiecewisePolynomial(self._times + offset, self._c)

    def elevated(self, degree: int) -> PiecewisePolynomial:
        """Same polynomial with coefficients padded to ``degree`` (>= self.degree).

        Parameters
        ----------
        degree : int
            New degree, at least the current one.
        """
        if degree < self.degree:
            raise InvalidInput(f"degree: {degree} is below the current degree {self.degree}")
        pad = np.zeros((self.num_segments, degree - self.degree, self.dim))
        return PiecewisePolynomial(self._times, np.concatenate([self._c, pad], axis=1))

    @staticmethod
    def concatenate(
        trajectories: Sequence[PiecewisePolynomial], *, tol: float = 1e-9
    ) -> PiecewisePolynomial:
        """Join trajectories end to start; each is shifted to begin where the previous ends.

        The end point of each must equal the start point of the next (relative tolerance
        ``tol``); degrees are raised to the largest one.

        Parameters
        ----------
        trajectories : sequence of PiecewisePolynomial
            Trajectories of one dimension, in order.
        tol : float
            Largest position jump allowed at a junction.
        """
        trajs = list(trajectories)
        if not trajs:
            raise InvalidInput("trajectories: need at least one trajectory")
        if any(not isinstance(p, PiecewisePolynomial) for p in trajs):
            raise InvalidInput("trajectories: every item must be a PiecewisePolynomial")
        dims = {p.dim for p in trajs}
        if len(dims) != 1:
            raise InvalidInput(f"trajectories: dimensions differ ({sorted(dims)})")
        deg = max(p.degree for p in trajs)
        times = [trajs[0].times]
        coeffs = [trajs[0].elevated(deg).coefficients]
        end_t = trajs[0].times[-1]
        end_p = trajs[0](end_t)
        for j, p in enumerate(trajs[1:], start=1):
            start = p(p.times[0])
            scale = max(1.0, float(np.max(np.abs(end_p))), float(np.max(np.abs(start))))
            if np.max(np.abs(start - end_p)) > tol * scale:
                raise InvalidInput(
                    f"trajectories: item {j} starts at {start} but item {j - 1} ends at {end_p}"
                )
            q = p.shifted(end_t - p.times[0])
            times.append(q.times[1:])
            coeffs.append(q.elevated(deg).coefficients)
            end_t = q.times[-1]
            end_p = q(end_t)
        return PiecewisePolynomial(np.concatenate(times), np.concatenate(coeffs, axis=0))

    # ------------------------------------------------------------------ reference protocol
    def reference_samples(self, t: np.ndarray) -> np.ndarray:
        """Reference samples (K, 22) in the layout of :mod:`plant.signals` (REF_DIM = 22).

        Dimension 3 gives x, y, z with yaw 0; dimension 4 adds yaw (with two derivatives).
        Before ``times[0]`` and after ``times[-1]`` the end points are held at rest.

        Parameters
        ----------
        t : float or (K,) array
            Times (s).
        """
        from trajgen.references import reference_from_polynomial

        return reference_from_polynomial(self, t)

    def initial_position(self) -> np.ndarray:
        """Position (3,) at t = 0, where a flight starts (dimension 3 or 4 only).

        That is the first point when ``times[0] >= 0`` (held before ``times[0]``).
        """
        self._check_reference_dim()
        return np.array(self(0.0)[:3])

    def initial_yaw(self) -> float:
        """Yaw at t = 0, where a flight starts (0 for dimension 3)."""
        self._check_reference_dim()
        return float(self(0.0)[3]) if self.dim == 4 else 0.0

    def _check_reference_dim(self) -> None:
        if self.dim not in (3, 4):
            raise InvalidInput(
                f"reference: a PiecewisePolynomial reference needs dim 3 or 4, got {self.dim}"
            )

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """Plain-data form (lists of floats) that :meth:`from_dict` reads back exactly."""
        return _polynomial_io.to_dict(self)

    @classmethod
    def from_dict(cls, data: dict) -> PiecewisePolynomial:
        """Inverse of :meth:`to_dict`.  A ``format`` other than this version's is refused
        (a file without one, from before formats were written, is read as version 1).

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned.
        """
        return _polynomial_io.from_dict(cls, data)

    def save(self, path: str | Path) -> Path:
        """Write to ``.json`` (exact: shortest round-trip float repr) or ``.npz`` (binary).

        Parameters
        ----------
        path : str or pathlib.Path
            Output file (``.json`` or ``.npz``).
        """
        return _polynomial_io.save(self, path)

    @classmethod
    def load(cls, path: str | Path) -> PiecewisePolynomial:
        """Read a trajectory written by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            A ``.json`` or ``.npz`` file written by :meth:`save`.
        """
        return _polynomial_io.load(cls, path)

    def plot(self, *, dt: float | None = None, max_derivative: int = 2, waypoints: bool = True):
        """Matplotlib figure: the path (3-D for dim >= 3) and derivatives against time.

        Parameters
        ----------
        dt : float, optional
            Sample step (s); default about 400 samples.
        max_derivative : int
            Highest derivative plotted against time.
        waypoints : bool
            Mark the waypoints.
        """
        from trajgen._plot import plot_trajectory

        return plot_trajectory(self, dt=dt, max_derivative=max_derivative, waypoints=waypoints)
