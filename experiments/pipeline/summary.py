"""The numbers of one flight: :class:`FlightSummary` (no logs, so it travels back from a worker
cheaply).  Its fields are the metric columns of a campaign's table
(:func:`experiments.campaigns.table.schema` derives the Parquet schema from them).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import metrics as M
from experiments.pipeline.spec import FlightSpec

NAN = math.nan
#: The metrics of the scored window (SI): NaN for a flight that crashed or raised, so that a
#: mean over flights is a mean over those that flew the whole window.
METRICS = ("rms_position", "max_position", "rms_yaw", "max_yaw", "saturation", "effort")
#: The same metrics from the window's start to the crash: set for a crashed flight that reached
#: the window, NaN for every other.
CRASH_METRICS = tuple(f"{k}_until_crash" for k in METRICS)


@dataclass(frozen=True)
class FlightSummary:
    """Numbers of one flight (SI; fractions in [0, 1]).

    The errors are measured over the path's scored window ``[t0, t1]`` (:func:`summarize`).

    Attributes
    ----------
    spec : FlightSpec
        The flight summarized.
    rms_position : float
        RMS over time of the norm of the 3-D position error, m.
    max_position : float
        Largest norm of the 3-D position error, m.
    rms_yaw : float
        RMS of the yaw error ``psi_d - psi`` (wrapped), rad.
    max_yaw : float
        Largest ``|psi_d - psi|`` (wrapped), rad.
    saturation : float
        Fraction of controller steps whose command the actuators could not produce, in [0, 1].
    effort : float
        RMS torque command, each axis divided by the robot's torque limit at hover, then the
        norm over the axes divided by sqrt(3) (:func:`normalized_effort`; 1: every axis at its
        limit), dimensionless.
    rms_position_until_crash, max_position_until_crash, rms_yaw_until_crash, \
max_yaw_until_crash, saturation_until_crash, effort_until_crash : float
        The same, from the window's start to the crash of a flight that crashed inside the
        window (the six above are then NaN); NaN for every other flight.
    crashed : bool
        Whether the flight ended in a crash.
    crash_reason : str or None
        Why it crashed (None where it did not).
    error : str or None
        ``"Kind: message (file:line)"`` of a flight that raised or was lost (None otherwise).
    flight_time : float
        Time flown, s (NaN for a flight that raised).
    wall_time : float
        Wall-clock time of setting up, flying and summarizing it, s.
    worker : str or None
        The process that flew it (a Dask worker's address, else ``host:pid``).
    limit_excess : float
        Largest relative excess of a command over the robot's actuator limits over the whole
        flight (:func:`experiments.metrics.limit_excess`; 0: every command within every limit).
    qp_fallbacks : float
        Steps where the controller's QP failed and it fell back, for a controller with a
        fallback counter in its state (``n_fallback``: the MPC); NaN for the others.
    """

    spec: FlightSpec
    rms_position: float = NAN
    max_position: float = NAN
    rms_yaw: float = NAN
    max_yaw: float = NAN
    saturation: float = NAN
    effort: float = NAN
    rms_position_until_crash: float = NAN
    max_position_until_crash: float = NAN
    rms_yaw_until_crash: float = NAN
    max_yaw_until_crash: float = NAN
    saturation_until_crash: float = NAN
    effort_until_crash: float = NAN
    crashed: bool = False
    crash_reason: str | None = None
    error: str | None = None
    flight_time: float = NAN
    wall_time: float = NAN
    worker: str | None = None
    limit_excess: float = NAN
    qp_fallbacks: float = NAN

    @property
    def failed(self) -> bool:
        """Whether the flight crashed or raised."""
        return self.crashed or self.error is not None

    @property
    def why(self) -> str | None:
        """The crash reason, else the error (None for a flight that flew)."""
        return self.crash_reason if self.crash_reason is not None else self.error

    def flown(self, metric: str) -> float:
        """A metric over the part of the window flown: the window's value, or up to the crash
        for a flight that crashed inside it.

        Parameters
        ----------
        metric : str
            A name of :data:`METRICS`.
        """
        value = getattr(self, metric)
        return getattr(self, f"{metric}_until_crash") if self.crashed else value

    def row(self) -> dict[str, Any]:
        """The campaign-table row: the spec's columns (:meth:`FlightSpec.columns`), then every
        field of this summary under its own name."""
        return self.spec.columns() | {k: getattr(self, k) for k in summary_fields()}

    @classmethod
    def from_row(cls, row: dict, spec: FlightSpec) -> FlightSummary:
        """The summary :meth:`row` wrote, back from a table row of ``spec``'s flight (nulls as
        NaN or None).

        Parameters
        ----------
        row : mapping
            Column -> value (:func:`experiments.campaigns.read_table`).
        spec : FlightSpec
            The flight of the row.

        Returns
        -------
        FlightSummary
            Equal to the one written.
        """
        values = {}
        for f in dataclasses.fields(cls)[1:]:
            v = row.get(f.name)
            if f.type == "float":
                v = NAN if v is None else float(v)
            elif f.type == "bool":
                v = bool(v)
            else:
                v = v if isinstance(v, str) else None
            values[f.name] = v
        return cls(spec, **values)

    def as_dict(self) -> dict[str, Any]:
        """Flat JSON-friendly dictionary (the spec's :meth:`FlightSpec.as_dict` and every
        number; NaN as None)."""
        d = self.spec.as_dict() | {k: getattr(self, k) for k in summary_fields()}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


def summary_fields() -> tuple[str, ...]:
    """The names of :class:`FlightSummary`'s fields after ``spec``, in order."""
    return _FIELDS


_FIELDS = tuple(f.name for f in dataclasses.fields(FlightSummary))[1:]


def normalized_effort(log, robot, t0=None, t1=None) -> float:
    """RMS torque command over ``[t0, t1]``, each axis divided by ``robot``'s torque limit at
    hover, then the norm over the axes divided by sqrt(3): 1 means every axis at its limit.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown (its ``max_torque``, (3,) N m, normalizes each axis).
    t0, t1 : float, optional
        Start and end of the window, s (default: the whole flight).

    Returns
    -------
    float
        The normalized effort, dimensionless (>= 0).
    """
    rms_tau = np.asarray(log.control_effort(t0, t1))[1:4]
    return float(np.linalg.norm(rms_tau / robot.max_torque) / math.sqrt(3.0))


def limit_numbers(log, robot, controller=None) -> dict[str, float]:
    """``limit_excess`` and ``qp_fallbacks`` of a flight (:class:`FlightSummary`).

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    robot : plant.Robot
        The robot flown.
    controller : optional
        The controller flown (its ``state_names``).

    Returns
    -------
    dict
    """
    out = {"limit_excess": M.limit_excess(log, robot)}
    names = list(getattr(controller, "state_names", ()) or ())
    if "n_fallback" in names and log.controller_state.shape[0]:
        out["qp_fallbacks"] = float(log.controller_state[-1, names.index("n_fallback")])
    return out


def summarize(log, spec: FlightSpec, robot, t0: float | None = None,
              t1: float | None = None, controller=None) -> FlightSummary:
    """A :class:`FlightSummary` of ``log`` (flown by ``robot``) over ``[t0, t1]``.

    A flight that crashed before ``t0`` has no errors to measure: every metric is NaN and the
    crash is what counts; one that crashed inside the window has its metrics up to the crash
    in the ``*_until_crash`` fields.

    Parameters
    ----------
    log : plant.FlightLog
        The flight.
    spec : FlightSpec
        What was flown (kept in the summary).
    robot : plant.Robot
        The robot flown (normalizes the effort, :func:`normalized_effort`).
    t0, t1 : float, optional
        Start and end of the scored window, s (default: the whole flight; ``t1`` is clipped to
        the end of a shorter flight).
    controller : optional
        The controller flown (its QP-fallback counter, :func:`limit_numbers`).

    Returns
    -------
    FlightSummary
        The flight's numbers (``wall_time`` and ``worker`` unset).
    """
    t_end = float(log.t[-1])
    crashed = bool(log.crashed)
    base = {"crashed": crashed, "crash_reason": log.crash_reason, "flight_time": t_end,
            **limit_numbers(log, robot, controller)}
    if t0 is not None and t_end < t0:
        return FlightSummary(spec, **base)
    t1 = t_end if t1 is None else min(t1, t_end)
    values = dict(rms_position=M.rms_position_norm(log, t0, t1),
                  max_position=M.max_position_error(log, t0, t1),
                  rms_yaw=float(log.rms_yaw_error(t0, t1)), max_yaw=M.max_yaw_error(log, t0, t1),
                  saturation=float(log.saturation_fraction(t0, t1)),
                  effort=normalized_effort(log, robot, t0, t1))
    if crashed:
        values = {f"{k}_until_crash": v for k, v in values.items()}
    return FlightSummary(spec, **base, **values)
