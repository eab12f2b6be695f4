"""Proof with PrusaSlicer itself (issue 11; Debian's prusa-slicer, installed by .ci/install-kit.sh).

* every plate of the default printer slices as laid out (``--dont-arrange``), every item is in the
  G-code, and every extruding move is on the bed;
* on each named profile, the largest parts (the two frame pieces and the driven roller, arranged
  for that bed) slice and stay on the bed -- a representative subset: slicing every plate on every
  profile takes several minutes on a 2-core machine;
* with ``--support-material``, a plate of one of every part the tool says needs no supports gets
  no support at all, while a part it says needs them gets some.

Slices that only ask "does it slice, and where" use one perimeter and no infill (slicer.FAST).
Without PrusaSlicer these tests skip when CI is unset and fail in CI.
"""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from vinedesign.build import build_parts
from vinedesign.device import load_design
from vinedesign.kit import slicer
from vinedesign.kit.files import kit_files, plate_files, posed_solids
from vinedesign.kit.plates import arrange, plate_3mf
from vinedesign.kit.printer import Printer, profile_overrides, profiles
from vinedesign.kit.threemf import read_items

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


def test_every_plate_slices_as_laid_out_on_the_default_printer(reference, default_kit, tmp_path):
    _, files = default_kit
    p = Printer.of(reference)
    names = sorted(n for n in files if n.startswith("plate_") and n.endswith(".3mf")) + ["fit_test.3mf"]
    for n in names:
        (tmp_path / n).write_bytes(files[n])

    def one(n):
        return n, slicer.slice_file(tmp_path / n, p, tmp_path / f"{n}.gcode", fast=True, layer_height_mm=0.3)

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = dict(pool.map(one, names))
    for n, r in results.items():
        assert r.filament_mm > 0 and r.time_s > 0, n
        assert _on_bed(r, p), (n, r.extent_min, r.extent_max)
        assert _labels(r, sorted(i["name"] for i in read_items(files[n]))), n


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


def test_parts_said_to_need_no_supports_get_none(reference, default_kit, tmp_path):
    import json

    built, files = default_kit
    report = json.loads(files["kit.json"])
    free = sorted(n for n, a in report["parts"].items() if not a["needs_supports"] and not a["cast"])
    assert {"support_arm", "motor_clamp", "coupler_link", "servo_horn_adapter", "fit_coupon"} <= set(free)
    p = Printer.of(reference)
    posed = posed_solids(reference, {b.name: b.solid for b in built})
    (plate,) = arrange((p.bed_x_mm, p.bed_y_mm), [(n, 1, posed[n][0]) for n in free])
    (tmp_path / "free.3mf").write_bytes(plate_3mf(plate, posed, "no supports"))
    roller = arrange((p.bed_x_mm, p.bed_y_mm), [("roller_idler", 1, posed["roller_idler"][0])])[0]
    (tmp_path / "roller.3mf").write_bytes(plate_3mf(roller, posed, "needs supports"))

    def one(n):
        return slicer.slice_file(tmp_path / n, p, tmp_path / f"{n}.gcode", supports=True, fast=True)

    with ThreadPoolExecutor(max_workers=2) as pool:
        r_free, r_roller = pool.map(one, ["free.3mf", "roller.3mf"])
    assert r_free.support_blocks == 0 and r_free.objects == sorted(f"{n}_1" for n in free)
    assert r_roller.support_blocks > 0  # the check can fail: a part that needs supports gets them


def test_read_gcode_times():
    assert slicer._seconds("1d 3h 19m 36s") == 98376 and slicer._seconds("12m 5s") == 725
