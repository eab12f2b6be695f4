"""The ``vinedesign track`` subcommand: the tip pose in camera frames, the marker sheet, the simulated check.

* ``track --camera SOURCE [--layout L.json] [--camera-model C.json] [--frames N] [--json]``: one
  pose per frame (or the reason it is refused); exit 0 if at least one frame is tracked, else 1.
* ``track [DESIGN] --sheet FILE.pdf|png [--layout L.json]``: the printable markers at true scale;
  the tip marker is the one the design's mount holds (its pocket takes the printed square with its
  quiet zone).
* ``track --camera sim --frames N --seed S [--map M]``: SYNTHETIC frames of random tip poses on a
  map (clutter15 by default), rendered by vinedesign.track.render, tracked, and the errors against
  the rendered truth reported (median and p95 of position and heading, refused frames).
"""

from __future__ import annotations

import argparse
import json

from vinedesign.commands.common import add_design_arguments, load_device, whole_number
from vinedesign.errors import InputError
from vinedesign.plan.maps import load_map, shipped_maps
from vinedesign.track.camera import default_camera, load_camera
from vinedesign.track.markers import MAX_SHEET_DPI, default_layout, layout_for_mount, load_layout, write_marker_sheet
from vinedesign.track.sim import Effects, pose_error, sim_frames, summarise
from vinedesign.track.sources import open_source
from vinedesign.track.tracker import Tracker, TrackingError

#: Frames read from a live camera or stream when --frames is not given (a file or folder: all).
LIVE_FRAMES = 30
SIM_FRAMES = 20
MAX_FRAMES = 100000


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``track`` and set ``func=run``."""
    p = subparsers.add_parser(
        "track",
        description="Find the tip pose (x_mm, y_mm, heading_deg CCW from +x, on the table) from ArUco markers: "
                    "table markers at known positions and one on the end-device (docs/tracking.md). "
                    "--camera sim renders SYNTHETIC frames of the simulated table and reports the error against their truth.")
    add_design_arguments(p, calibration=False)
    p.add_argument("--camera", metavar="SOURCE", help="camera index (0), video file, stream URL, folder of images, or sim")
    p.add_argument("--sheet", metavar="FILE.pdf|png", help="write the printable marker sheet at true scale and stop")
    p.add_argument("--dpi", default="300", metavar="N", help=f"resolution of a PNG sheet (default 300, at most {MAX_SHEET_DPI})")
    p.add_argument("--layout", metavar="L.json", help="marker layout (default: four 120 mm corner markers, and the tip marker the design's "
                        "mount holds: its id, size, height and offset, docs/end-device.md)")
    p.add_argument("--camera-model", metavar="C.json", help="calibrated camera (camera_matrix, dist_coeffs); "
                   "without it the focal length is estimated per frame and distortion is ignored")
    p.add_argument("--frames", default=None, metavar="N", help=f"frames to read (default: all of a file or folder, "
                   f"{LIVE_FRAMES} of a live camera, {SIM_FRAMES} for sim)")
    p.add_argument("--seed", default="0", metavar="S", help="random seed of --camera sim")
    p.add_argument("--map", default=None, metavar="FILE", help="map of --camera sim (default: the shipped clutter15)")
    p.add_argument("--uncalibrated", action="store_true",
                   help="with --camera sim: track without the simulated camera's model (focal length estimated)")
    p.add_argument("--refinement", default="contour", choices=("contour", "apriltag", "subpix", "none"),
                   help="ArUco corner refinement (default contour: docs/tracking.md compares them)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    if (args.camera is None) == (args.sheet is None):
        raise InputError("track: give exactly one of --camera SOURCE and --sheet FILE; valid: --camera 0, "
                         "--camera frames/, --camera sim, --sheet markers.pdf")
    layout = load_layout(args.layout) if args.layout else layout_for_mount(default_layout(), load_device(args).marker_mount)
    if args.sheet is not None:
        info = write_marker_sheet(layout, args.sheet, dpi=whole_number("--dpi", args.dpi, 50, MAX_SHEET_DPI))
        if args.json:
            print(json.dumps({"sheet": info, "layout": layout.as_dict()}))
        else:
            print(f"wrote {info['path']}: {info['pages']} markers at true scale; print at 100 % and check the 100 mm bar")
        return 0
    model = load_camera(args.camera_model) if args.camera_model else None
    sim = args.camera == "sim"
    if args.uncalibrated and not sim:
        raise InputError("--uncalibrated: only with --camera sim (a real camera is uncalibrated without --camera-model); "
                         "valid: --camera sim --uncalibrated")
    if args.map and not sim:
        raise InputError("--map: only with --camera sim; valid: --camera sim --map FILE")
    frames_n = None if args.frames is None else whole_number("--frames", args.frames, 1, MAX_FRAMES)
    seed = whole_number("--seed", args.seed, 0, 2 ** 32 - 1)
    if sim:
        camera = default_camera()
        if model is not None and (model.width, model.height) != (camera.width, camera.height):
            raise InputError(f"--camera-model: {model.width} x {model.height} px, the simulated camera is "
                             f"{camera.width} x {camera.height}; valid: a model of a {camera.width} x {camera.height} camera")
        tracker = Tracker(layout, None if args.uncalibrated else (model or camera), refinement=args.refinement)
        wmap = load_map(args.map or shipped_maps()["clutter15"])
        stream = sim_frames(wmap, camera, layout, frames_n or SIM_FRAMES, seed, Effects())
    else:
        tracker = Tracker(layout, model, refinement=args.refinement)
        live = (args.camera.isascii() and args.camera.isdigit()) or "://" in args.camera
        stream = ((f, None) for f in open_source(args.camera, frames_n or (LIVE_FRAMES if live else None)))
    poses, refused, errors = [], [], []
    for i, (frame, scene) in enumerate(stream):
        try:
            obs = tracker.track(frame)
        except TrackingError as exc:
            refused.append({"frame": i, "reason": str(exc)})
            if not args.json:
                print(f"frame {i}: refused: {exc}")
            continue
        row = {"frame": i, **obs.as_dict()}
        if scene is not None:
            err = pose_error(obs, scene)
            errors.append(err)
            row["truth"] = {"x_mm": round(scene.tip_x_mm, 3), "y_mm": round(scene.tip_y_mm, 3),
                            "heading_deg": round(scene.tip_heading_deg, 3)}
            row["error"] = {"position_mm": round(err[0], 3), "heading_deg": round(err[1], 4)}
        poses.append(row)
        if not args.json:
            line = (f"frame {i}: x {obs.x_mm:.1f} mm, y {obs.y_mm:.1f} mm, heading {obs.heading_deg:.2f} deg "
                    f"(+-{obs.std_xy_mm:.1f} mm, +-{obs.std_heading_deg:.2f} deg), {obs.table_markers_seen} table markers, "
                    f"reprojection {obs.reprojection_px:.2f} px")
            if scene is not None:
                line += f"; error {err[0]:.2f} mm, {err[1]:.2f} deg (SYNTHETIC truth)"
            print(line)
    out = {"source": args.camera, "calibrated": tracker.camera is not None, "note": tracker.note,
           "frames": len(poses) + len(refused), "tracked": len(poses), "poses": poses, "refused": refused}
    if sim:
        out["synthetic"] = True
        out["errors"] = summarise(errors, len(refused))
    if args.json:
        print(json.dumps(out))
    else:
        if tracker.note:
            print(f"note: {tracker.note}")
        print(f"tracked {len(poses)} of {out['frames']} frames")
        if sim and errors:
            s = out["errors"]
            print(f"SYNTHETIC error against the rendered truth: position median {s['position_median_mm']:.2f} mm, "
                  f"p95 {s['position_p95_mm']:.2f} mm; heading median {s['heading_median_deg']:.3f} deg, "
                  f"p95 {s['heading_p95_deg']:.3f} deg; refused {len(refused)}")
    return 0 if poses else 1
