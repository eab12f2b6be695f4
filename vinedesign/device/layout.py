"""Where everything sits: the end-device layout, one step of the derived device (pure math, no meshes).

World frame (docs/design-file.md): the flat tube lies in the nip plane z = 0 and travels along +y
through the nip line (the x axis); the roller axes run along x at y = 0, z = +/- C / 2 (driven
roller on top); the uninflated side, where the wrinkle is made, is y < 0.

Each part is built in its own frame and placed by a 4x4 matrix computed here, from the part's
derived sizes and named frames, never from copied numbers:

* rollers, gears, sleeves: their ``shaft_axis`` frame (local +z) onto the world x axis, body
  centred on x = 0;
* support arms, bonding arms, compensation arms, cranks: their ``pivot`` frame (local x axis)
  onto their pivot axis, turned about x by the state's angle;
* the frame's two cheeks stand beyond the roller ends (the motor side leaves the motor shaft's
  spare length as a gap; the gear side a clearance gap) and carry every bore and pocket on the
  axes computed here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from vinedesign.design import Design
from vinedesign.model import linkage
from vinedesign.sizes.roller import RollerDims
from vinedesign.sizes.tape_guide import post_depth_mm


def rot_x(deg: float) -> np.ndarray:
    """4x4 rotation about +x by ``deg`` (counter-clockwise seen from +x: +y turns towards +z)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[1, 1], m[1, 2], m[2, 1], m[2, 2] = c, -s, s, c
    return m


def rot_y(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[0, 0], m[0, 1], m[1, 0], m[1, 1] = c, -s, s, c
    return m


def move(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


#: the reflection z -> -z through the nip plane (world), and the local reflections that make a mirrored
#: placement a proper motion again: ``MZ @ m @ MX`` for a part symmetric in its local x (the arms, the
#: tape guides), ``MZ @ m @ MZ`` for a part symmetric in its local z (the cranks and the coupler)
MZ = np.diag([1.0, 1.0, -1.0, 1.0])
MX = np.diag([-1.0, 1.0, 1.0, 1.0])

#: local +z (a roller's or gear's shaft axis) onto world +x
AXIS_Z_TO_X = rot_y(90.0)
#: local +z onto world -x (for parts facing the other way)
AXIS_Z_TO_MINUS_X = rot_y(-90.0)


@dataclass(frozen=True)
class State:
    """One pose of the wrinkle cycle of one inducer station.

    ``stroke`` is the inducer servo's stroke (0 standby, 1 full: support arms rotated by
    ``wrinkle_inducer.rotation_deg`` and, through the linkage, the bonding arm pressed);
    ``compensate_left`` / ``compensate_right`` say which compensation arm is pressed. ``station``
    is the set they belong to (``"top"``, or ``"bottom"`` with ``tape.layers = "both"``); the other
    station stands by (the controller makes one wrinkle at a time).
    """

    name: str
    stroke: float
    compensate_left: bool
    compensate_right: bool
    description: str
    station: str = "top"

    def stroke_of(self, station: str) -> float:
        """The inducer stroke of ``station`` in this state (0 for the station standing by)."""
        return self.stroke if self.station == station else 0.0

    def presses(self, station: str, side: str) -> bool:
        """Whether the compensation arm on ``side`` ("left"/"right") of ``station`` is pressed."""
        if self.station != station:
            return False
        return self.compensate_left if side == "left" else self.compensate_right


#: The wrinkle cycle. A wrinkle on the right side is made with the LEFT tape pre-attached by the
#: left compensation arm (the paper's Step 1), then induced and bonded (Step 2: one servo, so the
#: support arms' full rotation and the bonding arm's press are one pose), then retracted (Step 3).
STATES: tuple[State, ...] = (
    State("standby", 0.0, False, False, "every arm at rest"),
    State("compensation_left", 0.0, True, False, "left compensation arm presses the left tape (right wrinkle next)"),
    State("compensation_right", 0.0, False, True, "right compensation arm presses the right tape (left wrinkle next)"),
    State("inducing", 0.5, True, False, "servo half-way: support arms half-raised, bonding arm half-way"),
    State("induced_right", 1.0, True, False, "support arms rotated, bonding arm pressed; left tape compensated"),
    State("induced_left", 1.0, False, True, "support arms rotated, bonding arm pressed; right tape compensated"),
    State("retracted", 0.0, False, False, "arms back at rest; the roller advances the wrinkle"),
)

#: The same cycle on the bottom station (``tape.layers = "both"``: tapes ``lower_left`` under
#: ``left``, ``lower_right`` under ``right``), the top station standing by.
LOWER_STATES: tuple[State, ...] = tuple(
    State("lower_" + s.name, s.stroke, s.compensate_left, s.compensate_right,
          "bottom station: " + s.description.replace("left tape", "lower_left tape").replace(
              "right tape", "lower_right tape"), "bottom")
    for s in STATES if s.name != "standby")


def state(name: str) -> State:
    for s in STATES + LOWER_STATES:
        if s.name == name:
            return s
    raise KeyError(f"unknown state '{name}'; states: {', '.join(s.name for s in STATES + LOWER_STATES)}")


@dataclass(frozen=True)
class Station:
    """One inducer station: support arms + inducer servo, bonding arms + linkage, compensation arms +
    their servos, tape guides. The top station is the reference design's; the bottom one
    (``tape.layers = "both"``) is the top one reflected through the nip plane (z -> -z) and moved
    ``offset_y_mm`` upstream (docs/four-tape-end-device.md).

    ``suffix`` ends every instance name of the station ("" top, "_lower" bottom); its sides are
    ``left``/``right`` and ``lower_left``/``lower_right``, the names of its tapes.
    """

    name: str
    suffix: str
    offset_y_mm: float
    mirrored: bool
    support_pivot: tuple[float, float]
    bonding_pivot: tuple[float, float]
    compensation_pivot: tuple[float, float]
    tape_guide_y_mm: float

    @property
    def sides(self) -> tuple[tuple[str, int], tuple[str, int]]:
        """(side name, sign of x) of the station's two tapes."""
        pre = "lower_" if self.mirrored else ""
        return ((pre + "left", -1), (pre + "right", 1))

    def place(self, m: np.ndarray, local: np.ndarray = MX) -> np.ndarray:
        """The top station's placement ``m`` of a part, as this station places it: the same for the top
        station; reflected z -> -z and moved ``offset_y_mm`` upstream for the bottom one, with the
        part's own local reflection ``local`` (:data:`MX` or :data:`MZ`) so the result is a proper motion."""
        if not self.mirrored:
            return m
        return move(0.0, -self.offset_y_mm, 0.0) @ MZ @ m @ local


@dataclass(frozen=True)
class Layout:
    """Derived positions of the end-device (mm, deg)."""

    design: Design
    # rollers
    centre_distance_mm: float
    rubber_radius_mm: float
    roller_body_length_mm: float
    roller_total_length_mm: float
    roller_x0_mm: float  # motor end of both rollers
    motor_gap_mm: float  # motor gearbox face to the driven roller's end
    end_gap_mm: float  # gear face to the right cheek
    # frame
    cheek_thickness_mm: float
    left_cheek_inner_x_mm: float
    right_cheek_inner_x_mm: float
    frame_y_mm: tuple[float, float]
    frame_z_mm: tuple[float, float]
    plate_thickness_mm: float
    # mechanism
    tape_x_mm: float
    pin_diameter_mm: float
    support_pivot: tuple[float, float]
    bonding_pivot: tuple[float, float]
    compensation_pivot: tuple[float, float]
    linkage_x_mm: float
    link_thickness_mm: float
    support_crank_mm: float
    bonding_crank_mm: float
    bonding_pressed_psi_deg: float
    tape_guide_y_mm: float
    tape_level_z_mm: float
    servo_mounts: dict = field(default_factory=dict)
    # the inducer stations: the top one, and with tape.layers = "both" the bottom one
    stations: tuple = ()
    station_y_extent_mm: tuple = (0.0, 0.0)
    lower_station_offset_mm: float = 0.0

    @property
    def four_tapes(self) -> bool:
        """Whether the device carries the bottom station (``tape.layers = "both"``)."""
        return len(self.stations) > 1

    @property
    def states(self) -> tuple[State, ...]:
        """Every pose ``check`` examines: the top cycle, then (four tapes) the bottom one."""
        return STATES + LOWER_STATES if self.four_tapes else STATES

    @property
    def beam_z_mm(self) -> tuple[float, float]:
        """(underside, top) of the beam across the cheeks' tops that carries the lower tape guides: the
        base plate reflected through the nip plane, so a lower guide is the top one's rotated copy."""
        return -self.plate_top_z_mm, -self.frame_z_mm[0]

    # -- rollers ----------------------------------------------------------------------------
    @property
    def driven_axis_z_mm(self) -> float:
        return self.centre_distance_mm / 2.0

    @property
    def idler_axis_z_mm(self) -> float:
        return -self.centre_distance_mm / 2.0

    @property
    def gear_x_mm(self) -> float:
        """Inner face of the side gears (the hub start)."""
        return self.roller_x0_mm + self.roller_body_length_mm

    @property
    def left_cheek_outer_x_mm(self) -> float:
        return self.left_cheek_inner_x_mm - self.cheek_thickness_mm

    @property
    def right_cheek_outer_x_mm(self) -> float:
        return self.right_cheek_inner_x_mm + self.cheek_thickness_mm

    @property
    def plate_top_z_mm(self) -> float:
        return self.frame_z_mm[0] + self.plate_thickness_mm

    def roller_placement(self, axis_z: float) -> np.ndarray:
        """Roller frame ``shaft_axis`` (local +z from the motor end) onto the world."""
        return move(self.roller_x0_mm, 0.0, axis_z) @ AXIS_Z_TO_X

    # -- poses -------------------------------------------------------------------------------
    def support_rotation_deg(self, stroke: float) -> float:
        """Rotation of the support-arm shaft from standby (deg, counter-clockwise seen from +x):
        ``stroke x wrinkle_inducer.rotation_deg``. The one place the inducer stroke becomes an angle."""
        return stroke * self.design.wrinkle_inducer.rotation_deg

    def support_arm_angle_deg(self, stroke: float) -> float:
        """Angle of the support arms to the nip plane: ``rest_angle_deg`` plus the shaft's rotation."""
        return self.design.wrinkle_inducer.rest_angle_deg + self.support_rotation_deg(stroke)

    def bonding_rotation_deg(self, stroke: float) -> float:
        """Clockwise rotation of the bonding shaft from standby, through the linkage (deg; NaN where
        the linkage locks, which the loader's rules refuse). Arrays of designs give arrays."""
        delta = self.support_rotation_deg(stroke)
        eps = linkage.bonding_rotation_deg_arrays(delta, self.support_pivot, self.bonding_pivot,
                                                  self.support_crank_mm, self.bonding_crank_mm)
        return float(eps) if np.ndim(eps) == 0 else eps

    @property
    def bonding_stroke_deg(self) -> float:
        """How far the linkage turns the bonding arm over the servo's full stroke (deg)."""
        return self.bonding_rotation_deg(1.0)

    def bonding_arm_angle_deg(self, stroke: float) -> float:
        """Direction of the bonding arm (counter-clockwise from +y): it points upstream, rising by psi.

        At full stroke the pad face reaches the nip plane (``bonding_pressed_psi_deg``)."""
        psi_standby = self.bonding_pressed_psi_deg - self.bonding_stroke_deg
        return 180.0 - (psi_standby + self.bonding_rotation_deg(stroke))

    def compensation_angle_deg(self, pressed: bool) -> float:
        """Compensation arms point downstream; pressing turns them clockwise (pad down)."""
        return -self.design.compensation_arm.rotation_deg if pressed else 0.0

    def pivot_placement(self, x: float, pivot: tuple[float, float], angle_deg: float) -> np.ndarray:
        return move(x, pivot[0], pivot[1]) @ rot_x(angle_deg)

    def support_arm_tip(self, stroke: float) -> np.ndarray:
        """World (y, z) of the support arm's top-face tip corner."""
        a = math.radians(self.support_arm_angle_deg(stroke))
        L = self.design.wrinkle_inducer.support_arm_length_mm
        return np.array([self.support_pivot[0] + L * math.cos(a), self.support_pivot[1] + L * math.sin(a)])


def _bar_y_range(pivot, length, thickness, body_side, hub_r, angles):
    """(lowest, highest) y of a pivoted bar's side profile and hub over the angles (deg) it takes."""
    lo, hi = _arr(pivot[0]) - hub_r, _arr(pivot[0]) + hub_r
    for ang in angles:
        a = np.radians(ang)
        uy, ny = np.cos(a), -np.sin(a) * body_side
        for s_ in (0.0, length):
            for t in (0.0, thickness):
                y = _arr(pivot[0]) + s_ * uy + t * ny
                lo, hi = np.minimum(lo, y), np.maximum(hi, y)
    return lo, hi


def _arr(x):
    return np.asarray(x, dtype=float)


#: Fractions of a stroke at which a station's y-extent is sampled (an arm's extreme y can lie inside
#: its stroke where it passes the horizontal; the endpoints and the crossing are added).
EXTENT_STEPS = 8


def station_y_extent(lay: "Layout", bars: dict) -> tuple:
    """(lowest, highest) y (mm) that the top station occupies over its whole cycle: the support,
    bonding and compensation arms' side profiles and hubs, the cranks' tips with their eyes, and the
    servo bodies with their tabs (the pockets in the cheeks). ``bars`` maps ``support_arm``,
    ``bonding_arm``, ``compensation_arm`` to their :class:`~vinedesign.parts.pivot_bar.PivotBarDims`."""
    d, s = lay.design, lay.design.servo
    steps = [k / EXTENT_STEPS for k in range(EXTENT_STEPS + 1)]
    sup, bon, com = bars["support_arm"], bars["bonding_arm"], bars["compensation_arm"]
    rot = d.compensation_arm.rotation_deg
    ranges = [
        _bar_y_range(lay.support_pivot, d.wrinkle_inducer.support_arm_length_mm, sup.thickness_mm, -1,
                     sup.hub_radius_mm, [lay.support_arm_angle_deg(k) for k in steps]
                     + [np.clip(0.0, lay.support_arm_angle_deg(0.0), lay.support_arm_angle_deg(1.0))]),
        _bar_y_range(lay.bonding_pivot, d.bonding_arm.length_mm, bon.thickness_mm, +1, bon.hub_radius_mm,
                     [lay.bonding_arm_angle_deg(k) for k in steps]),
        _bar_y_range(lay.compensation_pivot, d.compensation_arm.length_mm, com.thickness_mm, +1, com.hub_radius_mm,
                     [-_arr(rot) * k for k in steps] + [np.clip(0.0, -_arr(rot), 0.0)]),
    ]
    for pivot, crank, turn in ((lay.support_pivot, lay.support_crank_mm, lambda k: -90.0 + lay.support_rotation_deg(k)),
                               (lay.bonding_pivot, lay.bonding_crank_mm, lambda k: 90.0 - lay.bonding_rotation_deg(k))):
        for k in steps:
            y = _arr(pivot[0]) + _arr(crank) * np.cos(np.radians(turn(k)))
            ranges.append((y - sup.hub_radius_mm, y + sup.hub_radius_mm))
    c = d.print_fit.clearance_mm
    over = (_arr(s.tab_span_mm) - s.body_length_mm) / 2.0
    for mount in lay.servo_mounts.values():
        y0 = _arr(mount["pivot"][0]) - s.shaft_offset_mm - c
        ranges.append((y0 - over, y0 + s.body_length_mm + 2 * c + over))
    lo = hi = None
    for a, b in ranges:
        lo = a if lo is None else np.minimum(lo, a)
        hi = b if hi is None else np.maximum(hi, b)
    return lo, hi


def _servo_mount(design: Design, side: str, pivot: tuple[float, float]) -> dict:
    """A servo on the outer face of a cheek, its output coaxial with ``pivot`` and pointing inwards.

    Along the servo's own axis (from body bottom towards the output) the tabs' top faces rest on
    the cheek's outer face; the body's length runs along +y with the output ``shaft_offset_mm``
    from its upstream end.
    """
    s = design.servo
    return {"side": side, "pivot": pivot,
            "inward": 1.0 if side == "left" else -1.0,
            "body_y_mm": (pivot[0] - s.shaft_offset_mm, pivot[0] - s.shaft_offset_mm + s.body_length_mm)}


def layout(design: Design, d: RollerDims, tape_x_mm: float, bonding_pressed_psi_deg: float, bars: dict,
           eye_wall_mm: float) -> Layout:
    """The layout of a validated design (called once per design by :func:`vinedesign.device.derive`).

    It reads the rollers' derived sizes, the tapes' distance from the centre line and the pressed
    bonding arm's angle from the model (:mod:`vinedesign.device.predict`), and the pivoted arms'
    sizes (``bars``: their hubs and thicknesses set each station's y-extent)."""
    r, fit, fr, wi, ba, ca = (design.rollers, design.print_fit, design.frame, design.wrinkle_inducer,
                              design.bonding_arm, design.compensation_arm)
    motor_gap = design.roller_motor.shaft_length_mm - r.motor_coupling_depth_mm
    end_gap = np.maximum(1.0, 2.0 * fit.clearance_mm)
    x0 = -d.body_length_mm / 2.0
    cheek_t = np.maximum(np.maximum(fr.wall_mm, design.frame.bearing_width_mm + fit.min_wall_mm),
                         design.servo.body_height_mm - design.servo.tab_height_mm - design.servo.tab_thickness_mm
                         + design.servo.spline_length_mm + fit.min_wall_mm)
    left_in = x0 - motor_gap
    right_in = x0 + d.total_length_mm + end_gap
    rubber_r = d.rubber_outer_diameter_mm / 2.0
    support_pivot = (wi.pivot_y_mm, wi.pivot_z_mm)
    bonding_pivot = (ba.pivot_y_mm, ba.pivot_z_mm)
    comp_pivot = (ca.pivot_y_mm, ca.pivot_z_mm)
    psi_pressed = bonding_pressed_psi_deg
    c_b = ba.bonding_crank_mm
    tape_x = tape_x_mm
    half_tube = design.tube.flat_width_mm / 2.0
    link_t = np.maximum(2.0 * fit.min_wall_mm, 3.0)
    # cranks and coupler between the tube's edge and the right cheek
    linkage_x = half_tube + (right_in - half_tube) / 2.0 - link_t
    servo_h = design.servo.tab_span_mm / 2.0
    y_min = np.minimum(ca.pivot_y_mm - design.servo.shaft_offset_mm - servo_h, wi.pivot_y_mm - servo_h) - 30.0
    y_max = rubber_r + fr.wall_mm
    z_top = np.maximum(d.centre_distance_mm / 2 + rubber_r, ca.pivot_z_mm + design.servo.body_width_mm / 2) + fr.wall_mm
    z_bottom = -d.centre_distance_mm / 2 - rubber_r - 2.0 - fr.wall_mm
    tape_level = wi.pivot_z_mm - wi.support_arm_thickness_mm - fit.clearance_mm
    servos = {
        "servo_inducer": _servo_mount(design, "right", support_pivot),
        "servo_compensation_left": _servo_mount(design, "left", comp_pivot),
        "servo_compensation_right": _servo_mount(design, "right", comp_pivot),
    }
    guide_y = y_min + fr.wall_mm + 10.0
    top = Layout(
        design=design, centre_distance_mm=r.centre_distance_mm, rubber_radius_mm=rubber_r,
        roller_body_length_mm=d.body_length_mm, roller_total_length_mm=d.total_length_mm, roller_x0_mm=x0,
        motor_gap_mm=motor_gap, end_gap_mm=end_gap, cheek_thickness_mm=cheek_t,
        left_cheek_inner_x_mm=left_in, right_cheek_inner_x_mm=right_in,
        frame_y_mm=(y_min, y_max), frame_z_mm=(z_bottom, z_top), plate_thickness_mm=fr.wall_mm,
        tape_x_mm=tape_x, pin_diameter_mm=fr.fastener_diameter_mm,
        support_pivot=support_pivot, bonding_pivot=bonding_pivot, compensation_pivot=comp_pivot,
        linkage_x_mm=linkage_x, link_thickness_mm=link_t, support_crank_mm=ba.support_crank_mm,
        bonding_crank_mm=c_b, bonding_pressed_psi_deg=psi_pressed,
        tape_guide_y_mm=guide_y, tape_level_z_mm=tape_level, servo_mounts=servos,
    )
    if not _four_tapes(design):
        # one station: its y-extent sizes nothing (it would only make the frame, which reads the layout,
        # depend on the arms' stroke), so it stays (0, 0)
        top_station = Station("top", "", 0.0, False, support_pivot, bonding_pivot, comp_pivot, guide_y)
        return replace(top, stations=(top_station,))
    lo, hi = station_y_extent(top, bars)
    # the bottom station: the top one reflected z -> -z and staggered upstream by its own y-extent plus
    # the fit clearance, so that no part of one station ever reaches into the other (docs/four-tape-end-device.md)
    dy = hi - lo + fit.clearance_mm

    def lower(p):
        return (p[0] - dy, -_arr(p[1]) if np.ndim(p[1]) else -p[1])

    # its tape guides are the top ones reflected (hanging under the beam); the top tapes, under the tube, must
    # not run under the bottom station (its fold is pushed down into them, its compensation arms press up), so
    # the top guides stand just downstream of the bottom support arms' reach: post clear of their tips
    bottom = Station("bottom", "_lower", dy, True, lower(support_pivot), lower(bonding_pivot), lower(comp_pivot),
                     guide_y - dy)
    top_guide_y = bottom.support_pivot[0] + wi.support_arm_length_mm + post_depth_mm(eye_wall_mm) / 2 \
        + fit.clearance_mm
    top_station = Station("top", "", 0.0, False, support_pivot, bonding_pivot, comp_pivot, top_guide_y)
    servos = dict(servos)
    # the controller's pin-map name (issue 24: one name per servo everywhere)
    servos["servo_inducer_bottom"] = _servo_mount(design, "right", bottom.support_pivot)
    servos["servo_compensation_lower_left"] = _servo_mount(design, "left", bottom.compensation_pivot)
    servos["servo_compensation_lower_right"] = _servo_mount(design, "right", bottom.compensation_pivot)
    # the frame grows upstream by the offset, and its cheeks reach as far above the nip plane as the base plate
    # lies below it: the beam across their tops (the base plate reflected) carries the lower tape guides
    return replace(top, frame_y_mm=(y_min - dy, y_max), frame_z_mm=(z_bottom, np.maximum(z_top, -z_bottom)),
                   servo_mounts=servos, stations=(top_station, bottom), station_y_extent_mm=(lo, hi),
                   tape_guide_y_mm=top_guide_y,
                   lower_station_offset_mm=dy)


def _four_tapes(design) -> bool:
    return bool(np.all(np.asarray(design.tape.layers) == "both"))
