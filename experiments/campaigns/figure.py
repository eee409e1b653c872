"""The campaign figure: crash rate and RMS-error percentiles against each grid parameter."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

#: Percentiles of the RMS error drawn per grid value.
PERCENTILES = (50, 90, 99)


def _error_column(frame: pd.DataFrame) -> tuple[str, float, str]:
    """``(column, scale, unit)`` of the error that matters for the campaign's path."""
    from experiments.paths import CAMPAIGN_FAMILIES as FAMILIES

    path = frame.attrs.get("campaign", {}).get("path")
    if path in FAMILIES and FAMILIES[path].error == "yaw":
        return "rms_yaw", 180 / math.pi, "deg"
    return "rms_position", 100.0, "cm"


def campaign_figure(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write the figure of a campaign frame (from :func:`experiments.campaign`) to ``path``.

    One panel per grid parameter: against its values, the crash rate (left axis, %) and the
    50th/90th/99th percentiles of the RMS error of the flights that did not crash (right axis),
    each value pooling every other parameter's values.

    Parameters
    ----------
    frame : pandas.DataFrame
        A campaign frame (its ``attrs["campaign"]`` names the grid).
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from experiments.campaigns.spec import display_unit

    grid = list(frame.attrs.get("campaign", {}).get("grid", {}))
    column, scale, unit = _error_column(frame)
    fig, axes = plt.subplots(1, max(1, len(grid)), figsize=(4.2 * max(1, len(grid)), 3.4),
                             squeeze=False, constrained_layout=True)
    failed = frame["crashed"] | frame["error"].notna()
    for ax, name in zip(axes[0], grid, strict=False):
        values = np.sort(frame[name].unique())
        crash = [100 * failed[frame[name] == v].mean() for v in values]
        x_unit, x_scale = display_unit(name)
        ax.plot(values * x_scale, crash, "o-", color="tab:red", label="crash rate")
        ax.set_xlabel(f"{name} ({x_unit})" if x_unit else name)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4), useMathText=True)
        ax.set_ylabel("crash rate (%)", color="tab:red")
        ax.set_ylim(-2, 102)
        ax2 = ax.twinx()
        for q, style in zip(PERCENTILES, ("-", "--", ":"), strict=True):
            ys = []
            for v in values:
                e = frame.loc[(frame[name] == v) & ~failed, column].to_numpy(float)
                e = e[np.isfinite(e)]
                ys.append(np.percentile(e, q) * scale if e.size else np.nan)
            ax2.plot(values * x_scale, ys, style, marker=".", color="tab:blue",
                     label=f"p{q} RMS error")
        ax2.set_ylabel(f"RMS error ({unit})", color="tab:blue")
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], fontsize=7, loc="best",
                  framealpha=0.6)
    spec = frame.attrs.get("campaign", {})
    fig.suptitle(f"{spec.get('robot', '')} / {spec.get('controller', '')}: "
                 f"{len(frame)} flights", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
