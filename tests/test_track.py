"""The camera tracker against closed forms and against the truth of SYNTHETIC rendered frames.

The renderer owns the truth (the scene); the tracker gets only the frame, the marker layout and
(optionally) the camera's intrinsics. Bounds on the errors come from benchmarks/bench_track.py's
measurements (median 0.6 mm / 0.2 deg, p95 1.4 mm / 0.6 deg on the default camera) with a
margin: robust, not tight.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import cv2
import numpy as np
import pytest

from vinedesign.cli import main
from vinedesign.errors import InputError
from vinedesign.plan.maps import load_map, shipped_maps
from vinedesign.track.camera import CameraModel, camera_from_dict, default_camera, load_camera, save_camera
from vinedesign.device import derive, load_design
from vinedesign.track.markers import (DICTIONARIES, default_layout, layout_for_mount, layout_from_dict, load_layout,
                                      marker_corners_mm, page_size_mm, save_layout, write_marker_sheet)
from vinedesign.track.render import TableScene, render_frame
from vinedesign.track.sim import pose_error, sim_frames, summarise
from vinedesign.track.sources import open_source
from vinedesign.track.tracker import Tracker, TrackingError

CAM = default_camera()
LAYOUT = default_layout()
#: The layout `track` uses without --layout: the tip marker the reference design's mount holds.
DESIGN_LAYOUT = layout_for_mount(LAYOUT, derive(load_design(None, [])).marker_mount)
DOWN = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])


def straight_down(height=3000.0, dist=(0.0, 0.0, 0.0, 0.0, 0.0)) -> CameraModel:
    """A camera looking straight down from (2000, 1000, height), f = 1000 px, principal point (640, 360)."""
    cam = CameraModel(1280, 720, ((1000.0, 0, 640.0), (0, 1000.0, 360.0), (0, 0, 1.0)), dist)
    return cam.with_pose(DOWN, -DOWN @ np.array([2000.0, 1000.0, height]))


# ------------------------------------------------------------------ camera model: closed forms

def test_a_point_straight_below_the_camera_is_at_the_principal_point():
    cam = straight_down(dist=(-0.08, 0.01, 0.001, -0.002, 0.0))
    assert np.allclose(cam.project([[2000.0, 1000.0, 0.0]]), [[640.0, 360.0]], atol=1e-9)
    # and the default camera's optical axis meets the table at its centre, by construction
    assert np.allclose(CAM.project([[2000.0, 1000.0, 0.0]]), [[639.5, 359.5]], atol=1e-6)
    assert CAM.centre_mm[2] == pytest.approx(3200.0)


def test_pinhole_and_radial_distortion_closed_form():
    k1, k2 = -0.08, 0.01
    cam = straight_down(height=3000.0, dist=(k1, k2, 0.0, 0.0, 0.0))
    dx, dy, z = 900.0, 400.0, 150.0  # a point 900 mm along +x, 400 along +y, 150 mm up
    x, y = dx / (3000.0 - z), -dy / (3000.0 - z)  # image y runs along -table y
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2
    expected = [640.0 + 1000.0 * x * radial, 360.0 + 1000.0 * y * radial]
    assert np.allclose(cam.project([[2000.0 + dx, 1000.0 + dy, z]]), [expected], atol=1e-9)


def test_projection_agrees_with_opencv_and_inverts():
    rng = np.random.default_rng(4)
    P = rng.uniform([0, 0, 0], [4000, 2000, 300], (50, 3))
    ours = CAM.project(P)
    cv, _ = cv2.projectPoints(P, np.array(CAM.rvec), np.array(CAM.tvec_mm), CAM.K_array, CAM.dist_array)
    assert np.abs(ours - cv.reshape(-1, 2)).max() < 1e-9
    ideal = CAM.undistort_pixels(ours)
    assert np.abs(ideal - CAM.project(P, distort=False)).max() < 1e-6
    for z in (0.0, 110.0):
        on_plane = np.c_[P[:, :2], np.full(len(P), z)]
        back = CAM.back_project(CAM.project(on_plane, distort=False), z)
        assert np.abs(back - on_plane).max() < 1e-6
        # the plane's homography K [r1 r2 z r3 + t] is the same map
        H = CAM.plane_homography(z)
        h = np.c_[P[:, :2], np.ones(len(P))] @ H.T
        assert np.abs(h[:, :2] / h[:, 2:] - CAM.project(on_plane, distort=False)).max() < 1e-6


def test_camera_json_round_trip_and_errors(tmp_path):
    save_camera(CAM, tmp_path / "c.json")
    assert load_camera(tmp_path / "c.json") == CAM
    good = CAM.as_dict()
    with pytest.raises(InputError, match=r"camera model camera_matrix .* is not an upper-triangular K"):
        camera_from_dict({**good, "camera_matrix": [[-5, 0, 640], [0, 900, 360], [0, 0, 1]]})
    with pytest.raises(InputError, match=r"camera model width = 0"):
        camera_from_dict({**good, "width": 0})
    with pytest.raises(InputError, match=r"camera model lens = .*is not a camera model key"):
        camera_from_dict({**good, "lens": 1})
    with pytest.raises(InputError, match=r"rational model"):
        camera_from_dict({**good, "dist_coeffs": [0.1, 0, 0, 0, 0, 0.2, 0, 0]})


# ------------------------------------------------------------------ the layout

def test_marker_corners_follow_opencv_order():
    c = marker_corners_mm(100.0, 50.0, 20.0, 90.0)  # +x of the marker along the table's +y, its +y along -x
    # top-left, top-right, bottom-right, bottom-left: the marker's +x runs top-left -> top-right
    assert np.allclose(c, [[90, 40], [90, 60], [110, 60], [110, 40]])
    assert np.allclose(marker_corners_mm(0.0, 0.0, 2.0), [[-1, 1], [1, 1], [1, -1], [-1, -1]])


@pytest.mark.parametrize("change, message", [
    ({"table_markers": [{"id": 0, "x_mm": 0, "y_mm": 0}, {"id": 1, "x_mm": 100, "y_mm": 0}]},
     r"table_markers = '2 markers': needs at least 3"),
    ({"table_markers": [{"id": 0, "x_mm": 0, "y_mm": 0}, {"id": 0, "x_mm": 100, "y_mm": 0},
                        {"id": 2, "x_mm": 0, "y_mm": 90}]}, r"table_markers = \[0, 0, 2\]: id 0 is used twice"),
    ({"tip_marker_id": 2}, r"tip_marker_id = 2: is also a table marker's id"),
    ({"tip_marker_id": 50}, r"tip_marker_id = 50: out of range; valid: a whole number in \[0, 49\]"),
    ({"dictionary": "DICT_9X9"}, r"dictionary = 'DICT_9X9': is not a known ArUco dictionary; valid: DICT_4X4_50"),
    ({"tip_marker_size_mm": -1}, r"tip_marker_size_mm = -1: must be positive"),
    ({"tip_marker_height_mm": "tall"}, r"tip_marker_height_mm = 'tall': must be a number, not a string"),
    ({"min_table_markers": 5}, r"min_table_markers = 5: out of range; valid: a whole number in \[3, 4\]"),
    ({"colour": "red"}, r"colour = 'red': is not a layout key"),
    ({"table_markers": [{"id": 0, "x_mm": 0, "y_mm": 0, "size_mm": 0}] * 3}, r"table_markers\[0\].size_mm = 0"),
])
def test_layout_validation_names_the_key(change, message):
    with pytest.raises(InputError, match="marker layout " + message):
        layout_from_dict({**LAYOUT.as_dict(), **change})


def test_layout_round_trip(tmp_path):
    changed = replace(LAYOUT, tip_marker_size_mm=80.0, tip_marker_offset_mm=-40.0)
    save_layout(changed, tmp_path / "l.json")
    assert load_layout(tmp_path / "l.json") == changed


# ------------------------------------------------------------------ the sheet at true scale

def test_png_sheet_is_at_true_scale(tmp_path):
    dpi = 100
    info = write_marker_sheet(LAYOUT, tmp_path / "s.png", dpi=dpi)
    img = cv2.imread(str(tmp_path / "s.png"), cv2.IMREAD_GRAYSCALE)
    pages = [page_size_mm(m.size_mm) for m in LAYOUT.table_markers] + [page_size_mm(LAYOUT.tip_marker_size_mm)]
    assert info["pages"] == 5
    assert img.shape == (round(max(h for _, h in pages) * dpi / 25.4), sum(round(w * dpi / 25.4) for w, _ in pages))
    from PIL import Image
    assert Image.open(tmp_path / "s.png").info["dpi"] == pytest.approx((dpi, dpi), abs=0.01)
    # every marker is found in the sheet and measures its size in mm at the sheet's dpi
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = detector.detectMarkers(img)
    sizes = {m.id: m.size_mm for m in LAYOUT.table_markers} | {LAYOUT.tip_marker_id: LAYOUT.tip_marker_size_mm}
    assert sorted(ids.ravel()) == sorted(sizes)
    for c, i in zip(corners, ids.ravel()):
        side_px = np.linalg.norm(np.diff(np.vstack([c[0], c[0][:1]]), axis=0), axis=1).mean()
        assert side_px == pytest.approx(sizes[int(i)] * dpi / 25.4, abs=1.5)


def test_pdf_sheet_has_one_a4_page_per_marker(tmp_path):
    write_marker_sheet(LAYOUT, tmp_path / "s.pdf")
    boxes = re.findall(rb"/MediaBox \[ ?([\d.]+) ([\d.]+) ([\d.]+) ([\d.]+) ?\]", (tmp_path / "s.pdf").read_bytes())
    assert len(boxes) == 5
    for box in boxes:
        assert float(box[2]) == pytest.approx(210 / 25.4 * 72, abs=0.01) and float(box[3]) == pytest.approx(297 / 25.4 * 72, abs=0.01)
    # a marker larger than A4 allows gets a page that fits it
    big = page_size_mm(300.0)
    assert big[0] >= 300 * 1.5 and big[1] > 297


# ------------------------------------------------------------------ the tracker on rendered frames

@pytest.fixture(scope="module")
def clutter15():
    return load_map(shipped_maps()["clutter15"])


def test_tracker_accuracy_on_rendered_frames(clutter15):
    tracker = Tracker(LAYOUT, CAM)
    errors, refused, within = [], 0, 0
    for frame, scene in sim_frames(clutter15, CAM, LAYOUT, 8, seed=11):
        try:
            obs = tracker.track(frame)
        except TrackingError:
            refused += 1
            continue
        errors.append(pose_error(obs, scene))
        within += errors[-1][0] < 4 * obs.std_xy_mm * math.sqrt(2) + 1.0
        assert obs.table_markers_seen == 4 and obs.calibrated and obs.reprojection_px < 2.0
    s = summarise(errors, refused)
    assert s["tracked"] >= 7
    assert s["position_median_mm"] < 3.0 and s["heading_median_deg"] < 0.7
    assert s["position_p95_mm"] < 6.0 and s["heading_p95_deg"] < 1.5
    assert within >= len(errors) - 1  # the reported uncertainty covers the error


def test_observe_takes_the_median_of_frames():
    scene = TableScene(1200.0, 700.0, 175.0)
    rng = np.random.default_rng(2)
    frames = [render_frame(scene, CAM, rng) for _ in range(3)] + [np.zeros((720, 1280, 3), np.uint8)]
    obs = Tracker(LAYOUT, CAM).observe(frames)
    assert obs.frames == 3
    assert pose_error(obs, scene)[0] < 3.0 and pose_error(obs, scene)[1] < 0.7
    with pytest.raises(TrackingError, match=r"none of 1 frames tracked: no markers seen"):
        Tracker(LAYOUT, CAM).observe(frames[-1:])


def test_uncalibrated_tracking_estimates_the_focal_length():
    # a lens without distortion: the homography's focal length is the only approximation
    cam = replace(CAM, dist=(0.0,) * 5)
    scene = TableScene(2600.0, 1300.0, -60.0)
    obs = Tracker(LAYOUT, None).track(render_frame(scene, cam, np.random.default_rng(3)))
    assert not obs.calibrated
    assert obs.focal_px == pytest.approx(cam.K[0][0], rel=0.3)
    assert pose_error(obs, scene)[0] < 15.0 and pose_error(obs, scene)[1] < 1.0
    assert "no camera model" in Tracker(LAYOUT, None).note


def _refusal(scene, tracker=None, camera=CAM) -> str:
    frame = render_frame(scene, camera, np.random.default_rng(5))
    with pytest.raises(TrackingError) as exc:
        (tracker or Tracker(LAYOUT, CAM)).track(frame)
    return str(exc.value)


def test_refuses_a_tip_marker_hidden_behind_a_tall_obstacle():
    free = TableScene(3250.0, 1000.0, 0.0)
    assert pose_error(Tracker(LAYOUT, CAM).track(render_frame(free, CAM, np.random.default_rng(5))), free)[0] < 3.0
    # a 1.2 m column between the camera (above x 2056) and the marker (centre x 3190)
    column = TableScene.obstacle([[2850, 850], [3060, 850], [3060, 1150], [2850, 1150]], 1200.0)
    assert _refusal(replace(free, obstacles=(column,))) == "tip marker (id 10) not seen"


def test_refuses_too_few_table_markers():
    covers = tuple(TableScene.obstacle(marker_corners_mm(m.x_mm, m.y_mm, 200.0), 20.0) for m in LAYOUT.table_markers[1:])
    assert _refusal(TableScene(2000.0, 1000.0, 30.0, covers)) == "only 1 of 4 table markers seen (need 3)"


def test_refuses_a_black_frame_and_a_wrong_frame_size():
    with pytest.raises(TrackingError, match=r"^no markers seen \(frame mean brightness 0 of 255: too dark\)$"):
        Tracker(LAYOUT, CAM).track(np.zeros((720, 1280, 3), np.uint8))
    with pytest.raises(InputError, match=r"frame of 640 x 480 px: the camera model is for 1280 x 720 px"):
        Tracker(LAYOUT, CAM).track(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(InputError, match=r"frame: a float64 array"):
        Tracker(LAYOUT, CAM).track(np.zeros((720, 1280)))


def test_refuses_a_moved_table_marker_and_a_wrong_marker_height():
    scene = TableScene(1800.0, 900.0, 45.0)
    # one marker 100 mm from where the layout says: the corners do not fit, and the others agree without it
    moved = replace(LAYOUT, table_markers=(replace(LAYOUT.table_markers[0], x_mm=190.0),) + LAYOUT.table_markers[1:])
    message = _refusal(scene, Tracker(moved, CAM))
    value = float(re.match(r"reprojection error ([\d.]+) px above 2 px", message).group(1))
    assert value > 2.0 and re.search(r"without table marker 0 the others agree \(0\.\d+ px\): check its position$", message)
    # 10 mm: the corners still fit under 2 px, the centres do not
    nudged = replace(LAYOUT, table_markers=(replace(LAYOUT.table_markers[2], y_mm=1900.0),) + LAYOUT.table_markers[:2]
                     + LAYOUT.table_markers[3:])
    assert re.match(r"the table markers disagree: their centres reproject 0\.\d\d px off, above 0.5 px \(a table marker "
                    r"moved\?\)$", _refusal(scene, Tracker(nudged, CAM)))
    tall = replace(LAYOUT, tip_marker_height_mm=900.0)
    assert re.match(r"tip marker measured \d+ mm wide, expected 100 mm \(\+-10%\)", _refusal(scene, Tracker(tall, CAM)))


# ------------------------------------------------------------------ sources and the command

@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory):
    """Two rendered frames (b.png the first tracked pose, a.png the second, to check name order) and a text file."""
    d = tmp_path_factory.mktemp("frames")
    rng = np.random.default_rng(8)
    scenes = {"b.png": TableScene(900.0, 600.0, 10.0, layout=DESIGN_LAYOUT),
              "a.png": TableScene(3000.0, 1400.0, -120.0, layout=DESIGN_LAYOUT)}
    for name, scene in scenes.items():
        cv2.imwrite(str(d / name), render_frame(scene, CAM, rng))
    (d / "notes.txt").write_text("not an image")
    return d, scenes


def test_folder_source_reads_images_in_name_order(frames_dir, tmp_path):
    d, scenes = frames_dir
    frames = list(open_source(str(d)))
    assert len(frames) == 2 and frames[0].shape == (720, 1280, 3)
    tracker = Tracker(DESIGN_LAYOUT, CAM)
    assert pose_error(tracker.track(frames[0]), scenes["a.png"])[0] < 3.0
    assert len(list(open_source(str(d), max_frames=1))) == 1
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"the folder holds no images"):
        open_source(str(tmp_path / "empty"))
    with pytest.raises(InputError, match=r"--camera = '.*nowhere': no such file or folder"):
        open_source(str(tmp_path / "nowhere"))
    (tmp_path / "broken.png").write_text("no png")
    with pytest.raises(InputError, match=r"is not a readable image"):
        list(open_source(str(tmp_path / "broken.png")))
    (tmp_path / "clip.avi").write_text("no video")
    with pytest.raises(InputError, match=r"is not a video OpenCV can read"):
        open_source(str(tmp_path / "clip.avi"))


def test_track_command_json_and_exit_codes(frames_dir, tmp_path, capsys):
    d, scenes = frames_dir
    save_camera(CAM, tmp_path / "cam.json")
    assert main(["track", "--camera", str(d), "--camera-model", str(tmp_path / "cam.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["tracked"] == 2 and out["calibrated"] and out["refused"] == []
    first = out["poses"][0]
    assert math.hypot(first["x_mm"] - 3000.0, first["y_mm"] - 1400.0) < 3.0
    # black frames only: every frame refused with its reason, exit 1
    (tmp_path / "dark").mkdir()
    cv2.imwrite(str(tmp_path / "dark" / "0.png"), np.zeros((720, 1280, 3), np.uint8))
    assert main(["track", "--camera", str(tmp_path / "dark"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["tracked"] == 0 and out["refused"][0]["reason"].startswith("no markers seen")
    assert "no camera model" in out["note"]
    for argv, message in [
        (["track", "--camera", str(d), "--frames", "0"], "--frames = '0': out of range; valid: a whole number in 1..100000"),
        (["track", "--camera", str(tmp_path / "nowhere")], "no such file or folder"),
        (["track"], "give exactly one of --camera SOURCE and --sheet FILE"),
        (["track", "--sheet", str(tmp_path / "s.svg")], "the sheet is written as PDF or PNG"),
        (["track", "--camera", str(d), "--layout", str(tmp_path / "cam.json")], "marker layout"),
        (["track", "--camera", str(d), "--uncalibrated"], "--uncalibrated: only with --camera sim"),
    ]:
        assert main(argv) == 2
        assert message in capsys.readouterr().err


def test_track_sim_reports_errors_against_the_truth(capsys, tmp_path):
    assert main(["track", "--camera", "sim", "--frames", "3", "--seed", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["synthetic"] and out["frames"] == 3
    s = out["errors"]
    assert s["tracked"] + s["refused"] == 3
    errs = [p["error"]["position_mm"] for p in out["poses"]]
    assert s["position_median_mm"] == pytest.approx(float(np.median(errs)), abs=1e-3) and s["position_median_mm"] < 3.0
    for p in out["poses"]:
        assert math.hypot(p["x_mm"] - p["truth"]["x_mm"], p["y_mm"] - p["truth"]["y_mm"]) == pytest.approx(
            p["error"]["position_mm"], abs=2e-3)
    assert main(["track", "--sheet", str(tmp_path / "m.png"), "--dpi", "60", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sheet"]["pages"] == 5
    assert (tmp_path / "m.png").stat().st_size > 0


def test_dictionaries_name_opencv_constants():
    for name, (n, cells) in DICTIONARIES.items():
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        assert d.bytesList.shape[0] == n and d.markerSize + 2 == cells


def test_pdf_pages_draw_the_markers_at_true_scale(tmp_path, monkeypatch):
    # the PDF's page drawing, saved as PNG at a known dpi instead: the marker and the bar measure their mm
    import matplotlib.backends.backend_pdf as backend

    pages = []

    class Pages:
        def __init__(self, path):
            open(path, "wb").close()

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def savefig(self, fig):
            fig.savefig(tmp_path / f"p{len(pages)}.png", dpi=100)
            pages.append(tmp_path / f"p{len(pages)}.png")

    monkeypatch.setattr(backend, "PdfPages", Pages)
    write_marker_sheet(LAYOUT, tmp_path / "s.pdf")
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    sizes = [m.size_mm for m in LAYOUT.table_markers] + [LAYOUT.tip_marker_size_mm]
    assert len(pages) == 5
    for path, size in zip(pages, sizes):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        assert img.shape == pytest.approx((297 / 25.4 * 100, 210 / 25.4 * 100), abs=1.0)  # A4 at 100 dpi
        corners, ids, _ = detector.detectMarkers(img)
        side_px = np.linalg.norm(np.diff(np.vstack([corners[0][0], corners[0][0][:1]]), axis=0), axis=1).mean()
        assert side_px == pytest.approx(size * 100 / 25.4, abs=1.5)


def test_scene_obstacles_take_a_default_height():
    square = [[0, 0], [100, 0], [100, 100], [0, 100]]
    scene = TableScene(500.0, 500.0, 0.0, (np.array(square), (square, 40.0)))
    assert [h for _, h in scene.obstacles] == [150.0, 40.0]
    assert scene.obstacles[1][0].shape == (4, 2)


def test_the_design_layout_prints_the_marker_the_mount_holds():
    """The printed tip marker with its quiet zone is the mount's marker size: it fills the pocket."""
    mount = derive(load_design(None, [])).marker_mount
    cells = DICTIONARIES[DESIGN_LAYOUT.dictionary][1]
    printed = DESIGN_LAYOUT.tip_marker_size_mm * (1 + 2 * 1.5 / cells)
    assert printed == pytest.approx(mount.marker_size_mm)
    assert DESIGN_LAYOUT.tip_marker_height_mm == pytest.approx(mount.marker_height_mm)
    assert DESIGN_LAYOUT.tip_marker_offset_mm == pytest.approx(mount.marker_offset_mm)
    assert DESIGN_LAYOUT.tip_marker_id == mount.marker_id
    # a larger mount marker gives a larger printed one
    big = derive(load_design(None, ["tracking.marker_size_mm=120"])).marker_mount
    assert layout_for_mount(LAYOUT, big).tip_marker_size_mm == pytest.approx(120 / 1.5)
