"""The flight arena's disturbances: what the papers blame for their errors, sized once.

Both papers fly tethered robots in still air and report errors far larger than sensing noise
alone produces in simulation (a disturbance-free Bee++ hover errs by ~0.002 cm): Bena et al. 2022
(Sec. IV-C) attribute the yaw drift of Fig. 7 to "yaw-torque disturbances exerted by the
surrounding airflow and electrical tether"; Chirarattananon et al. 2014 (Sec. V) note the tether's
"unpredictable nature" and fabrication torque offsets. Neither gives a magnitude.

We model these as a random body torque (``plant.Disturbances.random_torque_std``: first-order
Gauss-Markov, 0.2-s correlation time, the plant's default) and size it **once per robot from one
experiment**, then hold it fixed for every other scenario and the comparison, so that those are
predictions, not fits:

* Bee++: roll/pitch 3.0e-7 N m, chosen so that the 20-s hover of Sec. IV-C has RMS roll/pitch
  near the paper's 7.0/4.2 deg (we get ~7.0/7.0 deg: the model is symmetric, the prototype is
  not); 3.5 % of the roll torque available at hover. Yaw 1.65e-7 N m, 22 % of the yaw torque
  available at hover: it gave the paper's 9.6 deg of hover yaw error with the first, 14-rad/s
  yaw loop; the stiffer yaw loop the controller now uses (``controllers.cascaded.gains``) holds it
  to ~5 deg, and matching 9.6 deg again would take ~60 % of the yaw authority as random torque,
  which we do not consider plausible, so we keep 1.65e-7 and report the difference.
* RoboBee: roll/pitch 1.0e-7 N m, yaw 5.0e-8 N m, chosen so that the hover of Table I row 1
  (after the trimming flight, :func:`experiments.papers.chirarattananon.trimmed_controller`) has a
  lateral RMS near its 0.72/0.70 cm (we get 0.73/0.69 cm). That is 10 % of the roll torque limit.

Vertical force disturbances are not modelled, so altitude errors come out smaller than reported.
``disturbances="none"`` flies without them, to show what the controller and sensing alone give.
"""

from __future__ import annotations

import plant
from microflight import MicroflightError

#: Robot short name -> (roll, pitch, yaw) standard deviation (N m) of the random torque.
LAB_TORQUE_STD: dict[str, tuple[float, float, float]] = {
    "bee++": (3.0e-7, 3.0e-7, 1.65e-7),
    "robobee": (1.0e-7, 1.0e-7, 5.0e-8),
}
DISTURBANCE_MODES = ("lab", "none")


def disturbances(robot: str, mode: str = "lab") -> plant.Disturbances:
    """The arena's disturbances for robot ``robot`` (``mode="lab"``) or none (``"none"``)."""
    if mode not in DISTURBANCE_MODES:
        raise MicroflightError(f"disturbances: must be 'lab' or 'none', not {mode!r}")
    if robot not in LAB_TORQUE_STD:
        raise MicroflightError(f"robot: no arena model for {robot!r}")
    if mode == "none":
        return plant.Disturbances()
    return plant.Disturbances(random_torque_std=LAB_TORQUE_STD[robot])
