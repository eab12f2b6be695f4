"""The frame in two printable pieces, joined by screws with their holes and nut traps (issue 11).

The whole frame (:mod:`vinedesign.parts.frame`) is about 147 x 224 x 83.5 mm on the reference
design: longer along the feed (y) than a 220 mm bed. It is cut across y at ``split_y_mm`` into
``frame_front`` (the rollers' end, y > split) and ``frame_rear`` (the arms' end), each printed
on its base plate. Each cheek is joined across the cut by ``SCREWS_PER_CHEEK`` socket-head screws
along y, near the plate and near the top:

* in the rear piece, a *head pocket* open to the cheek's outer face (head diameter plus the fit
  clearance, as long as the screw plus its head so that the screw goes in sideways and is pushed
  home) ending ``grip_rear_mm`` before the cut, and the clearance bore (screw plus clearance) from
  it across the cut;
* in the front piece, the clearance bore on to the screw's tip and a *nut trap*, a slot for a hex
  nut (across flats plus clearance, nut thickness plus clearance) open to the outer face,
  ``grip_front_mm`` beyond the cut.

The cut is placed, by pure math from the layout, as near the frame's middle as it can be
without any joint feature running into a bore, pocket or hole of the frame or a bought part on a
cheek's outer face (servo tabs, motor clamp flange): see :func:`frame_joint`. Every piece is
built in the world frame like the whole frame (placement = identity); the pieces' volumes add
up to the whole frame's less the joint features' (tested).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid, arc_points
from vinedesign.parts import frame
from vinedesign.parts.printable import peaked_box, teardrop_hole
from vinedesign.sizes.frame_split import (
    FrameJoint,
    clamp_nut_traps,
    frame_joint,
)
from vinedesign.sizes.gear import hexagon

if TYPE_CHECKING:
    from vinedesign.device import Device

FRONT = "frame_front"
REAR = "frame_rear"
PIECES = (FRONT, REAR)


def joint_cutters(k: Kernel, j: FrameJoint) -> tuple[list[Solid], list[Solid]]:
    """The cutters of the joint: (rear piece's, front piece's). Each bore is cut from both."""
    c = j.clearance_mm
    rear, front = [], []
    b0, b1 = j.bore_y_mm
    p0, p1 = j.pocket_y_mm
    n0, n1 = j.nut_slot_y_mm
    head_r = j.head_diameter_mm / 2 + c
    for x, z, cheek in j.screws:
        outer = j.outer_x_mm[cheek]
        sgn = -1.0 if cheek == "left" else 1.0
        bore = teardrop_hole(k, j.screw_diameter_mm / 2 + c, "y", b0, b1, (x, z), "joint screw bore")
        rear.append(bore)
        front.append(bore)
        xa, xb = sorted((x - sgn * head_r, outer + sgn * 1.0))
        rear.append(peaked_box(k, (xa, p0, z - head_r), (xb, p1, z + head_r), "x", "joint head pocket"))
        corner = j.nut_across_flats_mm / math.sqrt(3.0) + c
        xa, xb = sorted((x - sgn * corner, outer + sgn * 1.0))
        h = j.nut_across_flats_mm / 2 + c
        front.append(peaked_box(k, (xa, n0, z - h), (xb, n1, z + h), "x", "joint nut trap"))
    return rear, front


def _clamp_trap_cutters(dev: "Device", k: Kernel) -> list[Solid]:
    t = clamp_nut_traps(dev)
    c = dev.design.print_fit.clearance_mm
    h = t.nut_across_flats_mm / 2 + c
    out = []
    for sgn in (-1.0, 1.0):
        ya, yb = sorted((sgn * (t.pocket_half_mm - 0.5), sgn * t.reach_y_mm))
        out.append(peaked_box(k, (t.x_mm[0], ya, t.z_mm - h), (t.x_mm[1], yb, t.z_mm + h), "y", "clamp nut trap"))
    return out


def build_pieces(dev: "Device", whole: Solid | None = None) -> dict[str, Solid]:
    """Both pieces, in the world frame: ``{"frame_front": ..., "frame_rear": ...}``."""
    lay = dev.layout
    j = frame_joint(dev)
    whole = whole or frame.build(dev)
    out = {}
    for name in PIECES:
        k = Kernel(name, dev.chord_error_mm)
        rear_cut, front_cut = joint_cutters(k, j)
        (x0, x1), (y0, y1), (z0, z1) = ((lay.left_cheek_outer_x_mm - 1, lay.right_cheek_outer_x_mm + 1),
                                        lay.frame_y_mm, lay.frame_z_mm)
        if name == FRONT:
            keep = k.box((x1 - x0, y1 + 1 - j.split_y_mm, z1 - z0 + 2), step="front half").translate(
                (x0, j.split_y_mm, z0 - 1))
            cuts = front_cut + _clamp_trap_cutters(dev, k)
        else:
            keep = k.box((x1 - x0, j.split_y_mm - y0 + 1, z1 - z0 + 2), step="rear half").translate(
                (x0, y0 - 1, z0 - 1))
            cuts = rear_cut
        out[name] = keep.intersection(whole, step="cut the frame").difference(*cuts, step="joint features")
    return out


_last: dict = {}


def _pieces_cached(dev: "Device") -> dict[str, Solid]:
    """Both pieces of the last device asked for (the build asks for each piece in turn).

    Kept for the same device object only, not for any object with the same hash: the design
    page builds each part through a view of the device that records what the part reads
    (vinedesign.web.engine), and a piece served from here would read nothing, so the page's
    cache would never build it again (the rear piece kept its first size whatever the frame)."""
    if _last.get("dev") is not dev or _last.get("hash") != dev.hash:
        _last.clear()
        _last.update(dev=dev, hash=dev.hash, pieces=build_pieces(dev))
    return _last["pieces"]


def build_front(dev: "Device") -> Solid:
    return _pieces_cached(dev)[FRONT]


def build_rear(dev: "Device") -> Solid:
    return _pieces_cached(dev)[REAR]


def joint_hardware(dev: "Device") -> list[tuple[str, str, Solid]]:
    """The joint's bought parts in the world frame, at nominal size: ``(name, kind, solid)``.

    Each screw's head bears on the head pocket's end, its shank along +y across the cut; each nut
    sits against the nut trap's face nearest the cut, on the screw's axis."""
    j = frame_joint(dev)
    chord = dev.chord_error_mm
    out = []
    for i, (x, z, cheek) in enumerate(j.screws, start=1):
        k = Kernel(f"frame_screw_{i}", chord)
        to_y = (-90, 0, 0)
        shank = k.cylinder(j.screw_diameter_mm / 2, j.screw_length_mm + 0.1, step="shank").rotate(to_y).translate(
            (x, j.head_seat_y_mm - 0.1, z))
        head = k.cylinder(j.head_diameter_mm / 2, j.head_height_mm, step="head").rotate(to_y).translate(
            (x, j.head_seat_y_mm - j.head_height_mm, z))
        out.append((f"frame_screw_{i}", "screw", head.union(shank, step="screw")))
        kn = Kernel(f"frame_nut_{i}", chord)
        y0 = j.nut_slot_y_mm[0] + j.clearance_mm
        # hexagon(af) has its flats normal to local y; turned onto the y axis they face +/- z
        nut = kn.extrude([hexagon(j.nut_across_flats_mm), _circle(j.screw_diameter_mm / 2, kn)], j.nut_thickness_mm,
                         step="nut").rotate(to_y).translate((x, y0, z))
        out.append((f"frame_nut_{i}", "nut", nut))
    return out


def _circle(r: float, k: Kernel):
    return arc_points(r, 0.0, 2 * math.pi, k.chord_error_mm, endpoint=False)
