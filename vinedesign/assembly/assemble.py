"""The end-device assembly: every part instance placed, in every state of the wrinkle cycle.

An :class:`Assembly` holds each instance's solid in its own frame once, and its placement as a
function of the :class:`~vinedesign.assembly.layout.State`; :meth:`Assembly.posed` gives the
world solids of one state. Printed parts come from the same build as the STL files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vinedesign.design import Design
from vinedesign.device import Device, derive
from vinedesign.device.layout import AXIS_Z_TO_MINUS_X, AXIS_Z_TO_X, MZ, Layout, State, move, rot_x, rot_z
from vinedesign.errors import GeometryError
from vinedesign.kernel import Solid, check_printable, to_trimesh
from vinedesign.model import linkage
from vinedesign.parts import PART_KEYS, PARTS, frame_split, vitamins
from vinedesign.parts.vitamins import frame_from_columns

STATIC = "static"


@dataclass
class Instance:
    """One placed copy of a part (``part`` is the STL part name, or None for a bought part)."""

    name: str
    part: str | None
    solid: Solid
    group: str
    placement: Callable[[State], np.ndarray]

    def posed(self, state: State) -> Solid:
        return self.solid.transform(self.placement(state))


#: Pairs that touch or overlap by design, with the reason; the check reports them apart.
CONTACTS: dict[frozenset, str] = {
    frozenset({"rubber_sleeve_upper", "rubber_sleeve_lower"}): "rubber preload at the nip",
    frozenset({"rubber_sleeve_upper", "roller_driven"}): "sleeve stretched on its seat",
    frozenset({"rubber_sleeve_lower", "roller_idler"}): "sleeve stretched on its seat",
    frozenset({"servo_inducer", "servo_horn_adapter_inducer"}): "adapter pressed on the spline",
    frozenset({"servo_compensation_left", "servo_horn_adapter_compensation_left"}): "adapter pressed on the spline",
    frozenset({"servo_compensation_right", "servo_horn_adapter_compensation_right"}): "adapter pressed on the spline",
    # the bottom station's (tape.layers = "both")
    frozenset({"servo_inducer_bottom", "servo_horn_adapter_inducer_bottom"}): "adapter pressed on the spline",
    frozenset({"servo_compensation_lower_left", "servo_horn_adapter_compensation_lower_left"}):
        "adapter pressed on the spline",
    frozenset({"servo_compensation_lower_right", "servo_horn_adapter_compensation_lower_right"}):
        "adapter pressed on the spline",
}


@dataclass
class Assembly:
    device: Device
    instances: list[Instance]

    @property
    def design(self) -> Design:
        return self.device.design

    @property
    def layout(self) -> Layout:
        return self.device.layout

    def posed(self, state: State) -> dict[str, Solid]:
        return {i.name: i.posed(state) for i in self.instances}

    def instance(self, name: str) -> Instance:
        for i in self.instances:
            if i.name == name:
                return i
        raise KeyError(name)


def _fixed(m: np.ndarray) -> Callable[[State], np.ndarray]:
    return lambda state: m


def _checked(spec, dev: Device) -> Solid:
    """A part built as ``build`` builds it: refused unless it is one closed, printable body."""
    try:
        solid = spec.build(dev)
        check_printable(spec.name, to_trimesh(solid))
    except GeometryError as exc:
        raise exc.with_keys(PART_KEYS.get(spec.name, ())) from None
    return solid


def instance_keys(name: str) -> tuple[str, ...]:
    """The design keys that size or move a placed instance (``support_arm_left`` -> the support arm's)."""
    for part in sorted(PART_KEYS, key=len, reverse=True):
        if name.startswith(part) or (part in ("pin", "shaft") and part in name):
            return PART_KEYS[part]
    return ()


def assemble(design: Design | Device, built: dict[str, Solid] | None = None) -> Assembly:
    """Place every part. ``built`` maps part names to solids already built (else they are built)."""
    dev = derive(design)
    design, lay = dev.design, dev.layout
    if built is None:
        built = {p.name: _checked(p, dev) for p in PARTS}
    s, fit = design.servo, design.print_fit
    d = dev.roller
    inst: list[Instance] = []

    def add(name, part, solid, group, placement):
        inst.append(Instance(name, part, solid, group, placement if callable(placement) else _fixed(placement)))

    # rollers, sleeves, gears
    zu, zl = lay.driven_axis_z_mm, lay.idler_axis_z_mm
    add("roller_driven", "roller_driven", built["roller_driven"], STATIC, lay.roller_placement(zu))
    add("roller_idler", "roller_idler", built["roller_idler"], STATIC, lay.roller_placement(zl))
    seat_x = lay.roller_x0_mm + d.seat_z_mm[0]
    for name, z in (("rubber_sleeve_upper", zu), ("rubber_sleeve_lower", zl)):
        add(name, "rubber_sleeve", built["rubber_sleeve"], STATIC, move(seat_x, 0, z) @ AXIS_Z_TO_X)
    # the upper gear's tooth 0 points down at the mesh; the lower gear (and the idler's hub) turns a gap to face it
    add("side_gear_upper", "side_gear", built["side_gear"], STATIC, move(lay.gear_x_mm, 0, zu) @ AXIS_Z_TO_X)
    add("side_gear_lower", "side_gear", built["side_gear"], STATIC,
        move(lay.gear_x_mm, 0, zl) @ AXIS_Z_TO_X @ rot_z(float(dev.gear.lower_mesh_phase_deg)))
    # the frame in its printed pieces, with the screws and nuts that join them (issue 11)
    for piece in frame_split.PIECES:
        add(piece, piece, built[piece], STATIC, np.eye(4))
    for name, _kind, solid in frame_split.joint_hardware(dev):
        add(name, None, solid, STATIC, np.eye(4))

    # each inducer station (the top one; with four tapes the bottom one, placed as the top one reflected)
    servo = vitamins.servo_body(design)
    adapter = dev.horn_adapter
    above_tabs = s.body_height_mm - s.tab_height_mm - s.tab_thickness_mm
    x_t = lay.tape_x_mm
    pin_d = lay.pin_diameter_mm
    w = design.compensation_arm.pad_width_mm
    for station in lay.stations:
        sx, st_name = station.suffix, station.name
        place = station.place

        def stroke(st, n=st_name):
            return st.stroke_of(n)

        # the wrinkle inducer: support arms, bonding arms, linkage
        for (side, sgn), top_side in zip(station.sides, ("left", "right")):
            add(f"support_arm_{side}", "support_arm", built["support_arm"], "inducer" + sx,
                lambda st, x=sgn * x_t, p=place, k=stroke: p(lay.pivot_placement(
                    x, lay.support_pivot, lay.support_arm_angle_deg(k(st)))))
            add(f"bonding_arm_{side}", "bonding_arm", built["bonding_arm"], "bonding" + sx,
                lambda st, x=sgn * x_t, p=place, k=stroke: p(lay.pivot_placement(
                    x, lay.bonding_pivot, lay.bonding_arm_angle_deg(k(st)))))
            add(f"compensation_arm_{side}", "compensation_arm", built["compensation_arm"], f"compensation_{side}",
                lambda st, x=sgn * x_t, p=place, n=st_name, t=top_side: p(lay.pivot_placement(
                    x, lay.compensation_pivot, lay.compensation_angle_deg(st.presses(n, t)))))

        def tips(st: State, k=stroke):
            delta = lay.support_rotation_deg(k(st))
            return linkage.crank_tips(lay.support_pivot, lay.bonding_pivot, lay.support_crank_mm,
                                      lay.bonding_crank_mm, delta, lay.bonding_rotation_deg(k(st)))

        add("support_crank" + sx, "support_crank", built["support_crank"], "inducer" + sx,
            lambda st, p=place, k=stroke: p(lay.pivot_placement(lay.linkage_x_mm, lay.support_pivot,
                                                                 -90.0 + lay.support_rotation_deg(k(st))), MZ))
        add("bonding_crank" + sx, "bonding_crank", built["bonding_crank"], "bonding" + sx,
            lambda st, p=place, k=stroke: p(lay.pivot_placement(lay.linkage_x_mm, lay.bonding_pivot,
                                                                 90.0 - lay.bonding_rotation_deg(k(st))), MZ))

        def coupler(st: State, p=place, t=tips) -> np.ndarray:
            a, b = t(st)
            ang = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
            return p(move(lay.linkage_x_mm + lay.link_thickness_mm + fit.clearance_mm, a[0], a[1]) @ rot_x(ang), MZ)

        add("coupler_link" + sx, "coupler_link", built["coupler_link"], "coupler" + sx, coupler)

        # servos on the cheeks, their horn adapters, and the pins they turn (on the station's own pivots)
        # the bottom inducer servo has the controller's name, servo_inducer_bottom (issue 24)
        inducer_servo = "servo_inducer" + ("_bottom" if sx else "")
        group_of = {inducer_servo: "inducer" + sx}
        for side, _ in station.sides:
            group_of[f"servo_compensation_{side}"] = f"compensation_{side}"
        adapter_inner_x = {}
        for name, group in group_of.items():
            mount = lay.servo_mounts[name]
            py, pz = mount["pivot"]
            if mount["side"] == "right":
                outer, inward = lay.right_cheek_outer_x_mm, -1.0
            else:
                outer, inward = lay.left_cheek_outer_x_mm, 1.0
            bottom_x = outer - inward * (s.tab_height_mm + s.tab_thickness_mm)
            z_axis = np.array([inward, 0.0, 0.0])
            x_axis = np.array([0.0, 1.0, 0.0])
            add(name, None, servo, STATIC, frame_from_columns(x_axis, np.cross(z_axis, x_axis), z_axis, (bottom_x, py, pz)))
            top_x = outer + inward * above_tabs
            turn = AXIS_Z_TO_MINUS_X if inward < 0 else AXIS_Z_TO_X
            add(f"servo_horn_adapter_{name.removeprefix('servo_')}", "servo_horn_adapter",
                built["servo_horn_adapter"], group, move(top_x, py, pz) @ turn)
            adapter_inner_x[name] = top_x + inward * adapter.length_mm
        sy, sz = station.support_pivot
        right_end = adapter_inner_x[inducer_servo] + (adapter.pin_depth_mm - 0.5)
        add("support_pin" + sx, None, vitamins.rod(design, "support_pin" + sx, pin_d, lay.left_cheek_outer_x_mm + 0.5,
                                                   right_end, 0.0, 0.0), "inducer" + sx, move(0, sy, sz))
        by, bz = station.bonding_pivot
        add("bonding_pin" + sx, None, vitamins.rod(design, "bonding_pin" + sx, pin_d, lay.left_cheek_outer_x_mm + 0.5,
                                                   lay.right_cheek_outer_x_mm - 0.5, 0.0, 0.0), "bonding" + sx,
            move(0, by, bz))
        cy, cz = station.compensation_pivot
        (left, _), (right, _) = station.sides
        left_start = adapter_inner_x[f"servo_compensation_{left}"] - (adapter.pin_depth_mm - 0.5)
        add(f"compensation_pin_{left}", None, vitamins.rod(design, f"compensation_pin_{left}", pin_d, left_start,
                                                           -x_t + w / 2 - 0.5, 0.0, 0.0), f"compensation_{left}",
            move(0, cy, cz))
        right_stop = adapter_inner_x[f"servo_compensation_{right}"] + (adapter.pin_depth_mm - 0.5)
        add(f"compensation_pin_{right}", None, vitamins.rod(design, f"compensation_pin_{right}", pin_d,
                                                            x_t - w / 2 + 0.5, right_stop, 0.0, 0.0),
            f"compensation_{right}", move(0, cy, cz))
    # roller shafts
    shaft_d = design.rollers.shaft_diameter_mm
    add("shaft_idler", None, vitamins.rod(design, "shaft_idler", shaft_d, lay.left_cheek_outer_x_mm + 0.5,
                                          lay.right_cheek_outer_x_mm - 0.5, 0.0, zl), STATIC, np.eye(4))
    add("shaft_driven", None, vitamins.rod(design, "shaft_driven", shaft_d,
                                           lay.roller_x0_mm + d.body_length_mm / 2 + 0.5,
                                           lay.right_cheek_outer_x_mm - 0.5, 0.0, zu), STATIC, np.eye(4))
    # the roller motor and its clamp on the left cheek
    add("roller_motor", None, vitamins.roller_motor(design), STATIC,
        frame_from_columns((0, 1, 0), (0, 0, 1), (1, 0, 0), (lay.left_cheek_inner_x_mm, 0.0, zu)))
    add("motor_clamp", "motor_clamp", built["motor_clamp"], STATIC,
        frame_from_columns((0, 1, 0), (0, 0, 1), (1, 0, 0), (lay.left_cheek_outer_x_mm, 0.0, zu)))
    # the tracking marker's mount on the cheeks' top edges (issue 19): its build frame's origin is the marker's
    # centre on the plate's underside
    add("marker_mount", "marker_mount", built["marker_mount"], STATIC, dev.marker_mount.frames()["underside"])
    # the tape guides on the base plate; the lower ones, reflected, hang under the beam across the cheeks' tops
    for station in lay.stations:
        for side, sgn in station.sides:
            add(f"tape_guide_{side}", "tape_guide", built["tape_guide"], STATIC,
                station.place(move(sgn * x_t, station.tape_guide_y_mm + station.offset_y_mm, lay.plate_top_z_mm)))
    return Assembly(dev, inst)
