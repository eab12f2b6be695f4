"""Proof with PrusaSlicer itself (issue 11; Debian's prusa-slicer, installed by .ci/install-kit.sh).

* every plate of the default printer slices as laid out (``--dont-arrange``), every item is in the
  G-code, and every extruding move is on the bed;
* on each named profile, the largest parts (the two frame pieces and the driven roller, arranged
  for that bed) slice and stay on the bed -- a representative subset: slicing every plate on every
  profile takes several minutes on a 2-core machine;
* every plate of the reference and the four-tape kit, sliced as the project it is (its embedded
  settings) with supports forced on, gets no support, stays on the bed with its skirt and purge
  line, and labels every object; one plate sliced with no command-line setting at all uses the
  project's settings; a per-object support setting is honoured (issue 24).

Slices that only ask "does it slice, and where" use one perimeter and no infill (slicer.FAST).
Without PrusaSlicer these tests skip when CI is unset and fail in CI.
"""

import io
import json
import os
import re
import zipfile
from xml.sax.saxutils import quoteattr
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from vinedesign.build import build_parts
from vinedesign.device import load_design
from vinedesign.kit import project, slicer
from vinedesign.kit.files import kit_files, posed_solids
from vinedesign.kit.plates import arrange, plate_3mf
from vinedesign.exchange.printer import Printer, profile_overrides, profiles
from vinedesign.exchange.threemf import read_items

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

if slicer.find() is None:
    if os.environ.get("CI"):
        raise RuntimeError("prusa-slicer is missing in CI: .ci/install-kit.sh should have installed it")
    pytest.skip("prusa-slicer is not installed (apt-get install prusa-slicer); CI installs it",
                allow_module_level=True)


def _on_bed(r, p: Printer):
    lo, hi = np.array(r.extent_min), np.array(r.extent_max)
    return lo[0] >= 0 and lo[1] >= 0 and hi[0] <= p.bed_x_mm and hi[1] <= p.bed_y_mm and hi[2] <= p.build_height_mm


def _labels(r, names):
    """PrusaSlicer labels each object with its 3MF name (a lone object with the file's name)."""
    return r.objects == names if len(names) > 1 else len(r.objects) == 1


@pytest.fixture(scope="module")
def default_kit(reference):
    built = build_parts(reference)
    return built, kit_files(reference, built)


def _support_settings(p: Printer):
    """What decides where PrusaSlicer puts supports: nozzle, layer height, overhang limit (not the bed)."""
    return p.nozzle_diameter_mm, p.layer_height_mm, p.max_overhang_deg


@pytest.fixture(scope="module")
def kits(reference_path, default_kit):
    four = load_design(reference_path.parent / "four-tape.toml")
    return {"reference": default_kit[1], "four-tape": kit_files(four, build_parts(four))}


@pytest.fixture(scope="module")
def sliced_plates(reference, reference_path, kits, tmp_path_factory):
    """Every plate of the reference and the four-tape kit, sliced once each as the project it is, with
    supports forced on for every object (PrusaSlicer's automatic detection), fast settings, 0.3 mm layers.

    Slicing at 0.3 mm tells the truth for 0.2 mm: the detection is by the slope against the threshold,
    and a thicker layer only makes each step of an overhang wider. Every shipped profile has the
    reference's nozzle, layer and overhang limit (asserted), so these slices stand for all of them."""
    tmp = tmp_path_factory.mktemp("projects")
    p = Printer.of(reference)
    kinds = {_support_settings(Printer.of(load_design(reference_path, profile_overrides(n)))) for n in profiles()}
    assert kinds == {_support_settings(p)}, "a profile slices differently: slice its plates too"
    jobs = []
    for design, files in kits.items():
        for n in sorted(n for n in files if n.startswith("plate_") and n.endswith(".3mf")) + ["fit_test.3mf"]:
            (tmp / f"{design}-{n}").write_bytes(files[n])
            jobs.append((design, n, files[n]))

    def one(job):
        design, n, _ = job
        f = tmp / f"{design}-{n}"
        return slicer.slice_file(f, None, f.with_suffix(".gcode"), supports=True, fast=True, layer_height_mm=0.3)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return [(d, n, data, r) for (d, n, data), r in zip(jobs, pool.map(one, jobs))], p


def test_only_the_parts_said_to_need_supports_get_any(sliced_plates, kits):
    """With supports on for every object, PrusaSlicer puts them exactly under the objects whose parts
    kit.json says need them: none of the reference; of the four-tape kit only frame_rear (the beam
    across the cheeks' tops is a bridge longer than orient.MAX_BRIDGE_MM)."""
    results, _ = sliced_plates
    assert {d for d, _, _, _ in results} == {"reference", "four-tape"}
    need = {d: {n for n, a in json.loads(files["kit.json"])["parts"].items() if a["needs_supports"]}
            for d, files in kits.items()}
    assert need == {"reference": set(), "four-tape": {"frame_rear"}}
    supported = {d: set() for d in kits}
    for design, n, data, r in results:
        assert r.filament_mm > 0 and r.time_s > 0, (design, n)
        supported[design] |= {o.rsplit("_", 1)[0] for o, k in r.support_by_object.items() if k}
    assert supported == need
    # and the project turns supports on for that part only
    for design, n, data, r in results:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            model = z.read("Metadata/Slic3r_PE_model.config").decode()
        for i in read_items(data):
            on = f'value={quoteattr(i["name"])}/>\n  <metadata type="object" key="support_material" value="1"/>'
            assert (on in model) == (i["name"].rsplit("_", 1)[0] in need[design]), (design, n, i["name"])


def test_every_plate_project_slices_on_the_bed_with_skirt_and_purge(sliced_plates):
    results, p = sliced_plates
    for design, n, data, r in results:
        assert _on_bed(r, p), (design, n, r.extent_min, r.extent_max)  # skirt, purge line and parts
        assert _labels(r, sorted(i["name"] for i in read_items(data))), (design, n)
        text = r.gcode.read_text()
        assert ";TYPE:Skirt" in text and "purge line inside the bed" in text
        # the purge line runs along the front edge (the start G-code's extruding move)
        assert f"Y{project.PURGE_Y_MM:g} E" in text


def test_a_plate_slices_as_it_is_with_its_own_settings(default_kit, reference, tmp_path):
    """No command-line setting at all: the fit-test project's printer, print and filament are used."""
    _, files = default_kit
    f = tmp_path / "fit_test.3mf"
    f.write_bytes(files["fit_test.3mf"])
    r = slicer.slice_file(f, None, tmp_path / "fit_test.gcode")
    meta = dict(re.findall(r"^; (\w+) = (.*)$", r.gcode.read_text(), flags=re.M))
    want = project.print_config(Printer.of(reference))
    for key in ("bed_shape", "layer_height", "perimeters", "fill_density", "skirt_distance", "temperature",
                "support_material_threshold", "filament_diameter"):
        assert meta[key] == want[key], key
    assert _on_bed(r, Printer.of(reference)) and r.support_blocks == 0


def test_the_per_object_support_setting_is_honoured(tmp_path):
    """A T whose cap's ledges need supports: none with the plate's supports off, some when the project
    turns them on for that object only (Metadata/Slic3r_PE_model.config)."""
    from vinedesign.kernel import Kernel

    k = Kernel("t", 0.05)
    t = k.box((10, 10, 10), step="stem").translate((10, 0, 0)).union(
        k.box((30, 10, 3), step="cap").translate((0, 0, 10)), step="T")
    v, f = t.arrays()
    v = v - [15, 5, 0]
    p = Printer("test", 220, 220, 250, 0.4, 0.3, "PLA", 1.75, 45.0)
    out = {}
    for on in (False, True):
        (plate,) = arrange((220, 220), [("tee", 1, v)])
        path = tmp_path / f"tee_{on}.3mf"
        path.write_bytes(plate_3mf(plate, {"tee": (v, f)}, "tee", p, {"tee"} if on else set()))
        out[on] = slicer.slice_file(path, None, path.with_suffix(".gcode"), fast=True)
    assert out[False].support_blocks == 0 and out[True].support_blocks > 0


def test_the_largest_parts_slice_on_every_named_printer(reference_path, tmp_path):
    def one(name):
        d = load_design(reference_path, profile_overrides(name))
        p = Printer.of(d)
        solids = {b.name: b.solid for b in build_parts(d) if b.name in ("frame_front", "frame_rear", "roller_driven")}
        posed = posed_solids(d, solids)
        plates = arrange((p.bed_x_mm, p.bed_y_mm), [(n, 1, posed[n][0]) for n in solids])
        out = []
        for pl in plates:
            f = tmp_path / f"{name}-{pl.filename}"
            f.write_bytes(plate_3mf(pl, posed, name))
            r = slicer.slice_file(f, p, f.with_suffix(".gcode"), fast=True, layer_height_mm=0.3)
            out.append((name, pl, r, p))
        return out

    names = sorted(set(profiles()) - {"generic-220"})
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = [x for rs in pool.map(one, names) for x in rs]
    assert {r[0] for r in results} == set(names)
    for name, pl, r, p in results:
        assert _on_bed(r, p), (name, pl.filename, r.extent_min, r.extent_max)
        assert _labels(r, sorted(f"{i.part}_{i.copy}" for i in pl.items))


def test_read_gcode_times():
    assert slicer._seconds("1d 3h 19m 36s") == 98376 and slicer._seconds("12m 5s") == 725
