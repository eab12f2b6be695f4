"""The bill of materials against the assembly (issue 11): every bought part in assembly.3mf and
every bearing seat, pin and shaft bore and fastener hole found in the meshes has a BOM line of
matching size and count."""

import csv
import io

import numpy as np
import pytest

from vinedesign.assembly import assemble, state
from vinedesign.device import derive
from vinedesign.assembly.export import assembly_3mf
from vinedesign.kit import bom
from vinedesign.exchange.printer import Printer
from vinedesign.exchange.threemf import read_items
from vinedesign.parts import PARTS, printable


@pytest.fixture(scope="module")
def asm(reference):
    return assemble(reference)


@pytest.fixture(scope="module")
def bought(reference, asm):
    return bom.bought_parts(reference, asm)


def round_holes(solid, axis, at):
    """Round holes of the section of ``solid`` normal to ``axis`` at ``at``: {(a, b, radius)} in world
    coordinates (a, b) = (y, z), (x, z) or (x, y). A hole is round when it is a regular polygon of 8
    or more sides (its farthest vertex within 1 / cos(pi / 8) of its apothem; a square's is sqrt 2);
    its radius is the apothem: the kernel's holes circumscribe their circle."""
    if axis == "x":
        turned, plane, to_world = solid.rotate((0, -90, 0)), at, lambda p: np.column_stack([p[:, 1], -p[:, 0]])
    elif axis == "y":
        turned, plane, to_world = solid.rotate((-90, 0, 0)), -at, lambda p: p
    else:
        turned, plane, to_world = solid, at, lambda p: p
    out = set()
    for p in turned.slice_z(plane):
        from vinedesign.kernel import signed_area

        if signed_area(p) >= 0 or len(p) < 8:
            continue
        p = to_world(p)
        centre = (p.min(0) + p.max(0)) / 2
        if axis != "z":  # a horizontal bore is a teardrop, tip up (issue 24): its centre from its round bottom
            centre = np.array([centre[0], p[:, 1].min() + (p[:, 0].max() - p[:, 0].min()) / 2])
        a, b = p, np.roll(p, -1, axis=0)
        ab = b - a
        t = np.clip(((centre - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
        apothem = float(np.hypot(*(a + t[:, None] * ab - centre).T).min())
        d = np.hypot(*(p - centre).T)
        tip = 1.0 / np.sin(np.radians(printable.PEAK_DEG)) if axis != "z" else 1.0
        if d[p[:, 1] <= centre[1] + 1e-9].max() > apothem / np.cos(np.pi / 8) or d.max() > tip * apothem / np.cos(
                np.pi / 8):
            continue
        out.add((round(float(centre[0]), 3), round(float(centre[1]), 3), round(apothem, 3)))
    return out


def _key(h):
    x, y, z = h.point
    a, b = {"x": (y, z), "y": (x, z), "z": (x, y)}[h.axis]
    side = ("L" if x < 0 else "R") if h.axis == "x" else ""
    return h.axis + side, (round(a, 3), round(b, 3), round(h.radius_mm, 3))


def test_every_hole_in_the_frame_clamp_and_tape_guides_has_a_bom_line(reference, asm, bought):
    lay = derive(reference).layout
    st = state("standby")
    posed = asm.posed(st)
    fr = reference.frame
    li, ri, t = lay.left_cheek_inner_x_mm, lay.right_cheek_inner_x_mm, lay.cheek_thickness_mm
    w = fr.bearing_width_mm
    x_planes = [li - w / 2, li - w - (t - w) / 2, li - t / 2, ri + w / 2, ri + w + (t - w) / 2, ri + t / 2]
    from vinedesign.sizes.frame_split import frame_joint

    j = frame_joint(derive(reference))
    found = set()
    for piece in ("frame_front", "frame_rear"):
        s = posed[piece]
        found |= {("xL" if x < 0 else "xR", h) for x in x_planes for h in round_holes(s, "x", x)}
        found |= {("y", h) for y in (j.split_y_mm - 1.5, j.split_y_mm + 1.5) for h in round_holes(s, "y", y)}
        found |= {("z", h) for h in round_holes(s, "z", lay.frame_z_mm[0] + lay.plate_thickness_mm / 2)}

    clamp = derive(reference).motor_clamp
    found |= {("xL", h) for h in round_holes(posed["motor_clamp"], "x", lay.left_cheek_outer_x_mm - clamp.wall_mm / 2)}
    for side in ("left", "right"):
        found |= {("z", h) for h in round_holes(posed[f"tape_guide_{side}"], "z", lay.plate_top_z_mm + 1.0)}
    # issue 19: the marker mount's clearance holes and the pilot holes under them in the cheeks' top edges
    mm = derive(reference).marker_mount
    found |= {("z", h) for h in round_holes(posed["marker_mount"], "z", mm.underside_z_mm + mm.plate_thickness_mm / 2)}
    for piece in ("frame_front", "frame_rear"):
        found |= {("z", h) for h in round_holes(posed[piece], "z", mm.underside_z_mm - mm.pilot_depth_mm / 2)}
    listed = {}
    for b in bought:
        for h in b.holes:
            listed.setdefault(_key(h), []).append(b)
    assert found == set(listed), (sorted(found - set(listed)), sorted(set(listed) - found))
    # by kind: 3 bearing seats, 3 pin bores and 3 shaft bores, 4 + 2 + 4 + 4 + 4 M3 holes (the last four the
    # marker mount's, over its four pilot holes), 6 servo pilot holes
    c = reference.print_fit.clearance_mm
    by_r = {}
    for axis, (_, _, r) in found:
        by_r[r] = by_r.get(r, 0) + 1
    seat_r = round(fr.bearing_outer_diameter_mm / 2 + c, 3)
    assert by_r[seat_r] == 3 == sum(b.quantity for b in bought if b.category == "bearing")
    m3 = round(fr.fastener_diameter_mm / 2 + c, 3)
    m3_screws = sum(b.quantity for b in bought if b.category == "fastener" and "screw" in b.item
                    and b.key["diameter_mm"] == fr.fastener_diameter_mm)
    pins_in_bores = 3  # support pin (left cheek), bonding pin (both cheeks); pins and M3 share the diameter
    # each M3 screw fills one frame hole, and the clamp's and guides' own holes line up with theirs
    assert by_r[m3] == m3_screws + pins_in_bores
    pilots = sum(b.quantity for b in bought if "self-tapping" in b.item)
    assert by_r[round(reference.servo.mount_hole_diameter_mm / 2, 3)] == pilots == 6
    assert by_r[round(mm.pilot_radius_mm, 3)] == 4 == sum(b.quantity for b in bought if b.key.get("joint") == "marker mount")
    for key, lines in listed.items():  # every hole's line has the hole's size
        for b in lines:
            if "diameter_mm" in b.key and b.category == "fastener" and "insert" not in b.key:
                assert b.key["diameter_mm"] / 2 + c == pytest.approx(key[1][2], abs=1e-3) or \
                    b.key["diameter_mm"] / 2 == pytest.approx(key[1][2], abs=1e-3) or \
                    b.key.get("pilot_diameter_mm", 0) / 2 == pytest.approx(key[1][2], abs=1e-3)


def test_every_bought_part_in_the_3mf_has_a_line_of_its_size(reference, asm, bought):
    items = [i for i in read_items(assembly_3mf(asm)) if not i["printable"]]
    used = {}
    for b in bought:
        for n in b.used_in.split(", "):
            used.setdefault(n, []).append(b)
    for it in items:
        (line,) = used[it["name"]]
        v = it["vertices"] @ it["transform"][:3, :3].T + it["transform"][:3, 3]
        ext = v.max(0) - v.min(0)
        if line.category == "shaft and pin":
            assert ext[0] == pytest.approx(line.key["length_mm"], abs=0.01)  # cut length along x
            assert ext[1] == pytest.approx(line.key["diameter_mm"], abs=0.01)
        elif "_screw_" in it["name"]:
            assert ext[1] - reference.frame.fastener_diameter_mm == pytest.approx(line.key["length_mm"], abs=1e-6)
        elif "_nut_" in it["name"]:
            assert ext[2] == pytest.approx(line.key["across_flats_mm"], abs=1e-6)
        elif it["name"].startswith("servo_"):
            assert line.key["model"] == reference.servo.model
        elif it["name"] == "roller_motor":
            assert line.key["model"] == reference.roller_motor.model
    for b in bought:  # and the counts agree
        names = [n for n in b.used_in.split(", ") if n in {i["name"] for i in items}]
        if names:
            assert b.quantity == len(names), b.item
    assert {"steel pin 3 mm", "steel shaft 5 mm"} <= {b.item for b in bought}
    lengths = sorted(b.key["length_mm"] for b in bought if b.category == "shaft and pin")
    assert lengths == [46.25, 51.25, 75.0, 137.5, 146.0, 146.0]  # the cut lengths


def test_bom_lists_electronics_tape_and_tube(reference, bought):
    items = {b.item: b for b in bought}
    assert items["controller board"].quantity == 1 and "Pico" in items["controller board"].spec
    assert "DIR" in items["motor driver"].spec
    assert f"{reference.tape.width_mm:g} mm wide" in items["tape"].spec
    assert f"{reference.tube.flat_width_mm:g} mm flat width" in items["tube"].spec
    assert items["685ZZ ball bearing"].spec.startswith("5 x 11 x 5 mm")


def test_print_estimate_of_a_cube_is_the_closed_form(reference):
    p = Printer.of(reference)
    t = bom.SHELL_LINES * 1.125 * p.nozzle_diameter_mm
    V, A = 20.0 ** 3, 6 * 20.0 ** 2
    plastic, mass, time_s = bom.estimate(V, A, p)
    assert plastic == pytest.approx(A * t + bom.INFILL * (V - A * t))
    assert mass == pytest.approx(plastic * p.density_g_cm3 / 1000)
    assert time_s == pytest.approx(plastic / bom.FLOW_MM3_S)
    assert bom.estimate(10.0, 1000.0, p)[0] == pytest.approx(10.0)  # all shell


def test_bom_csv_has_every_printed_part_with_its_quantity(reference, tmp_path):
    from vinedesign.build import build_parts
    from vinedesign.kit.files import kit_files

    files = kit_files(reference, build_parts(reference))
    rows = list(csv.DictReader(io.StringIO(files["bom.csv"].decode())))
    printed = {r["item"]: r for r in rows if r["category"] in ("printed", "cast")}
    assert {n: int(r["quantity"]) for n, r in printed.items()} == {p.name: p.quantity for p in PARTS}
    assert printed["support_arm"]["material"] == "PLA" and float(printed["support_arm"]["mass_g_total"]) > 0
    md = files["bom.md"].decode()
    assert "estimated from each part's volume" in md and "| frame_rear | 1 | PLA |" in md
