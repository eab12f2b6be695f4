"""Print frames (issue 11): every part in its best axis pose, contact and overhang on closed forms,
the support-arm hub flush with its flat face, STL files written in their print pose."""

import numpy as np
import pytest

from vinedesign.build import build_parts
from vinedesign.device import derive, load_design
from vinedesign.exchange import orient
from vinedesign.kernel import Kernel
from vinedesign.exchange.orient import AXES, PRINT_DOWN, analyse, analyse_pose, pose_matrix, rotation_down
from vinedesign.parts import fit_coupon, printable


@pytest.fixture(scope="module")
def solids(reference):
    out = {b.name: b.solid for b in build_parts(reference)}
    out[fit_coupon.PART] = fit_coupon.build(reference)
    out[fit_coupon.KEY] = fit_coupon.build_key(reference)
    return out


@pytest.mark.parametrize("down", AXES)
def test_rotation_down_is_a_proper_rotation_onto_minus_z(down):
    r = rotation_down(down)[:3, :3]
    assert np.allclose(r @ np.array(down, float), [0, 0, -1])
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)


def test_every_printed_part_declares_a_print_frame(solids):
    assert set(solids) - {fit_coupon.KEY} <= set(PRINT_DOWN) | {fit_coupon.KEY}
    assert set(PRINT_DOWN) >= set(solids) - {fit_coupon.KEY}


def test_the_declared_pose_is_the_best_axis_pose(reference, solids):
    """No supports if some pose needs none, then the most bed contact: no other axis pose beats the declared one."""
    lim, layer = reference.printer.max_overhang_deg, reference.printer.layer_height_mm
    for name, s in solids.items():
        v, f = s.arrays()
        down = PRINT_DOWN.get(name, (0, 0, -1))
        mine = analyse_pose(v, f, down, lim, layer)
        for ax in AXES:
            other = analyse_pose(v, f, ax, lim, layer)
            assert (mine.needs_supports, -round(mine.contact_mm2, 3)) <= \
                (other.needs_supports, -round(other.contact_mm2, 3)), (name, ax)


def test_no_part_needs_supports_but_the_four_tape_beam(reference, reference_path, solids):
    """Issue 24: the rollers' far shoulder is a cone, the frame's horizontal bores teardrops, its slots peaked."""
    lim, layer = reference.printer.max_overhang_deg, reference.printer.layer_height_mm
    need = {n: round(a.support_mm2, 1) for n, s in solids.items()
            if (a := analyse_pose(*s.arrays(), PRINT_DOWN.get(n, (0, 0, -1)), lim, layer)).needs_supports}
    assert need == {}
    four = load_design(reference_path.parent / "four-tape.toml")
    need = {b.name: analyse_pose(*b.solid.arrays(), PRINT_DOWN.get(b.name, (0, 0, -1)), lim, layer)
            for b in build_parts(four)}
    need = {n: a for n, a in need.items() if a.needs_supports}
    # only the four-tape frame's rear piece: the beam across the cheeks' tops is a bridge longer than
    # MAX_BRIDGE_MM, its underside (less the lower tape guides' holes) the whole support area
    assert set(need) == {"frame_rear"}
    lay = derive(four).layout
    g = derive(four).tape_guide
    beam_y = g.foot_depth_mm / 2 + four.frame.wall_mm + derive(four).layout.stations[1].tape_guide_y_mm \
        - lay.frame_y_mm[0]
    span = lay.right_cheek_inner_x_mm - lay.left_cheek_inner_x_mm
    assert span > orient.MAX_BRIDGE_MM
    holes = 4 * np.pi * g.hole_radius_mm ** 2
    assert need["frame_rear"].support_mm2 == pytest.approx(span * beam_y - holes, rel=0.02)


def test_a_teardrop_bore_needs_no_support_where_a_round_one_does():
    k = Kernel("test", 0.02)
    r = 3.0
    n = k.segments(r)
    out = printable.teardrop_outline(r, n)
    rc = r / np.cos(np.pi / n)
    # every edge is at least r from the centre (the round bore fits), the tip at rc / sin(peak)
    a, b = out, np.roll(out, -1, axis=0)
    t = np.clip(np.einsum("ij,ij->i", -a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    assert np.hypot(*(a + (b - a) * t[:, None]).T).min() >= r - 1e-9
    assert out[:, 1].max() == pytest.approx(rc / np.sin(np.radians(printable.PEAK_DEG)))
    assert out[:, 1].min() == pytest.approx(-rc) and out[:, 0].max() == pytest.approx(rc)
    # the flanks: from the tip to the tangent points, at PEAK_DEG from the vertical
    tip = int(np.argmax(out[:, 1]))
    for j in (tip - 1, (tip + 1) % len(out)):
        d = out[j] - out[tip]
        assert np.degrees(np.arctan2(abs(d[0]), abs(d[1]))) == pytest.approx(printable.PEAK_DEG)
    block = _box(k, (20, 10, 20), (-10, 0, 0))
    round_bore = k.hole(r, 12.0, step="bore").rotate((-90, 0, 0)).translate((0, -1.0, 10.0))
    tear = printable.teardrop_hole(k, r, "y", -1.0, 11.0, (0.0, 10.0), "bore")
    assert analyse(*block.difference(round_bore, step="round").arrays(), 45.0, 0.2).needs_supports
    assert not analyse(*block.difference(tear, step="tear").arrays(), 45.0, 0.2).needs_supports
    # a slot open on one side: a flat ceiling needs support, a peaked one none; same width and height
    flat = block.difference(_box(k, (12, 4, 6), (-1, 3, 4)), step="flat")
    peak = block.difference(printable.peaked_box(k, (-1, 3, 4), (11, 7, 10), "x", "peaked"), step="peaked")
    assert analyse(*flat.arrays(), 45.0, 0.2).needs_supports and not analyse(*peak.arrays(), 45.0, 0.2).needs_supports
    rise = 2.0 / np.tan(np.radians(printable.PEAK_DEG))
    assert flat.volume - peak.volume == pytest.approx(0.5 * 4 * rise * 11, rel=1e-9)  # the roof, inside the block


def _box(k, size, at=(0, 0, 0)):
    return k.box(size, step="box").translate(at)


def test_contact_and_overhang_of_closed_forms():
    k = Kernel("test", 0.05)
    # a plain box: all bottom in contact, nothing overhangs
    v, f = _box(k, (10, 20, 30)).arrays()
    a = analyse(v, f, 45.0, 0.2)
    assert a.contact_mm2 == pytest.approx(200.0) and a.overhang_mm2 == 0.0
    # a T: 10 x 10 stem, 30 x 10 cap from z = 10: two 10 x 10 ledges held on one side need support
    t = _box(k, (10, 10, 10), (10, 0, 0)).union(_box(k, (30, 10, 2), (0, 0, 10)), step="T")
    a = analyse(*t.arrays(), 45.0, 0.2)
    assert a.contact_mm2 == pytest.approx(100.0)
    assert a.overhang_mm2 == pytest.approx(200.0) and a.bridge_mm2 == 0.0 and a.needs_supports
    # an arch: a 20 mm gap under a 40 x 10 x 3 top, held at both ends -> a bridge, no support
    arch = _box(k, (10, 10, 10)).union(_box(k, (10, 10, 10), (30, 0, 0)), _box(k, (40, 10, 3), (0, 0, 10)),
                                       step="arch")
    a = analyse(*arch.arrays(), 45.0, 0.2)
    assert a.contact_mm2 == pytest.approx(200.0)
    assert a.overhang_mm2 == pytest.approx(200.0) and a.bridge_mm2 == pytest.approx(200.0)
    assert not a.needs_supports
    # a 30 deg chamfer (60 deg from vertical) overhangs at a 45 deg limit, not at a 65 deg one
    wedge = k.extrude([np.array([[0, 0], [10, 0], [10 + 10 * np.tan(np.radians(60)), 10], [0, 10]])], 10,
                      step="wedge").rotate((90, 0, 0))
    v, f = wedge.arrays()
    m = pose_matrix((0, 0, -1), v)
    v = v @ m[:3, :3].T + m[:3, 3]
    slope = 10 / np.cos(np.radians(60)) * 10
    assert analyse(v, f, 45.0, 0.2).overhang_mm2 == pytest.approx(slope, rel=1e-6)
    assert analyse(v, f, 65.0, 0.2).overhang_mm2 == 0.0


def test_support_arm_hub_is_flush_with_its_flat_face(reference, solids):
    wi = reference.wrinkle_inducer
    lo, hi = solids["support_arm"].bounds
    assert lo[2] == pytest.approx(-wi.support_arm_thickness_mm, abs=1e-9)  # was 0.2 mm below it
    # the flat underside is one face of the full bar width and length (plus the hub's flat)
    v, f = solids["support_arm"].arrays()
    a = analyse_pose(v, f, (0, 0, -1), 45.0, 0.2)
    assert a.contact_mm2 > wi.support_arm_width_mm * wi.support_arm_length_mm
    lo, hi = solids["compensation_arm"].bounds
    assert hi[2] == pytest.approx(reference.compensation_arm.thickness_mm, abs=1e-9)


def test_stl_files_are_written_in_their_print_pose(reference, tmp_path):
    import trimesh

    from vinedesign.build import write_build

    built = build_parts(reference)
    write_build(reference, built, tmp_path)
    arm = trimesh.load(tmp_path / "support_arm.stl")
    lo, hi = arm.bounds
    # on its side: the arm's width is the print height, the bar stands on z = 0 centred on x = y = 0
    assert lo[2] == pytest.approx(0.0, abs=1e-4)
    assert hi[2] == pytest.approx(reference.wrinkle_inducer.support_arm_width_mm, abs=1e-4)
    assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-4)
    clamp = trimesh.load(tmp_path / "motor_clamp.stl")  # upside down against its build frame: flange on the bed
    z0 = clamp.vertices[:, 2] < 1e-4
    assert clamp.area_faces[np.all(z0[clamp.faces], axis=1)].sum() > 400
