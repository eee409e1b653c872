"""The numbers the two papers report for their flight experiments.

This module is the only place in ``experiments`` where numbers are typed in; each carries its
source (section, table or figure of the paper). Everything ``microflight reproduce`` prints in the
"ours" column is computed from simulated flights. Values are stored in the paper's units (cm, deg,
ms, deg/s, rad/s^2) because they are only ever shown next to our numbers in printed tables.

Sources
-------
* Bena, Yang, Calderón, Pérez-Arancibia, "High-Performance Six-DOF Flight Control of the Bee++: An
  Inclined-Stroke-Plane Approach", IEEE T-RO 2022 (``BENA``).
* Chirarattananon, Ma, Wood, "Single-Loop Control and Trajectory Following of a Flapping-Wing
  Microrobot", IEEE ICRA 2014 (``CHIRA``).
"""

from __future__ import annotations

from dataclasses import dataclass

BENA = "Bena et al. 2022"
CHIRA = "Chirarattananon et al. 2014"


@dataclass(frozen=True)
class PaperValue:
    """One number reported by a paper.

    Attributes
    ----------
    value : float
        The reported value, in ``unit``.
    unit : str
        Paper unit, e.g. ``"cm"`` or ``"deg"``.
    source : str
        Paper and location, e.g. ``"Bena et al. 2022, Sec. IV-C"``.
    note : str
        Qualifier, e.g. ``"mean of five 20-s flights"`` or ``"approximate (≈)"``.
    """

    value: float
    unit: str
    source: str
    note: str = ""


def _b(value: float, unit: str, where: str, note: str = "") -> PaperValue:
    return PaperValue(value, unit, f"{BENA}, {where}", note)


def _c(value: float, unit: str, where: str, note: str = "") -> PaperValue:
    return PaperValue(value, unit, f"{CHIRA}, {where}", note)


#: ``PAPER[scenario][metric]``: the reported numbers, keyed like the scenario results' metrics.
PAPER: dict[str, dict[str, PaperValue]] = {
    # Bena et al., Sec. IV-C: five 20-s hover flights at r_d = [0, 0, 15] cm, psi_d = 0.
    "bena_hover": {
        "rms_x": _b(2.9, "cm", "Sec. IV-C", "mean of five 20-s flights (± 1.3)"),
        "rms_y": _b(2.3, "cm", "Sec. IV-C", "mean of five 20-s flights (± 0.6)"),
        "rms_z": _b(1.1, "cm", "Sec. IV-C", "mean of five 20-s flights (± 0.4)"),
        "rms_roll": _b(7.0, "deg", "Sec. IV-C", "mean of five 20-s flights (± 0.6)"),
        "rms_pitch": _b(4.2, "deg", "Sec. IV-C", "mean of five 20-s flights (± 1.2)"),
        "rms_yaw": _b(9.6, "deg", "Sec. IV-C", "mean of five 20-s flights (± 0.8)"),
        "rms_yaw_table_i": _b(9.0, "deg", "Table I", "Bee++ row, 'RMS value of error'"),
    },
    # Bena et al., Sec. IV-C, Fig. 7: psi_d = psi, yaw in open loop; "at one point accumulating
    # almost -900° of uncontrolled rotation" (Fig. 7 caption): compared in magnitude.
    "bena_yaw_off": {
        "yaw_drift": _b(900.0, "deg", "Fig. 7 caption", "almost -900° (magnitude compared)"),
    },
    # Bena et al., Sec. IV-D, Fig. 8(a): steps 0, 90, 0, -90 deg.
    "bena_yaw_steps": {
        "turn_time_90": _b(200.0, "ms", "Sec. IV-D", "≈ 200 ms per 90° turn"),
        "max_turn_time": _b(300.0, "ms", "Sec. IV-D", "transitions 'in less than 300 ms'"),
        "avg_yaw_rate": _b(382.0, "deg/s", "Sec. IV-D", "≈ 382 °/s over a 90° turn (average)"),
        "peak_yaw_acc": _b(143.0, "rad/s^2", "Sec. IV-D", "≈ 143 rad/s² (maximum)"),
        "step_yaw_torque": _b(5.7, "1e-7 N m", "Sec. IV-D",
                              "≈ 5.7e-7 N m = 4e-9 kg m² x 143 rad/s²"),
        "rms_yaw_tracking": _b(6.7, "deg", "Sec. IV-D",
                               "RMS control error in yaw-tracking experiments, ≈ 6.7°"),
    },
    # Bena et al., Sec. IV-D, eq. (19), Fig. 8(b).
    "bena_yaw_sine": {
        "rms_yaw": _b(7.1, "deg", "Sec. IV-D, eq. (19)"),
    },
    # Bena et al., Sec. IV-E, eq. (20), Fig. 9: pointing at [10, 0, 15] cm from t = 2 s.
    "bena_yaw_pointing": {
        "rms_yaw": _b(11.0, "deg", "Sec. IV-E, eq. (20)", "≈ 11°"),
        "rms_focal_misalignment": _b(1.9, "cm", "Sec. IV-E", "≈ 1.9 cm at 10-cm focal length"),
        "rms_yaw_regulation": _b(13.0, "deg", "Sec. IV-E", "plain psi_d = 0 regulation, ≈ 13°"),
    },
    # Bena et al., Sec. IV-F, eq. (21), Table II.
    "bena_infinity_yaw_off": {
        "rms_x": _b(1.7, "cm", "Table II", "without yaw control"),
        "rms_y": _b(1.9, "cm", "Table II", "without yaw control"),
        "rms_z": _b(0.5, "cm", "Table II", "without yaw control"),
    },
    "bena_infinity_yaw_on": {
        "rms_x": _b(3.3, "cm", "Table II", "with yaw control"),
        "rms_y": _b(3.5, "cm", "Table II", "with yaw control"),
        "rms_z": _b(0.8, "cm", "Table II", "with yaw control"),
    },
    # Chirarattananon et al., Sec. V-B, Table I rows 1-2.
    "robobee_hover_1": {
        "rms_x": _c(0.72, "cm", "Table I, row 1"),
        "rms_y": _c(0.70, "cm", "Table I, row 1"),
        "rms_z": _c(0.15, "cm", "Table I, row 1"),
    },
    "robobee_hover_2": {
        "rms_x": _c(1.25, "cm", "Table I, row 2"),
        "rms_y": _c(0.57, "cm", "Table I, row 2"),
        "rms_z": _c(0.12, "cm", "Table I, row 2"),
    },
    # Chirarattananon et al., Sec. V-C, Table I rows 3-5 (RMS over the maneuver ± 0.5 s).
    "robobee_trajectory_1.0s": {
        "rms_x": _c(1.24, "cm", "Table I, row 3"),
        "rms_y": _c(1.01, "cm", "Table I, row 3"),
        "rms_z": _c(0.16, "cm", "Table I, row 3"),
    },
    "robobee_trajectory_1.5s": {
        "rms_x": _c(0.84, "cm", "Table I, row 4"),
        "rms_y": _c(0.82, "cm", "Table I, row 4"),
        "rms_z": _c(0.13, "cm", "Table I, row 4"),
    },
    "robobee_trajectory_2.0s": {
        "rms_x": _c(0.93, "cm", "Table I, row 5"),
        "rms_y": _c(0.57, "cm", "Table I, row 5"),
        "rms_z": _c(0.10, "cm", "Table I, row 5"),
    },
}


# The paper's routine minimizes feedforward torque (Sec. IV): Table I rows 3-5 are the numbers of
# those trajectories, so our minimum-torque flights are compared with the same rows.
for _T in ("1.0", "1.5", "2.0"):
    PAPER[f"robobee_trajectory_{_T}s_min_torque"] = PAPER[f"robobee_trajectory_{_T}s"]


#: ``(scenario, metric)`` rows used to size a model parameter, and the parameter each sized: they
#: agree with the paper by construction; every other row with a paper value is a prediction.
CALIBRATED: dict[tuple[str, str], str] = {
    ("bena_hover", "rms_roll"): "Bee++ arena roll/pitch random torque (experiments.lab)",
    ("bena_hover", "rms_pitch"): "Bee++ arena roll/pitch random torque (experiments.lab)",
    ("bena_hover", "rms_yaw"): "Bee++ arena yaw random torque (experiments.lab)",
    ("bena_hover", "rms_yaw_table_i"): "Bee++ arena yaw random torque (the same flights)",
    ("bena_hover", "rms_z"): "Bee++ arena random vertical force (experiments.lab)",
    ("robobee_hover_1", "rms_x"): "RoboBee arena random torque (experiments.lab)",
    ("robobee_hover_1", "rms_y"): "RoboBee arena random torque (experiments.lab)",
    ("robobee_hover_1", "rms_z"): "RoboBee arena random vertical force (experiments.lab)",
}


def is_calibrated(scenario: str, metric: str) -> bool:
    """Whether the row ``(scenario, metric)`` was used to size a model parameter.

    Parameters
    ----------
    scenario, metric : str
        Scenario and metric names (the keys of :data:`PAPER`).

    Returns
    -------
    bool
        True for the rows of :data:`CALIBRATED`.
    """
    return (scenario, metric) in CALIBRATED


def paper_value(scenario: str, metric: str) -> PaperValue | None:
    """The paper's number for ``metric`` of ``scenario``, or ``None`` if the paper gives none.

    Parameters
    ----------
    scenario : str
        Scenario name.
    metric : str
        Metric key.
    """
    return PAPER.get(scenario, {}).get(metric)
