"""SYNTHETIC test frames for the tracker: random tip poses on a map, rendered, with their truth.

Used by ``vinedesign track --camera sim`` and benchmarks/bench_track.py. The truth is returned
beside each frame and only compared with the tracker's output afterwards; the tracker never sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Point
from shapely.ops import unary_union

from vinedesign.track.camera import CameraModel
from vinedesign.track.markers import MarkerLayout
from vinedesign.track.render import TableScene, render_frame, scene_from_map

#: The tip keeps this far from the table's edge and from obstacles (the end-device's half-width and more).
CLEARANCE_MM = 150.0


@dataclass(frozen=True)
class Effects:
    """The image effects of render_frame: noise sigma (grey levels), blur sigma (px), lighting strength."""

    noise_std: float = 3.0
    blur_px: float = 0.6
    light: float = 0.5


def random_scene(wmap, rng: np.random.Generator, layout: MarkerLayout, *, obstacle_height_mm: float = 150.0) -> TableScene:
    """A tip pose uniform on the table away from its edges and obstacles, heading uniform, and a
    straight body behind it (200..1500 mm, cut at the table's edge)."""
    blocked = unary_union([p.buffer(CLEARANCE_MM) for p in wmap.obstacles]) if wmap.obstacles else None
    x0, y0, x1, y1 = (0.0, 0.0, 4000.0, 2000.0) if wmap.bounds is None else wmap.bounds.bounds
    for _ in range(1000):
        x = rng.uniform(x0 + CLEARANCE_MM + 100, x1 - CLEARANCE_MM - 100)
        y = rng.uniform(y0 + CLEARANCE_MM + 100, y1 - CLEARANCE_MM - 100)
        if blocked is None or not blocked.contains(Point(x, y)):
            break
    heading = rng.uniform(-180.0, 180.0)
    length = rng.uniform(200.0, 1500.0)
    back = np.array([x, y]) - length * np.array([math.cos(math.radians(heading)), math.sin(math.radians(heading))])
    back = np.clip(back, [x0, y0], [x1, y1])
    return scene_from_map(wmap, (x, y, heading), np.array([back, [x, y]]), height_mm=obstacle_height_mm, layout=layout)


def sim_frames(wmap, camera: CameraModel, layout: MarkerLayout, n: int, seed: int, effects: Effects = Effects()):
    """Yield (frame, scene) for n random scenes; the same seed gives the same frames."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        scene = random_scene(wmap, rng, layout)
        yield render_frame(scene, camera, rng, noise_std=effects.noise_std, blur_px=effects.blur_px, light=effects.light), scene


def pose_error(obs, scene: TableScene) -> tuple[float, float]:
    """(position error mm, absolute heading error deg) of an observation against the scene's truth."""
    d = math.hypot(obs.x_mm - scene.tip_x_mm, obs.y_mm - scene.tip_y_mm)
    return d, abs((obs.heading_deg - scene.tip_heading_deg + 180.0) % 360.0 - 180.0)


def summarise(errors: list[tuple[float, float]], refused: int) -> dict:
    """Median and p95 of position and heading errors, and the refused count and share."""
    total = len(errors) + refused
    out = {"frames": total, "tracked": len(errors), "refused": refused, "refused_share": refused / total if total else 0.0}
    if errors:
        e = np.array(errors)
        out.update(position_median_mm=float(np.median(e[:, 0])), position_p95_mm=float(np.percentile(e[:, 0], 95)),
                   heading_median_deg=float(np.median(e[:, 1])), heading_p95_deg=float(np.percentile(e[:, 1], 95)))
    return out
