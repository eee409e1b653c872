"""``FlightLog``: the result of a flight, with metrics, export and plots.

Arrays are samples along axis 0 at the log rate.  Metrics take an optional time window
``[t0, t1]`` (inclusive; ``None`` = the start / the end of the log).
"""

from __future__ import annotations

import dataclasses
from functools import cached_property, lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from microflight import InvalidInput
from plant._compiled import evaluate
from plant.quaternion import euler_zyx
from plant.signals import wrap_angle

_ARRAYS = ("t", "position", "velocity", "quaternion", "angular_velocity", "reference",
           "reference_yaw", "command", "force", "torque", "disturbance_torque", "saturated",
           "saturation", "measurement", "controller_state", "actuator_state")


@lru_cache(maxsize=1)
def _euler_function() -> ca.Function:
    q = ca.SX.sym("q", 4)
    return ca.Function("euler", [q], [euler_zyx(q)])


@lru_cache(maxsize=8)
def _euler_map(samples: int) -> ca.Function:
    """:func:`_euler_function` mapped over ``samples`` columns (a campaign's flights share
    one length: building the map cost as much as evaluating it)."""
    return _euler_function().map(samples)


@dataclasses.dataclass(eq=False)
class FlightLog:
    """One flight (``plant.simulate``): K samples at the log rate, time along axis 0.

    Attributes
    ----------
    t : numpy.ndarray
        (K,) time (s).
    position, velocity : numpy.ndarray
        (K, 3) inertial frame (m, m/s).
    quaternion : numpy.ndarray
        (K, 4) attitude ``[w, x, y, z]`` (body to inertial).
    angular_velocity : numpy.ndarray
        (K, 3) body frame (rad/s).
    reference : numpy.ndarray
        (K, 22) reference samples.
    reference_yaw : numpy.ndarray
        (K,) desired yaw (for pointing: eq. (20) at the measured position).
    command : numpy.ndarray
        (K, 4) controller output ``[f, tau]``.
    force, torque : numpy.ndarray
        (K, 3) body wrench the actuators produced.
    disturbance_torque : numpy.ndarray
        (K, 3) body frame (N m).
    saturated : numpy.ndarray
        (K,) bool at the log sample.
    saturation : numpy.ndarray
        (K,) fraction of controller steps since the previous sample that saturated.
    measurement : numpy.ndarray
        (K, 16) what the controller saw.
    controller_state : numpy.ndarray
        (K, n) after each step (adaptive estimates).
    actuator_state : numpy.ndarray
        (K, n_a).
    crashed, crash_reason : bool, str or None
        Outcome.
    robot_name, controller_name : str
        Who flew.
    info : dict
        Flight settings (duration, rates, sensing, disturbances, the robot's wing positions).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    reference: np.ndarray
    reference_yaw: np.ndarray
    command: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    disturbance_torque: np.ndarray
    saturated: np.ndarray
    saturation: np.ndarray
    measurement: np.ndarray
    controller_state: np.ndarray
    actuator_state: np.ndarray
    crashed: bool = False
    crash_reason: str | None = None
    robot_name: str = ""
    controller_name: str = ""
    info: dict = dataclasses.field(default_factory=dict)

    def __repr__(self) -> str:
        """One line: who flew, how long, the outcome (the arrays are attributes, not printed)."""
        who = " / ".join(n for n in (self.robot_name, self.controller_name) if n) or "flight"
        span = f"{self.t.size} samples over {float(self.t[-1]):.3f} s" if self.t.size else \
            "no samples"
        end = f"crashed: {self.crash_reason}" if self.crashed else "not crashed"
        return f"FlightLog({who}, {span}, {end})"

    # -- derived signals ------------------------------------------------------------------------
    @property
    def reference_position(self) -> np.ndarray:
        """(K, 3) desired position."""
        return self.reference[:, 0:3]

    @cached_property
    def euler(self) -> np.ndarray:
        """(K, 3) Z-Y-X ``[roll, pitch, yaw]`` (rad), yaw unwrapped."""
        if self.t.size == 0:
            return np.zeros((0, 3))
        # NumPy in and out through a FunctionBuffer: no DM conversion (3x faster).
        e = evaluate(_euler_map(self.t.size), [self.quaternion.T])[0].T
        e[:, 2] = np.unwrap(e[:, 2])
        return e

    @property
    def position_error(self) -> np.ndarray:
        """(K, 3) ``position - reference_position`` (m)."""
        return self.position - self.reference_position

    @property
    def yaw_error(self) -> np.ndarray:
        """(K,) wrapped ``yaw - reference_yaw`` (rad)."""
        return wrap_angle(self.euler[:, 2] - self.reference_yaw)

    @property
    def crash_time(self) -> float | None:
        """Time of the last logged sample of a crashed flight, else None."""
        return float(self.t[-1]) if self.crashed and self.t.size else None

    def _window(self, t0: float | None, t1: float | None) -> np.ndarray:
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        m = (self.t >= lo - 1e-12) & (self.t <= hi + 1e-12)
        if not np.any(m):
            raise InvalidInput(f"no log samples in the window [{t0}, {t1}] (log covers "
                                   f"{self.t[:1]}..{self.t[-1:]} s)")
        return m

    # -- metrics --------------------------------------------------------------------------------
    def rms_position_error(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """(3,) RMS position error per axis (m) over ``[t0, t1]``."""
        m = self._window(t0, t1)
        return np.sqrt(np.mean(self.position_error[m] ** 2, axis=0))

    def max_position_error(self, t0: float | None = None, t1: float | None = None) -> float:
        """Largest Euclidean position error (m) over ``[t0, t1]``."""
        m = self._window(t0, t1)
        return float(np.max(np.linalg.norm(self.position_error[m], axis=1)))

    def rms_yaw_error(self, t0: float | None = None, t1: float | None = None) -> float:
        """RMS of the wrapped yaw error (rad) over ``[t0, t1]``."""
        m = self._window(t0, t1)
        return float(np.sqrt(np.mean(self.yaw_error[m] ** 2)))

    def rms_attitude(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """(3,) RMS roll, pitch and wrapped yaw error (rad), as Bena et al. report for hover."""
        m = self._window(t0, t1)
        e = self.euler[m].copy()
        e[:, 2] = self.yaw_error[m]
        return np.sqrt(np.mean(e**2, axis=0))

    def saturation_fraction(self, t0: float | None = None, t1: float | None = None) -> float:
        """Fraction of controller steps whose command the actuators could not produce."""
        return float(np.mean(self.saturation[self._window(t0, t1)]))

    def control_effort(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """(4,) RMS of the command ``[f (N), tau (N m)]`` over ``[t0, t1]``."""
        m = self._window(t0, t1)
        return np.sqrt(np.mean(self.command[m] ** 2, axis=0))

    def metrics(self, t0: float | None = None, t1: float | None = None) -> dict:
        """All metrics over ``[t0, t1]`` as a flat dict (SI units)."""
        rms = self.rms_position_error(t0, t1)
        att = self.rms_attitude(t0, t1)
        eff = self.control_effort(t0, t1)
        return {
            "rms_x": rms[0], "rms_y": rms[1], "rms_z": rms[2],
            "max_position_error": self.max_position_error(t0, t1),
            "rms_roll": att[0], "rms_pitch": att[1], "rms_yaw_error": att[2],
            "saturation_fraction": self.saturation_fraction(t0, t1),
            "rms_thrust": eff[0], "rms_torque_1": eff[1], "rms_torque_2": eff[2],
            "rms_torque_3": eff[3], "crashed": self.crashed, "crash_reason": self.crash_reason,
        }

    # -- export ---------------------------------------------------------------------------------
    def _columns(self) -> list[tuple[str, str, np.ndarray]]:
        """``(name, unit, values (K,))`` of every per-sample column of :meth:`to_frame` and
        :meth:`to_csv`."""
        out = [("t", "s", self.t)]
        for name, arr, labels, unit in (
            ("p", self.position, "xyz", "m"), ("v", self.velocity, "xyz", "m/s"),
            ("q", self.quaternion, "wxyz", "1"), ("omega", self.angular_velocity, "123", "rad/s"),
            ("euler", self.euler, ("roll", "pitch", "yaw"), "rad"),
            ("p_ref", self.reference_position, "xyz", "m"),
            ("yaw_ref", self.reference_yaw[:, None], [""], "rad"),
            ("u", self.command, ("f", "tau1", "tau2", "tau3"), ("N", "N m", "N m", "N m")),
            ("force", self.force, "123", "N"), ("torque", self.torque, "123", "N m"),
            ("saturation", self.saturation[:, None], [""], "1"),
        ):
            units = (unit,) * len(labels) if isinstance(unit, str) else unit
            for k, (label, u) in enumerate(zip(labels, units, strict=True)):
                out.append((f"{name}_{label}".rstrip("_"), u, arr[:, k]))
        return out

    def to_frame(self):
        """One row per sample as a ``pandas.DataFrame``: the columns of :meth:`to_csv` (time,
        position, velocity, quaternion, body rates, Euler angles, reference, command, wrench,
        saturation), SI units, listed per column in ``frame.attrs["units"]`` (``"t": "s"``,
        ``"p_x": "m"``, ``"euler_roll": "rad"``, ...); ``frame.attrs`` also holds the robot,
        controller and outcome (``crashed``, ``crash_reason``).

        Returns
        -------
        pandas.DataFrame
            K rows.
        """
        import pandas as pd

        cols = self._columns()
        frame = pd.DataFrame({name: values for name, _, values in cols})
        frame.attrs.update(units={name: unit for name, unit, _ in cols},
                           robot=self.robot_name, controller=self.controller_name,
                           crashed=self.crashed, crash_reason=self.crash_reason)
        return frame

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample (time, state, Euler angles, reference, command, wrench; the
        columns and units of :meth:`to_frame`).  A folder is refused."""
        path = Path(path)
        if path.is_dir():
            raise InvalidInput(f"path: {path} is a folder; give a file name such as "
                                   f"{path / 'flight.csv'}")
        cols = self._columns()
        np.savetxt(path, np.column_stack([c[2] for c in cols]), delimiter=",",
                   header=",".join(c[0] for c in cols), comments="")
        return path

    def to_npz(self, path: str | Path) -> Path:
        """Save every array and the outcome to a ``.npz`` file (see :meth:`load`); returns the
        path written (``.npz`` appended when ``path`` lacks it).  A folder is refused."""
        path = Path(path)
        if path.is_dir():
            raise InvalidInput(f"path: {path} is a folder; give a file name such as "
                                   f"{path / 'flight.npz'}")
        meta = np.array([repr(dict(crashed=self.crashed, crash_reason=self.crash_reason,
                                   robot_name=self.robot_name,
                                   controller_name=self.controller_name, info=self.info))])
        np.savez_compressed(path, meta=meta, **{k: getattr(self, k) for k in _ARRAYS})
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> FlightLog:
        """Read a log written by :meth:`to_npz`."""
        import ast

        with np.load(Path(path), allow_pickle=False) as z:
            arrays = {k: z[k] for k in _ARRAYS}
            meta = ast.literal_eval(str(z["meta"][0]))
        return cls(**arrays, **meta)

    def animate(self, path: str | Path, *, speed: float = 1.0, fps: float = 30,
                robot=None, dpi: int = 80) -> Path:
        """Write an animation of the flight: a GIF (``.gif``, Pillow) or an MP4 (``.mp4``,
        needs the ``video`` extra, imageio-ffmpeg).

        3-D, in cm, n3 up: the reference path, the trail, the body with its axes and wing force
        centres, a clock and the position error; ``round(duration * fps / speed)`` frames.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file, ``.gif`` or ``.mp4``; its folder is created.
        speed : float
            Playback speed (1 = real time, 0.5 = slow motion).
        fps : float
            Frames per second.
        robot : Robot, optional
            The robot flown, for its ``wing_positions``; default the ones in ``info``.
        dpi : int
            Frame resolution (a 6.4 x 4.8 in figure).

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        microflight.MicroflightError
            Unknown suffix, a folder that cannot be created, ``speed``/``fps`` not positive.
        """
        from plant._animation import animate

        return animate(self, path, speed=speed, fps=fps, robot=robot, dpi=dpi)

    def plot(self, path: str | Path | None = None):
        """Figure in the style of Bena et al. Figs. 6-9: 3-D path with the reference, position
        against time, and roll/pitch/yaw against time (with the yaw reference).  Saved to
        ``path`` when given; the matplotlib Figure is returned."""
        import matplotlib.pyplot as plt  # the backend is the caller's (inline in notebooks)

        fig = plt.figure(figsize=(12, 6.5))
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        cm = 100.0
        P, R = self.position * cm, self.reference_position * cm
        ax3.plot(R[:, 0], R[:, 1], R[:, 2], "r-", lw=1, label="reference")
        ax3.plot(P[:, 0], P[:, 1], P[:, 2], "b-", lw=1, label="flight")
        ax3.set_xlabel("x (cm)"), ax3.set_ylabel("y (cm)"), ax3.set_zlabel("z (cm)")
        ax3.legend(loc="upper left")
        title = f"{self.robot_name} / {self.controller_name}"
        if self.crashed:
            title += f" -- crashed: {self.crash_reason}"
        ax3.set_title(title, fontsize=9)
        e = np.degrees(self.euler)
        for i, lab in enumerate("xyz"):
            ax = fig.add_subplot(6, 2, 2 * i + 2)
            ax.plot(self.t, R[:, i], "r-", lw=1)
            ax.plot(self.t, P[:, i], "b-", lw=1)
            ax.set_ylabel(f"{lab} (cm)")
            ax.tick_params(labelbottom=False)
        for i, lab in enumerate(("roll", "pitch", "yaw")):
            ax = fig.add_subplot(6, 2, 2 * i + 8)
            if i == 2:
                ax.plot(self.t, np.degrees(np.unwrap(self.reference_yaw)), "r-", lw=1)
            ax.plot(self.t, e[:, i], "b-", lw=1)
            ax.set_ylabel(f"{lab} (deg)")
            if i < 2:
                ax.tick_params(labelbottom=False)
        ax.set_xlabel("t (s)")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig
