"""Quick pictures of meshes: orthographic view, flat shading, painter's algorithm, drawn with Pillow.

matplotlib's 3D axes take about half a second per picture of the device; the assembly
instructions need one picture per step, so they are drawn here directly: triangles facing away
from the viewer are dropped, the rest are sorted far to near and filled with Pillow (alpha
blended, so context parts can be drawn see-through, or cut away: back faces only, so that a box
shows its inside). About 50 ms for the whole device.
"""

from __future__ import annotations

import io
import math

import numpy as np

LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def view_matrix(elev_deg: float = 28.0, azim_deg: float = -35.0) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer (world coordinates), as matplotlib's view_init."""
    e, a = math.radians(elev_deg), math.radians(azim_deg)
    towards = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    right = np.array([-math.sin(a), math.cos(a), 0.0])
    up = np.cross(towards, right)
    return np.vstack([right, up, towards])


def render(layers: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], int]], size=(900, 640),
           view: np.ndarray | None = None, title: str = "", arrows: list[tuple[np.ndarray, np.ndarray]] = (),
           bounds: tuple[np.ndarray, np.ndarray] | None = None, floor: int = 0) -> bytes:
    """PNG bytes of ``layers`` = [(vertices (n, 3), triangles (m, 3), rgb, alpha)] in world mm.

    ``alpha`` 0-255 blends the layer's front faces; -1 draws it cut away (its far inner walls only).

    ``arrows``: (from, to) world points drawn as lines with a head; ``bounds``: the world box to fit
    in the picture (default: every layer); the first ``floor`` layers (a bed) are drawn first, under
    everything, whatever their depth."""
    from PIL import Image, ImageDraw

    v = view if view is not None else view_matrix()
    w, h = size
    img = Image.new("RGB", size, (255, 255, 255))
    draw = ImageDraw.Draw(img, "RGBA")
    if bounds is None:
        allv = np.vstack([lv for lv, _, _, _ in layers])
        bounds = (allv.min(0), allv.max(0))
    corners = np.array([[x, y, z] for x in (bounds[0][0], bounds[1][0]) for y in (bounds[0][1], bounds[1][1])
                        for z in (bounds[0][2], bounds[1][2])]) @ v[:2].T
    lo, hi = corners.min(0), corners.max(0)
    scale = 0.9 * min(w / max(hi[0] - lo[0], 1e-9), (h - 40) / max(hi[1] - lo[1], 1e-9))
    centre = (lo + hi) / 2

    def to_px(p2):
        return np.column_stack([w / 2 + (p2[:, 0] - centre[0]) * scale, (h + 30) / 2 - (p2[:, 1] - centre[1]) * scale])

    polys, depth, colours = [], [], []
    for verts, tris, rgb, alpha in layers:
        t = verts[tris]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        nn = np.linalg.norm(n, axis=1)
        ok = nn > 0
        n[ok] /= nn[ok, None]
        facing = (n @ v[2]) > 0
        if alpha < 0:  # cut away: only the faces turned away from the viewer (the far walls' inner sides)
            facing = ok & ~facing
            alpha = 255
        t, n = t[facing], n[facing]
        shade = 0.45 + 0.55 * np.abs(n @ LIGHT)
        col = np.clip(np.asarray(rgb)[None, :] * shade[:, None], 0, 255).astype(int)
        p = t @ v.T
        polys.append(p[:, :, :2])
        depth.append(p[:, :, 2].mean(1))
        colours.append(np.column_stack([col, np.full(len(col), alpha)]))
    if polys:
        P, D, C = np.concatenate(polys), np.concatenate(depth), np.concatenate(colours)
        px = to_px(P.reshape(-1, 2)).reshape(-1, 3, 2)
        e1, e2 = px[:, 1] - px[:, 0], px[:, 2] - px[:, 0]
        visible = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 0.2  # drop sub-pixel slivers
        n_floor = sum(len(polys[i]) for i in range(floor))
        D = D.copy()
        D[:n_floor] -= 1e9  # under everything, in their own depth order
        order = np.flatnonzero(visible)[np.argsort(D[visible], kind="stable")]
        flat = px[order].reshape(len(order), 6).tolist()
        # shades quantised to 4 steps of 255, so that Pillow's colour lookup runs once per colour
        q = (C[order] // 4 * 4).astype(np.int64)
        keys = (q[:, 0] << 24) | (q[:, 1] << 16) | (q[:, 2] << 8) | q[:, 3]
        inks = {}
        core = draw.draw  # Pillow's C drawing object: ImageDraw.polygon minus its per-call colour parsing
        for poly, key, c in zip(flat, keys.tolist(), q.tolist()):
            ink = inks.get(key)
            if ink is None:
                ink = inks[key] = draw._getink(None, tuple(c))[1]
            core.draw_polygon(poly, ink, 1)
    for a, b in arrows:
        pa, pb = to_px((np.array([a, b]) @ v[:2].T))
        draw.line([tuple(pa), tuple(pb)], fill=(200, 30, 30, 255), width=2)
        d = pb - pa
        L = np.linalg.norm(d)
        if L > 1:
            d /= L
            nrm = np.array([-d[1], d[0]])
            head = [tuple(pb), tuple(pb - 10 * d + 5 * nrm), tuple(pb - 10 * d - 5 * nrm)]
            draw.polygon(head, fill=(200, 30, 30, 255))
    if title:
        draw.text((10, 8), title, fill=(0, 0, 0, 255))
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=False, compress_level=1)
    return buf.getvalue()


def hex_to_rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return tuple(int(c[i:i + 2], 16) for i in (0, 2, 4))
