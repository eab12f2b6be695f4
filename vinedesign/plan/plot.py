"""Drawing of a plan: map, inflated obstacles, body footprint, centreline and wrinkle points (matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from shapely.geometry import LineString, Point

from vinedesign.errors import InputError
from vinedesign.limits import check_path_length


def check_plot_path(filename) -> Path:
    """Refuse a ``--plot`` target that cannot be written as a PNG file (InputError, exit 2): a
    folder (matplotlib would write FOLDER.png beside it), a missing parent folder, another
    suffix. Checked before planning, so a long search is not lost to a typo."""
    check_path_length("--plot", filename)  # ENAMETOOLONG otherwise, from matplotlib after the plan
    p = Path(filename)
    valid = "a .png file name in an existing folder, e.g. --plot out/plan.png"
    if p.is_dir():
        raise InputError(f"--plot = {str(filename)!r}: is a folder, not a file; valid: {valid}")
    if p.suffix.lower() != ".png":
        raise InputError(f"--plot = {str(filename)!r}: the plot is written as PNG, the name must end in .png; "
                         f"valid: {valid}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"--plot = {str(filename)!r}: folder {str(parent)!r} does not exist; valid: {valid}")
    return p


def _fill(ax, geom, **kw):
    polys = getattr(geom, "geoms", [geom])
    for poly in polys:
        if poly.is_empty:
            continue
        x, y = poly.exterior.xy
        ax.fill(x, y, **kw)


def draw_plan(ax, path, *, body_width_mm: float, inflated=None, goal_xy=None, label: str | None = None,
              color: str = "tab:blue"):
    """Draw one body on ``ax``: footprint (centreline buffered by the radius), centreline, wrinkles."""
    pts = path.points()
    geom = LineString(pts) if len(pts) > 1 and np.ptp(pts, axis=0).max() > 0 else Point(pts[0])
    _fill(ax, geom.buffer(0.5 * body_width_mm), color=color, alpha=0.25, lw=0)
    ax.plot(pts[:, 0], pts[:, 1], "-", color=color, lw=1.2, label=label)
    if len(pts) > 2:
        ax.plot(pts[1:-1, 0], pts[1:-1, 1], "o", color=color, ms=3.5, label=None)
    ax.plot(*pts[0], "ks", ms=5)
    if goal_xy is not None:
        ax.plot(goal_xy[0], goal_xy[1], "r*", ms=10)


def draw_map(ax, inflated):
    """Draw obstacles (dark), their inflation (light) and the workspace bounds."""
    src = inflated.source
    for poly in inflated.inflated:
        _fill(ax, poly, color="tab:orange", alpha=0.3, lw=0)
    for poly in src.obstacles:
        _fill(ax, poly, color="0.3", alpha=0.9, lw=0)
    if src.bounds is not None:
        x, y = src.bounds.exterior.xy
        ax.plot(x, y, "k-", lw=1)


def plot_result(result, filename: str) -> None:
    """Write a PNG of a :class:`~vinedesign.plan.planner.PlanResult`."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(7, 6))
    if result.inflated is not None:
        draw_map(ax, result.inflated)
    draw_plan(ax, result.path, body_width_mm=result.problem.body_width_mm, goal_xy=result.problem.goal_xy,
              label=f"{result.path.planner}: {result.path.length_mm:.0f} mm, {result.path.turns} wrinkles")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    save_png(fig, filename, dpi=120)


def save_png(fig, filename, dpi: int = 120) -> None:
    """Write ``fig`` as the ``--plot`` PNG (InputError naming the option if it cannot) and close it."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig.tight_layout()
    try:
        fig.savefig(check_plot_path(filename), dpi=dpi, format="png")
    except OSError as exc:
        raise InputError(f"--plot = {str(filename)!r}: cannot write the file ({exc.strerror}); "
                         f"valid: a writable .png path") from None
    finally:
        plt.close(fig)
