"""Figure: located events on the specimen outline, with sensors and MTM centroids."""

from __future__ import annotations

import os
from pathlib import Path
import numpy as np
import pandas as pd

from aekit.locate.geometry import SensorArray
from aekit.utils import atomic_write

__all__ = ["plot_locations"]


def plot_locations(events: pd.DataFrame, sensors: SensorArray, path: str | os.PathLike, *,
                   mtm: pd.DataFrame | None = None, ellipses: bool = True, title: str = "",
                   max_ellipse: float | None = None) -> Path:
    """Draw located events (x-y, mm) on the outline with the sensors; write a PNG atomically.

    Parameters
    ----------
    events : Catalogue
        From :func:`aekit.locate.locate`.
    sensors : SensorArray
    path : path
        PNG file.
    mtm : DataFrame, optional
        MTM events (``x``, ``y`` in m) drawn as crosses.
    ellipses : bool
        Draw each event's error ellipse.
    title : str
    max_ellipse : float, optional
        Skip ellipses larger than this semi-major axis (m).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    path = Path(path)
    pos = sensors.positions * 1e3
    lo, hi = sensors.grid_bounds()
    ext = (hi - lo)[:2]
    h = 6.0
    w = max(3.0, min(10.0, h * float(ext[0] / ext[1]) + 1.5)) if ext[1] > 0 else 6.0
    fig, ax = plt.subplots(figsize=(w, h), dpi=120)
    if sensors.outline is not None:
        poly = sensors.outline.xy_polygon() * 1e3
        ax.plot(poly[:, 0], poly[:, 1], color="0.3", lw=1.2)
    if mtm is not None and len(mtm):
        ax.plot(mtm["x"].to_numpy(float) * 1e3, mtm["y"].to_numpy(float) * 1e3, "x",
                color="tab:red", ms=5, mew=1.0, label=f"MTM centroids ({len(mtm)})")
    if len(events):
        ev = events
        inside = ~ev["outside"].to_numpy(dtype=bool)
        ax.plot(ev["x"].to_numpy(float)[inside] * 1e3, ev["y"].to_numpy(float)[inside] * 1e3,
                "o", ms=3.5, color="tab:blue", alpha=0.8, label=f"located ({int(inside.sum())})")
        if (~inside).any():
            ax.plot(ev["x"].to_numpy(float)[~inside] * 1e3,
                    ev["y"].to_numpy(float)[~inside] * 1e3, "o", ms=3.5, mfc="none",
                    color="tab:gray", label=f"outside ({int((~inside).sum())})")
        if ellipses and "ellipse_major" in ev:
            for _, r in ev.iterrows():
                a, b, ang = r["ellipse_major"], r["ellipse_minor"], r["ellipse_angle"]
                if not np.all(np.isfinite([a, b, ang])):
                    continue
                if max_ellipse is not None and a > max_ellipse:
                    continue
                ax.add_patch(Ellipse((r["x"] * 1e3, r["y"] * 1e3), 2e3 * a, 2e3 * b, angle=ang,
                                     fill=False, color="tab:blue", lw=0.5, alpha=0.5))
    ax.plot(pos[:, 0], pos[:, 1], "^", color="k", ms=6, label=f"sensors ({len(sensors)})")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    pad = 0.08 * float(ext.max()) * 1e3
    ax.set_xlim(lo[0] * 1e3 - pad, hi[0] * 1e3 + pad)
    ax.set_ylim(lo[1] * 1e3 - pad, hi[1] * 1e3 + pad)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path
