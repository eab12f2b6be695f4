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


FONT_FILE = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"


def font(size: int = 13):
    """A TrueType font (DejaVu Sans where installed, else Pillow's own scalable font): Pillow's old
    bitmap default dropped the spaces of a picture's text ("partson"; issue 24)."""
    from PIL import ImageFont

    try:
        return ImageFont.truetype(FONT_FILE, size)
    except OSError:
        return ImageFont.load_default(size=size)


def _callouts(draw, labels, to_px, v, w: int, h: int, fnt) -> None:
    """Labels in two columns at the picture's sides, each with a leader line to its world point."""
    if not labels:
        return
    pts = to_px(np.array([p for p, _ in labels]) @ v[:2].T)
    order = np.argsort(pts[:, 1], kind="stable")
    sides = {"left": [], "right": []}
    for i in order:
        sides["left" if pts[i, 0] < w / 2 else "right"].append(i)
    for side, idx in sides.items():
        if not idx:
            continue
        top, bottom = 40, h - 10
        step = max(16, (bottom - top) / max(len(idx), 1))
        for k, i in enumerate(idx):
            text = labels[i][1]
            tw = draw.textlength(text, font=fnt)
            y = min(top + k * step, bottom - 14)
            x = 6 if side == "left" else w - 6 - tw
            anchor = (x + tw + 3, y + 7) if side == "left" else (x - 3, y + 7)
            draw.line([anchor, tuple(pts[i])], fill=(40, 40, 40, 200), width=1)
            draw.ellipse([pts[i][0] - 3, pts[i][1] - 3, pts[i][0] + 3, pts[i][1] + 3], fill=(40, 40, 40, 255))
            draw.rectangle([x - 2, y, x + tw + 2, y + 15], fill=(255, 255, 255, 230))
            draw.text((x, y), text, fill=(0, 0, 0, 255), font=fnt)


def render(layers: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], int]], size=(900, 640),
           view: np.ndarray | None = None, title: str = "", arrows: list[tuple[np.ndarray, np.ndarray]] = (),
           bounds: tuple[np.ndarray, np.ndarray] | None = None, floor: int = 0,
           labels: list[tuple[np.ndarray, str]] = (), marks: list[np.ndarray] = ()) -> bytes:
    """PNG bytes of ``layers`` = [(vertices (n, 3), triangles (m, 3), rgb, alpha)] in world mm.

    ``alpha`` 0-255 blends the layer's front faces; -1 draws it cut away (its far inner walls only).

    ``arrows``: (from, to) world points drawn as lines with a head; ``bounds``: the world box to fit
    in the picture (default: every layer); the first ``floor`` layers (a bed) are drawn first, under
    everything, whatever their depth. ``labels``: (world point, text) callouts with leader lines;
    ``marks``: world points ringed in orange (where a screw or nut goes), drawn over the solids.

    Each triangle is filled and outlined in its own colour, so that neighbouring triangles of a flat
    face leave no hairline gap between them (issue 24: the edges showed like cracks)."""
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
            core.draw_polygon(poly, ink, 0)  # the outline closes the anti-aliasing gap between neighbours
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
    for m in marks:
        (px_m,) = to_px(np.asarray(m, float)[None, :] @ v[:2].T)
        draw.ellipse([px_m[0] - 6, px_m[1] - 6, px_m[0] + 6, px_m[1] + 6], outline=(230, 120, 0, 255), width=3)
    fnt = font(13)
    _callouts(draw, list(labels), to_px, v, w, h, fnt)
    if title:
        draw.text((10, 8), title, fill=(0, 0, 0, 255), font=font(16))
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=False, compress_level=1)
    return buf.getvalue()


def hex_to_rgb(colour: str) -> tuple[int, int, int]:
    c = colour.lstrip("#")
    return tuple(int(c[i:i + 2], 16) for i in (0, 2, 4))
