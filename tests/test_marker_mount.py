"""The tracking marker's mount (issue 19): its sizes against closed forms, the mesh, where the placed
pocket floor is (the height and offset the device states, measured on the assembly), the check, the
kit's lines and step, and the messages of the new rules and keys."""

import math

import numpy as np
import pytest

from conftest import ROOT, cli_json
from vinedesign.assembly import assemble, check_assembly, state
from vinedesign.design import read_design
from vinedesign.device import derive, design_from_dict, load_design
from vinedesign.device.rules import marker_mount_pilots_clear_the_cheek_bores
from vinedesign.errors import DesignError
from vinedesign.kernel import Kernel, circumscribed_radius, signed_area, to_trimesh
from vinedesign.kit import bom, instructions
from vinedesign.exchange.orient import analyse_pose, PRINT_DOWN
from vinedesign.parts import marker_mount
from vinedesign.sizes.frame_split import SCREW_LENGTHS_MM, frame_joint

FOUR_TAPE = ROOT / "parts" / "four-tape.toml"


@pytest.fixture(scope="module")
def dev(reference):
    return derive(reference)


@pytest.fixture(scope="module")
def solid(dev):
    return marker_mount.build(dev)


@pytest.fixture(scope="module")
def asm(reference):
    return assemble(reference)


def test_dims_are_the_closed_forms(reference, dev):
    m, lay = dev.marker_mount, dev.layout
    c, fr, t = reference.print_fit.clearance_mm, reference.frame, reference.tracking
    wall = max(fr.wall_mm, 2 * reference.print_fit.min_wall_mm)
    assert m.pocket_side_mm == pytest.approx(t.marker_size_mm + 2 * c) == pytest.approx(100.4)
    assert m.plate_thickness_mm == pytest.approx(wall + t.pocket_depth_mm)
    # the stack-up: cheeks' top edge + plate - pocket = floor; the table under the base plate (it reaches
    # lower than the inflated body's underside, -L / pi, on the reference)
    z0, z1 = lay.frame_z_mm
    assert z0 < -reference.tube.flat_width_mm / math.pi
    assert m.floor_z_mm == pytest.approx(z1 + wall + t.pocket_depth_mm - t.pocket_depth_mm)
    assert m.marker_height_mm == pytest.approx(z1 + wall - z0) == pytest.approx(40.75 + 3.0 + 42.75)
    # the plate's downstream edge flush with the frame's end; the marker centred in it
    length = t.marker_size_mm + 2 * c + 2 * wall
    assert m.marker_offset_mm == pytest.approx(lay.frame_y_mm[1] - length / 2) == pytest.approx(22.0 - 53.2)
    # screws: in each cheek's middle, M3 tap drill 2.5 mm, a stock length with two diameters of thread
    assert m.screw_x_mm == pytest.approx(((lay.left_cheek_outer_x_mm + lay.left_cheek_inner_x_mm) / 2,
                                          (lay.right_cheek_outer_x_mm + lay.right_cheek_inner_x_mm) / 2))
    assert 2 * m.pilot_radius_mm == pytest.approx(2.5)
    need = m.plate_thickness_mm + 2 * fr.fastener_diameter_mm
    assert m.screw_length_mm == min(L for L in SCREW_LENGTHS_MM if L >= need)
    assert m.pilot_depth_mm == pytest.approx(m.screw_length_mm - m.plate_thickness_mm + 1.0)


def test_a_body_lying_on_the_table_sets_the_table_when_the_frame_is_shallower(reference):
    # a wider tube: its inflated underside (-L / pi) is below the base plate, so the body carries the device
    d = design_from_dict({**reference.as_dict(), "tube": {**reference.section("tube"), "flat_width_mm": 150.0},
                          "rollers": {**reference.section("rollers"), "length_mm": 160.0}})
    m, lay = derive(d).marker_mount, derive(d).layout
    assert m.table_z_mm == pytest.approx(min(-150.0 / math.pi, lay.frame_z_mm[0]))
    assert m.table_z_mm == pytest.approx(-150.0 / math.pi)  # -47.75 mm, below the plate's -42.75 mm
    assert m.marker_height_mm == pytest.approx(m.floor_z_mm + 150.0 / math.pi)


def test_dims_take_arrays(reference):
    from vinedesign.device import derive_arrays

    sizes = np.array([40.0, 100.0, 120.0])
    m = derive_arrays({"tracking.marker_size_mm": sizes}, reference).marker_mount
    assert np.allclose(m.pocket_side_mm, sizes + 0.4)
    assert np.allclose(m.marker_offset_mm, 22.0 - (sizes + 0.4 + 6.0) / 2)


def test_mesh_is_one_closed_body_of_the_closed_form_volume(dev, solid):
    m = dev.marker_mount
    mesh = to_trimesh(solid)
    assert solid.bodies == 1 and mesh.is_watertight and solid.genus == 4  # four screw holes
    (x0, x1), (y0, y1) = m.plate_x_mm, m.plate_y_mm
    n = Kernel("t", dev.chord_error_mm).segments(m.hole_radius_mm)
    rc = circumscribed_radius(m.hole_radius_mm, n)
    hole = 0.5 * n * rc ** 2 * math.sin(2 * math.pi / n)
    expect = (x1 - x0) * (y1 - y0) * m.plate_thickness_mm - m.pocket_side_mm ** 2 * m.pocket_depth_mm \
        - 4 * hole * m.plate_thickness_mm
    assert solid.volume == pytest.approx(expect, rel=1e-9)
    lo, hi = solid.bounds
    assert np.allclose(hi - lo, (x1 - x0, y1 - y0, m.plate_thickness_mm))


def test_prints_flat_without_supports(reference, solid):
    verts, faces = solid.arrays()
    a = analyse_pose(verts, faces, PRINT_DOWN["marker_mount"], reference.printer.max_overhang_deg,
                     reference.printer.layer_height_mm)
    assert not a.needs_supports and a.size_mm[2] == pytest.approx(dev_thickness(reference))
    assert a.size_mm[0] <= reference.printer.bed_x_mm and a.size_mm[1] <= reference.printer.bed_y_mm


def dev_thickness(design):
    return derive(design).marker_mount.plate_thickness_mm


def _pocket_on_the_placed_mesh(posed, m):
    """(floor z, centre (x, y), side) of the pocket, measured on the posed mesh: the floor is the one
    upward face level inside the pocket's footprint; its outline is the largest hole of the section
    half-way up the pocket."""
    mesh = to_trimesh(posed)
    up = mesh.face_normals[:, 2] > 0.999
    tri = mesh.triangles[up]  # (k, 3, 3)
    h = m.pocket_side_mm / 2 + 1e-6
    inside = (np.abs(tri[:, :, 0]) <= h).all(1) & (np.abs(tri[:, :, 1] - m.centre_y_mm) <= h).all(1)
    floor = np.unique(np.round(tri[inside][:, :, 2], 6))
    assert len(floor) == 1
    holes = [p for p in posed.slice_z(float(floor[0]) + m.pocket_depth_mm / 2) if signed_area(p) < 0]
    big = max(holes, key=lambda p: abs(signed_area(p)))
    lo, hi = big.min(0), big.max(0)
    return float(floor[0]), (lo + hi) / 2, hi - lo


def test_placed_marker_centre_is_the_stated_height_and_offset(reference, dev, asm):
    m = dev.marker_mount
    posed = asm.posed(state("standby"))
    floor, centre, side = _pocket_on_the_placed_mesh(posed["marker_mount"], m)
    # the table: the lowest of the frame's underside (measured) and the inflated body's (-L / pi)
    frame_lo = min(float(posed[p].bounds[0][2]) for p in ("frame_front", "frame_rear"))
    table = min(frame_lo, -reference.tube.flat_width_mm / math.pi)
    # the nip line: midway between the rollers' axes, measured on the rollers' meshes
    nip_y = np.mean([np.mean(np.asarray(posed[r].bounds)[:, 1]) for r in ("roller_driven", "roller_idler")])
    assert floor - table == pytest.approx(m.marker_height_mm, abs=1e-4)
    assert centre[1] - nip_y == pytest.approx(m.marker_offset_mm, abs=1e-4)
    assert centre[0] == pytest.approx(0.0, abs=1e-4)  # on the tube's centre line
    assert np.allclose(side, m.pocket_side_mm, atol=1e-4)
    frame = m.frames()["marker_centre"]
    assert np.allclose(frame[:3, 3], (centre[0], centre[1], floor), atol=1e-4)
    assert np.allclose(frame[:3, 0], (0, 1, 0)) and np.allclose(frame[:3, 2], (0, 0, 1))  # +x: growth, z up
    # and it rests on the cheeks' top edges
    assert float(posed["marker_mount"].bounds[0][2]) == pytest.approx(
        max(float(posed[p].bounds[1][2]) for p in ("frame_front", "frame_rear")))


def test_pilot_holes_in_the_cheeks_under_the_plate_holes(dev, asm):
    m = dev.marker_mount
    posed = asm.posed(state("standby"))
    z = m.underside_z_mm - m.pilot_depth_mm / 2
    found = set()
    for piece in ("frame_front", "frame_rear"):
        for p in posed[piece].slice_z(z):
            if signed_area(p) < 0 and len(p) >= 8:
                c = (p.min(0) + p.max(0)) / 2
                half = float((p.max(0) - p.min(0))[0]) / 2  # a circumscribing polygon's: r .. r / cos(pi / 8)
                if m.pilot_radius_mm - 1e-6 <= half <= m.pilot_radius_mm / math.cos(math.pi / 8):
                    found.add((round(float(c[0]), 3), round(float(c[1]), 3)))
    want = {(round(float(x), 3), round(float(y), 3)) for x, y in marker_mount.screw_points(m)}
    assert want <= found
    # the frame joint keeps clear of them
    j = frame_joint(dev)
    lo, hi = j.extent_y_mm
    for y in m.screw_y_mm:
        assert y + m.pilot_radius_mm < j.split_y_mm + lo or y - m.pilot_radius_mm > j.split_y_mm + hi


@pytest.mark.parametrize("path", [None, FOUR_TAPE], ids=["reference", "four-tape"])
def test_check_finds_no_collision_with_the_mount(path, reference):
    design = reference if path is None else load_design(path)
    a = assemble(design)
    report = check_assembly(design, a)
    assert report.ok, [(c.state, c.a, c.b, c.volume_mm3) for c in report.collisions]
    assert "marker_mount" in {i.name for i in a.instances}


def test_bom_has_the_mount_screws_and_the_marker_sheet(reference, asm):
    m = derive(reference).marker_mount
    bought = bom.bought_parts(reference, asm)
    sheet = [b for b in bought if "marker sheet" in b.item]
    assert len(sheet) == 1 and "vinedesign track --sheet markers.pdf" in sheet[0].item
    assert sheet[0].key == {"marker_id": 10, "marker_size_mm": 100.0}
    (screws,) = [b for b in bought if b.key.get("joint") == "marker mount"]
    assert screws.quantity == 4 and f"x {m.screw_length_mm:g}" in screws.item
    assert sorted({round(h.radius_mm, 3) for h in screws.holes}) == [m.pilot_radius_mm, m.hole_radius_mm]


def test_instructions_step_glues_the_marker_toward_the_nip(asm):
    (step,) = [s for s in instructions.steps(asm) if "marker_mount" in s.parts]
    for words in ("100 %", "scale bar", "+x toward the nip", "glue"):
        assert words in step.text
    assert step.joints == ("marker mount",) and step.extra == ("tracking",)


def test_predict_states_the_two_numbers(reference_path, dev):
    out = cli_json(["predict", str(reference_path), "--json"])
    assert out["marker_mount"]["marker_height_mm"] == pytest.approx(dev.marker_mount.marker_height_mm, abs=1e-3)
    assert out["marker_mount"]["marker_offset_mm"] == pytest.approx(dev.marker_mount.marker_offset_mm, abs=1e-3)


def _problems(raw):
    with pytest.raises(DesignError) as err:
        design_from_dict(raw, "bad.toml")
    return {p.key: str(p) for p in err.value.problems}


@pytest.mark.parametrize("key, value, fragments", [
    ("tracking.marker_size_mm", 10.0, ["out of range", "a number in [20, 500]"]),
    ("tracking.marker_id", 50, ["out of range", "an integer in [0, 49]"]),
    ("tracking.marker_id", 2.5, ["must be a whole number"]),
    ("tracking.pocket_depth_mm", 0.0, ["out of range", "a number in [0.2, 5]"]),
    ("tracking.marker_size_mm", 125.0, ["= 125.0", "must fit between the mount's screw heads",
                                        "tracking.marker_size_mm <= 121.2"]),
])
def test_bad_tracking_values_get_a_message(reference_raw, key, value, fragments):
    section, name = key.split(".")
    reference_raw[section][name] = value
    problems = _problems(reference_raw)
    assert key in problems, problems
    for f in fragments:
        assert f in problems[key], problems[key]
    assert "valid:" in problems[key]


def test_arms_reaching_into_the_mount_are_refused(reference_raw):
    reference_raw["wrinkle_inducer"]["rest_angle_deg"] = 30.0  # tips at 70 sin 45 deg = 49.5 mm > 40.55 mm
    problems = _problems(reference_raw)
    msg = problems["wrinkle_inducer.support_arm_length_mm"]
    assert "reaches z = 49.4975 mm, into the marker mount" in msg and "40.55 mm" in msg


def test_pilot_holes_over_a_servo_pocket_are_refused(reference):
    # the compensation servos moved under the mount's centre-line screws: their pockets' tops (36.3 mm) are
    # less than a wall under the pilot holes' ends (33.75 mm); no other rule refuses this design
    ov = {"compensation_arm.pivot_y_mm": -31.2, "compensation_arm.pivot_z_mm": 30.0}
    with pytest.raises(DesignError) as err:
        reference.with_values(ov)
    assert {p.key for p in err.value.problems} == {"frame.fastener_diameter_mm"}
    assert "pilot holes down to z = 33.75 mm" in str(err.value) and "z = 36.3 mm" in str(err.value)
    (f,) = marker_mount_pilots_clear_the_cheek_bores(derive(read_design(None, ov)))
    assert bool(f.bad)


def test_the_mount_has_its_own_colour_and_page_kind():
    from vinedesign.assembly.export import COLOURS, colour_of
    from vinedesign.web.engine import _kind

    assert colour_of("marker_mount", "marker_mount") == COLOURS["marker_mount"]
    assert list(COLOURS.values()).count(COLOURS["marker_mount"]) == 1
    assert _kind("marker_mount", "marker_mount") == "marker mount"


def test_the_build_manifest_states_the_two_numbers(reference, dev):
    from vinedesign.build import manifest

    record = manifest(reference, [])
    assert record["marker_mount"] == dev.marker_mount.stated()
    assert set(record["marker_mount"]) >= {"marker_height_mm", "marker_offset_mm", "marker_size_mm", "marker_id"}
