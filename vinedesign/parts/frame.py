"""The end-device frame: two cheeks and a base plate that hold everything on its axis.

Built directly in the world frame of :mod:`vinedesign.assembly.layout` (the frame *is* the
reference every other part is placed against). Every bore and pocket is cut on an axis computed
by the layout, with the fit clearance:

* bearing seats (``frame.bearing_outer_diameter_mm`` + clearance, ``bearing_width_mm`` deep from
  the inner face) and shaft clearance bores on the roller axes: both cheeks for the idler, the
  right cheek for the driven roller;
* the motor pocket through the left cheek on the driven roller's axis (gearbox section plus
  clearance) and the motor clamp's two fastener holes;
* pin bores for the support-arm pin (left cheek) and the bonding-arm pin (both cheeks);
* a servo pocket through the cheek for each servo (body plus clearance; the tabs rest on the
  cheek's outer face) with two pilot holes for the tab screws: the inducer servo (right cheek,
  on the support-arm pivot) and one compensation servo per cheek (on the compensation pivot);
* four fastener holes for each pair of tape guides and four mounting holes in the base plate;
* four tap-drill pilot holes in the cheeks' top edges for the tracking marker's mount
  (:mod:`vinedesign.parts.marker_mount`: two per cheek, in the middle of its thickness).

With ``tape.layers = "both"`` the bottom inducer station adds its pin bores and three more servo
pockets (all on the station's own axes, from the device's layout), and a *beam* across the cheeks'
tops, the base plate reflected through the nip plane, under which the lower tape guides hang
(their fastener holes go through it).

Printing: on the base plate, cheeks up. The horizontal bores in the cheeks are teardrops, tip up
(:mod:`vinedesign.parts.printable`): round where a pin or bearing bears, a 42 deg peak above, so
they print without supports (issue 24); the pockets through the cheeks bridge.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts import marker_mount
from vinedesign.parts.printable import teardrop_hole
from vinedesign.sizes.frame import servo_pocket_bounds

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "frame"


def _x_cylinder(k: Kernel, radius: float, x0: float, x1: float, y: float, z: float, step: str, hole=True) -> Solid:
    """A bore along x; a cutter (``hole``) is a teardrop, tip up, so it prints without supports."""
    if hole:
        return teardrop_hole(k, radius, "x", x0, x1, (y, z), step)
    return k.cylinder(radius, x1 - x0, step=step).rotate((0, 90, 0)).translate((x0, y, z))


def _x_box(k: Kernel, x0, x1, y0, y1, z0, z1, step: str) -> Solid:
    return k.box((x1 - x0, y1 - y0, z1 - z0), step=step).translate((x0, y0, z0))


def build(device: "Device") -> Solid:
    design, lay = device.design, device.layout
    k = Kernel(PART, device.chord_error_mm)
    fit, fr, s, m = design.print_fit, design.frame, design.servo, design.roller_motor
    c = fit.clearance_mm
    (y0, y1), (z0, z1) = lay.frame_y_mm, lay.frame_z_mm
    lo, li, ri, ro = lay.left_cheek_outer_x_mm, lay.left_cheek_inner_x_mm, lay.right_cheek_inner_x_mm, \
        lay.right_cheek_outer_x_mm
    eps = 0.1
    left = _x_box(k, lo, li + eps, y0, y1, z0, z1, "left cheek")
    right = _x_box(k, ri - eps, ro, y0, y1, z0, z1, "right cheek")
    plate = _x_box(k, lo, ro, y0, y1, z0, z0 + lay.plate_thickness_mm, "base plate")
    pieces = [left, right, plate]
    if lay.four_tapes:
        bottom = lay.stations[1]
        g = device.tape_guide
        by0, by1 = y0, bottom.tape_guide_y_mm + g.foot_depth_mm / 2 + fr.wall_mm
        pieces.append(_x_box(k, lo, ro, by0, by1, z1 - lay.plate_thickness_mm, z1, "tape guide beam"))
    body = k.union_all(pieces, step="join cheeks and plate")

    cuts = []
    shaft_r = design.rollers.shaft_diameter_mm / 2 + c
    seat_r = fr.bearing_outer_diameter_mm / 2 + c
    seat_w = fr.bearing_width_mm
    # idler: bearing seats in both cheeks; driven: right cheek (the motor holds its other end)
    for z in (lay.idler_axis_z_mm, lay.driven_axis_z_mm):
        cuts.append(_x_cylinder(k, seat_r, ri - 1.0, ri + seat_w, 0.0, z, "right bearing seat"))
        cuts.append(_x_cylinder(k, shaft_r, ri - 1.0, ro + 1.0, 0.0, z, "right shaft bore"))
    cuts.append(_x_cylinder(k, seat_r, li - seat_w, li + 1.0, 0.0, lay.idler_axis_z_mm, "left bearing seat"))
    cuts.append(_x_cylinder(k, shaft_r, lo - 1.0, li + 1.0, 0.0, lay.idler_axis_z_mm, "left shaft bore"))
    # motor pocket and clamp holes
    mw, mh = m.body_width_mm / 2 + c, m.body_height_mm / 2 + c
    zd = lay.driven_axis_z_mm
    cuts.append(_x_box(k, lo - 1.0, li + 1.0, -mw, mw, zd - mh, zd + mh, "motor pocket"))
    clamp = device.motor_clamp
    for sgn in (-1, 1):
        cuts.append(_x_cylinder(k, fr.fastener_diameter_mm / 2 + c, lo - 1.0, li + 1.0, sgn * clamp.hole_offset_mm,
                                zd, "motor clamp hole"))
    # pin bores
    pin_r = lay.pin_diameter_mm / 2 + c
    for station in lay.stations:
        cuts.append(_x_cylinder(k, pin_r, lo - 1.0, li + 1.0, *station.support_pivot, "support pin bore"))
        for x0, x1 in ((lo - 1.0, li + 1.0), (ri - 1.0, ro + 1.0)):
            cuts.append(_x_cylinder(k, pin_r, x0, x1, *station.bonding_pivot, "bonding pin bore"))
    # servo pockets with pilot holes for the tab screws
    for name, mount in lay.servo_mounts.items():
        xa, xb = (lo - 1.0, li + 1.0) if mount["side"] == "left" else (ri - 1.0, ro + 1.0)
        by0, by1, bz0, bz1 = servo_pocket_bounds(design, mount["pivot"])
        cuts.append(_x_box(k, xa, xb, by0, by1, bz0, bz1, f"{name} pocket"))
        centre = (by0 + by1) / 2
        for sgn in (-1, 1):
            cuts.append(_x_cylinder(k, s.mount_hole_diameter_mm / 2, xa, xb, centre + sgn * s.mount_hole_spacing_mm / 2,
                                    mount["pivot"][1], f"{name} tab hole"))
    # tape guide holes and mounting holes through the base plate
    g = device.tape_guide
    plate_z = z0 - 1.0
    for station in lay.stations:
        hole_z = z1 - lay.plate_thickness_mm - 1.0 if station.mirrored else plate_z
        for x in (-lay.tape_x_mm, lay.tape_x_mm):
            for sgn in (-1, 1):
                cuts.append(k.hole(g.hole_radius_mm, lay.plate_thickness_mm + 2.0, step="tape guide hole").translate(
                    (x, station.tape_guide_y_mm + sgn * g.hole_offset_y_mm, hole_z)))
    # issue 19: tap-drill pilot holes in the cheeks' top edges for the marker mount's four screws
    mm = device.marker_mount
    for x, y in marker_mount.screw_points(mm):
        cuts.append(k.hole(mm.pilot_radius_mm, mm.pilot_depth_mm + 1.0, step="marker mount pilot hole").translate(
            (x, y, z1 - mm.pilot_depth_mm)))
    margin = fr.fastener_head_diameter_mm
    for x in (lo + margin, ro - margin):
        for y in (y0 + margin, y1 - margin):
            cuts.append(k.hole(fr.fastener_diameter_mm / 2 + c, lay.plate_thickness_mm + 2.0, step="mounting hole")
                        .translate((x, y, plate_z)))
    return body.difference(*cuts, step="cut bores, pockets and holes")
