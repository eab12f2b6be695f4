"""Geometry of the roller set, against closed-form values."""

import json
import math

import numpy as np
import pytest

from vinedesign.build import build_parts, check_printable, manifest, write_build
from vinedesign.device import derive
from vinedesign.errors import GeometryError
from vinedesign.kernel import Kernel, circumscribed_radius, segments_for, signed_area, to_trimesh
from vinedesign.parts import PARTS, PartSpec, gear, mould, printable, roller, sleeve


def ngon_area(radius: float, n: int) -> float:
    """Area of the regular n-gon inscribed in a circle of ``radius``."""
    return 0.5 * n * radius * radius * math.sin(2 * math.pi / n)


def inner_radius(outline: np.ndarray) -> float:
    """Smallest distance from the axis to an outline's edges (a hole's narrowest radius)."""
    a, b = outline, np.roll(outline, -1, axis=0)
    ab = b - a
    t = np.clip(-(a * ab).sum(1) / (ab * ab).sum(1), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.hypot(closest[:, 0], closest[:, 1]).min())


def hex_area(across_flats: float) -> float:
    return math.sqrt(3.0) / 2.0 * across_flats**2


@pytest.fixture(scope="module")
def built(reference):
    return {b.name: b for b in build_parts(reference)}


# -- rollers ---------------------------------------------------------------------------------
def _body_volume(d: roller.RollerDims, e: float) -> float:
    n = segments_for(d.shoulder_diameter_mm / 2, e)
    rs, rc = d.shoulder_diameter_mm / 2, d.core_diameter_mm / 2
    # the far shoulder's cone (issue 24): a frustum at PEAK_DEG from the axis, 2 mm out over 2.22 mm
    h = (rs - rc) / math.tan(math.radians(printable.PEAK_DEG))
    assert h <= d.shoulder_width_mm
    a_s, a_c, a_h = ngon_area(rs, n), ngon_area(rc, n), ngon_area(rs, n)
    cone = h / 3 * (a_c + a_h + math.sqrt(a_c * a_h))
    return (2 * a_s * d.shoulder_width_mm - a_s * h + cone
            + ngon_area(d.core_diameter_mm / 2, n) * d.seat_length_mm
            + hex_area(d.hub_across_flats_mm) * d.hub_length_mm)


def _bore_area(diameter: float, e: float) -> float:
    r = diameter / 2
    n = segments_for(r, e)
    return ngon_area(circumscribed_radius(r, n), n)


def test_idler_volume_genus_and_bounds(reference, built):
    d, e = derive(reference).roller, reference.print_fit.chord_error_mm
    solid = built[roller.IDLER].solid
    expected = _body_volume(d, e) - _bore_area(d.shaft_bore_diameter_mm, e) * d.total_length_mm
    assert solid.volume == pytest.approx(expected, rel=1e-6)
    assert solid.genus == 1  # the shaft bore goes right through
    lo, hi = solid.bounds
    assert hi[2] - lo[2] == pytest.approx(115 + 2 * 3 + 6)
    assert hi[0] == pytest.approx(d.shoulder_diameter_mm / 2)


def test_driven_roller_has_two_blind_bores(reference, built):
    d, e = derive(reference).roller, reference.print_fit.chord_error_mm
    solid = built[roller.DRIVEN].solid
    assert solid.genus == 0
    # the D-bore, measured on a cross-section inside it
    outlines = solid.slice_z(d.motor_bore_depth_mm / 2)
    holes = [p for p in outlines if signed_area(p) < 0]
    assert len(holes) == 1
    hole = holes[0]
    c = reference.print_fit.clearance_mm
    motor = reference.roller_motor
    # the flat lies (flat - d/2) + clearance from the axis; the round side at least d/2 + clearance
    assert hole[:, 1].max() == pytest.approx(motor.shaft_flat_mm - motor.shaft_diameter_mm / 2 + c, abs=1e-6)
    assert -hole[:, 1].min() >= motor.shaft_diameter_mm / 2 + c - 1e-6
    assert np.hypot(hole[:, 0], hole[:, 1]).max() <= circumscribed_radius(motor.shaft_diameter_mm / 2 + c, 100) + 0.2
    d_area = -signed_area(hole)
    expected = (_body_volume(d, e) - d_area * d.motor_bore_depth_mm
                - _bore_area(d.shaft_bore_diameter_mm, e) * d.driven_shaft_bore_depth_mm)
    assert solid.volume == pytest.approx(expected, rel=1e-6)
    # the shaft bore: its narrowest width is the shaft plus clearance on each side
    top = [p for p in solid.slice_z(d.total_length_mm - 1.0) if signed_area(p) < 0][0]
    apothem = inner_radius(top)
    assert apothem == pytest.approx(reference.rollers.shaft_diameter_mm / 2 + c, abs=1e-6)


def test_roller_frames_follow_the_dims(reference):
    d = derive(reference).roller
    f = d.frames()
    assert f["gear_seat"][2, 3] == pytest.approx(d.body_length_mm)
    assert np.allclose(f["shaft_axis"], np.eye(4))


# -- side gears -----------------------------------------------------------------------------
def test_gear_sizes(reference):
    g = derive(reference).gear
    assert g.pitch_radius_mm == pytest.approx(37.5 / 2)
    assert 2 * g.pitch_radius_mm == pytest.approx(reference.rollers.centre_distance_mm)
    assert g.base_radius_mm == pytest.approx(18.75 * math.cos(math.radians(20)))
    assert g.tip_radius_mm == pytest.approx(18.75 + 1.5)
    assert g.root_radius_mm == pytest.approx(18.75 - 1.875)


def test_gear_outline_has_the_teeth_and_radii(reference):
    g = derive(reference).gear
    pts = gear.gear_outline(g, 0.05)
    rho = np.hypot(pts[:, 0], pts[:, 1])
    assert rho.max() == pytest.approx(g.tip_radius_mm, abs=1e-9)
    assert rho.min() == pytest.approx(g.root_radius_mm, abs=1e-9)
    # count teeth: runs of consecutive vertices on the tip circle
    on_tip = np.isclose(rho, g.tip_radius_mm, atol=1e-9)
    starts = np.count_nonzero(on_tip & ~np.roll(on_tip, 1))
    assert starts == reference.rollers.gear_teeth
    assert signed_area(pts) > 0


def test_gear_flanks_lie_on_the_base_circle_involute(reference):
    """Every flank vertex above the base circle equals the involute built from its parametric form."""
    g = derive(reference).gear
    pts = gear.gear_outline(g, 0.05)
    rb = g.base_radius_mm
    rho = np.hypot(pts[:, 0], pts[:, 1])
    flank = (rho > rb + 1e-6) & (rho < g.tip_radius_mm - 1e-6)
    assert flank.sum() >= 4 * g.teeth
    theta = np.arctan2(pts[:, 1], pts[:, 0])
    pitch = 2 * math.pi / g.teeth
    psi_base = g.pitch_thickness_mm / (2 * g.pitch_radius_mm) + (math.tan(g.pressure_angle_rad) - g.pressure_angle_rad)
    checked = 0
    for p, r, th in zip(pts[flank], rho[flank], theta[flank]):
        k = round(th / pitch)
        centre = k * pitch
        t = math.sqrt((r / rb) ** 2 - 1.0)
        side = 1 if (th - centre + math.pi) % (2 * math.pi) - math.pi < 0 else -1  # +1: clockwise flank
        beta = centre - side * psi_base  # where this flank's involute leaves the base circle
        u = beta + side * t
        # involute unwound from the base circle at beta, in the sense of `side`
        q = rb * np.array([math.cos(u) + t * side * math.sin(u), math.sin(u) - t * side * math.cos(u)])
        assert np.allclose(p, q, atol=1e-9), (p, q)
        checked += 1
    assert checked == flank.sum()


def test_tooth_thickness_at_pitch_circle_includes_backlash(reference):
    g = derive(reference).gear
    psi = float(g.half_thickness_angle(g.pitch_radius_mm))
    thickness = 2 * psi * g.pitch_radius_mm
    assert thickness == pytest.approx(math.pi * 1.5 / 2 - reference.print_fit.clearance_mm / 2)


def test_gear_pair_meshes_at_the_centre_distance_with_backlash(reference, built):
    g = derive(reference).gear
    a = built[gear.PART].solid
    z = g.teeth
    pitch = 360.0 / z
    # turn the second gear so that a tooth gap faces the first gear's tooth 0
    turn = (180.0 - pitch / 2) % pitch
    C = reference.rollers.centre_distance_mm
    b = a.rotate((0, 0, turn)).translate((C, 0, 0))
    gap = a.min_gap(b, 2.0)
    assert 0.0 < gap < reference.print_fit.clearance_mm
    # pushed 0.6 mm closer (backlash shrinks by 2 x 0.6 tan(20 deg) = 0.44 mm > 0.2 mm) they interfere
    closer = a.rotate((0, 0, turn)).translate((C - 0.6, 0, 0))
    overlap = a.intersection(closer, step="pair").volume
    assert overlap > 0.1


def test_gear_bore_fits_the_hub_with_clearance(reference, built):
    solid = built[gear.PART].solid
    hole = [p for p in solid.slice_z(3.0) if signed_area(p) < 0][0]
    af = reference.rollers.hub_hex_across_flats_mm + 2 * reference.print_fit.clearance_mm
    assert -signed_area(hole) == pytest.approx(hex_area(af), rel=1e-9)
    assert solid.genus == 1


# -- sleeve and mould -----------------------------------------------------------------------
def test_sleeve_volume_closed_form(reference, built):
    s, e = derive(reference).sleeve, reference.print_fit.chord_error_mm
    ro, ri = s.outer_diameter_mm / 2, s.inner_diameter_mm / 2
    expected = (ngon_area(ro, segments_for(ro, e)) - ngon_area(ri, segments_for(ri, e))) * s.length_mm
    solid = built[sleeve.PART].solid
    assert solid.volume == pytest.approx(expected, rel=1e-9)
    # and it is the true annulus within the facets' chord error
    true = math.pi * (ro**2 - ri**2) * s.length_mm
    assert abs(solid.volume - true) <= 2 * math.pi * (ro + ri) * e * s.length_mm
    assert solid.genus == 1


def test_mould_cavity_is_the_sleeve(reference, built):
    d = derive(reference).mould
    e = reference.print_fit.chord_error_mm
    cup = built[mould.CUP].solid
    envelope = ngon_area(d.cup_radius_mm, segments_for(d.cup_radius_mm, e)) * d.cup_height_mm
    cavity = envelope - cup.volume
    assert cavity == pytest.approx(built[sleeve.PART].solid.volume, rel=1e-6)
    assert cup.genus == 0


def test_mould_lid_fits_over_the_cup(reference, built):
    d = derive(reference).mould
    lid = built[mould.LID].solid
    assert lid.genus == 2  # pour and vent holes
    skirt_hole = [p for p in lid.slice_z(d.wall_mm + 1.0) if signed_area(p) < 0][0]
    apothem = inner_radius(skirt_hole)
    assert apothem == pytest.approx(d.cup_radius_mm + reference.print_fit.clearance_mm, abs=1e-6)
    cup_outline = built[mould.CUP].solid.slice_z(1.0)[0]
    cup_r = np.hypot(cup_outline[:, 0], cup_outline[:, 1]).max()
    assert apothem - cup_r == pytest.approx(reference.print_fit.clearance_mm, abs=1e-6)


# -- the build --------------------------------------------------------------------------------
def test_every_part_is_printable(built):
    assert [b.name for b in built.values()] == [p.name for p in PARTS]
    for b in built.values():
        assert b.mesh.is_watertight and b.mesh.is_winding_consistent
        assert b.mesh.body_count == 1
        assert b.mesh.volume == pytest.approx(b.solid.volume, rel=1e-9)


def test_build_writes_stl_and_manifest(reference, built, tmp_path):
    import trimesh

    path = write_build(reference, list(built.values()), tmp_path)
    record = json.loads(path.read_text())
    assert record["design_hash"] == reference.hash
    assert record["versions"]["manifold3d"].startswith("3.5")
    by_part = {f["part"]: f for f in record["files"]}
    assert set(by_part) == set(built)
    for name, b in built.items():
        f = by_part[name]
        mesh = trimesh.load(tmp_path / f["file"])
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(f["volume_mm3"], rel=1e-4)  # STL stores float32
        assert np.allclose(mesh.bounds, [f["bounding_box_mm"]["min"], f["bounding_box_mm"]["max"]], atol=1e-3)
        assert len(mesh.faces) == f["triangles"]
    assert not list(tmp_path.glob("*.tmp"))


def test_export_refuses_a_mesh_of_two_bodies(reference):
    k = Kernel("broken_part", 0.05)
    two = k.box((1, 1, 1), step="a").union(k.box((1, 1, 1), step="b").translate((3, 0, 0)), step="both")
    with pytest.raises(GeometryError, match="broken_part.*2 separate bodies"):
        check_printable("broken_part", to_trimesh(two))


def test_failed_build_writes_nothing(reference, tmp_path, monkeypatch, capsys):
    from vinedesign import build as build_module
    from vinedesign.cli import main

    def two_bodies(design):
        k = Kernel("bad_part", 0.05)
        return k.box((1, 1, 1), step="a").union(k.box((1, 1, 1), step="b").translate((3, 0, 0)), step="both")

    monkeypatch.setattr(build_module, "PARTS", PARTS + [PartSpec("bad_part", two_bodies, 1, "test", "two bodies")])
    (tmp_path / "keep.stl").write_bytes(b"previous build")
    code = main(["build", str(reference.source), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 3
    assert "geometry of part 'bad_part' failed at step 'export check'" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.stl"]
    assert (tmp_path / "keep.stl").read_bytes() == b"previous build"


def test_manifest_records_the_design(reference, built):
    record = manifest(reference, list(built.values()))
    assert record["design"]["rollers"]["gear_teeth"] == 25
    assert {f["genus"] for f in record["files"] if f["part"] == roller.IDLER} == {1}
