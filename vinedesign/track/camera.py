"""The pinhole camera with lens distortion, as OpenCV models it.

A world point X (table mm, z up) goes to the camera frame as Xc = R X + t (R, t: world -> camera;
the camera's x right, y down, z along the optical axis), to normalised coordinates
(x, y) = (Xc_x / Xc_z, Xc_y / Xc_z), through the Brown-Conrady distortion of OpenCV
(docs.opencv.org, "Camera Calibration and 3D Reconstruction"; k1, k2, k3 radial, p1, p2 tangential):

    r^2 = x^2 + y^2,   radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
    x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y

and to pixels (u, v) = (fx x_d + cx, fy y_d + cy) (K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; pixel
centres at integer coordinates, as OpenCV). Pure numpy; the same numbers as ``cv2.projectPoints``
(tests/test_track.py checks both).

The JSON file holds ``width``, ``height``, ``camera_matrix`` (3 x 3) and ``dist_coeffs`` (k1, k2,
p1, p2, k3), the names OpenCV's calibrateCamera results are usually saved under, and optionally the
pose ``rvec`` (Rodrigues vector) and ``tvec_mm``. The tracker needs only the intrinsics: it finds
the pose from the table markers in every frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError
from vinedesign.inputs import read_json


def rodrigues(rvec) -> np.ndarray:
    """Rotation matrix of a Rodrigues vector (axis * angle in rad): R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2."""
    r = np.asarray(rvec, float).reshape(3)
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.eye(3)
    k = r / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def rotation_to_rvec(R: np.ndarray) -> np.ndarray:
    """The Rodrigues vector of a rotation matrix (inverse of :func:`rodrigues`, angle in [0, pi))."""
    R = np.asarray(R, float)
    a = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    if a < 1e-12:
        return np.zeros(3)
    if a > math.pi - 1e-6:
        # near a half turn sin(a) vanishes: the axis is the column of R + I of largest norm
        B = (R + np.eye(3)) / 2
        k = B[:, int(np.argmax(np.diag(B)))]
        return k / np.linalg.norm(k) * a
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * math.sin(a))
    return v * a


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics (K, distortion) and the pose world -> camera of one camera; pixels and mm."""

    width: int
    height: int
    K: tuple = ((1000.0, 0.0, 640.0), (0.0, 1000.0, 360.0), (0.0, 0.0, 1.0))
    dist: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)
    rvec: tuple = (0.0, 0.0, 0.0)
    tvec_mm: tuple = (0.0, 0.0, 0.0)

    @property
    def K_array(self) -> np.ndarray:
        return np.array(self.K, float)

    @property
    def dist_array(self) -> np.ndarray:
        return np.array(self.dist, float)

    @property
    def R(self) -> np.ndarray:
        return rodrigues(self.rvec)

    @property
    def t(self) -> np.ndarray:
        return np.array(self.tvec_mm, float)

    @property
    def centre_mm(self) -> np.ndarray:
        """The camera's optical centre in the world: C = -R^T t."""
        return -self.R.T @ self.t

    def to_camera(self, points_mm) -> np.ndarray:
        P = np.asarray(points_mm, float).reshape(-1, 3)
        return P @ self.R.T + self.t

    def distort_normalised(self, xy) -> np.ndarray:
        """Ideal normalised coordinates (N, 2) -> distorted normalised ones (the equations above)."""
        k1, k2, p1, p2, k3 = self.dist
        x, y = np.asarray(xy, float).reshape(-1, 2).T
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def normalised_to_pixels(self, xy) -> np.ndarray:
        K = self.K_array
        xy = np.asarray(xy, float).reshape(-1, 2)
        return np.stack([K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2], K[1, 1] * xy[:, 1] + K[1, 2]], axis=1)

    def project(self, points_mm, *, distort: bool = True) -> np.ndarray:
        """Pixels (N, 2) of world points (N, 3); ``distort=False`` gives the ideal pinhole image."""
        Pc = self.to_camera(points_mm)
        if np.any(Pc[:, 2] <= 0):
            raise InputError("camera model: a point lies behind the camera; valid: points in front of it (z_cam > 0)")
        xy = Pc[:, :2] / Pc[:, 2:3]
        return self.normalised_to_pixels(self.distort_normalised(xy) if distort else xy)

    def undistort_pixels(self, uv, iterations: int = 20) -> np.ndarray:
        """Distorted pixels (N, 2) -> ideal (pinhole) pixels, by fixed-point iteration on the
        distortion equations (as cv2.undistortPoints does); exact to < 1e-6 px for moderate distortion."""
        K = self.K_array
        uv = np.asarray(uv, float).reshape(-1, 2)
        yd = (uv[:, 1] - K[1, 2]) / K[1, 1]
        xd = (uv[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        k1, k2, p1, p2, k3 = self.dist
        x, y = xd.copy(), yd.copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
            x = (xd - (2 * p1 * x * y + p2 * (r2 + 2 * x * x))) / radial
            y = (yd - (p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)) / radial
        return self.normalised_to_pixels(np.stack([x, y], axis=1))

    def back_project(self, uv_ideal, z_mm: float) -> np.ndarray:
        """World points (N, 3) on the plane z = z_mm seen at ideal pixels (N, 2): the ray
        X = C + s d, d = R^T K^-1 (u, v, 1), meets the plane at s = (z - C_z) / d_z."""
        uv = np.asarray(uv_ideal, float).reshape(-1, 2)
        rays = np.linalg.solve(self.K_array, np.vstack([uv.T, np.ones(len(uv))]))
        d = (self.R.T @ rays).T
        C = self.centre_mm
        s = (z_mm - C[2]) / d[:, 2]
        return C + s[:, None] * d

    def plane_homography(self, z_mm: float) -> np.ndarray:
        """The 3 x 3 homography from (x, y, 1) on the plane z = z_mm to ideal pixels:
        H = K [r1 r2 (z r3 + t)] (r_i the columns of R)."""
        R = self.R
        return self.K_array @ np.column_stack([R[:, 0], R[:, 1], z_mm * R[:, 2] + self.t])

    def with_pose(self, R: np.ndarray, t: np.ndarray) -> "CameraModel":
        return replace(self, rvec=tuple(float(v) for v in rotation_to_rvec(R)), tvec_mm=tuple(float(v) for v in t))

    def as_dict(self) -> dict:
        return {"width": self.width, "height": self.height, "camera_matrix": [list(r) for r in self.K],
                "dist_coeffs": list(self.dist), "rvec": list(self.rvec), "tvec_mm": list(self.tvec_mm)}


def default_camera(height_mm: float = 3200.0, tilt_deg: float = 3.0, k1: float = -0.08) -> CameraModel:
    """The simulated table's camera: 1280 x 720 px, 68 deg horizontal field of view
    (fx = 640 / tan 34 deg = 948.9 px), square pixels, centred principal point, barrel distortion
    k1 = -0.08 (k2 = 0.01), its optical centre ``height_mm`` above the table, looking down with
    image +x along table +x and image up along table +y, tilted ``tilt_deg`` about its x axis and
    1 deg about its y axis (so the perspective is not fronto-parallel), its optical axis through
    the table centre (2000, 1000) (the centre is then about 170 mm off the centre's vertical).
    3200 mm (not 3000) so that the corner markers and their quiet zones stay in the frame."""
    f = 640.0 / math.tan(math.radians(34.0))
    K = ((f, 0.0, 639.5), (0.0, f, 359.5), (0.0, 0.0, 1.0))
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    a, b = math.radians(tilt_deg), math.radians(1.0)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    R = ry @ rx @ down
    axis = R.T @ np.array([0.0, 0.0, 1.0])  # the optical axis in the world; aimed at the table centre
    C = np.array([2000.0, 1000.0, 0.0]) - axis * (height_mm / -axis[2])
    cam = CameraModel(1280, 720, K, (k1, 0.01, 0.0, 0.0, 0.0))
    return cam.with_pose(R, -R @ C)


def _bad(key, value, rule, valid) -> InputError:
    return InputError(f"camera model {key} = {value!r}: {rule}; valid: {valid}")


def _vector(d: dict, key: str, n: int, default=None):
    v = d.get(key, default)
    if v is None:
        raise _bad(key, v, "is missing", f"a list of {n} numbers")
    if (not isinstance(v, list) or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise _bad(key, v, f"is not a list of {n} finite numbers", f"a list of {n} numbers")
    return tuple(float(x) for x in v)


def camera_from_dict(data) -> CameraModel:
    """A validated :class:`CameraModel` from the JSON object described in the module docstring."""
    if not isinstance(data, dict):
        raise _bad("(whole file)", type(data).__name__, "is not a JSON object", "an object with width, height, camera_matrix, dist_coeffs")
    known = {"width", "height", "camera_matrix", "dist_coeffs", "rvec", "tvec_mm"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise _bad(unknown[0], data[unknown[0]], "is not a camera model key", ", ".join(sorted(known)))
    for key in ("width", "height"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 20000:
            raise _bad(key, v, "is not a whole number of pixels in [16, 20000]", "e.g. 1280 and 720")
    rows = data.get("camera_matrix")
    if not isinstance(rows, list) or len(rows) != 3:
        raise _bad("camera_matrix", rows, "is not a 3 x 3 matrix", "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    K = tuple(_vector({"camera_matrix": r}, "camera_matrix", 3) for r in rows)
    if K[0][0] <= 0 or K[1][1] <= 0 or K[1][0] != 0 or K[2] != (0.0, 0.0, 1.0):
        raise _bad("camera_matrix", rows, "is not an upper-triangular K with positive fx, fy and last row 0 0 1",
                   "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]] from calibrateCamera")
    dist = data.get("dist_coeffs", [0.0] * 5)
    if isinstance(dist, list) and len(dist) in (4, 5, 8) and len(dist) != 5:
        dist = (list(dist) + [0.0])[:5] if len(dist) == 4 else dist
        if len(dist) == 8:
            if any(abs(x) > 0 for x in dist[5:]):
                raise _bad("dist_coeffs", data["dist_coeffs"], "uses the rational model (k4..k6), which is not supported",
                           "5 numbers k1, k2, p1, p2, k3 (calibrate without CALIB_RATIONAL_MODEL)")
            dist = dist[:5]
    dist = _vector({"dist_coeffs": dist}, "dist_coeffs", 5)
    if any(abs(x) > 10 for x in dist):
        raise _bad("dist_coeffs", list(dist), "has a coefficient beyond +-10", "a lens model from calibrateCamera")
    return CameraModel(data["width"], data["height"], K, dist, _vector(data, "rvec", 3, [0.0, 0.0, 0.0]),
                       _vector(data, "tvec_mm", 3, [0.0, 0.0, 0.0]))


def load_camera(path: str | Path) -> CameraModel:
    return camera_from_dict(read_json(path, "camera model", "calibration", "a JSON object with width, height, camera_matrix, dist_coeffs"))


def save_camera(camera: CameraModel, path: str | Path) -> None:
    Path(path).write_text(json.dumps(camera.as_dict(), indent=2) + "\n", encoding="utf-8")
