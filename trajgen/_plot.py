"""Matplotlib figure of a trajectory: the path and its derivatives against time."""

from __future__ import annotations

from microflight import InvalidInput

_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")
_AXES = ("x", "y", "z", "yaw")


def _unit(base: str, r: int) -> str:
    """``m``, ``m/s``, ``m/s^2``, ... for the r-th derivative."""
    return base if r == 0 else f"{base}/s" if r == 1 else f"{base}/s^{r}"


def plot_trajectory(traj, *, dt: float | None = None, max_derivative: int = 2, waypoints=True):
    """Figure with the 3-D path (or value against time for dim < 3) and derivatives 0..max."""
    import matplotlib.pyplot as plt

    if isinstance(max_derivative, bool) or int(max_derivative) != max_derivative:
        raise InvalidInput(f"max_derivative: must be an integer, got {max_derivative!r}")
    if not 0 <= max_derivative <= 4:
        raise InvalidInput(f"max_derivative: must be in [0, 4], got {max_derivative}")
    step = traj.duration / 1000.0 if dt is None else dt
    t, values = traj.sample(step, max_derivative)
    knots = traj(traj.times)
    rows = max_derivative + 1
    fig = plt.figure(figsize=(11, 2.2 * rows + 1))
    grid = fig.add_gridspec(rows, 2, width_ratios=(1.1, 1.0))
    if traj.dim >= 3:
        ax = fig.add_subplot(grid[:, 0], projection="3d")
        ax.plot(values[0, :, 0], values[0, :, 1], values[0, :, 2], lw=1.5)
        if waypoints:
            ax.scatter(knots[:, 0], knots[:, 1], knots[:, 2], color="k", s=15)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    else:
        ax = fig.add_subplot(grid[:, 0])
        ax.plot(values[0, :, 0], values[0, :, -1] if traj.dim > 1 else t, lw=1.5)
        ax.set_xlabel("value (axis 0)")
    ax.set_title("path")
    yaw = traj.dim == 4  # x, y, z (m) and yaw (rad): yaw on its own axis, with its own unit
    for r in range(rows):
        a = fig.add_subplot(grid[r, 1])
        for j in range(3 if yaw else traj.dim):
            a.plot(t, values[r, :, j], label=_AXES[j] if j < 4 else str(j))
        for tk in traj.times:
            a.axvline(tk, color="0.85", lw=0.5, zorder=0)
        a.set_ylabel(f"{_NAMES[r]} ({_unit('m', r)})", fontsize="small")
        lines, labels = a.get_legend_handles_labels()
        if yaw:
            b = a.twinx()
            b.plot(t, values[r, :, 3], color="C3", ls="--", lw=1.0, label="yaw")
            b.set_ylabel(f"yaw ({_unit('rad', r)})", fontsize="small", color="C3")
            more, names = b.get_legend_handles_labels()
            lines, labels = lines + more, labels + names
        if r == 0:
            a.legend(lines, labels, loc="best", fontsize="small")
        if r == rows - 1:
            a.set_xlabel("t (s)")
        else:
            a.tick_params(labelbottom=False)
    fig.tight_layout()
    return fig
