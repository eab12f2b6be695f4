"""The tip tracker: ArUco markers in a camera frame -> the tip pose in table millimetres.

Steps of :meth:`Tracker.track` (docs/tracking.md has the equations with their sources):

1. With a camera model, remap the frame to the ideal pinhole image first (``cv2.remap`` with
   ``cv2.initUndistortRectifyMap``, built once; the principal point moved so the whole frame fits):
   a barrel lens bends a marker's edges near the frame's corners, and the corner refinement fits
   straight lines to them (``undistort_frame=False`` detects on the raw frame and undistorts
   the corners with ``cv2.undistortPoints`` instead: a worse heading, 0.22 against 0.18 deg
   median, and a position better or worse by 0.1-0.2 mm depending on the layout;
   docs/tracking.md).
2. Detect the markers (``cv2.aruco.ArucoDetector``, sub-pixel corner refinement by contour).
3. The camera pose (R, t: world -> camera) from the corners of the table markers, whose table
   positions the layout gives: ``cv2.solvePnP`` (IPPE for the planar points, then Levenberg-
   Marquardt refinement). Without a camera model the focal length f is estimated first from the
   table homography H (world plane -> pixels), assuming square pixels, the principal point at the
   frame centre and no distortion (Zhang 2000, "A flexible new technique for camera
   calibration", the two constraints of one view): with h1, h2 the first columns of
   T H (T moves the principal point to the origin), r1 ~ (h11 / f, h21 / f, h31) and
   r2 ~ (h12 / f, h22 / f, h32) must be orthogonal and of equal norm, two equations linear in
   a = 1 / f^2, solved by least squares.
4. The tip marker's corners back-projected onto the plane z = ``tip_marker_height_mm``: the ray
   X = C + s d, C = -R^T t, d = R^T K^-1 (u, v, 1), meets it at s = (z - C_z) / d_z.
5. Centre = the mean of the four corners; heading = the direction of the marker's +x axis, the mean
   of its top and bottom edges (top-right - top-left, bottom-right - bottom-left); the tip = centre
   - offset (cos h, sin h).

Uncertainty (one standard deviation per axis; a first-order model, checked against the errors on
rendered frames by benchmarks/bench_track.py): the tip marker's corner noise sigma_c (px) is the
residual of its four back-projected corners from the best-fitting square (centre, angle and size
free: 8 coordinates, 4 fitted, so RMS = sqrt(sum of squares / 4)), converted to px, with a floor of
0.05 px. With s_px the tip marker's side in
pixels and m = size_mm / s_px (mm per px on the marker's plane):

    sigma_centre = (sigma_c / 2) m                 (mean of 4 corners)
    sigma_heading = sigma_c / s_px   (rad)         (two edges of length s_px, endpoint noise sigma_c)
    sigma_pose = rms_centres m sqrt(6 / 2M)        (6 pose parameters; rms_centres the RMS reprojection
                                                    residual of the M table markers' centres)
    std_xy = sqrt(sigma_centre^2 + (offset sigma_heading)^2 + sigma_pose^2)

The pose is checked by its residuals: the RMS over the corners (``max_reprojection_px``, 2 px) and
over the markers' centres (``max_centre_residual_px``, 0.5 px: a table marker 5 mm from where the
layout says gives about 0.45 px, good frames 0.1 px or less). Only four or more markers check each
other: three markers' centres are 6 numbers for the pose's 6 unknowns, so a moved one of three
bends the pose unseen (100 mm moved gave 1.4 px corner RMS and 53 mm of tip error in the
simulation). A refused frame of four or more markers names the one the others agree without,
when leaving it out clearly fits best (a marker moved 100 mm, not one moved 10 mm).
A frame is refused with :class:`TrackingError` (exit code 1) saying why: no marker at all, the
tip marker not seen, too few table markers, a residual above its limit, a tip marker whose
measured size is off by more than ``size_tolerance`` (wrong height, or a misdetection).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from vinedesign.errors import InputError, VineDesignError
from vinedesign.track.camera import CameraModel
from vinedesign.track.markers import MarkerLayout, marker_corners_mm

#: Floor of the corner noise (px) used in the uncertainty: sub-pixel refinement does not do better.
MIN_CORNER_NOISE_PX = 0.05


class TrackingError(VineDesignError):
    """A frame the tracker refuses; the message says why. Exit code 1: the answer is no."""

    exit_code = 1


@dataclass(frozen=True)
class TipObservation:
    """The tip pose measured in one frame (or the median of several): table mm, heading deg CCW
    from +x, one-sigma uncertainties, and what the measurement rests on."""

    x_mm: float
    y_mm: float
    heading_deg: float
    std_xy_mm: float
    std_heading_deg: float
    table_markers_seen: int
    reprojection_px: float
    tip_marker_px: float
    focal_px: float
    calibrated: bool
    frames: int = 1

    def as_dict(self) -> dict:
        d = asdict(self)
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}


def _wrap_deg(a):
    return (np.asarray(a, float) + 180.0) % 360.0 - 180.0


class Tracker:
    """Finds the tip pose in frames of a camera looking at the table (module docstring).

    ``camera``: a calibrated :class:`CameraModel` (its intrinsics and distortion are used; the
    pose is found in every frame), or None to estimate the focal length from each frame's table
    homography (no distortion correction then: :attr:`note` says so).
    """

    def __init__(self, layout: MarkerLayout, camera: CameraModel | None = None, *, max_reprojection_px: float = 2.0,
                 size_tolerance: float = 0.1, refinement: str = "contour", undistort_frame: bool = True,
                 max_centre_residual_px: float = 0.5):
        if not (isinstance(max_reprojection_px, (int, float)) and 0 < max_reprojection_px < 1000):
            raise InputError(f"max_reprojection_px = {max_reprojection_px!r}: must be positive; valid: e.g. 2 px")
        if refinement not in ("subpix", "contour", "apriltag", "none"):
            raise InputError(f"refinement = {refinement!r}: unknown; valid: subpix, contour, apriltag, none")
        self.layout, self.camera = layout, camera
        self.max_reprojection_px = float(max_reprojection_px)
        self.max_centre_residual_px = float(max_centre_residual_px)
        self.size_tolerance = float(size_tolerance)
        self.refinement = refinement
        self._detector = None
        self.undistort_frame = bool(undistort_frame)
        self._undistort_maps = None
        self.note = ("" if camera is not None else
                     "no camera model: the focal length is estimated from the table homography of each frame, "
                     "assuming square pixels, the principal point at the frame centre and no lens distortion")

    def _detect(self, gray):
        import cv2

        if self._detector is None:
            params = cv2.aruco.DetectorParameters()
            params.cornerRefinementMethod = {"subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
                                             "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
                                             "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
                                             "none": cv2.aruco.CORNER_REFINE_NONE}[self.refinement]
            # read each cell's bit from 8 x 8 samples and ignore a fifth of the cell at its edges
            # (defaults 4 and 0.13): with a 1.8 px blur the default misread one corner marker in
            # every frame of benchmarks/bench_track.py, these read all of them
            params.perspectiveRemovePixelPerCell = 8
            params.perspectiveRemoveIgnoredMarginPerCell = 0.2
            dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.layout.dictionary))
            self._detector = cv2.aruco.ArucoDetector(dictionary, params)
        corners, ids, _ = self._detector.detectMarkers(gray)
        found: dict[int, np.ndarray] = {}
        if ids is not None:
            for c, i in zip(corners, ids.ravel()):
                c = c.reshape(4, 2).astype(np.float64)
                # the same id twice: keep the larger (a misread small one is likelier)
                if int(i) not in found or _perimeter(c) > _perimeter(found[int(i)]):
                    found[int(i)] = c
        return found

    def _gray(self, frame):
        import cv2

        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim not in (2, 3) \
                or (frame.ndim == 3 and frame.shape[2] not in (1, 3, 4)) or min(frame.shape[:2]) < 16:
            what = f"{frame.dtype} array of shape {frame.shape}" if isinstance(frame, np.ndarray) else type(frame).__name__
            raise InputError(f"frame: a {what}; valid: an 8-bit grey or BGR image of at least 16 x 16 px")
        if frame.ndim == 2 or frame.shape[2] == 1:
            return frame.reshape(frame.shape[:2])
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)

    def track(self, frame: np.ndarray) -> TipObservation:
        """The tip pose in one frame, or :class:`TrackingError` saying why the frame is refused."""
        import cv2

        gray = self._gray(frame)
        h_px, w_px = gray.shape
        cam = self.camera
        if cam is not None and (cam.width, cam.height) != (w_px, h_px):
            raise InputError(f"frame of {w_px} x {h_px} px: the camera model is for {cam.width} x {cam.height} px; "
                             f"valid: frames of the calibrated camera at its calibrated resolution")
        ideal_K = None
        if cam is not None and self.undistort_frame:
            ideal_K, gray = self._undistorted(gray)
        found = self._detect(gray)
        layout = self.layout
        if not found:
            mean = float(gray.mean())
            hint = ": too dark" if mean < 25 else (": overexposed" if mean > 235 else "")
            raise TrackingError(f"no markers seen (frame mean brightness {mean:.0f} of 255{hint})")
        table = [m for m in layout.table_markers if m.id in found]
        reasons = []
        if layout.tip_marker_id not in found:
            reasons.append(f"tip marker (id {layout.tip_marker_id}) not seen")
        if len(table) < layout.min_table_markers:
            reasons.append(f"only {len(table)} of {len(layout.table_markers)} table markers seen "
                           f"(need {layout.min_table_markers})")
        if reasons:
            raise TrackingError("; ".join(reasons))
        tip_raw = found[layout.tip_marker_id]
        if ideal_K is not None:  # detected on the undistorted frame: the corners are ideal pixels already
            tip_img = tip_raw
        elif cam is not None:
            tip_img = cv2.undistortPoints(tip_raw.reshape(-1, 1, 2), cam.K_array, cam.dist_array, P=cam.K_array).reshape(-1, 2)
        else:
            tip_img = tip_raw
        K, rvec, tvec, rms, rms_centres = self._camera_pose(table, found, ideal_K, w_px, h_px)
        problem = None
        if rms > self.max_reprojection_px:
            problem = (f"reprojection error {rms:.1f} px above {self.max_reprojection_px:g} px (a table marker moved "
                       f"or misread, or a wrong camera model)")
        elif rms_centres > self.max_centre_residual_px:
            problem = (f"the table markers disagree: their centres reproject {rms_centres:.2f} px off, above "
                       f"{self.max_centre_residual_px:g} px (a table marker moved?)")
        if problem:
            if len(table) > 3:  # which marker the others disagree with (three always agree: 6 numbers, 6 unknowns)
                trials = []
                for out in table:
                    try:
                        trials.append((self._camera_pose([m for m in table if m is not out], found, ideal_K, w_px, h_px)[3],
                                       out.id))
                    except TrackingError:  # no pose (or focal length) from these three
                        trials.append((math.inf, out.id))
                (best, out_id), (second, _) = sorted(trials)[:2]
                # named only when leaving it out clearly fits best (a small shift leaves no such trace)
                if best <= self.max_reprojection_px and best < 0.5 * rms and best < 0.7 * second:
                    problem += f"; without table marker {out_id} the others agree ({best:.2f} px): check its position"
            raise TrackingError(problem)
        R, _ = cv2.Rodrigues(rvec)
        pose = CameraModel(w_px, h_px, tuple(map(tuple, K)), (0.0,) * 5)
        pose = pose.with_pose(R, tvec.ravel())
        z = layout.tip_marker_height_mm
        C = -R.T @ tvec.ravel()
        if C[2] <= z:
            raise TrackingError(f"the camera found at {C[2]:.0f} mm above the table is not above the tip marker "
                                f"({z:g} mm): table markers misread")
        world = pose.back_project(tip_img, z)[:, :2]
        centre = world.mean(axis=0)
        axis_x = (world[1] - world[0]) + (world[2] - world[3])
        heading = math.degrees(math.atan2(axis_x[1], axis_x[0]))
        sides = np.linalg.norm(world - np.roll(world, -1, axis=0), axis=1)
        size = layout.tip_marker_size_mm
        if abs(sides.mean() / size - 1) > self.size_tolerance:
            raise TrackingError(f"tip marker measured {sides.mean():.0f} mm wide, expected {size:g} mm "
                                f"(+-{self.size_tolerance:.0%}): a wrong tip_marker_height_mm or a misdetection")
        # residual from the best square (free centre, angle and size: a uniform shrink of the
        # detected outline, as contour refinement gives, moves no centre and turns no edge)
        ideal = marker_corners_mm(centre[0], centre[1], float(sides.mean()), heading)
        side_px = float(np.mean(np.linalg.norm(tip_img - np.roll(tip_img, -1, axis=0), axis=1)))
        mm_per_px = size / side_px
        tip_res_px = float(np.sqrt(np.sum((ideal - world) ** 2) / 4.0)) / mm_per_px  # 8 coordinates, 4 fitted
        sigma_c = max(tip_res_px, MIN_CORNER_NOISE_PX)
        sigma_heading = sigma_c / side_px
        sigma_pose = max(rms_centres, MIN_CORNER_NOISE_PX) * mm_per_px * math.sqrt(6.0 / (2 * len(table)))
        std_xy = math.sqrt((sigma_c / 2 * mm_per_px) ** 2 + (layout.tip_marker_offset_mm * sigma_heading) ** 2 + sigma_pose ** 2)
        h = math.radians(heading)
        tip = centre - layout.tip_marker_offset_mm * np.array([math.cos(h), math.sin(h)])
        return TipObservation(float(tip[0]), float(tip[1]), float(heading), std_xy, math.degrees(sigma_heading),
                              len(table), rms, side_px, float(K[0, 0]), cam is not None)

    def _camera_pose(self, table, found, ideal_K, w_px, h_px):
        """(K, rvec, tvec, corner RMS px, centre RMS px) of the camera from these table markers."""
        import cv2

        cam = self.camera
        obj = np.concatenate([np.c_[marker_corners_mm(m.x_mm, m.y_mm, m.size_mm), np.zeros(4)] for m in table])
        raw = np.concatenate([found[m.id] for m in table])
        if ideal_K is not None:
            K, img = ideal_K, raw
        elif cam is not None:
            K = cam.K_array
            img = cv2.undistortPoints(raw.reshape(-1, 1, 2), K, cam.dist_array, P=K).reshape(-1, 2)
        else:
            K = self._estimate_K(obj[:, :2], raw, w_px, h_px)
            img = raw
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            raise TrackingError("the camera pose could not be found from the table markers (solvePnP failed)")
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec, tvec)
        proj, _ = cv2.projectPoints(obj, rvec, tvec, K, None)
        residual = proj.reshape(-1, 2) - img
        rms = float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1))))
        # the markers' centres: a uniform shrink of an outline (contour refinement) moves none of them
        rms_centres = float(np.sqrt(np.mean(np.sum(residual.reshape(-1, 4, 2).mean(axis=1) ** 2, axis=1))))
        return K, rvec, tvec, rms, rms_centres

    def _undistorted(self, gray):
        """The frame remapped to the ideal pinhole image (the camera's K, its principal point moved
        so that the whole frame fits: a barrel lens sees more than its pinhole), and that K."""
        import cv2

        if self._undistort_maps is None:
            cam = self.camera
            w, h = cam.width, cam.height
            edge = np.concatenate([np.c_[np.linspace(0, w - 1, 32), np.zeros(32)], np.c_[np.linspace(0, w - 1, 32), np.full(32, h - 1)],
                                   np.c_[np.zeros(32), np.linspace(0, h - 1, 32)], np.c_[np.full(32, w - 1), np.linspace(0, h - 1, 32)]])
            ideal = cam.undistort_pixels(edge)
            lo, hi = np.floor(ideal.min(axis=0)) - 1, np.ceil(ideal.max(axis=0)) + 1
            K = cam.K_array.copy()
            K[0, 2] -= lo[0]
            K[1, 2] -= lo[1]
            size = (int(hi[0] - lo[0]), int(hi[1] - lo[1]))
            m1, m2 = cv2.initUndistortRectifyMap(cam.K_array, cam.dist_array, None, K, size, cv2.CV_16SC2)
            self._undistort_maps = (K, m1, m2)
        K, m1, m2 = self._undistort_maps
        return K, cv2.remap(gray, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def _estimate_K(self, world_xy: np.ndarray, uv: np.ndarray, w_px: int, h_px: int) -> np.ndarray:
        """K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] with f from the table homography (module docstring)."""
        import cv2

        cx, cy = (w_px - 1) / 2, (h_px - 1) / 2
        H, _ = cv2.findHomography(world_xy, uv, 0)
        if H is None:
            raise TrackingError("the table homography could not be found from the table markers")
        H = np.array([[1, 0, -cx], [0, 1, -cy], [0, 0, 1]]) @ H
        H = H / np.linalg.norm(H[:, 0])
        (h11, h12), (h21, h22), (h31, h32) = H[0, :2], H[1, :2], H[2, :2]
        A = np.array([h11 * h12 + h21 * h22, h11 ** 2 + h21 ** 2 - h12 ** 2 - h22 ** 2])
        B = np.array([h31 * h32, h31 ** 2 - h32 ** 2])
        a = -float(A @ B) / float(A @ A)
        if not a > 0 or not 0.2 * w_px < 1 / math.sqrt(a) < 20 * w_px:
            f = "none (1/f^2 <= 0)" if not a > 0 else f"{1 / math.sqrt(a):.0f} px"
            raise TrackingError(f"the focal length cannot be estimated from the table homography (found {f}): the "
                                f"camera looks too straight down; give a camera model (--camera-model)")
        f = 1 / math.sqrt(a)
        return np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])

    def observe(self, frames) -> TipObservation:
        """The median pose of several frames (refused ones skipped) with a combined uncertainty:
        per axis max(median std / sqrt(n), 1.2533 * 1.4826 MAD / sqrt(n)) (the standard error of a
        median of n Gaussian samples is 1.2533 sigma / sqrt(n); 1.4826 MAD estimates sigma)."""
        obs, reasons = [], []
        for frame in frames:
            try:
                obs.append(self.track(frame))
            except TrackingError as exc:
                reasons.append(str(exc))
        if not obs:
            raise TrackingError(f"none of {len(reasons)} frames tracked" + (f": {reasons[0]}" if reasons else ""))
        n = len(obs)
        x = np.array([o.x_mm for o in obs])
        y = np.array([o.y_mm for o in obs])
        h0 = obs[0].heading_deg
        hd = h0 + _wrap_deg(np.array([o.heading_deg for o in obs]) - h0)
        mad = lambda v: 1.4826 * float(np.median(np.abs(v - np.median(v))))  # noqa: E731
        std_xy = max(float(np.median([o.std_xy_mm for o in obs])), 1.2533 * max(mad(x), mad(y))) / math.sqrt(n)
        std_h = max(float(np.median([o.std_heading_deg for o in obs])), 1.2533 * mad(hd)) / math.sqrt(n)
        return TipObservation(float(np.median(x)), float(np.median(y)), float(_wrap_deg(np.median(hd))), std_xy, std_h,
                              min(o.table_markers_seen for o in obs), float(np.median([o.reprojection_px for o in obs])),
                              float(np.median([o.tip_marker_px for o in obs])), float(np.median([o.focal_px for o in obs])),
                              obs[0].calibrated, n)


def _perimeter(c: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))
