"""A matplotlib 3D picture of a planned body among the obstacles (files only, Agg backend)."""

from __future__ import annotations

import numpy as np


def _tube_surface(a, b, radius, n=16):
    """Open cylinder about segment a-b as three (2, n) arrays for ``plot_surface``."""
    v = b - a
    length = np.linalg.norm(v)
    d = v / length
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    ang = np.linspace(0, 2 * np.pi, n)
    ring = radius * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    pts = np.stack([a + ring, b + ring])             # (2, n, 3)
    return pts[..., 0], pts[..., 1], pts[..., 2]


def plot_result3d(result, path) -> None:
    """Write a PNG with two views of the same scene: obstacles (grey), the body's tube (blue),
    centreline, wrinkle points (labelled with their tape), start (green) and goal (red), equal
    axes. The left view is the usual oblique one; the right one looks straight down (x across,
    y up: the plan), so that whether the body passes in front of or behind an obstacle -- the
    depth one oblique view hides -- reads from the pair."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(14, 7))
    for k, (elev, azim, label) in enumerate(((None, None, "oblique view"), (90.0, -90.0, "top view (looking down -z)"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        _draw(ax, result, labels=k == 0)
        if elev is not None:
            ax.view_init(elev=elev, azim=azim)
            ax.set_zticks([])  # seen end-on
            ax.set_zlabel("")
        ax.set_title(label, fontsize=9, loc="left")
    clear = result.min_clearance_mm
    fig.suptitle(f"{result.path.planner}: {result.path.length_mm:.0f} mm, {result.path.turns} wrinkles"
                 + ("" if not np.isfinite(clear) else f", clearance {clear:.0f} mm"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _draw(ax, result, labels: bool) -> None:
    """One view: the obstacles, the body and its marks on a 3D axes, equal axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    pts = result.path.points()
    radius = result.problem.device.body_radius_mm
    everything = [pts]
    if result.scene is not None:
        for ob in result.scene.obstacles:
            tri = ob.mesh.vertices[ob.mesh.faces]
            ax.add_collection3d(Poly3DCollection(tri, facecolor="0.6", edgecolor="0.35", linewidths=0.2, alpha=0.35))
            everything.append(ob.mesh.vertices)
    for i in range(len(pts) - 1):
        if np.linalg.norm(pts[i + 1] - pts[i]) > 1e-6:
            ax.plot_surface(*_tube_surface(pts[i], pts[i + 1], radius), color="tab:blue", alpha=0.25, linewidth=0)
    ax.plot(*pts.T, color="tab:blue", lw=2)
    for k, name in enumerate(result.path.tapes):
        p = pts[k + 1]
        ax.scatter(*p, color="k", s=14)
        if labels:
            ax.text(*p, f" {k + 1}:{name}", fontsize=7)
    goal = np.asarray(result.problem.goal_xyz, float)
    ax.scatter(*pts[0], color="tab:green", s=40, label="start")
    ax.scatter(*goal, color="tab:red", s=40, label="goal")
    allp = np.vstack(everything + [goal[None]])
    lo, hi = allp.min(axis=0) - radius, allp.max(axis=0) + radius
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    if labels:
        ax.legend(loc="upper left", fontsize=8)
