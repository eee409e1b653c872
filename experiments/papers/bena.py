"""The flight experiments of Bena et al. 2022 (Bee++, Sec. IV), as simulated scenarios.

Each function flies the Bee++ with the cascaded controller (eqs. 4-8 and 18) and returns a
:class:`~experiments.results.ScenarioResult` whose metrics carry the paper's number. All flights
use realistic sensing (motion capture at 500 Hz with latency and noise) unless the ``conditions``
(:class:`experiments.FlightConditions`; ``sensing=``/``disturbances=`` work too) say otherwise.
Positions are SI: the paper's ``[0, 0, 15] cm`` is ``[0, 0, 0.15] m``.

Choices where the paper is silent
---------------------------------
* Yaw steps: set points 0, 90, 0, -90 deg held for 2 s each (Fig. 8(a) shows four consecutive steps
  without printing their times).
* Infinity path (eq. 21): 20 s, i.e. about three periods of 2*pi s, the length of the paper's
  other flights (Sec. IV-C); the paper does not state it.
* Yaw pointing (eq. 20): 20 s, pointing switched on at t = 2 s as in Sec. IV-E.

Controller configuration (``configuration``, :data:`CONFIGURATIONS`)
--------------------------------------------------------------------
``"as-flown"`` (default) is what Sec. IV-A says was flown: "we implemented the experimental
real-time controller with the nonlinear gyroscopic coupling term, w x J w, off", and the
angular-acceleration reference "replaced with the approximation (18)" built from the analytic
``dpsi_d`` of the a-priori known yaw reference (``feedforward="yaw"``), turned off for the
real-time pointing yaw of Sec. IV-E (the controller zeroes those derivatives itself).
``"full"``: eq. (8) as printed, gyroscopic term on and the full flatness feedforward of the
reference trajectory (what ``reproduce`` flew before; it gives the same numbers to ~0.01 cm).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from experiments import metrics as M
from experiments.conditions import FlightConditions
from experiments.flights import fly_seeds, nominal_controller
from experiments.results import ScenarioResult, scenario_result
from microflight import InvalidInput
from plant import Robot

#: What the paper flies, by registered name (experiments.registry).
ROBOT = "bee++"
CONTROLLER = "cascaded"
#: Hover set point of every Bee++ experiment, Sec. IV-C: [0, 0, 15] cm.
HOVER_POSITION = np.array([0.0, 0.0, 0.15])
#: Pointing target of Sec. IV-E: [10, 0, 15] cm.
POINTING_TARGET = np.array([0.10, 0.0, 0.15])
#: Yaw-step schedule (s, rad): 0, 90, 0, -90 deg (Fig. 8(a)).
YAW_STEP_TIMES = (0.0, 2.0, 4.0, 6.0)
YAW_STEP_ANGLES = (0.0, math.pi / 2, 0.0, -math.pi / 2)
#: Controller options of each configuration (module docstring).
CONFIGURATIONS: dict[str, dict] = {
    "as-flown": {"feedforward": "yaw", "gyroscopic": False},
    "full": {"feedforward": "flatness", "gyroscopic": True},
}


def _controller(configuration: str, **options):
    """The nominal cascaded controller in ``configuration`` (plus ``options``, e.g. ``yaw``)."""
    if configuration not in CONFIGURATIONS:
        raise InvalidInput(f"configuration: must be one of {', '.join(CONFIGURATIONS)}, "
                               f"not {configuration!r}")
    return nominal_controller(ROBOT, CONTROLLER, **CONFIGURATIONS[configuration], **options)


def nominal_robot_inertia() -> np.ndarray:
    """Inertia (kg m^2) of the nominal Bee++ (``J_zz = 4e-9``, Sec. IV-D)."""
    from experiments.registry import make_robot

    return np.asarray(make_robot(ROBOT).inertia, dtype=float)


def _references():
    from trajgen import references

    return references


def _position_metrics(logs, t0=None, t1=None, desc=""):
    rows = np.array([log.rms_position_error(t0, t1) for log in logs])
    return {
        f"rms_{a}": (list(rows[:, i]), "cm", f"RMS position error along n{i + 1}{desc}")
        for i, a in enumerate("xyz")
    }


def _result(name, description, logs, values, seeds, conditions, controller, start, extra=None):
    return scenario_result(name, description, robot=ROBOT, controller=controller.name,
                           logs=logs, values=values, seeds=seeds, conditions=conditions,
                           start=start, extra=extra)


def hover(
    *, duration: float = 20.0, seeds: Sequence[int] = (0, 1, 2, 3, 4),
    conditions: FlightConditions = FlightConditions(),
    configuration: str = "as-flown",
    robot: Robot | None = None,
) -> ScenarioResult:
    """20-s hover at [0, 0, 15] cm with psi_d = 0 (Bena et al. 2022, Sec. IV-C, Fig. 6).

    Metrics: RMS position error per axis and RMS roll, pitch (about level) and yaw error over the
    whole flight, averaged over ``seeds`` (the paper averages five 20-s flights).

    Parameters
    ----------
    duration : float
        Flight time (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    robot : plant.Robot or None
        The robot flown (a variant of the Bee++, e.g. with a tether or trim offsets, flown by
        :mod:`experiments.papers.hypotheses`); ``None``: the nominal Bee++.  The controller is
        the one designed for the nominal Bee++ either way.
    """
    start = time.perf_counter()
    ctrl = _controller(configuration)
    ref = _references().hover(HOVER_POSITION, yaw=0.0)
    logs = fly_seeds(robot or ROBOT, ctrl, ref, duration, seeds, conditions=conditions)
    values = _position_metrics(logs)
    rp = np.array([M.rms_roll_pitch(log) for log in logs])
    values["rms_roll"] = (list(rp[:, 0]), "deg", "RMS roll angle")
    values["rms_pitch"] = (list(rp[:, 1]), "deg", "RMS pitch angle")
    values["rms_yaw"] = ([log.rms_yaw_error() for log in logs], "deg", "RMS yaw error")
    values["rms_yaw_table_i"] = (values["rms_yaw"][0], "deg",
                                 "RMS yaw error (the Bee++ row of Table I)")
    return _result(
        "bena_hover", "Bee++ hover at [0, 0, 15] cm, psi_d = 0", logs, values, seeds,
        conditions, ctrl, start,
    )


def yaw_off(
    *, duration: float = 20.0, seeds: Sequence[int] = (0,),
    conditions: FlightConditions = FlightConditions(),
    configuration: str = "as-flown",
    robot: Robot | None = None,
) -> ScenarioResult:
    """Hover with yaw control off, psi_d = psi (Bena et al. 2022, Sec. IV-C, Fig. 7).

    The paper's Fig. 7 shows the yaw "at one point accumulating almost -900° of uncontrolled
    rotation"; the like quantity is our largest accumulated rotation ``|yaw(t) - yaw(0)|`` (the
    sign of a random drift is random, so magnitudes are compared).  Also the RMS yaw angle, next
    to the closed-loop RMS yaw angle of :func:`hover` flown with the same seeds.

    Parameters
    ----------
    duration : float
        Flight time (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    robot : plant.Robot or None
        The robot flown (a variant of the Bee++, e.g. with a tether or trim offsets, flown by
        :mod:`experiments.papers.hypotheses`); ``None``: the nominal Bee++.  The controller is
        the one designed for the nominal Bee++ either way.
    """
    start = time.perf_counter()
    ref = _references().hover(HOVER_POSITION, yaw=0.0)
    off = _controller(configuration, yaw="off")
    on = _controller(configuration)
    logs = fly_seeds(robot or ROBOT, off, ref, duration, seeds, conditions=conditions)
    logs_on = fly_seeds(robot or ROBOT, on, ref, duration, seeds, conditions=conditions)
    values = {
        "yaw_drift": (
            [float(np.max(np.abs(log.euler[:, 2] - log.euler[0, 2]))) for log in logs],
            "deg",
            "largest |yaw(t) - yaw(0)| with yaw in open loop",
        ),
        "rms_yaw_angle_off": (
            [float(M.rms(log.euler[:, 2])) for log in logs], "deg", "RMS yaw angle, yaw off",
        ),
        "rms_yaw_angle_on": (
            [float(M.rms(log.euler[:, 2])) for log in logs_on], "deg", "RMS yaw angle, yaw on",
        ),
    }
    return _result(
        "bena_yaw_off", "Bee++ hover, yaw control off (psi_d = psi) vs on", logs, values,
        seeds, conditions, off, start, extra={"logs_on": logs_on},
    )


def yaw_steps(
    *, seeds: Sequence[int] = (0, 1, 2), conditions: FlightConditions = FlightConditions(),
    hold: float = 2.0, configuration: str = "as-flown",
) -> ScenarioResult:
    """Yaw steps 0, 90, 0, -90 deg at [0, 0, 15] cm (Bena et al. 2022, Sec. IV-D, Fig. 8(a)).

    Metrics: median over the steps of every seed of the 10-90 % rise time, the turn time (step
    onset to within 10 % of the new set point, the paper's "90° turn in about 200 ms") and the
    overshoot (medians, because a gust of the arena's random torque can stall a single turn);
    peak yaw rate and peak yaw angular acceleration over each flight (mean over seeds); and the
    RMS yaw error outside the 0.5 s after each step.

    Parameters
    ----------
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    hold : float
        Time each set point is held (s).
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    """
    start = time.perf_counter()
    refs = _references()
    times = tuple(hold * k for k in range(len(YAW_STEP_ANGLES)))
    duration = hold * len(YAW_STEP_ANGLES)
    ctrl = _controller(configuration)
    ref = refs.hover(HOVER_POSITION, yaw=refs.yaw_steps(times, YAW_STEP_ANGLES))
    logs = fly_seeds(ROBOT, ctrl, ref, duration, seeds, conditions=conditions)
    rate, acc, settled, tracking, steps = [], [], [], [], []
    for log in logs:
        steps += M.step_responses(log.t, log.euler[:, 2], times, YAW_STEP_ANGLES, duration)
        r, a = M.peak_yaw_rate_and_acceleration(log)
        rate.append(r)
        acc.append(a)
        keep = np.ones(log.t.shape, dtype=bool)
        for ts in times[1:]:
            keep &= ~((log.t >= ts) & (log.t < ts + 0.5))
        err = M.wrap_angle(log.reference_yaw[keep] - log.euler[keep, 2])
        settled.append(float(M.rms(err)))
        tracking.append(log.rms_yaw_error())
    def median(name):
        return [float(np.nanmedian([getattr(s, name) for s in steps]))]

    turn = [s.turn_time for s in steps]
    jzz = float(nominal_robot_inertia()[2, 2])
    values = {
        "rise_time": (median("rise_time"), "ms", "median 10-90 % rise time of the 90° steps"),
        "turn_time_90": (median("turn_time"), "ms",
                         "median time from a step to within 10 % of its set point"),
        "max_turn_time": ([float(np.max(turn)) if np.all(np.isfinite(turn)) else math.nan],
                          "ms", "slowest step, onset to within 10 % of its set point"),
        "overshoot": (median("overshoot"), "%", "median overshoot of the steps"),
        # Sec. IV-D: "a 90° yaw turn in about 200 ms, ... a yaw-angle rate of change of about
        # 382°/s": an average over the turn, so ours is the step size over the turn time.
        "avg_yaw_rate": ([float(np.nanmedian([abs(s.size) / s.turn_time for s in steps]))],
                         "deg/s", "median step size / turn time (average turn rate)"),
        "peak_yaw_rate": (rate, "deg/s", "peak |omega_3| over the flight"),
        "peak_yaw_acc": (acc, "rad/s^2", "peak |d omega_3 / dt| over the flight"),
        # Sec. IV-D: J_zz (4e-9 kg m^2) times the peak yaw acceleration, computed as the paper does.
        "step_yaw_torque": ([jzz * a for a in acc], "1e-7 N m",
                            "J_zz x peak |d omega_3 / dt| (the paper's estimate)"),
        "rms_yaw_tracking": (tracking, "deg",
                             "RMS yaw control error over the whole flight (the paper's measure)"),
        "rms_yaw_settled": (settled, "deg", "RMS yaw error outside 0.5 s after each step"),
    }
    return _result(
        "bena_yaw_steps", "Bee++ yaw steps 0/90/0/-90 deg at [0, 0, 15] cm", logs, values,
        seeds, conditions, ctrl, start, extra={"step_times": times, "step_angles": YAW_STEP_ANGLES},
    )


def yaw_sine(
    *, duration: float = 20.0, seeds: Sequence[int] = (0,),
    conditions: FlightConditions = FlightConditions(),
    configuration: str = "as-flown",
    robot: Robot | None = None,
) -> ScenarioResult:
    """Yaw sine psi_d = (pi/4) sin(4 t) at [0, 0, 15] cm (Bena et al. 2022, eq. 19, Fig. 8(b)).

    Metric: RMS yaw error over the flight (paper: 7.1°).

    Parameters
    ----------
    duration : float
        Flight time (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    robot : plant.Robot or None
        The robot flown (a variant of the Bee++, e.g. with a tether or trim offsets, flown by
        :mod:`experiments.papers.hypotheses`); ``None``: the nominal Bee++.  The controller is
        the one designed for the nominal Bee++ either way.
    """
    start = time.perf_counter()
    refs = _references()
    ctrl = _controller(configuration)
    ref = refs.hover(HOVER_POSITION, yaw=refs.yaw_sine(amplitude=math.pi / 4, omega=4.0))
    logs = fly_seeds(robot or ROBOT, ctrl, ref, duration, seeds, conditions=conditions)
    values = {"rms_yaw": ([log.rms_yaw_error() for log in logs], "deg", "RMS yaw error")}
    values.update(_position_metrics(logs))
    return _result(
        "bena_yaw_sine", "Bee++ yaw sine (pi/4) sin(4t) at [0, 0, 15] cm", logs, values, seeds,
        conditions, ctrl, start,
    )


def yaw_pointing(
    *, duration: float = 20.0, t_on: float = 2.0, seeds: Sequence[int] = (0,),
    conditions: FlightConditions = FlightConditions(),
    configuration: str = "as-flown",
) -> ScenarioResult:
    """Yaw pointing at [10, 0, 15] cm from t = 2 s (Bena et al. 2022, eq. 20, Sec. IV-E, Fig. 9).

    Metrics (from ``t_on`` on, on the true state): RMS angle between b1 and the direction to the
    target, RMS focal-point misalignment, and the same angle for plain psi_d = 0 regulation
    flown with the same seeds (the paper's "13° instead of 11°").

    Parameters
    ----------
    duration : float
        Flight time (s).
    t_on : float
        Time pointing starts (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    """
    start = time.perf_counter()
    refs = _references()
    ctrl = _controller(configuration)
    ref = refs.hover(HOVER_POSITION, yaw=refs.yaw_pointing(POINTING_TARGET, t_on=t_on))
    logs = fly_seeds(ROBOT, ctrl, ref, duration, seeds, conditions=conditions)
    reg = fly_seeds(ROBOT, ctrl, refs.hover(HOVER_POSITION, yaw=0.0), duration, seeds,
                    conditions=conditions)
    point = [M.pointing_errors(log, POINTING_TARGET, t_on) for log in logs]
    plain = [M.pointing_errors(log, POINTING_TARGET, t_on) for log in reg]
    values = {
        "rms_yaw": ([p[0] for p in point], "deg", "RMS pointing error after t_on"),
        "rms_focal_misalignment": (
            [p[1] for p in point], "cm", "RMS distance of the target from b1's heading line",
        ),
        "rms_yaw_regulation": (
            [p[0] for p in plain], "deg", "RMS pointing error of psi_d = 0 regulation",
        ),
    }
    return _result(
        "bena_yaw_pointing", "Bee++ yaw pointing at [10, 0, 15] cm from t = 2 s", logs, values,
        seeds, conditions, ctrl, start, extra={"regulation_logs": reg, "point": POINTING_TARGET},
    )


def infinity(
    *, yaw: str = "track", duration: float = 20.0, seeds: Sequence[int] = (0,),
    conditions: FlightConditions = FlightConditions(), omega: float = 1.0,
    configuration: str = "as-flown",
    robot: Robot | None = None,
) -> ScenarioResult:
    """The infinity path of eq. (21) with yaw control on or off (Bena et al. 2022, Table II).

    ``yaw="track"`` regulates psi_d = 0, ``yaw="off"`` flies psi_d = psi. Metrics: RMS position
    error per axis over the flight.

    Parameters
    ----------
    yaw : {'track', 'off'}
        Yaw control on (psi_d = 0) or off (psi_d = psi).
    duration : float
        Flight time (s).
    seeds : sequence of int
        One flight per seed.
    conditions : FlightConditions
        Sensing and disturbances.
    omega : float
        Angular frequency of eq. (21) (rad/s).
    configuration : {"as-flown", "full"}
        Controller set-up (module docstring): Sec. IV-A's as flown (default) or eq. (8) as
        printed with the full flatness feedforward.
    robot : plant.Robot or None
        The robot flown (a variant of the Bee++, e.g. with a tether or trim offsets, flown by
        :mod:`experiments.papers.hypotheses`); ``None``: the nominal Bee++.  The controller is
        the one designed for the nominal Bee++ either way.
    """
    if yaw not in ("track", "off"):
        raise InvalidInput(f"yaw: must be 'track' or 'off', not {yaw!r}")
    start = time.perf_counter()
    ctrl = _controller(configuration, yaw=yaw)
    ref = _references().infinity(yaw=0.0, omega=omega)
    logs = fly_seeds(robot or ROBOT, ctrl, ref, duration, seeds, conditions=conditions)
    values = _position_metrics(logs)
    values["rms_yaw_angle"] = (
        [float(M.rms(log.euler[:, 2])) for log in logs], "deg", "RMS yaw angle (psi_d = 0)",
    )
    name = "bena_infinity_yaw_" + ("on" if yaw == "track" else "off")
    return _result(
        name, f"Bee++ infinity path, eq. (21), yaw control {'on' if yaw == 'track' else 'off'}",
        logs, values, seeds,
        conditions, ctrl, start,
    )
