"""The four-tape end-device (tape.layers = "both", docs/four-tape-end-device.md): the bottom inducer
station built, placed and checked, its kit, the loader's rules, and the two-tape design unchanged."""

import csv
import io
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from test_end_device import centre_and_apothem, cheek_holes, hole_at, whole_frame
from vinedesign.assembly import assemble, check_assembly
from vinedesign.assembly.check import measure_tip_lift_mm
from vinedesign.build import build_parts
from vinedesign.cli import main
from vinedesign.device import derive, derive_arrays, load_design
from vinedesign.device.layout import LOWER_STATES, MX, MZ, STATES, state
from vinedesign.device.rules import check_rules, rule_failures
from vinedesign.errors import DesignError
from vinedesign.kit import instructions
from vinedesign.kit.files import kit_files
from vinedesign.model.fold import support_arm_tip_lift_mm
from vinedesign.parts import PARTS
from vinedesign.sizes.frame import servo_pocket_bounds

FOUR = Path(__file__).resolve().parents[1] / "vinedesign" / "designs" / "four-tape.toml"


@pytest.fixture(scope="module")
def four():
    return load_design(FOUR)


@pytest.fixture(scope="module")
def dev(four):
    return derive(four)


@pytest.fixture(scope="module")
def asm(four):
    return assemble(four)


@pytest.fixture(scope="module")
def report(four, asm):
    return check_assembly(four, asm)


@pytest.fixture(scope="module")
def kit(four):
    return kit_files(four, build_parts(four))


def bottom_of(name: str) -> bool:
    """Whether an instance belongs to the bottom inducer station (the rollers' lower sleeve and gear do not)."""
    return ("lower_" in name or name.endswith(("_lower", "_bottom"))) and not name.startswith(("rubber_sleeve",
                                                                                                  "side_gear"))


def test_the_design_file_is_the_reference_with_four_tapes(four, reference):
    a, b = four.as_dict(), reference.as_dict()
    assert a["tape"].pop("layers") == "both" and b["tape"].pop("layers") == "top"
    assert a == b


def test_the_bottom_station_is_the_top_one_reflected_and_staggered(dev):
    lay = dev.layout
    top, bottom = lay.stations
    lo, hi = lay.station_y_extent_mm
    c = dev.design.print_fit.clearance_mm
    assert lay.lower_station_offset_mm == pytest.approx(hi - lo + c)
    dy = lay.lower_station_offset_mm
    for a, b in ((top.support_pivot, bottom.support_pivot), (top.bonding_pivot, bottom.bonding_pivot),
                 (top.compensation_pivot, bottom.compensation_pivot)):
        assert b == pytest.approx((a[0] - dy, -a[1]))
    # the frame grows upstream by the offset and reaches as far above the nip plane as below it
    assert lay.frame_z_mm[1] == pytest.approx(-lay.frame_z_mm[0])
    assert len(lay.servo_mounts) == 6


def test_check_is_clean_over_both_cycles(report):
    assert report.ok, [(c.state, c.a, c.b, c.volume_mm3) for c in report.collisions]
    assert [s.state.name for s in report.states] == [s.name for s in STATES + LOWER_STATES]
    assert report.min_gap_mm > 0
    assert {s["station"] for s in report.as_dict()["states"]} == {"top", "bottom"}


def test_check_text_columns_align_over_both_cycles(report):
    """Every state line of ``check``'s text puts its status and its tip lift in the same columns,
    the longer bottom state names (``lower_compensation_right``) and a collision count included."""
    from vinedesign.assembly.check import AssemblyReport, Collision, StateReport, format_report

    fake = AssemblyReport("0" * 16, [StateReport(st, tip_lift_mm=1.0) for st in STATES + LOWER_STATES], True)
    fake.states[-1].collisions = [Collision("lower_retracted", "a", "b", 1.0)] * 12
    for rep in (report, fake):
        lines = [line for line in format_report(rep).splitlines() if "tip lift" in line and "fold lift" not in line]
        assert len(lines) == len(rep.states) == 13
        names = [st.state.name for st in rep.states]
        # where each line's status starts: past its name and at least one space
        status_at = {len(line) - len(line[len(name):].lstrip()) for line, name in zip(lines, names)}
        assert len(status_at) == 1 and min(status_at) > max(map(len, names)), lines
        assert len({line.index("tip lift") for line in lines}) == 1, lines
        assert len({line.index(" mm   (") for line in lines}) == 1, lines


def test_never_both_stations_at_once(asm):
    """In every state the station that does not cycle stands exactly as in standby."""
    rest = {i.name: i.placement(state("standby")) for i in asm.instances}
    for st in STATES + LOWER_STATES:
        for i in asm.instances:
            if bottom_of(i.name) != (st.station == "bottom"):
                assert np.allclose(i.placement(st), rest[i.name]), (st.name, i.name)


def test_the_stations_never_reach_each_other(asm):
    """Over the whole cycle of both stations, the bottom station's moving parts stay upstream of the
    top station's by at least the fit clearance (measured on the posed meshes)."""
    top_lo, bottom_hi = np.inf, -np.inf
    for st in STATES + LOWER_STATES:
        for i in asm.instances:
            if i.group == "static":
                continue
            lo, hi = i.posed(st).bounds
            if bottom_of(i.name):
                bottom_hi = max(bottom_hi, hi[1])
            else:
                top_lo = min(top_lo, lo[1])
    assert top_lo - bottom_hi >= asm.design.print_fit.clearance_mm - 1e-6


def test_servo_pockets_hold_their_servos_in_both_sets(four, dev, asm):
    lay, frame = dev.layout, whole_frame(asm)
    c, s = four.print_fit.clearance_mm, four.servo
    for name, mount in lay.servo_mounts.items():
        x_mid = (lay.right_cheek_inner_x_mm + lay.cheek_thickness_mm / 2 if mount["side"] == "right"
                 else lay.left_cheek_inner_x_mm - lay.cheek_thickness_mm / 2)
        hole = hole_at(cheek_holes(frame, x_mid), *mount["pivot"])
        (y0, z0), (y1, z1) = hole.min(0), hole.max(0)
        assert (y1 - y0, z1 - z0) == pytest.approx((s.body_length_mm + 2 * c, s.body_width_mm + 2 * c), abs=1e-6)
        assert (y0, y1, z0, z1) == pytest.approx(servo_pocket_bounds(four, mount["pivot"]), abs=1e-6)
        lo, hi = asm.instance(name).posed(state("standby")).bounds
        assert z1 - hi[2] == pytest.approx(c, abs=1e-6) and lo[2] - z0 == pytest.approx(c, abs=1e-6), name


def test_pivots_are_coaxial_with_servo_outputs_and_frame_bores_in_both_sets(four, dev, asm):
    lay, frame = dev.layout, whole_frame(asm)
    pin_r = four.frame.fastener_diameter_mm / 2 + four.print_fit.clearance_mm
    left_x = lay.left_cheek_inner_x_mm - lay.cheek_thickness_mm / 2
    for station in lay.stations:
        sx = station.suffix
        inducer = "servo_inducer" + ("_bottom" if sx else "")
        (left, _), (right, _) = station.sides
        for arm, servo, pivot in ((f"support_arm_{right}", inducer, station.support_pivot),
                                  (f"compensation_arm_{left}", f"servo_compensation_{left}", station.compensation_pivot),
                                  (f"compensation_arm_{right}", f"servo_compensation_{right}", station.compensation_pivot)):
            out = asm.instance(servo).placement(state("standby"))
            assert np.allclose(out[:3, 2], [np.sign(out[0, 2]), 0, 0]) and out[1:3, 3] == pytest.approx(pivot)
            adapter = asm.instance("servo_horn_adapter_" + servo.removeprefix("servo_")).placement(state("standby"))
            assert adapter[1:3, 3] == pytest.approx(pivot)
            for st in STATES + LOWER_STATES:
                assert asm.instance(arm).placement(st)[1:3, 3] == pytest.approx(pivot), (arm, st.name)
        for pivot in (station.support_pivot, station.bonding_pivot):
            centre, apothem = centre_and_apothem(hole_at(cheek_holes(frame, left_x), *pivot))
            assert centre == pytest.approx(pivot, abs=1e-6) and apothem == pytest.approx(pin_r, abs=1e-6)


def test_the_bottom_fold_lift_on_the_mesh_is_the_models_reflected(four, dev, asm, report):
    wi = four.wrinkle_inducer
    model = float(support_arm_tip_lift_mm(wi.support_arm_length_mm, wi.pivot_z_mm, wi.rest_angle_deg,
                                          wi.rotation_deg))
    bottom = dev.layout.stations[1]
    hub = dev.support_arm.hub_radius_mm
    for side, _ in bottom.sides:
        arm = asm.instance(f"support_arm_{side}").posed(state("lower_induced_right"))
        verts, _ = arm.arrays()
        r = np.hypot(verts[:, 1] - bottom.support_pivot[0], verts[:, 2] - bottom.support_pivot[1])
        lowest = float(verts[r > hub + 1e-6, 2].min())
        assert lowest == pytest.approx(-model, abs=1e-6)  # the fold is pushed down, z mirrored
        # and measured the check's way, on the arm turned back over
        up = arm.transform(MZ @ MX)
        assert measure_tip_lift_mm(up, (bottom.support_pivot[0], -bottom.support_pivot[1]), hub) == \
            pytest.approx(model, abs=1e-6)
    lifts = {s.state.name: s.tip_lift_mm for s in report.states}
    assert lifts["lower_induced_left"] == pytest.approx(model, abs=1e-6)
    assert lifts["lower_inducing"] == pytest.approx(lifts["inducing"], abs=1e-6)
    assert lifts["lower_compensation_left"] == pytest.approx(0.0, abs=1e-6)


def test_bom_lists_six_servos_four_tape_guides_and_the_lower_pins(kit):
    rows = list(csv.DictReader(io.StringIO(kit["bom.csv"].decode())))
    servo = next(r for r in rows if r["item"].startswith("servo "))
    assert int(servo["quantity"]) == 6 and "servo_compensation_lower_right" in servo["used_in"]
    printed = {r["item"]: int(r["quantity"]) for r in rows if r["category"] == "printed"}
    assert printed["tape_guide"] == 4 and printed["servo_horn_adapter"] == 6
    assert printed["support_arm"] == printed["bonding_arm"] == printed["compensation_arm"] == 4
    assert printed["support_crank"] == printed["bonding_crank"] == printed["coupler_link"] == 2
    pins = [r for r in rows if r["category"] == "shaft and pin" and "pin" in r["item"]]
    used = ", ".join(r["used_in"] for r in pins).split(", ")
    assert {"support_pin_lower", "bonding_pin_lower", "compensation_pin_lower_left",
            "compensation_pin_lower_right"} <= set(used)
    assert sum(int(r["quantity"]) for r in pins) == 8
    tape = next(r for r in rows if r["item"] == "tape")
    assert int(tape["quantity"]) == 4
    assert any("lower tape guide" in r["specification"] for r in rows)


def test_plates_and_instructions_include_the_bottom_set(kit, asm):
    items = [i for p in json.loads(kit["kit.json"])["plates"] for i in p["items"]]
    for part, n in (("tape_guide", 4), ("support_arm", 4), ("servo_horn_adapter", 6), ("coupler_link", 2)):
        assert sum(i.rsplit("_", 1)[0] == part for i in items) == n, part
    text = kit["instructions.md"].decode()
    assert "Lower wrinkle inducer" in text and "Lower tape guides" in text
    added = [n for s in instructions.steps(asm) for n in s.parts]
    assert sorted(added) == sorted(i.name for i in asm.instances)  # each instance in exactly one step


def test_wiring_table_and_supply_cover_the_six_servos(four, kit, asm):
    """The instructions' wiring table is the pin map controller.json gets (GP3, GP10, GP11 for the
    bottom set), one row per servo of the assembly; the supply is rated for all six at once."""
    from vinedesign.controller.config import build_config

    pins = build_config(derive(four))["pins"]
    text = kit["instructions.md"].decode()
    for name, gp in pins.items():
        assert f"| `{name}` | GP{gp} | {instructions.PICO_PIN[gp]} |" in text, name
    for name, gp in (("servo_inducer_bottom", 3), ("servo_compensation_lower_left", 10),
                     ("servo_compensation_lower_right", 11)):
        assert pins[name] == gp
    servos = sorted(i.name for i in asm.instances if i.part is None and i.name.startswith("servo_"))
    assert len(servos) == len([n for n in pins if n.startswith("servo_")]) == 6
    rows = list(csv.DictReader(io.StringIO(kit["bom.csv"].decode())))
    supply = next(r for r in rows if r["item"] == "power supply")
    assert "at least 4 A" in supply["specification"] and "all 6 servos" in supply["specification"]
    assert "at least 4 A" in kit["bom.md"].decode()


def test_loader_refuses_cheeks_that_cannot_hold_six_servos(capsys):
    args = ["--set", "compensation_arm.pivot_z_mm=12", "--set", "compensation_arm.pivot_y_mm=-125",
            "--set", "compensation_arm.rotation_deg=10"]
    with pytest.raises(DesignError) as exc:
        load_design(FOUR, [a for a in args if a != "--set"])
    text = str(exc.value)
    assert "compensation_arm.pivot_y_mm = -125" in text and "cannot hold its servos" in text
    assert "servo_inducer_bottom and servo_compensation_lower_right" in text and "valid:" in text
    assert main(["check", str(FOUR)] + args) == 2
    assert "cannot hold its servos" in capsys.readouterr().err
    # the same pivots on the two-tape device: its compensation servo's pocket runs into the
    # inducer's (check found 7 collisions there when the rule covered four tapes only)
    with pytest.raises(DesignError) as exc:
        load_design(None, [a for a in args if a != "--set"])
    assert "servo_inducer and servo_compensation" in str(exc.value) and "cannot hold its servos" in str(exc.value)


def test_the_station_overlap_rule_names_key_value_rule_and_what_is_valid(dev):
    lay = dev.layout
    squeezed = replace(dev, layout=replace(lay, lower_station_offset_mm=lay.lower_station_offset_mm - 10.0))
    problems = [p for p in check_rules(squeezed) if p.key == "tape.layers"]
    assert len(problems) == 1
    p = problems[0]
    assert p.value == "both" and "two tapes too close to fit two inducers" in p.rule
    assert "offset by 132.928 mm, 10 mm too little" in p.rule and f"{lay.lower_station_offset_mm:.6g}" in p.valid
    assert not [q for q in check_rules(dev)]


def test_four_tape_rules_evaluate_on_arrays(four):
    pz = np.array([15.0, 12.0, 13.0])
    py = np.array([-150.0, -125.0, -140.0])
    arr = derive_arrays({"compensation_arm.pivot_z_mm": pz, "compensation_arm.pivot_y_mm": py,
                         "compensation_arm.rotation_deg": np.full(3, 10.0)}, four)
    bad = np.zeros(3, dtype=bool)
    for name, f in rule_failures(arr):
        if name == "cheeks_hold_their_servo_pockets":
            bad |= np.broadcast_to(np.asarray(f.bad), (3,))
    assert bad.tolist() == [False, True, False]


def test_build_writes_single_watertight_shells_for_four_tapes(tmp_path):
    out = tmp_path / "four"
    assert main(["build", "--set", "tape.layers=both", "--out", str(out)]) == 0
    record = json.loads((out / "manifest.json").read_text())
    q = {f["part"]: f["quantity"] for f in record["files"]}
    assert q["support_arm"] == 4 and q["tape_guide"] == 4 and q["servo_horn_adapter"] == 6
    for f in record["files"]:
        mesh = trimesh.load(out / f["file"], file_type="stl")
        assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 1, f["file"]


def test_the_two_tape_design_is_unchanged(reference):
    d = derive(reference)
    lay = d.layout
    assert len(lay.stations) == 1 and not lay.four_tapes and lay.states == STATES
    assert lay.lower_station_offset_mm == 0.0 and lay.stations[0].tape_guide_y_mm == lay.tape_guide_y_mm
    assert list(lay.servo_mounts) == ["servo_inducer", "servo_compensation_left", "servo_compensation_right"]
    assert {p.name: p.count(d) for p in PARTS} == {p.name: p.quantity for p in PARTS}
    names = [i.name for i in assemble(reference).instances]
    assert not [n for n in names if bottom_of(n)]
    assert "station" not in check_assembly(reference).as_dict()["states"][0]
