"""The kit, round two (issue 24): plates as slicer projects, balanced plates, a manifest of every
file written, one name per servo. PrusaSlicer itself is in tests/test_kit_slicer.py (slow)."""

import io
import json
import os
import zipfile

import numpy as np
import pytest
from lxml import etree

from vinedesign.build import build_parts
from vinedesign.cli import main
from vinedesign.device import load_design
from vinedesign.kit import bom, instructions, plates, project
from vinedesign.kit.files import plate_files, posed_solids
from vinedesign.exchange.printer import Printer
from vinedesign.exchange.threemf import read_items


@pytest.fixture(scope="module")
def build_dir(reference_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("build")
    assert main(["build", str(reference_path), "--out", str(out), "--json"]) == 0
    return out


@pytest.fixture(scope="module")
def four(reference_path):
    d = load_design(reference_path.parent / "four-tape.toml")
    return d, build_parts(d)


def test_the_manifest_lists_every_file_the_build_writes(build_dir):
    record = json.loads((build_dir / "manifest.json").read_text())
    on_disk = sorted(os.listdir(build_dir))
    assert record["written"] == on_disk
    assert {"fit_coupon.stl", "fit_coupon_key.stl", "fit_test.3mf", "manifest.json"} <= set(on_disk)


def _times(kit):
    return [p["time_s"] for p in kit["plates"]]


def test_plates_are_balanced_by_time(build_dir, four):
    kit = json.loads((build_dir / "kit.json").read_text())
    t = _times(kit)
    assert len(t) >= 2 and max(t) <= 2 * min(t), t
    d, built = four
    posed = posed_solids(d, {b.name: b.solid for b in built})
    plate_list, _ = plate_files(d, posed)
    p = Printer.of(d)
    times = [sum(bom.estimate(*_vol_area(posed[i.part]), p)[2] for i in pl.items) for pl in plate_list]
    assert len(times) >= 2 and max(times) <= 2 * min(times), times


def _vol_area(vf):
    import trimesh

    m = trimesh.Trimesh(*vf, process=False)
    return float(m.volume), float(m.area)


def test_a_time_limit_splits_the_plates(reference):
    built = build_parts(reference)
    posed = posed_solids(reference, {b.name: b.solid for b in built})
    p = Printer.of(reference)
    from vinedesign.kit import device

    specs, dev = device.part_specs(), device.derive(reference)
    printed = [(n, specs[n].count(dev), posed[n][0]) for n in specs if n not in device.CAST_PARTS]
    times = {n: bom.estimate(*_vol_area(posed[n]), p)[2] for n, _, _ in printed}
    limit = 10 * 3600.0
    plate_list = plates.arrange((p.bed_x_mm, p.bed_y_mm), printed, times, limit)
    copies = sorted((i.part, i.copy) for pl in plate_list for i in pl.items)
    assert copies == sorted((n, k + 1) for n, q, _ in printed for k in range(q))  # every copy once
    for pl in plate_list:
        total = sum(times[i.part] for i in pl.items)
        assert total <= limit or len(pl.items) == 1, (pl.filename, total / 3600)
    balanced = plates.arrange((p.bed_x_mm, p.bed_y_mm), printed, times)
    assert len(plate_list) > len(balanced)
    # every plate's items lie inside the bed less its border, none overlapping
    for pl in plate_list:
        boxes = []
        for i in pl.items:
            v = posed[i.part][0] @ i.transform[:3, :3].T + i.transform[:3, 3]
            lo, hi = v[:, :2].min(0), v[:, :2].max(0)
            assert lo.min() >= plates.MARGIN_MM - 1e-6 and hi[0] <= p.bed_x_mm - plates.MARGIN_MM + 1e-6
            assert hi[1] <= p.bed_y_mm - plates.MARGIN_MM + 1e-6
            for a, b in boxes:
                assert np.any(hi <= a + 1e-6) or np.any(lo >= b - 1e-6)
            boxes.append((lo, hi))


def test_each_plate_carries_its_prusaslicer_project(build_dir, reference):
    want = project.print_config(Printer.of(reference))
    names = sorted(n for n in os.listdir(build_dir) if n.endswith(".3mf") and n != "assembly.3mf")
    assert "fit_test.3mf" in names and "plate_1.3mf" in names
    for n in names:
        data = (build_dir / n).read_bytes()
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            config = project.read_config(z.read("Metadata/Slic3r_PE.config").decode())
            model = etree.fromstring(z.read("Metadata/Slic3r_PE_model.config"))
        assert config == want
        items = read_items(data)
        objects = model.findall("object")
        assert [o.find("metadata[@key='name']").get("value") for o in objects] == [i["name"] for i in items]
        for o, it in zip(objects, items):
            vol = o.find("volume")
            assert (int(vol.get("firstid")), int(vol.get("lastid"))) == (0, len(it["triangles"]) - 1)
            # no part of the reference needs supports: no object turns them on
            assert o.find("metadata[@key='support_material']") is None
    bx, by = reference.printer.bed_x_mm, reference.printer.bed_y_mm
    assert want["bed_shape"] == f"0x0,{bx:g}x0,{bx:g}x{by:g},0x{by:g}"
    assert want["support_material_threshold"] == f"{90 - reference.printer.max_overhang_deg:g}"
    # the purge line and the skirt stay inside the border the plates leave free
    assert project.PURGE_Y_MM + 0.4 < plates.MARGIN_MM - project.SKIRT_DISTANCE_MM - 0.5


def test_one_name_per_servo_in_the_assembly_the_bom_and_the_wiring_table(four):
    d, _ = four
    from vinedesign.kit import device

    asm = device.assemble(d)
    servos = {i.name for i in asm.instances if i.part is None and i.name.startswith("servo_")}
    wired = {row[0] for row in instructions.wiring_rows(d.tape.layers) if row[0].startswith("servo_")}
    assert servos == wired and "servo_inducer_bottom" in servos
    used = " ".join(line.used_in for line in bom.bought_parts(d, asm))
    assert "servo_inducer_lower" not in used
