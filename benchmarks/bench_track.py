"""Tracker benchmark on SYNTHETIC rendered 1280 x 720 frames: accuracy, refusals and frame rates.

For random tip poses on the clutter15 map (uniform on the table away from its edges and the
obstacles, heading uniform, obstacles 150 mm tall), frames are rendered by
vinedesign.track.render with a range of effects and tracked; the errors against the rendered
truth are printed as median and p95 of position (mm) and heading (deg), with the refused share
and how well the reported one-sigma uncertainty matches the error (median of error / std). Then
with and without a camera model, the corner refinement methods, and tip marker sizes. Frame
rates of ``Tracker.track`` alone (frames rendered beforehand) and of ``render_frame``.

Targets of issue 19: <= 2 mm and <= 0.5 deg median error, >= 30 frames/s of tracking. Not a
test: run ``python benchmarks/bench_track.py [--quick]``. A load gauge (one small numpy call) is
printed first: the machine is shared and the frame rates scale with it.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from dataclasses import replace

import numpy as np

from vinedesign.plan.maps import load_map, shipped_maps
from vinedesign.track.camera import default_camera
from vinedesign.track.markers import default_layout
from vinedesign.track.render import render_frame
from vinedesign.track.sim import Effects, pose_error, random_scene, sim_frames, summarise
from vinedesign.track.tracker import Tracker, TrackingError

EFFECTS = {
    "clean (no noise, blur, lighting)": Effects(0.0, 0.0, 0.0),
    "default (noise 3, blur 0.6 px, light 0.5)": Effects(),
    "noisy (noise 8, blur 1.0 px, light 1.0)": Effects(8.0, 1.0, 1.0),
    "blurred (noise 3, blur 1.8 px, light 0.5)": Effects(3.0, 1.8, 0.5),
    "dim and uneven (noise 5, blur 0.6, light 1.0, gain down to 0.6)": Effects(5.0, 0.6, 1.0),
}


def measure(wmap, camera, layout, tracker, n, seed, effects=Effects()):
    errors, refused, ratio, reasons, bias = [], 0, [], {}, []
    for frame, scene in sim_frames(wmap, camera, layout, n, seed, effects):
        try:
            obs = tracker.track(frame)
        except TrackingError as exc:
            refused += 1
            key = str(exc).split(" (")[0][:60]
            reasons[key] = reasons.get(key, 0) + 1
            continue
        err = pose_error(obs, scene)
        errors.append(err)
        bias.append((obs.x_mm - scene.tip_x_mm, obs.y_mm - scene.tip_y_mm))
        ratio.append((err[0] / (obs.std_xy_mm * math.sqrt(2)), err[1] / obs.std_heading_deg))
    s = summarise(errors, refused)
    if ratio:
        r = np.array(ratio)
        s["error_over_std"] = (float(np.median(r[:, 0])), float(np.median(r[:, 1])))
    if bias:
        s["mean_error_mm"] = tuple(float(v) for v in np.mean(bias, axis=0))
    s["reasons"] = reasons
    return s


def line(label, s) -> str:
    if not s["tracked"]:
        return f"  {label:58s} tracked 0/{s['frames']}  {s['reasons']}"
    text = (f"  {label:58s} position median {s['position_median_mm']:6.2f} mm p95 {s['position_p95_mm']:6.2f}  "
            f"heading median {s['heading_median_deg']:5.3f} deg p95 {s['heading_p95_deg']:5.3f}  "
            f"refused {s['refused_share']:5.1%}")
    if "mean_error_mm" in s:
        text += f"  mean error x {s['mean_error_mm'][0]:+.2f} y {s['mean_error_mm'][1]:+.2f}"
    if "error_over_std" in s:
        text += f"  error/std {s['error_over_std'][0]:.2f}, {s['error_over_std'][1]:.2f}"
    if s["reasons"]:
        text += f"  ({'; '.join(f'{k}: {v}' for k, v in s['reasons'].items())})"
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames per setting (30 instead of 200)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    n = 30 if args.quick else 200
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    t0 = time.perf_counter()
    one = np.ones(3)
    for _ in range(20000):
        np.sqrt(one)
    print(f"load gauge: one small numpy call takes {(time.perf_counter() - t0) / 20000 * 1e6:.2f} us "
          f"(about 0.5 us on an idle core); the frame rates scale with it")
    wmap = load_map(shipped_maps()["clutter15"])
    camera, layout = default_camera(), default_layout()
    print(f"SYNTHETIC frames: {camera.width} x {camera.height} px, f = {camera.K[0][0]:.1f} px, camera "
          f"{camera.centre_mm[2]:.0f} mm up, k1 = {camera.dist[0]}; tip marker {layout.tip_marker_size_mm:g} mm at "
          f"{layout.tip_marker_height_mm:g} mm, table markers {layout.table_markers[0].size_mm:g} mm; {n} frames per line")

    print("\n== with the camera model (calibrated intrinsics and distortion), by image effects")
    for label, fx in EFFECTS.items():
        print(line(label, measure(wmap, camera, layout, Tracker(layout, camera), n, args.seed, fx)))

    print("\n== without a camera model (focal length from the table homography, distortion ignored)")
    print(line("the default lens (k1 = -0.08)", measure(wmap, camera, layout, Tracker(layout, None), n, args.seed)))
    flat = replace(camera, dist=(0.0,) * 5)
    print(line("a lens without distortion", measure(wmap, flat, layout, Tracker(layout, None), n, args.seed)))
    print(line("  (the same lens, with its camera model)", measure(wmap, flat, layout, Tracker(layout, flat), n, args.seed)))

    print("\n== corner refinement (camera model, default effects)")
    for method in ("contour", "subpix", "apriltag", "none"):
        tracker = Tracker(layout, camera, refinement=method)
        frames = [f for f, _ in sim_frames(wmap, camera, layout, 10, args.seed + 7)]
        t0 = time.perf_counter()
        for f in frames:
            try:
                tracker.track(f)
            except TrackingError:
                pass
        ms = (time.perf_counter() - t0) / len(frames) * 1e3
        print(line(f"{method} ({ms:.1f} ms per frame)", measure(wmap, camera, layout, tracker, n, args.seed)))
    raw = Tracker(layout, camera, undistort_frame=False)
    print(line("contour on the raw frame, corners undistorted", measure(wmap, camera, layout, raw, n, args.seed)))

    print("\n== tip marker size (camera model, default effects)")
    for size in (60.0, 80.0, 100.0, 120.0):
        lay = replace(layout, tip_marker_size_mm=size)
        print(line(f"{size:g} mm", measure(wmap, camera, lay, Tracker(lay, camera), n, args.seed)))

    print("\n== frame rates (1280 x 720)")
    rng = np.random.default_rng(args.seed)
    scenes = [random_scene(wmap, rng, layout) for _ in range(max(20, n // 2))]
    render_frame(scenes[0], camera, rng)  # the camera's remap tables are built once, not timed
    t0 = time.perf_counter()
    frames = [render_frame(s, camera, rng) for s in scenes]
    render_ms = (time.perf_counter() - t0) / len(frames) * 1e3
    for label, model in (("with the camera model", camera), ("without", None)):
        tracker = Tracker(layout, model)
        times = []
        for f in frames:
            t0 = time.perf_counter()
            try:
                tracker.track(f)
            except TrackingError:
                pass
            times.append(time.perf_counter() - t0)
        t = np.array(times) * 1e3
        print(f"  track() {label:22s} median {np.median(t):6.2f} ms, p95 {np.percentile(t, 95):6.2f} ms: "
              f"{1000 / np.mean(t):6.1f} frames/s")
    print(f"  render_frame()                        mean {render_ms:6.2f} ms: {1000 / render_ms:6.1f} frames/s")


if __name__ == "__main__":
    main()
