"""Animations of a flight (``FlightLog.animate``): GIF with Pillow, MP4 with imageio-ffmpeg.

Each frame draws, in the inertial frame N of both papers (n1, n2 horizontal, n3 up; cm), the
reference path (dashed), the trail flown so far, the reference point now, and the robot as a small
rigid body: its body axes b1 (red), b2 (green), b3 (blue) and arms from the centre of mass to the
wing force centres the robot reports (``Robot.wing_positions``: four for the Bee++, one pair for
the RoboBee). A clock and the position error are written in the corner. When the path is much
larger than the robot, the body is drawn magnified (the factor is shown in the corner).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from microflight import InvalidInput

#: Suffixes and the writer each one uses.
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
_CM = 100.0
_AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def frame_times(t: np.ndarray, speed: float, fps: float) -> np.ndarray:
    """Log times shown by each frame: ``round(duration * fps / speed)`` frames, at least one.

    Parameters
    ----------
    t : numpy.ndarray
        (K,) log times (s), increasing.
    speed : float
        Playback speed: 2 plays the flight twice as fast as real time.
    fps : float
        Frames per second of the animation.

    Returns
    -------
    numpy.ndarray
        (n_frames,) flight times (s), starting at ``t[0]``, ``speed / fps`` apart.
    """
    duration = float(t[-1] - t[0])
    n = max(1, int(round(duration * fps / speed)))
    return t[0] + np.minimum(np.arange(n) * speed / fps, duration)


def _check(log, path, speed, fps) -> tuple[Path, str]:
    path = Path(path)
    writer = FORMATS.get(path.suffix.lower())
    if writer is None:
        raise InvalidInput(f"path: an animation is written as {' or '.join(FORMATS)}, got "
                               f"{str(path)!r}")
    for name, v in (("speed", speed), ("fps", fps)):
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise InvalidInput(f"{name} must be a positive number, got {v!r}")
    if log.t.size < 2:
        raise InvalidInput(f"the flight has {log.t.size} log sample(s); an animation needs 2")
    if path.is_dir():
        raise InvalidInput(f"path: {str(path)!r} is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInput(f"path: cannot create the folder of {str(path)!r} ({exc})") from None
    if writer == "ffmpeg":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise InvalidInput("path: an MP4 needs imageio-ffmpeg (pip install "
                                   "'microflight[video]'); a .gif needs nothing more") from None
    return path, writer


def _rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(K, 3, 3) body-to-inertial rotations of quaternions ``[w, x, y, z]`` (plant.quaternion)."""
    import casadi as ca

    from plant.quaternion import rotation_matrix

    qs = ca.SX.sym("q", 4)
    f = ca.Function("R", [qs], [ca.reshape(rotation_matrix(qs), 9, 1)]).map(len(q))
    return np.array(f(q.T)).T.reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major reshape


def _ffmpeg_path(writer_name: str) -> str:
    if writer_name != "ffmpeg":
        import matplotlib

        return matplotlib.rcParams["animation.ffmpeg_path"]
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def animate(log, path, *, speed: float = 1.0, fps: float = 30, robot=None,
            dpi: int = 80) -> Path:
    """Write an animation of ``log`` to ``path`` (``.gif`` or ``.mp4``); see ``FlightLog.animate``.

    Parameters
    ----------
    log : FlightLog
        The flight.
    path : str or pathlib.Path
        Output file; its folder is created.
    speed : float
        Playback speed (1 = real time).
    fps : float
        Frames per second.
    robot : Robot, optional
        The robot flown; its ``wing_positions`` are drawn. Default: the ones the log carries in
        ``info["wing_positions"]`` (written by ``plant.simulate``), else none.
    dpi : int
        Resolution of the frames (dots per inch of a 6.4 x 4.8 in figure).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path, writer_name = _check(log, path, speed, fps)
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.ticker import MaxNLocator

    if robot is not None:
        wings = np.asarray(getattr(robot, "wing_positions", ()), float).reshape(-1, 3)
    else:
        wings = np.asarray(log.info.get("wing_positions", ()), float).reshape(-1, 3)
    times = frame_times(log.t, speed, fps)
    k = np.minimum(np.searchsorted(log.t, times - 1e-12), log.t.size - 1)
    P, Rf = log.position * _CM, log.reference_position * _CM
    rot = _rotation_matrices(log.quaternion[k])
    err = np.linalg.norm(log.position_error, axis=1) * _CM

    both = np.vstack([P, Rf])
    lo, hi = both.min(axis=0), both.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 2.0) * 1.1
    arm = max(float(np.max(np.linalg.norm(wings, axis=1))) * _CM if wings.size else 1.0, 0.5)
    scale = max(1.0, round(0.25 * half / arm))  # the body spans about a quarter of the box
    body = 1.2 * arm * scale  # axis length drawn (cm)

    fig = plt.figure(figsize=(6.4, 4.8), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half),
           zlim=(centre[2] - half, centre[2] + half), xlabel="x (cm)", ylabel="y (cm)",
           zlabel="z (cm), up")
    ax.set_box_aspect((1, 1, 1))
    for a in (ax.xaxis, ax.yaxis, ax.zaxis):
        a.set_major_locator(MaxNLocator(4))  # fewer tick labels: text is most of a frame's cost
    stride = max(1, log.t.size // 400)  # lines of at most ~400 points: drawing cost per frame
    ax.plot(*Rf[::stride].T, color="tab:red", ls="--", lw=0.9, alpha=0.7, label="reference")
    trail, = ax.plot([], [], [], color="tab:cyan", lw=1.3, label="flight (trail)")
    target, = ax.plot([], [], [], "x", color="darkred", ms=7, mew=2, label="reference now")
    axes_lines = [ax.plot([], [], [], color=c, lw=2.2)[0] for c in _AXIS_COLORS]
    arms = [ax.plot([], [], [], color="0.15", lw=1.4)[0] for _ in wings]
    wing_dots, = ax.plot([], [], [], "o", color="tab:orange", ms=6, mec="k", mew=0.6,
                         label=f"wings ({len(wings)})" if len(wings) else None)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    title = f"{log.robot_name} / {log.controller_name}".strip(" /")
    if log.crashed:
        title += f" -- crashed: {log.crash_reason}"
    ax.set_title(title, fontsize=9)
    clock = fig.text(0.98, 0.95, "", ha="right", va="top", family="monospace", fontsize=9)
    fig.text(0.98, 0.03, "axes b1 red, b2 green, b3 blue"
             + (f"; body drawn x{scale:g}" if scale > 1 else ""), ha="right", fontsize=7)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.93)

    def draw(i: int):
        j = k[i]
        p = P[j]
        trail.set_data_3d(*np.vstack([P[:j:stride], P[j]]).T)
        target.set_data_3d(*Rf[j : j + 1].T)
        for a, line in enumerate(axes_lines):
            tip = p + body * rot[i][:, a]
            line.set_data_3d(*np.stack([p, tip]).T)
        tips = p + scale * _CM * wings @ rot[i].T
        for line, w in zip(arms, tips, strict=True):
            line.set_data_3d(*np.stack([p, w]).T)
        if len(wings):
            wing_dots.set_data_3d(*tips.T)
        clock.set_text(f"t = {log.t[j]:6.2f} s\n|e| = {err[j]:5.2f} cm")
        return [trail, target, *axes_lines, *arms, wing_dots, clock]

    writer = animation.FFMpegWriter(fps=fps) if writer_name == "ffmpeg" else \
        animation.PillowWriter(fps=fps)
    try:  # the writer's own loop: one draw per frame (FuncAnimation.save draws each one twice)
        with matplotlib.rc_context({"animation.ffmpeg_path": _ffmpeg_path(writer_name)}), \
                writer.saving(fig, path, dpi):
            for i in range(len(times)):
                draw(i)
                writer.grab_frame()
    except OSError as exc:
        raise InvalidInput(f"path: cannot write {str(path)!r} ({exc})") from None
    finally:
        plt.close(fig)
    return path
