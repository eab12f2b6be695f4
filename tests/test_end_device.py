"""The complete end-device: placement from frames, fits, motion through the cycle, and the check."""

import io
import json
import math

import numpy as np
import pytest

from vinedesign.assembly import STATES, assemble, check_assembly, state
from vinedesign.assembly.check import measure_tip_lift_mm
from vinedesign.build import assembly_files, build_parts, write_build
from vinedesign.cli import main
from vinedesign.design import read_design
from vinedesign.device import derive
from vinedesign.kernel import signed_area
from vinedesign.model.fold import support_arm_tip_lift_mm
from vinedesign.sizes.frame import servo_pocket_bounds


@pytest.fixture(scope="module")
def asm(reference):
    return assemble(reference)


@pytest.fixture(scope="module")
def report(reference, asm):
    return check_assembly(reference, asm)


def whole_frame(asm):
    """The frame's printed pieces (issue 11), posed and united: the frame less its joint features."""
    from vinedesign.parts.frame_split import PIECES

    front, rear = (asm.instance(p).posed(state("standby")) for p in PIECES)
    return front.union(rear, step="frame pieces")


def cheek_holes(frame, x):
    """Holes of the frame's cross-section at x, as (k, 2) arrays of world (y, z)."""
    rotated = frame.rotate((0, -90, 0))  # world x -> slice axis; a slice point (u, v) is world (y, z) = (v, -u)
    holes = []
    for p in rotated.slice_z(x):
        if signed_area(p) < 0:
            holes.append(np.column_stack([p[:, 1], -p[:, 0]]))
    return holes


def hole_at(holes, y, z):
    """The hole whose outline surrounds the point (y, z)."""
    from matplotlib.path import Path

    found = [h for h in holes if Path(h).contains_point((y, z))]
    assert len(found) == 1, f"{len(found)} holes around ({y}, {z})"
    return found[0]


def centre_and_apothem(hole):
    """Centre and apothem of a bore's section (world (y, z)): a round polygon or a teardrop, tip up
    (issue 24), whose round part has the regular polygon's widest and lowest vertices."""
    lo, hi = hole.min(0), hole.max(0)
    c = np.array([(lo[0] + hi[0]) / 2, lo[1] + (hi[0] - lo[0]) / 2])
    a, b = hole, np.roll(hole, -1, axis=0)
    ab = b - a
    t = np.clip(((c - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
    return c, float(np.hypot(*(a + t[:, None] * ab - c).T).min())


def test_reference_passes_the_check(report):
    assert report.ok, [(c.state, c.a, c.b, c.volume_mm3) for c in report.collisions]
    assert [s.state.name for s in report.states] == [s.name for s in STATES]
    assert report.min_gap_mm > 0


def test_the_expected_contacts_and_nothing_else(report):
    for s in report.states:
        pairs = {frozenset({c.a, c.b}) for c in s.contacts}
        assert frozenset({"rubber_sleeve_upper", "rubber_sleeve_lower"}) in pairs  # the nip preload
        assert not s.collisions


def test_servo_bodies_fit_their_pockets_with_the_clearance(reference, asm, report):
    lay = derive(reference).layout
    frame = whole_frame(asm)
    c = reference.print_fit.clearance_mm
    s = reference.servo
    for name, mount in lay.servo_mounts.items():
        x_mid = (lay.right_cheek_inner_x_mm + lay.cheek_thickness_mm / 2 if mount["side"] == "right"
                 else lay.left_cheek_inner_x_mm - lay.cheek_thickness_mm / 2)
        hole = hole_at(cheek_holes(frame, x_mid), *mount["pivot"])
        (y0, z0), (y1, z1) = hole.min(0), hole.max(0)
        assert y1 - y0 == pytest.approx(s.body_length_mm + 2 * c, abs=1e-6)
        assert z1 - z0 == pytest.approx(s.body_width_mm + 2 * c, abs=1e-6)
        assert (y0, y1, z0, z1) == pytest.approx(servo_pocket_bounds(reference, mount["pivot"]), abs=1e-6)
        # the posed servo body sits in it without touching the walls, its tabs on the cheek
        servo = asm.instance(name).posed(state("standby"))
        lo, hi = servo.bounds
        assert lo[1] - y0 == pytest.approx(c, abs=1e-6) or lo[1] < y0  # tabs overhang in y
        assert z1 - hi[2] == pytest.approx(c, abs=1e-6) and lo[2] - z0 == pytest.approx(c, abs=1e-6)
    assert not [col for col in report.collisions if col.a.startswith("servo") or col.b.startswith("servo")]


def test_bearing_seats_lie_on_the_roller_axes(reference, asm):
    lay = derive(reference).layout
    frame = whole_frame(asm)
    c = reference.print_fit.clearance_mm
    seat_x = lay.right_cheek_inner_x_mm + reference.frame.bearing_width_mm / 2
    bore_x = lay.right_cheek_inner_x_mm + reference.frame.bearing_width_mm + 1.0
    for roller in ("roller_driven", "roller_idler"):
        inst = asm.instance(roller)
        placement = inst.placement(state("standby"))
        origin, direction = placement[:3, 3], placement[:3, 2]
        assert np.allclose(direction, [1, 0, 0])  # the roller's shaft axis runs along x
        seat = hole_at(cheek_holes(frame, seat_x), origin[1], origin[2])
        centre, apothem = centre_and_apothem(seat)
        assert centre == pytest.approx(origin[1:], abs=1e-6)
        assert apothem == pytest.approx(reference.frame.bearing_outer_diameter_mm / 2 + c, abs=1e-6)
        bore = hole_at(cheek_holes(frame, bore_x), origin[1], origin[2])
        centre, apothem = centre_and_apothem(bore)
        assert centre == pytest.approx(origin[1:], abs=1e-6)
        assert apothem == pytest.approx(reference.rollers.shaft_diameter_mm / 2 + c, abs=1e-6)


def test_arm_pivots_are_coaxial_with_their_frame_bores(reference, asm):
    lay = derive(reference).layout
    frame = whole_frame(asm)
    left_x = lay.left_cheek_inner_x_mm - lay.cheek_thickness_mm / 2
    right_x = lay.right_cheek_inner_x_mm + lay.cheek_thickness_mm / 2
    pin_r = reference.frame.fastener_diameter_mm / 2 + reference.print_fit.clearance_mm
    for arm, xs in (("support_arm_left", [left_x]), ("bonding_arm_left", [left_x, right_x])):
        for st in STATES:
            pivot = asm.instance(arm).placement(st)[:3, 3]  # the arm's pivot frame in the world
            for x in xs:
                centre, apothem = centre_and_apothem(hole_at(cheek_holes(frame, x), pivot[1], pivot[2]))
                assert centre == pytest.approx(pivot[1:], abs=1e-6)
                assert apothem == pytest.approx(pin_r, abs=1e-6)


def test_support_and_bonding_arms_turn_opposite_ways_and_both_press(reference, asm):
    lay = derive(reference).layout
    strokes = np.linspace(0, 1, 11)
    support = np.array([lay.support_arm_angle_deg(s) for s in strokes])
    bonding = np.array([lay.bonding_arm_angle_deg(s) for s in strokes])
    assert np.all(np.diff(support) > 0)  # counter-clockwise seen from +x
    assert np.all(np.diff(bonding) < 0)  # clockwise
    assert support[-1] - support[0] == pytest.approx(reference.wrinkle_inducer.rotation_deg)
    assert bonding[0] - bonding[-1] == pytest.approx(lay.bonding_stroke_deg, abs=1e-9)
    # equal cranks: the bonding arm turns about as far as the support arms (exactly so for small angles)
    assert lay.bonding_stroke_deg == pytest.approx(reference.wrinkle_inducer.rotation_deg, rel=0.05)
    # measured on the posed meshes: the support tips rise and the bonding pad rises to the nip plane
    arm = asm.instance("bonding_arm_left")
    hub = derive(reference).bonding_arm.hub_radius_mm
    pad_top = []
    for s in strokes:
        st = type(STATES[0])("probe", float(s), False, False, "")
        pad_top.append(measure_tip_lift_mm(arm.posed(st), lay.bonding_pivot, hub))  # highest point beyond the hub
    assert np.all(np.diff(pad_top) > 0)
    assert pad_top[-1] == pytest.approx(0.0, abs=1e-6)


def test_tip_lift_on_the_mesh_matches_the_model(reference):
    """Across the parameter range, within 0.1 mm (issue 4's cross-check)."""
    cases = [(70, 15, 0, 0), (50, 25, 0, 0), (90, 8, 2, 0), (60, 20, -1, 5), (110, 30, 0, -10), (40, 45, 3, 0)]
    for length, rot, pz, rest in cases:
        # the mesh against the model, on the design layer: some of these arms the loader now refuses
        # for reaching the bonding arms, which does not change the lift measured on the arm's mesh
        d = read_design(reference.source).with_values({"wrinkle_inducer.support_arm_length_mm": length,
                                   "wrinkle_inducer.rotation_deg": rot,
                                   "wrinkle_inducer.pivot_z_mm": pz, "wrinkle_inducer.rest_angle_deg": rest,
                                   "wrinkle_inducer.pivot_y_mm": -length - 35,
                                   # the compensation arms kept upstream of the support arms' hubs
                                   "compensation_arm.pivot_y_mm": -length - 95})
        asm = assemble(d)
        lay = derive(d).layout
        arm = asm.instance("support_arm_right").posed(state("induced_right"))
        measured = measure_tip_lift_mm(arm, lay.support_pivot, derive(d).support_arm.hub_radius_mm)
        model = float(support_arm_tip_lift_mm(length, pz, rest, rot))
        assert abs(measured - model) < 0.1, (length, rot, pz, rest, measured, model)


def test_check_reports_the_fold_lift(reference, report):
    assert report.tip_lift_mm == pytest.approx(float(support_arm_tip_lift_mm(70, 0, 0, 15)), abs=1e-6)
    assert report.states[0].tip_lift_mm == pytest.approx(0.0, abs=1e-6)


def test_arms_that_hit_the_rollers_are_refused_and_the_mesh_check_agrees(reference_path, capsys):
    """The loader refuses the design (its rule names the key); the mesh check, run on the design
    without the cross-field rules, finds the same arms in the rollers."""
    code = main(["check", str(reference_path), "--set", "wrinkle_inducer.support_arm_length_mm=96"])
    err = capsys.readouterr().err
    assert code == 2 and "wrinkle_inducer.pivot_y_mm" in err and "runs" in err and "into a roller" in err
    unchecked = read_design(reference_path, ["wrinkle_inducer.support_arm_length_mm=96"])
    report = check_assembly(unchecked)
    assert any("support_arm" in c.a + c.b and ("roller" in c.a + c.b or "rubber_sleeve" in c.a + c.b)
               for c in report.collisions), report.collisions


def test_check_json(reference_path, capsys):
    assert main(["check", str(reference_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True
    assert out["support_arm_tip_lift_mm"] == pytest.approx(out["predicted_support_arm_tip_lift_mm"], abs=0.1)
    assert {s["state"] for s in out["states"]} == {s.name for s in STATES}


def test_build_writes_the_assembly_and_its_picture(reference, tmp_path):
    import trimesh

    built = build_parts(reference)
    files = assembly_files(reference, built)
    path = write_build(reference, built, tmp_path, files)
    record = json.loads(path.read_text())
    assert record["assembly"] == ["assembly.3mf", "assembly.png"]
    scene = trimesh.load(tmp_path / "assembly.3mf")
    names = set(scene.graph.nodes_geometry)
    assert {"frame_front", "frame_rear", "support_arm_left", "support_arm_right", "bonding_arm_left", "side_gear_upper",
            "servo_inducer", "roller_motor", "compensation_arm_right"} <= names
    png = (tmp_path / "assembly.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    from PIL import Image

    w, h = Image.open(io.BytesIO(png)).size
    assert w > h > 400
    # the placed frame in the 3MF sits where the layout says
    lo = np.min([scene.geometry[scene.graph[p][1]].bounds[0] for p in ("frame_front", "frame_rear")], axis=0)
    hi = np.max([scene.geometry[scene.graph[p][1]].bounds[1] for p in ("frame_front", "frame_rear")], axis=0)
    lay = derive(reference).layout
    assert lo[0] == pytest.approx(lay.left_cheek_outer_x_mm, abs=1e-3)
    assert hi[0] == pytest.approx(lay.right_cheek_outer_x_mm, abs=1e-3)
    assert math.isfinite(lay.bonding_crank_mm)
