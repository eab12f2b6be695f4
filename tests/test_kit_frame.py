"""The frame in two pieces (issue 11): they fit every profile's bed, their joints line up, the
check still passes, and their volumes add up to the whole frame's less the joint features."""

import numpy as np
import pytest

from vinedesign.assembly import STATES, assemble, check_assembly, state
from vinedesign.device import derive
from vinedesign.kernel import Kernel, signed_area
from vinedesign.exchange.orient import analyse_pose
from vinedesign.exchange.printer import Printer, profiles
from vinedesign.parts import frame, frame_split, printable


@pytest.fixture(scope="module")
def pieces(reference):
    return frame_split.build_pieces(derive(reference))


@pytest.fixture(scope="module")
def joint(reference):
    return frame_split.frame_joint(derive(reference))


def test_the_whole_frame_does_not_fit_but_each_piece_fits_every_profile(reference, pieces):
    whole = frame.build(derive(reference))
    lo, hi = whole.bounds
    assert not Printer.of(reference).fits(hi - lo)  # 147 x 224 x 83.5 mm on a 220 mm bed
    for name, table in profiles().items():
        p = Printer(name, *(table[k] for k in ("bed_x_mm", "bed_y_mm", "build_height_mm", "nozzle_diameter_mm",
                                                 "layer_height_mm", "filament", "filament_diameter_mm",
                                                 "max_overhang_deg")))
        for piece in pieces.values():
            size = analyse_pose(*piece.arrays(), (0, 0, -1), p.max_overhang_deg, p.layer_height_mm).size_mm
            assert p.fits(size), (name, piece.part, size)


def test_pieces_are_the_frame_less_the_joint_features(reference, pieces, joint):
    whole = frame.build(derive(reference))
    k = Kernel("test", reference.print_fit.chord_error_mm)
    rear_cut, front_cut = frame_split.joint_cutters(k, joint)
    features = rear_cut + front_cut + frame_split._clamp_trap_cutters(derive(reference), k)
    expected = whole.difference(*features, step="joint features").volume
    front, rear = pieces[frame_split.FRONT], pieces[frame_split.REAR]
    assert front.volume + rear.volume == pytest.approx(expected, rel=1e-9)
    assert front.union(rear, step="u").volume == pytest.approx(front.volume + rear.volume, rel=1e-9)  # no overlap
    assert whole.volume - expected > 0  # the features took material away
    lo_f, _ = front.bounds
    _, hi_r = rear.bounds
    assert lo_f[1] == pytest.approx(joint.split_y_mm) and hi_r[1] == pytest.approx(joint.split_y_mm)


def _holes_at_y(solid, y):
    """Holes of the cross-section at y as (k, 2) arrays of world (x, z)."""
    turned = solid.rotate((-90, 0, 0))  # world (x, y, z) -> (x, z, -y): slice at -y, a point (u, v) is world (x, z)
    return [p for p in turned.slice_z(-y) if signed_area(p) < 0]


def test_joint_bores_are_coaxial_within_the_clearance(reference, pieces, joint):
    c = reference.print_fit.clearance_mm
    r = joint.screw_diameter_mm / 2 + c
    for name, y in ((frame_split.REAR, joint.split_y_mm - joint.grip_rear_mm / 2),
                    (frame_split.FRONT, joint.split_y_mm + joint.grip_front_mm / 2)):
        holes = _holes_at_y(pieces[name], y)
        for x, z, _ in joint.screws:
            (h,) = [h for h in holes if np.hypot(*(h.mean(0) - (x, z))) < 2 * r]
            # a teardrop, tip up (issue 24): symmetric about the screw's axis, round below it
            assert abs((h[:, 0].min() + h[:, 0].max()) / 2 - x) < 1e-6 < c  # coaxial in x
            d = np.hypot(*(h - (x, z)).T)
            below = h[:, 1] < z - 1e-9
            rc = d[below].max()
            assert np.all(d[below] >= r - 1e-6) and r <= rc <= r / np.cos(np.pi / 8) + 1e-9
            # every edge of the section stays at least r from the axis: the round bore fits inside
            a, b = h, np.roll(h, -1, axis=0)
            t = np.clip(np.einsum("ij,ij->i", (x, z) - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
            foot = a + (b - a) * t[:, None]
            assert np.hypot(*(foot - (x, z)).T).min() >= r - 1e-6
            tip = h[:, 1].max() - z  # the peak: r_c / sin(PEAK_DEG) above the axis
            assert tip == pytest.approx(rc / np.sin(np.radians(printable.PEAK_DEG)), abs=1e-6)


def test_screws_and_nuts_sit_on_the_bore_axes_and_the_check_passes(reference, joint):
    asm = assemble(reference)
    st = state("standby")
    for i, (x, z, _) in enumerate(joint.screws, start=1):
        for n in (f"frame_screw_{i}", f"frame_nut_{i}"):
            lo, hi = asm.instance(n).posed(st).bounds
            assert (lo[0] + hi[0]) / 2 == pytest.approx(x, abs=1e-6) and (lo[2] + hi[2]) / 2 == pytest.approx(z, abs=1e-6)
        lo, hi = asm.instance(f"frame_screw_{i}").posed(st).bounds
        assert lo[1] < joint.split_y_mm < hi[1]  # each screw crosses the cut
    report = check_assembly(reference, asm)
    assert report.ok and [s.state.name for s in report.states] == [s.name for s in STATES]
    assert not [c for c in report.collisions if "frame" in c.a or "frame" in c.b]


def test_the_cut_clears_the_servos_pins_and_bearings(reference, joint):
    lay = derive(reference).layout
    lo, hi = joint.extent_y_mm  # world y of the joint's features
    y0, y1 = lay.frame_y_mm
    assert y0 < lo < joint.split_y_mm < hi < y1
    for mount in lay.servo_mounts.values():  # the reference's cut clears every feature at any height
        s = reference.servo
        a = mount["pivot"][0] - s.shaft_offset_mm - (s.tab_span_mm - s.body_length_mm) / 2
        b = a + s.tab_span_mm
        assert hi <= a or lo >= b
