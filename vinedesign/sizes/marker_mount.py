"""Sizes of the marker mount part(s), pure numpy (no mesh kernel): the numbers
:mod:`vinedesign.parts.marker_mount` builds from, derived once per design by :func:`vinedesign.device.derive`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vinedesign.design import Design

if TYPE_CHECKING:
    from vinedesign.device.layout import Layout

#: ISO 261 coarse thread pitch (mm) by nominal diameter: the tap drill is d - pitch.
COARSE_PITCH_MM = {2.0: 0.4, 2.5: 0.45, 3.0: 0.5, 4.0: 0.7, 5.0: 0.8, 6.0: 1.0}

#: Stock lengths of ISO 4762 socket-head screws (mm), as the frame joint's.
SCREW_LENGTHS_MM = (4, 5, 6, 8, 10, 12, 14, 16, 20, 25, 30)

#: Thread engaged in the cheek, in screw diameters: a machine screw cutting its own thread in a
#: printed tap-drill hole holds with about two diameters of engagement (vinedesign's default).
ENGAGEMENT_DIAMETERS = 2.0


def tap_drill_mm(diameter_mm):
    """Pilot (tap-drill) diameter of a metric screw (mm): ``d - pitch`` with the ISO coarse pitch where
    tabulated, else ``0.83 d`` (the same ratio for M3). Arrays give arrays."""
    d = np.asarray(diameter_mm, dtype=float)
    pitch = np.vectorize(lambda x: COARSE_PITCH_MM.get(float(x), 0.17 * float(x)), otypes=[float])(d)
    out = d - pitch
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class MarkerMountDims:
    """Sizes and positions of the marker mount (mm; positions in device coordinates)."""

    marker_size_mm: float
    marker_id: int
    pocket_side_mm: float  # marker + 2 x clearance
    pocket_depth_mm: float
    plate_thickness_mm: float
    wall_mm: float
    plate_x_mm: tuple  # (left, right) world x of the plate: the cheeks' outer faces
    plate_y_mm: tuple  # (upstream, downstream) world y of the plate
    underside_z_mm: float  # the cheeks' top edges
    centre_y_mm: float  # the marker's (and the pocket's) centre along y
    screw_x_mm: tuple  # (left, right): the middle of each cheek
    screw_y_mm: tuple  # (downstream pair, centre-line pair)
    screw_diameter_mm: float
    hole_radius_mm: float  # clearance hole in the plate
    head_radius_mm: float
    pilot_radius_mm: float  # tap-drill pilot hole in the cheek's top edge
    pilot_depth_mm: float
    screw_length_mm: float
    table_z_mm: float  # the table plane in device coordinates (module docstring)

    @property
    def floor_z_mm(self) -> float:
        """Height of the pocket floor in device coordinates (mm): the plate's top less the pocket."""
        return self.underside_z_mm + self.plate_thickness_mm - self.pocket_depth_mm

    @property
    def marker_height_mm(self) -> float:
        """The pocket floor above the table plane (mm): ``underside + plate - pocket - table_z``."""
        return self.floor_z_mm - self.table_z_mm

    @property
    def marker_offset_mm(self) -> float:
        """The marker's centre along the growth direction from the nip line y = 0 (mm; negative: behind)."""
        return self.centre_y_mm

    def frames(self) -> dict[str, np.ndarray]:
        """Named frames in device coordinates (4x4): ``marker_centre`` (origin at the pocket floor's
        centre; its x axis along the growth direction +y, its z axis up, so the marker's own axes when
        it is glued in with +x toward the nip) and ``underside`` (the build frame's placement)."""
        centre = np.eye(4)
        centre[:3, 0], centre[:3, 1], centre[:3, 2] = (0, 1, 0), (-1, 0, 0), (0, 0, 1)
        centre[:3, 3] = (0.0, self.centre_y_mm, self.floor_z_mm)
        under = np.eye(4)
        under[:3, 3] = (0.0, self.centre_y_mm, self.underside_z_mm)
        return {"marker_centre": centre, "underside": under}

    def stated(self) -> dict:
        """What the device states for the tracker (plain floats; ``predict`` and the build's manifest)."""
        return {"marker_height_mm": round(float(self.marker_height_mm), 3),
                "marker_offset_mm": round(float(self.marker_offset_mm), 3),
                "marker_size_mm": float(self.marker_size_mm), "marker_id": int(self.marker_id),
                "marker_centre_mm": [0.0, round(float(self.centre_y_mm), 3), round(float(self.floor_z_mm), 3)],
                "table_z_mm": round(float(self.table_z_mm), 3)}


def marker_mount_dims(design: Design, lay: "Layout") -> MarkerMountDims:
    """The mount's sizes from the design and the layout (pure numpy: arrays of designs give arrays)."""
    t, fit, fr = design.tracking, design.print_fit, design.frame
    c = fit.clearance_mm
    wall = np.maximum(fr.wall_mm, 2 * fit.min_wall_mm)
    pocket = t.marker_size_mm + 2 * c
    thickness = wall + t.pocket_depth_mm
    y1 = lay.frame_y_mm[1]
    length = pocket + 2 * wall
    centre_y = y1 - length / 2
    lo, li = lay.left_cheek_outer_x_mm, lay.left_cheek_inner_x_mm
    ri, ro = lay.right_cheek_inner_x_mm, lay.right_cheek_outer_x_mm
    d = fr.fastener_diameter_mm
    head_r = fr.fastener_head_diameter_mm / 2
    edge = head_r + c
    need = thickness + ENGAGEMENT_DIAMETERS * d
    stock = np.asarray(SCREW_LENGTHS_MM, dtype=float)
    screw = stock[np.minimum(np.searchsorted(stock, np.asarray(need) - 1e-9), len(stock) - 1)]
    screw = float(screw) if np.ndim(screw) == 0 else screw
    table_z = np.minimum(-design.tube.flat_width_mm / math.pi, lay.frame_z_mm[0])
    return MarkerMountDims(
        marker_size_mm=t.marker_size_mm, marker_id=t.marker_id, pocket_side_mm=pocket,
        pocket_depth_mm=t.pocket_depth_mm, plate_thickness_mm=thickness, wall_mm=wall,
        plate_x_mm=(lo, ro), plate_y_mm=(y1 - length, y1), underside_z_mm=lay.frame_z_mm[1],
        centre_y_mm=centre_y, screw_x_mm=((lo + li) / 2, (ri + ro) / 2), screw_y_mm=(y1 - edge, centre_y),
        screw_diameter_mm=d, hole_radius_mm=d / 2 + c, head_radius_mm=head_r,
        pilot_radius_mm=tap_drill_mm(d) / 2, pilot_depth_mm=screw - thickness + 1.0, screw_length_mm=screw,
        table_z_mm=table_z)


def screw_points(d: MarkerMountDims) -> list[tuple[float, float]]:
    """World (x, y) of the four screws: each cheek's middle, at the two screw rows."""
    return [(x, y) for x in d.screw_x_mm for y in d.screw_y_mm]
