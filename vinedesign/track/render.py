"""SYNTHETIC camera frames of the simulated table, rendered from the truth the scene holds.

The scene (:class:`TableScene`) is a table plane (z = 0) with the table markers and the body on
it, obstacles as vertical prisms (a footprint polygon and a height), and the end-device as a grey
box whose top carries the tip marker at ``tip_marker_height_mm``. :func:`render_frame` draws it as
the camera sees it:

1. Perspective. Every face is a planar polygon; its corners are projected with the pinhole model
   (the camera's K, R, t, no distortion) into an *ideal* canvas a little larger than the frame (a
   barrel lens sees more than its pinhole). Polygons are filled antialiased with 1/16 px corner
   precision; a marker image (a real ArUco image from ``cv2.aruco.generateImageMarker`` with its
   white quiet zone) is warped onto its plane with that plane's homography.
2. Occlusion, in painter's order: the table and what lies on it first, then the prisms (obstacles
   and the end-device) from the farthest from the camera's foot point to the nearest, each prism's
   walls from the farthest to the nearest, then its top (the tip marker right after the end-device's
   top). A tall obstacle between the camera and the tip hides the marker as a real one would. The
   order is exact for convex prisms that do not overlap as seen from the camera's foot point (the
   shipped maps' obstacles are convex quadrilaterals); it is an approximation otherwise.
3. Lens distortion: one ``cv2.remap`` takes each frame pixel (u, v) from the ideal canvas at its
   undistorted position (the camera's distortion equations inverted, camera.py).
4. Lighting: a global gain, a linear gradient in a random direction and a vignette (1 - v r^2),
   all drawn from ``rng``; then a Gaussian blur of ``blur_px`` (sigma in px) and Gaussian noise of
   ``noise_std`` grey levels (independent per pixel and channel; each frame takes a window at a
   random offset into one bank of noise drawn per camera, for speed).

Nothing here is measured from a real camera: the frames test the tracker against known truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from vinedesign.errors import InputError
from vinedesign.track.camera import CameraModel
from vinedesign.track.markers import DICTIONARIES, QUIET_CELLS, MarkerLayout, default_layout, marker_corners_mm

#: Colours (BGR) of the simulated world.
FLOOR_BGR = (60, 62, 66)
TABLE_BGR = (168, 186, 198)
BODY_BGR = (214, 220, 222)
DEVICE_BGR = (128, 128, 128)
OBSTACLE_BGR = ((92, 110, 140), (70, 96, 120), (110, 104, 96), (84, 84, 98))
#: Direction the light comes from (for the shading of walls), unit vector in the table plane.
LIGHT_DIR = np.array([0.6, 0.8])
#: The end-device box around the tip marker: its footprint is the marker plus this much on every side.
DEVICE_MARGIN_MM = 30.0
#: Height of an obstacle given without one (mm).
DEFAULT_OBSTACLE_HEIGHT_MM = 150.0
#: Sub-pixel bits of cv2.fillPoly (1/16 px corners).
SHIFT = 4


@dataclass(frozen=True)
class TableScene:
    """The truth of one frame: table, obstacles (footprint (N, 2) mm, height mm), body centreline
    (N, 2) mm and width, tip pose (table mm, heading deg CCW from +x) and the marker layout."""

    tip_x_mm: float
    tip_y_mm: float
    tip_heading_deg: float
    obstacles: tuple = ()
    body_centreline: np.ndarray | None = None
    body_width_mm: float = 66.8
    table_size_mm: tuple[float, float] = (4000.0, 2000.0)
    layout: MarkerLayout = field(default_factory=default_layout)

    def __post_init__(self):
        # an obstacle is (footprint, height_mm) or a bare footprint of the default height
        obstacles = []
        for item in self.obstacles:
            if isinstance(item, tuple) and len(item) == 2 and np.ndim(item[1]) == 0:
                obstacles.append(TableScene.obstacle(*item))
            else:
                obstacles.append(TableScene.obstacle(item))
        object.__setattr__(self, "obstacles", tuple(obstacles))

    @staticmethod
    def obstacle(polygon, height_mm: float = DEFAULT_OBSTACLE_HEIGHT_MM) -> tuple[np.ndarray, float]:
        return np.asarray(polygon, float).reshape(-1, 2), float(height_mm)

    def tip_marker_centre(self) -> tuple[float, float]:
        return self.layout.tip_marker_centre(self.tip_x_mm, self.tip_y_mm, self.tip_heading_deg)


def scene_from_map(wmap, tip_xy_heading, body_centreline=None, *, height_mm: float = DEFAULT_OBSTACLE_HEIGHT_MM,
                   layout: MarkerLayout | None = None, body_width_mm: float = 66.8) -> TableScene:
    """A scene of a planner map (vinedesign.plan.maps.WorkspaceMap): its obstacles' exteriors as
    prisms of ``height_mm``, the table the map's bounds (4000 x 2000 mm without bounds)."""
    obstacles = tuple(TableScene.obstacle(np.asarray(p.exterior.coords)[:-1], height_mm) for p in wmap.obstacles)
    size = (4000.0, 2000.0)
    if wmap.bounds is not None:
        x0, y0, x1, y1 = wmap.bounds.bounds
        size = (x1, y1) if (x0, y0) == (0, 0) else size
    x, y, h = tip_xy_heading
    return TableScene(float(x), float(y), float(h), obstacles, None if body_centreline is None else np.asarray(body_centreline, float),
                      body_width_mm, size, layout or default_layout())


class _Frame:
    """The per-camera constants of rendering: the ideal canvas and the distortion remap, built once."""

    def __init__(self, camera: CameraModel):
        import cv2

        self.camera = camera
        w, h = camera.width, camera.height
        border = np.concatenate([np.c_[np.linspace(-0.5, w - 0.5, 64), np.full(64, -0.5)],
                                 np.c_[np.linspace(-0.5, w - 0.5, 64), np.full(64, h - 0.5)],
                                 np.c_[np.full(64, -0.5), np.linspace(-0.5, h - 0.5, 64)],
                                 np.c_[np.full(64, w - 0.5), np.linspace(-0.5, h - 0.5, 64)]])
        ideal = camera.undistort_pixels(border)
        lo = np.floor(ideal.min(axis=0)) - 3
        hi = np.ceil(ideal.max(axis=0)) + 3
        self.offset = lo
        self.size = (int(hi[0] - lo[0]), int(hi[1] - lo[1]))
        gu, gv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        src = camera.undistort_pixels(np.c_[gu.ravel(), gv.ravel()]) - lo
        mx = src[:, 0].reshape(h, w).astype(np.float32)
        my = src[:, 1].reshape(h, w).astype(np.float32)
        self.map1, self.map2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        xn = (gu - (w - 1) / 2) / (w / 2)
        yn = (gv - (h - 1) / 2) / (w / 2)
        self.xn, self.yn = xn.astype(np.float32), yn.astype(np.float32)
        self.r2 = (xn ** 2 + yn ** 2).astype(np.float32)
        self.foot = camera.centre_mm[:2]
        # the pinhole projection onto the canvas as one 3 x 4 matrix: K' [R | t], K' = K moved by the offset
        Kc = camera.K_array.copy()
        Kc[0, 2] -= lo[0]
        Kc[1, 2] -= lo[1]
        self.P = Kc @ np.column_stack([camera.R, camera.t])
        self._noise = None

    def to_canvas(self, points_mm) -> np.ndarray:
        P = np.asarray(points_mm, float).reshape(-1, 3)
        h = P @ self.P[:, :3].T + self.P[:, 3]
        return h[:, :2] / h[:, 2:3]

    def noise(self, rng: np.random.Generator, channels: int = 3) -> np.ndarray:
        """Unit Gaussian noise of the frame's size: a window at a random offset into a bank drawn
        once (128 px larger each way), so frames get different noise without drawing 2.8 M numbers each."""
        import cv2

        h, w = self.camera.height, self.camera.width
        if self._noise is None:
            self._noise = np.empty((h + 128, w + 128, channels), np.float32)
            cv2.setRNGSeed(12345)
            cv2.randn(self._noise, 0.0, 1.0)
        dy, dx = (int(v) for v in rng.integers(0, 128, 2))
        return self._noise[dy:dy + h, dx:dx + w]


@lru_cache(maxsize=8)
def _frame_of(key: tuple) -> _Frame:
    return _Frame(CameraModel(*key))


def _camera_key(camera: CameraModel) -> tuple:
    return (camera.width, camera.height, camera.K, camera.dist, camera.rvec, camera.tvec_mm)


@lru_cache(maxsize=64)
def _marker_with_quiet_zone(dictionary: str, marker_id: int, px_per_cell: int = 8) -> np.ndarray:
    """The marker image with its white quiet zone of QUIET_CELLS cells, BGR uint8."""
    import cv2

    cells = DICTIONARIES[dictionary][1]
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    img = cv2.aruco.generateImageMarker(d, int(marker_id), cells * px_per_cell, borderBits=1)
    q = int(round(QUIET_CELLS * px_per_cell))
    img = cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def _fill(canvas, pts_canvas, colour) -> None:
    import cv2

    if not np.all(np.isfinite(pts_canvas)):
        return
    pts = np.round(pts_canvas * (1 << SHIFT)).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillPoly(canvas, [pts], colour, lineType=cv2.LINE_AA, shift=SHIFT)


def _draw_marker(canvas, frame: _Frame, layout: MarkerLayout, marker_id: int, x, y, size_mm, heading_deg, z_mm) -> None:
    """Warp the marker (with its quiet zone) onto the plane z = z_mm, centre (x, y), +x at heading."""
    import cv2

    img = _marker_with_quiet_zone(layout.dictionary, marker_id)
    cells = DICTIONARIES[layout.dictionary][1]
    total_mm = size_mm * (cells + 2 * QUIET_CELLS) / cells
    world = marker_corners_mm(x, y, total_mm, heading_deg)
    dst = frame.to_canvas(np.c_[world, np.full(4, z_mm)])
    n = img.shape[0]
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], np.float32)
    x0, y0 = np.floor(dst.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(dst.max(axis=0)).astype(int) + 2
    W, H = frame.size
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    if cx1 <= cx0 or cy1 <= cy0:
        return
    M = cv2.getPerspectiveTransform(src, (dst - [cx0, cy0]).astype(np.float32))
    roi = canvas[cy0:cy1, cx0:cx1]
    cv2.warpPerspective(img, M, (cx1 - cx0, cy1 - cy0), dst=roi, flags=cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_TRANSPARENT)


def _prism(canvas, frame: _Frame, footprint: np.ndarray, height: float, colour) -> None:
    """Walls (farthest from the camera's foot first, shaded by the light) then the top of a prism."""
    n = len(footprint)
    ccw = np.sign(np.sum(footprint[:, 0] * np.roll(footprint[:, 1], -1) - np.roll(footprint[:, 0], -1) * footprint[:, 1])) or 1.0
    walls = []
    for i in range(n):
        a, b = footprint[i], footprint[(i + 1) % n]
        edge = b - a
        length = float(np.hypot(*edge))
        if length < 1e-9:
            continue
        normal = ccw * np.array([edge[1], -edge[0]]) / length
        mid = (a + b) / 2
        shade = 0.55 + 0.3 * max(0.0, float(normal @ LIGHT_DIR))
        walls.append((-float(np.hypot(*(mid - frame.foot))), a, b, shade))
    walls.sort(key=lambda w: w[0])
    for _, a, b, shade in walls:
        quad = np.array([[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], height], [a[0], a[1], height]])
        _fill(canvas, frame.to_canvas(quad), tuple(int(c * shade) for c in colour))
    _fill(canvas, frame.to_canvas(np.c_[footprint, np.full(n, height)]), colour)


def _body_outline(centreline: np.ndarray, width_mm: float) -> list[np.ndarray]:
    from shapely.geometry import LineString

    if centreline is None or len(centreline) < 2:
        return []
    shape = LineString(centreline).buffer(width_mm / 2, cap_style="flat", join_style="round", quad_segs=4)
    polys = [shape] if shape.geom_type == "Polygon" else list(getattr(shape, "geoms", []))
    return [np.asarray(p.exterior.coords)[:-1] for p in polys if not p.is_empty]


def check_scene(scene: TableScene) -> None:
    """Refuse a scene the renderer cannot draw (InputError names the field)."""
    for name in ("tip_x_mm", "tip_y_mm", "tip_heading_deg", "body_width_mm"):
        v = getattr(scene, name)
        if not math.isfinite(v):
            raise InputError(f"scene {name} = {v!r}: is not finite; valid: a finite number")
    for i, (poly, height) in enumerate(scene.obstacles):
        if len(poly) < 3 or not 0 < height < 2500:
            raise InputError(f"scene obstacles[{i}]: {len(poly)} corners, height {height} mm; valid: >= 3 corners and "
                             f"a height in (0, 2500) mm, below the camera")


def render_frame(scene: TableScene, camera: CameraModel, rng: np.random.Generator, *, noise_std: float = 3.0,
                 blur_px: float = 0.6, light: float = 0.5) -> np.ndarray:
    """One SYNTHETIC 8-bit BGR frame (camera.height x camera.width x 3) of ``scene`` (module docstring).

    ``noise_std``: Gaussian noise (grey levels, sigma); ``blur_px``: Gaussian blur sigma (px, 0 for
    none); ``light`` in [0, 1]: the strength of the lighting changes drawn from ``rng`` (gain in
    [1 - 0.4 light, 1 + 0.15 light], gradient up to +-0.25 light across the frame, vignette
    0.4 light at the frame's corner)."""
    import cv2

    check_scene(scene)
    frame = _frame_of(_camera_key(camera))
    W, H = frame.size
    canvas = np.empty((H, W, 3), np.uint8)
    canvas[:] = FLOOR_BGR
    tw, th = scene.table_size_mm
    _fill(canvas, frame.to_canvas([[0, 0, 0], [tw, 0, 0], [tw, th, 0], [0, th, 0]]), TABLE_BGR)
    layout = scene.layout
    for m in layout.table_markers:
        _draw_marker(canvas, frame, layout, m.id, m.x_mm, m.y_mm, m.size_mm, 0.0, 0.0)
    for outline in _body_outline(scene.body_centreline, scene.body_width_mm):
        _fill(canvas, frame.to_canvas(np.c_[outline, np.zeros(len(outline))]), BODY_BGR)
    # prisms, farthest from the camera's foot point first; the end-device is one of them
    mx, my = scene.tip_marker_centre()
    side = layout.tip_marker_size_mm + 2 * DEVICE_MARGIN_MM
    device = marker_corners_mm(mx, my, side, scene.tip_heading_deg)
    prisms = [(poly, height, OBSTACLE_BGR[i % len(OBSTACLE_BGR)], False) for i, (poly, height) in enumerate(scene.obstacles)]
    prisms.append((device, layout.tip_marker_height_mm, DEVICE_BGR, True))
    prisms.sort(key=lambda p: -float(np.hypot(*(p[0].mean(axis=0) - frame.foot))))
    for poly, height, colour, is_device in prisms:
        if height <= 0:
            continue
        _prism(canvas, frame, poly, height, colour)
        if is_device:
            _draw_marker(canvas, frame, layout, layout.tip_marker_id, mx, my, layout.tip_marker_size_mm,
                         scene.tip_heading_deg, layout.tip_marker_height_mm)
    img = cv2.remap(canvas, frame.map1, frame.map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # lighting: gain * (1 + gradient) * (1 - vignette r^2)
    light = float(np.clip(light, 0.0, 1.0))
    gain = rng.uniform(1 - 0.4 * light, 1 + 0.15 * light)
    angle = rng.uniform(0, 2 * math.pi)
    grad = rng.uniform(0, 0.25 * light)
    vig = 0.4 * light * rng.uniform(0.5, 1.0)
    lighting = (frame.xn * (gain * grad * math.cos(angle)) + frame.yn * (gain * grad * math.sin(angle)) + gain)
    lighting *= 1 - (vig / float(frame.r2.max())) * frame.r2
    if blur_px > 0:  # the optics blur before the sensor; the lighting is smooth, so the order hardly matters
        img = cv2.GaussianBlur(img, (0, 0), float(blur_px))
    out = cv2.multiply(img, cv2.merge([lighting, lighting, lighting]), dtype=cv2.CV_32F)
    if noise_std > 0:
        out = cv2.scaleAdd(frame.noise(rng), float(noise_std), out)
    np.clip(out, 0, 255, out=out)
    return out.astype(np.uint8)
