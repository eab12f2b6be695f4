"""Where the tip is: the measurement step of the closed loop.

A measurement is a tip pose (x, y in table mm, heading in degrees CCW from +x) with its
standard deviations. Three sources:

* :class:`CameraMeasure`: frames from a camera, a video, a folder of images or the simulated
  table, through the marker tracker (:mod:`vinedesign.track`): several frames are taken and
  combined; a frame the tracker refuses is logged with its reason.
* :class:`ManualMeasure`: the user types the pose measured with a tape measure (``x,y,heading``
  or ``x,y,heading,std_mm,std_deg``), for a maker without a camera.
* the loop's own prediction when nothing could be measured (:func:`dead_reckoned`): the last
  measured pose moved by the commanded feed and the turn model's mean angle, its standard
  deviation grown by the spread times the lever arm. The loop logs it as ``predicted``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from vinedesign.errors import InputError, VineDesignError
from vinedesign.plan.geometry import Pose


@dataclass
class Measurement:
    """A measured tip pose with its standard deviations and where it came from."""

    pose: Pose
    std_xy_mm: float
    std_heading_deg: float
    source: str                     # "camera", "manual" or "predicted"
    frames: int = 0
    refused: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"x_mm": round(self.pose.x_mm, 3), "y_mm": round(self.pose.y_mm, 3),
                "heading_deg": round(self.pose.heading_deg, 4), "std_xy_mm": round(self.std_xy_mm, 3),
                "std_heading_deg": round(self.std_heading_deg, 4), "source": self.source, "frames": self.frames,
                "refused": list(self.refused)}


class MeasureFailed(VineDesignError):
    """No frame of a measurement showed the tip (the reasons are in the message)."""

    exit_code = 1


class CameraMeasure:
    """Tip poses from frames through the tracker.

    ``frames`` is a callable returning the next frame (BGR array); ``tracker`` has
    ``track(frame) -> observation`` (x_mm, y_mm, heading_deg, std_xy_mm, std_heading_deg) and
    raises an error saying why a frame is refused. ``per_measure`` frames are combined: the
    median position and circular-mean heading, their standard deviation the tracker's divided
    by the square root of the frames used (frames of one still scene share their errors in part,
    so this is optimistic by at most that factor; the loop's margins use the tracker's own std
    when fewer than 3 frames are used). ``on_frame`` receives every frame's result for the log.
    ``flush`` frames are read and dropped first: a live camera or stream buffers a few frames, and
    those were taken before the job ended.
    """

    def __init__(self, frames: Callable[[], np.ndarray | None], tracker, per_measure: int = 3,
                 attempts: int = 6, on_frame: Callable[[dict], None] | None = None, flush: int = 0):
        self.frames = frames
        self.flush = max(0, int(flush))
        self.tracker = tracker
        self.per_measure = max(1, int(per_measure))
        self.attempts = max(self.per_measure, int(attempts))
        self.on_frame = on_frame

    def __call__(self) -> Measurement:
        seen, refused = [], []
        for _ in range(self.flush):   # a live camera's buffered frames show the tip before the cycle
            if self.frames() is None:
                break
        for _ in range(self.attempts):
            frame = self.frames()
            if frame is None:
                refused.append("no frame from the source (end of the video or folder)")
                break
            try:
                obs = self.tracker.track(frame)
            except VineDesignError as e:
                refused.append(str(e))
                if self.on_frame:
                    self.on_frame({"refused": str(e)})
                continue
            seen.append(obs)
            if self.on_frame:
                self.on_frame(obs.as_dict() if hasattr(obs, "as_dict") else dict(obs.__dict__))
            if len(seen) >= self.per_measure:
                break
        if not seen:
            raise MeasureFailed("; ".join(dict.fromkeys(refused)) or "no frame")
        xs = np.array([o.x_mm for o in seen])
        ys = np.array([o.y_mm for o in seen])
        hs = np.radians([o.heading_deg for o in seen])
        heading = math.degrees(math.atan2(np.sin(hs).mean(), np.cos(hs).mean()))
        n = len(seen)
        std_xy = float(np.median([o.std_xy_mm for o in seen])) / math.sqrt(n if n >= 3 else 1)
        std_h = float(np.median([o.std_heading_deg for o in seen])) / math.sqrt(n if n >= 3 else 1)
        return Measurement(Pose(float(np.median(xs)), float(np.median(ys)), heading), std_xy, std_h, "camera",
                           frames=n, refused=refused)


def parse_manual_pose(text: str, default_std_mm: float, default_std_deg: float) -> Measurement:
    """``x,y,heading`` or ``x,y,heading,std_mm,std_deg`` typed by the user (InputError otherwise)."""
    parts = [p.strip() for p in text.replace(" ", ",").split(",") if p.strip()]
    valid = "x_mm,y_mm,heading_deg[,std_mm,std_deg], e.g. 1520,980,12.5"
    if len(parts) not in (3, 5):
        raise InputError(f"measured pose = {text.strip()!r}: needs 3 or 5 numbers; valid: {valid}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"measured pose = {text.strip()!r}: not numbers; valid: {valid}") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"measured pose = {text.strip()!r}: must be finite; valid: {valid}")
    std_mm, std_deg = (vals[3], vals[4]) if len(vals) == 5 else (default_std_mm, default_std_deg)
    if std_mm <= 0 or std_deg <= 0:
        raise InputError(f"measured pose = {text.strip()!r}: standard deviations must be positive; valid: {valid}")
    return Measurement(Pose(vals[0], vals[1], vals[2]), std_mm, std_deg, "manual", frames=0)


class ManualMeasure:
    """Poses typed by the user, one line per measurement (a bad line is asked again, 3 times)."""

    def __init__(self, lines: Iterator[str] | None = None, prompt: Callable[[str], None] | None = None,
                 std_mm: float = 5.0, std_deg: float = 1.0):
        self.lines = lines if lines is not None else iter(sys.stdin.readline, "")
        self.prompt = prompt or (lambda text: print(text, end="", file=sys.stderr, flush=True))
        self.std_mm, self.std_deg = std_mm, std_deg

    def __call__(self) -> Measurement:
        last = None
        for _ in range(3):
            self.prompt("measured tip pose x_mm,y_mm,heading_deg[,std_mm,std_deg]: ")
            try:
                line = next(self.lines)
            except StopIteration:
                break
            try:
                return parse_manual_pose(line, self.std_mm, self.std_deg)
            except InputError as e:
                last = e
                self.prompt(f"{e}\n")
        raise MeasureFailed(f"no measured pose typed{': ' + str(last) if last else ' (input ended)'}")


def dead_reckoned(last: Measurement, run_mm: float, turn_signed_deg: float, after_mm: float,
                  spread_deg: float) -> Measurement:
    """The pose predicted from the last measurement: grow ``run_mm`` on its heading, turn by the
    model's mean ``turn_signed_deg``, grow ``after_mm``. Its heading std adds the spread; its
    position std adds the heading std times the lever arm ``after_mm`` and the old heading's
    times the whole run (first order)."""
    h0 = math.radians(last.pose.heading_deg)
    xy = last.pose.xy + run_mm * np.array([math.cos(h0), math.sin(h0)])
    h1 = last.pose.heading_deg + turn_signed_deg
    xy = xy + after_mm * np.array([math.cos(math.radians(h1)), math.sin(math.radians(h1))])
    sh = math.hypot(last.std_heading_deg, spread_deg)
    sxy = math.sqrt(last.std_xy_mm ** 2 + (math.radians(last.std_heading_deg) * (run_mm + after_mm)) ** 2
                    + (math.radians(spread_deg) * after_mm) ** 2)
    return Measurement(Pose(float(xy[0]), float(xy[1]), h1), sxy, sh, "predicted")

