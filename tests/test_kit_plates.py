"""Print plates and the assembly 3MF (issue 11): quantities honoured, every item on the bed, no
overlaps, no cast or bought parts; bought parts not printable in assembly.3mf."""

import numpy as np
import pytest

from vinedesign.assembly import assemble
from vinedesign.assembly.export import assembly_3mf
from vinedesign.build import build_parts
from vinedesign.device import load_design
from vinedesign.kit.files import kit_files, plate_files, posed_solids
from vinedesign.exchange.printer import profile_overrides, profiles
from vinedesign.exchange.threemf import read_items
from vinedesign.parts import PARTS


def _plates(files):
    return {n: read_items(b) for n, b in files.items() if n.startswith("plate_") and n.endswith(".3mf")}


def _check_plates(design, files):
    p = design.printer
    count = {}
    boxes = []
    for name, items in _plates(files).items():
        placed = []
        for it in items:
            v = it["vertices"] @ it["transform"][:3, :3].T + it["transform"][:3, 3]
            lo, hi = v.min(0), v.max(0)
            assert lo[0] >= 0 and lo[1] >= 0 and hi[0] <= p.bed_x_mm and hi[1] <= p.bed_y_mm, (name, it["name"])
            assert lo[2] == pytest.approx(0.0, abs=1e-6) and hi[2] <= p.build_height_mm
            assert it["printable"]
            placed.append((lo, hi))
            part = it["name"].rsplit("_", 1)[0]
            count[part] = count.get(part, 0) + 1
        for i in range(len(placed)):
            for j in range(i + 1, len(placed)):
                (a0, a1), (b0, b1) = placed[i], placed[j]
                assert a1[0] <= b0[0] or b1[0] <= a0[0] or a1[1] <= b0[1] or b1[1] <= a0[1], name
        boxes += placed
    return count


def test_plates_hold_every_printed_part_as_often_as_needed(reference):
    files = kit_files(reference, build_parts(reference))
    count = _check_plates(reference, files)
    assert count == {p.name: p.quantity for p in PARTS if p.name != "rubber_sleeve"}
    assert count["support_arm"] == 2 and count["servo_horn_adapter"] == 3
    fit = read_items(files["fit_test.3mf"])
    assert sorted(i["name"] for i in fit) == ["fit_coupon_1", "fit_coupon_key_1"]


@pytest.mark.parametrize("name", sorted(set(profiles()) - {"generic-220"}))
def test_plates_fit_every_named_printer(reference_path, name):
    design = load_design(reference_path, profile_overrides(name))
    _, files = plate_files(design, posed_solids(design, {b.name: b.solid for b in build_parts(design)}))
    count = _check_plates(design, files)
    assert sum(count.values()) == sum(p.quantity for p in PARTS if p.name != "rubber_sleeve")


def test_assembly_3mf_marks_bought_parts_not_printable(reference):
    asm = assemble(reference)
    items = {i["name"]: i for i in read_items(assembly_3mf(asm))}
    assert set(items) == {i.name for i in asm.instances}
    for inst in asm.instances:
        assert items[inst.name]["printable"] == (inst.part is not None), inst.name
    assert not items["servo_inducer"]["printable"] and not items["frame_screw_1"]["printable"]
    assert np.allclose(items["frame_front"]["transform"], np.eye(4))
