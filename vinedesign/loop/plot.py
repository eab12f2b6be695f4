"""The picture of a closed-loop run: the map, every plan (the first bold, the replans faint), the
tracked tip poses and, on the simulated table, the true body with its footprint (matplotlib)."""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString

from vinedesign.plan.plot import save_png


def _fill(ax, geom, **kw):
    for poly in getattr(geom, "geoms", [geom]):
        if not poly.is_empty:
            ax.fill(*poly.exterior.xy, **kw)


def plot_run(records: list[dict], filename: str, *, wmap=None, goal_xy=None, goal_tolerance_mm: float | None = None,
             true_centreline: np.ndarray | None = None, body_width_mm: float = 66.8, title: str = "") -> None:
    """Write a PNG of a run log's records (:class:`vinedesign.loop.grow.RunLog`)."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(11, 6))
    if wmap is not None:
        for poly in wmap.obstacles:
            _fill(ax, poly, color="0.35", alpha=0.9, lw=0)
        if wmap.bounds is not None:
            x, y = wmap.bounds.exterior.xy
            ax.plot(x, y, "k-", lw=1)
    plans = [r for r in records if r["kind"] == "plan" and "centreline" in r]
    for i, r in enumerate(plans):
        pts = np.asarray(r["centreline"], float)
        first = i == 0
        ax.plot(pts[:, 0], pts[:, 1], "--", color="tab:blue", lw=1.4 if first else 0.7, alpha=0.9 if first else 0.35,
                label="first plan" if first else ("replans" if i == 1 else None))
    if true_centreline is not None and len(true_centreline) > 1:
        line = LineString(true_centreline)
        _fill(ax, line.buffer(0.5 * body_width_mm), color="tab:green", alpha=0.25, lw=0)
        ax.plot(true_centreline[:, 0], true_centreline[:, 1], "-", color="tab:green", lw=1.5, label="true body (simulated)")
    meas = [r for r in records if r["kind"] == "measure"]
    if meas:
        xy = np.array([[r["x_mm"], r["y_mm"]] for r in meas])
        cam = np.array([r["source"] != "predicted" for r in meas])
        ax.plot(xy[cam, 0], xy[cam, 1], "o", color="tab:red", ms=4, label="tracked tip")
        if (~cam).any():
            ax.plot(xy[~cam, 0], xy[~cam, 1], "x", color="tab:purple", ms=6, label="predicted (not seen)")
    if goal_xy is not None:
        ax.plot(goal_xy[0], goal_xy[1], "r*", ms=12)
        if goal_tolerance_mm:
            t = np.linspace(0, 2 * np.pi, 73)
            ax.plot(goal_xy[0] + goal_tolerance_mm * np.cos(t), goal_xy[1] + goal_tolerance_mm * np.sin(t), "r-", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    save_png(fig, filename, dpi=110)
