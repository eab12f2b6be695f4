"""Mass properties of the end-device and its load on the tube (issue 23): closed forms and independent sums."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vinedesign.assembly.mass import TOOLING, PrintSettings, _mesh_body
from vinedesign.build import build_parts
from vinedesign.errors import InputError
from vinedesign.kernel import Kernel
from vinedesign.kit import bom
from vinedesign.kit.mass import device_mass_with_bom, mass_files
from vinedesign.exchange.printer import Printer
from vinedesign.model import mass as mm


@pytest.fixture(scope="module")
def built(reference):
    return build_parts(reference)


@pytest.fixture(scope="module")
def report(reference, built):
    return device_mass_with_bom(reference, {b.name: b.solid for b in built})


def test_plastic_model_is_the_kits_estimate_at_its_settings(built, reference):
    p = Printer.of(reference)
    for b in built:
        V, A = float(b.mesh.volume), float(b.mesh.area)
        assert mm.plastic_volume_mm3(V, A, p.nozzle_diameter_mm) == pytest.approx(bom.estimate(V, A, p)[0], rel=1e-12)


def test_plastic_model_limits():
    # a solid cube 20 mm: area 2400, shell 3 x 0.45 = 1.35 mm -> 3240 mm^3 of shell, the rest at the infill
    V, A = 8000.0, 2400.0
    assert mm.plastic_volume_mm3(V, A, 0.4, 3, 0.0) == pytest.approx(2400 * 1.35)
    assert mm.plastic_volume_mm3(V, A, 0.4, 3, 1.0) == pytest.approx(V)
    assert mm.plastic_volume_mm3(V, A, 0.4, 3, 0.2) == pytest.approx(3240 + 0.2 * (8000 - 3240))
    # a thin part is all shell
    assert mm.plastic_volume_mm3(100.0, 1000.0, 0.4, 2, 0.1) == pytest.approx(100.0)
    with pytest.raises(InputError, match="perimeters"):
        mm.validate_print_settings(0, 0.2)
    with pytest.raises(InputError, match="infill"):
        mm.validate_print_settings(3, 1.5)


def test_combine_is_the_parallel_axis_theorem():
    a = mm.point_body("a", "bought", 2.0, (0.0, 0.0, 0.0))
    b = mm.point_body("b", "bought", 1.0, (3.0, 0.0, 0.0))
    M, com, inertia = mm.combine([a, b])
    assert M == 3.0 and com == pytest.approx([1.0, 0.0, 0.0])
    # about the centre: 2 x 1^2 + 1 x 2^2 = 6 about y and z, 0 about x
    assert np.diag(inertia) == pytest.approx([0.0, 6.0, 6.0])


def test_a_box_bodys_inertia_is_the_closed_form():
    solid = Kernel("box", 0.05).box((10.0, 20.0, 30.0), "box", center=True).translate((5.0, -7.0, 2.0))
    body = _mesh_body("box", "printed", solid, 12.0, True, "", {})
    assert body.com_mm == pytest.approx([5.0, -7.0, 2.0], abs=1e-9)
    want = 12.0 / 12.0 * np.array([20 ** 2 + 30 ** 2, 10 ** 2 + 30 ** 2, 10 ** 2 + 20 ** 2])
    assert np.diag(body.inertia_g_mm2) == pytest.approx(want, rel=1e-9)


def test_device_mass_adds_up_from_the_bom_and_the_solids(report, reference, built):
    """On-robot printed mass = the BOM's printed mass less the tooling; the totals are the sums of the bodies."""
    printed = bom.printed_parts(reference, {b.name: b.mesh for b in built}, {})
    bom_robot = sum(pl.mass_g for pl in printed if pl.part not in TOOLING)
    assert report.by_kind()["printed"] == pytest.approx(bom_robot, rel=1e-9)
    tooling = sum(pl.mass_g for pl in printed if pl.part in TOOLING)
    assert sum(b.mass_g for b in report.bodies if not b.on_robot) == pytest.approx(tooling, rel=1e-9)
    # the sleeves: the annulus of the sleeve's dims at the silicone's density
    sl = bom.device.sleeve_dims(reference)
    annulus = math.pi / 4 * (sl.outer_diameter_mm ** 2 - sl.inner_diameter_mm ** 2) * sl.length_mm
    assert report.by_kind()["cast"] == pytest.approx(2 * annulus * mm.density_g_cm3("silicone") / 1000, rel=0.02)
    # three SG90 at 9 g and the N20 at 10.5 g are in the bought mass
    names = {b.name: b.mass_g for b in report.bodies}
    assert [names[n] for n in ("servo_inducer", "servo_compensation_left", "servo_compensation_right")] == [9.0] * 3
    assert names["roller_motor"] == 10.5
    t = report.totals()
    assert t["mass_g"] == pytest.approx(sum(b.mass_g for b in report.on_robot()))
    com = sum(b.mass_g * b.com_mm for b in report.on_robot()) / t["mass_g"]
    assert t["com_mm"] == pytest.approx(com)
    # the inertia tensor is symmetric positive definite
    assert np.allclose(t["inertia_g_mm2"], t["inertia_g_mm2"].T)
    assert np.linalg.eigvalsh(t["inertia_g_mm2"]).min() > 0


def test_more_infill_weighs_more_and_only_the_printed_parts(reference, built, report):
    solids = {b.name: b.solid for b in built}
    dense = device_mass_with_bom(reference, solids, PrintSettings(perimeters=3, infill=1.0))
    assert dense.by_kind()["printed"] > report.by_kind()["printed"]
    assert dense.by_kind()["bought"] == pytest.approx(report.by_kind()["bought"])
    # at 100 % infill the plastic is the solid volume
    frame = next(b for b in dense.bodies if b.name == "frame_rear")
    rho = Printer.of(reference).density_g_cm3
    assert frame.mass_g == pytest.approx(frame.detail["volume_mm3"] * rho / 1000, rel=1e-4)


def test_mass_summary_for_the_manifest(reference, built):
    short, blob = mass_files(reference, {b.name: b.solid for b in built})
    assert "bodies" not in short and b'"bodies"' in blob
    assert short["tooling"] == list(TOOLING)
    assert short["on_robot_mass_g"] > short["on_robot_by_kind_g"]["printed"]


def test_load_closed_forms():
    r, p = 105 / math.pi, 2.0
    assert mm.collapse_moment_n_mm(p, r) == pytest.approx(2e-3 * math.pi * r ** 3)
    assert mm.wrinkle_moment_n_mm(p, r) == pytest.approx(mm.collapse_moment_n_mm(p, r) / 2)
    w = float(mm.tube_weight_n_per_mm(r, 0.1, 1.38))
    L = mm.max_reach_mm(100.0, -20.0, p, r, w)
    F = 0.1 * mm.G_M_S2
    assert F * (L + 20) + w * L * L / 2 == pytest.approx(mm.collapse_moment_n_mm(p, r), rel=1e-9)
    assert mm.max_reach_mm(100.0, -20.0, p, r, 0.0) == pytest.approx(mm.collapse_moment_n_mm(p, r) / F - 20)
    # the pressure for a reach is the reach equation inverted
    p_need = mm.pressure_for_reach_kpa(100.0, -20.0, L, r, w)
    assert p_need == pytest.approx(p, rel=1e-9)
    # a device that alone kinks the tube has no reach
    assert mm.max_reach_mm(5000.0, -50.0, p, r, w) == 0.0
    # sag: a point load's F L^3 / 3EI, halving E doubles it
    s1 = mm.tip_sag_mm(100.0, 0.0, 300.0, r, 0.1, 300.0)
    assert s1 == pytest.approx(F * 300 ** 3 / (3 * 300 * math.pi * r ** 3 * 0.1))
    assert mm.tip_sag_mm(100.0, 0.0, 300.0, r, 0.1, 150.0) == pytest.approx(2 * s1)


def test_the_reference_kinks_a_horizontal_tube(report, reference):
    """The paper's 'limited to planar motion partly due to the heavy end-device': at 2 kPa the reference's
    weight about the tip exceeds the tube's collapse moment, so it has no horizontal reach."""
    load = report.summary(reference)["load"]
    assert load["tip_moment_n_mm"] > load["collapse_moment_n_mm"]
    assert load["max_horizontal_reach_mm"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("perimeters, infill", [(3, 0.20), (2, 0.10)])
def test_plastic_model_against_prusaslicer(tmp_path, built, reference, perimeters, infill):
    """The motor clamp sliced by PrusaSlicer at the same perimeters and infill: the model within 8 %."""
    import subprocess

    from vinedesign.kit import slicer

    if slicer.find() is None:
        pytest.skip("prusa-slicer is not installed (.ci/install-kit.sh)")
    part = next(b for b in built if b.name == "motor_clamp")
    stl = tmp_path / "motor_clamp.stl"
    stl.write_bytes(part.mesh.export(file_type="stl"))
    p = Printer.of(reference)
    out = tmp_path / "clamp.gcode"
    subprocess.run([slicer.find(), "--export-gcode", *slicer.printer_args(p), "--perimeters", str(perimeters),
                    "--fill-density", f"{round(infill * 100)}%", "--skirts", "0", "-o", str(out), str(stl)],
                   check=True, capture_output=True, timeout=600)
    sliced = slicer.read_gcode(out).filament_g
    model = mm.plastic_volume_mm3(float(part.mesh.volume), float(part.mesh.area), p.nozzle_diameter_mm, perimeters,
                                  infill) * p.density_g_cm3 / 1000
    assert model == pytest.approx(sliced, rel=0.08)


def test_build_refuses_bad_print_settings(tmp_path):
    from vinedesign.cli import main

    assert main(["build", "--infill-pct", "150", "--out", str(tmp_path / "a"), "--json"]) == 2
    assert main(["build", "--perimeters", "0", "--out", str(tmp_path / "b"), "--json"]) == 2
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
