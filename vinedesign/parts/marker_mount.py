"""The tracking marker's mount (issue 19): a plate on the cheeks' tops that holds the printed ArUco
marker flat, level and facing up, so the camera above the table can measure the tip's pose.

The frame has no flat top of its own between the cheeks (the rollers and the arms are there), but
both cheeks end in one flat edge at the frame's top ``z1`` (``lay.frame_z_mm[1]``; with four tapes
the beam across them shares it). The mount is a plate lying on those two edges, from the left
cheek's outer face to the right cheek's, its downstream edge flush with the frame's downstream end
(``lay.frame_y_mm[1]``). Its top has a square pocket, ``tracking.marker_size_mm`` plus the fit
clearance on each side and ``tracking.pocket_depth_mm`` deep, centred on the tube's centre line
(x = 0) along the growth direction; the printed marker is glued into it with its +x toward the nip.
Two screws per cheek (new holes: a clearance hole in the plate, a tap-drill pilot hole in the
cheek's top edge) fix it: one pair near the downstream edge, one on the marker's centre line.

Local frame (the build frame): x across the tube as the world's x, y along the growth direction,
z up; the origin is the marker's centre on the plate's underside, so the assembly places the
mount with ``move(0, centre_y_mm, underside_z_mm)``. The print pose is as built (underside down):
every wall is vertical and the pocket opens upwards, so it needs no supports.

The two numbers the tracker needs (:class:`MarkerMountDims`): ``marker_height_mm``, the pocket
floor above the table plane, and ``marker_offset_mm``, the marker's centre along the growth
direction from the nip line (y = 0, where the body leaves the rollers; negative: behind it).

The table plane (an assumption, docs/end-device.md): the end-device lies on the table with the
inflated body behind it. The nip is on the body's axis (the nip plane z = 0), and the inflated
body's radius is ``tube.flat_width_mm / pi`` (circumference = twice the flat width), so the body
lying on the table puts the table at z = -L / pi. Where the frame's base plate reaches lower than
that (``lay.frame_z_mm[0] < -L / pi``, as on the reference design: -42.75 < -33.42 mm), the
device rests on its base plate instead and the table is its underside. So
``table_z_mm = min(-L / pi, frame_z_mm[0])``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.sizes.marker_mount import screw_points

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "marker_mount"


def build(device: "Device") -> Solid:
    """The plate with its pocket and four clearance holes, in the build frame (module docstring)."""
    d = device.marker_mount
    k = Kernel(PART, device.chord_error_mm)
    (x0, x1), (y0, y1) = d.plate_x_mm, d.plate_y_mm
    cy = d.centre_y_mm
    # 2D first: the plate's outline, extruded; the pocket a square prism cut from the top
    outline = [(x0, y0 - cy), (x1, y0 - cy), (x1, y1 - cy), (x0, y1 - cy)]
    plate = k.extrude([outline], d.plate_thickness_mm, step="plate")
    h = d.pocket_side_mm / 2
    pocket = k.extrude([[(-h, -h), (h, -h), (h, h), (-h, h)]], d.pocket_depth_mm + 1.0, step="marker pocket").translate(
        (0.0, 0.0, d.plate_thickness_mm - d.pocket_depth_mm))
    holes = [k.hole(d.hole_radius_mm, d.plate_thickness_mm + 2.0, step="screw hole").translate((x, y - cy, -1.0))
             for x, y in screw_points(d)]
    return plate.difference(pocket, *holes, step="cut pocket and screw holes")
