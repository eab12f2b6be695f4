"""Bad inputs get exit 2 and a message naming what was wrong; unphysical fits are refused; the hash is canonical."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from vinedesign.cli import main
from vinedesign.device import derive, load_design
from vinedesign.inputs import LIMITS, MAX_DEPTH, check_toml_text, parse_json, FileReadError
from vinedesign.model.calibration import (
    MeasurementError,
    calibrate,
    largest_planar_turn_deg,
    load_calibration,
    parse_measurements,
)

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "parts" / "two-tape-prototype.toml"
SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"
BIG = "9" * 400


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.err


def with_line(key: str, value: str, tmp_path: Path) -> Path:
    """The reference design with ``key = ...`` (the first one) replaced by ``key = value``."""
    lines = REFERENCE.read_text().splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.split("=")[0].strip() == key)
    lines[i] = f"{key} = {value}"
    path = tmp_path / "d.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("key,section", [("gear_teeth", "rollers"), ("core_diameter_mm", "rollers"),
                                         ("pressure_kpa", "tube"), ("count", "compensation_arm")])
def test_a_400_digit_integer_is_out_of_range(tmp_path, capsys, key, section):
    path = with_line(key, BIG, tmp_path)
    code, err = run(["predict", path], capsys)
    assert code == 2
    assert f"{section}.{key} = 'an integer of 400 digits': out of range; valid:" in err


def test_an_integer_tomllib_cannot_convert_is_refused(tmp_path, capsys):
    path = with_line("gear_teeth", "9" * 5000, tmp_path)
    code, err = run(["predict", path], capsys)
    assert code == 2 and "not valid TOML" in err and "4300 digits" in err


@pytest.mark.parametrize("override,rule", [
    ("rollers.gear_module_mm=1e-308", "valid: a number in [0.2, 10]"),
    ("servo.mount_hole_diameter_mm=5e-324", "valid: a number in [0.01, 10]"),
    ("rollers.gear_face_width_mm=1e-6", "valid: a number in [0.01, 100]"),
    ("rollers.gear_teeth=" + "9" * 150, "out of range"),
    ("rollers.gear_teeth=" + "9" * 400, "at most 200 characters"),
    ("rollers.gear_teeth=" + "[" * 150, "must be an integer"),
])
def test_tiny_and_huge_overrides(capsys, override, rule):
    code, err = run(["predict", REFERENCE, "--set", override], capsys)
    assert code == 2 and rule in err


def test_an_arm_inside_its_hub_names_the_key(capsys):
    code, err = run(["check", REFERENCE, "--set", "wrinkle_inducer.support_arm_length_mm=1"], capsys)
    assert code == 2
    assert "wrinkle_inducer.support_arm_length_mm" in err


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + REFERENCE.read_bytes())
    assert load_design(path).hash == load_design(REFERENCE).hash


def test_odd_design_files(tmp_path, capsys):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (LIMITS["design"] + 1))
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'[tube]\nmaterial = "\xe9"\n')
    dotted = tmp_path / "dotted.toml"
    dotted.write_text("a." * 100_000 + "b = 1\n")  # tomllib would take minutes and gigabytes
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    cases = {"/dev/zero": "is a device, not a regular file", fifo: "is a FIFO (named pipe)",
             big: "more than the 1 MB limit", latin: "is not UTF-8 text (byte 0xe9",
             dotted: "dotted key of more than 16 parts", deep: f"nested more than {MAX_DEPTH} levels",
             tmp_path: "is a folder", tmp_path / "none.toml": "does not exist"}
    done = threading.Event()
    # a FIFO must be refused without opening it: opening waits for a writer forever
    watchdog = threading.Timer(20, lambda: done.is_set() or os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    watchdog.start()
    try:
        for path, reason in cases.items():
            code, err = run(["predict", path], capsys)
            assert code == 2, path
            assert f"DESIGN = '{path}'" in err and reason in err, err
    finally:
        done.set()
        watchdog.cancel()


MAP_OK = {"type": "FeatureCollection", "features": [
    {"type": "Feature", "properties": {"role": "obstacle"},
     "geometry": {"type": "Polygon", "coordinates": [[[100, 100], [200, 100], [200, 200], [100, 100]]]}}]}


@pytest.mark.parametrize("content,reason", [
    (json.dumps(MAP_OK).replace("200, 200", BIG + ", 200"), "an integer of 400 digits"),
    (json.dumps(MAP_OK).replace("200, 200", "1e400, 200"), "beyond the range of a float"),
    (json.dumps(MAP_OK).replace("200, 200", "NaN, 200"), "NaN, which is not a finite number"),
    ("[" * 100_000 + "]" * 100_000, f"nested more than {MAX_DEPTH} levels"),
    (b'{"type": "\xff"}', "is not UTF-8 text (byte 0xff at offset 10)"),
])
def test_odd_map_files(tmp_path, capsys, content, reason):
    path = tmp_path / "map.json"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    code, err = run(["plan", "--start", "0,0,90", "--goal", "400,900", "--map", path], capsys)
    assert code == 2
    assert f"--map {path}: " in err and reason in err


def test_json_parse_limits_keep_good_documents():
    doc = parse_json(json.dumps(MAP_OK), "--map", "m", "GeoJSON")
    assert doc == MAP_OK
    assert parse_json(json.dumps(["[" * 40 + '\\"{']), "x", "m", "v") == ["[" * 40 + '\\"{']  # brackets in a string
    with pytest.raises(FileReadError, match="nested more than"):
        parse_json("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "x", "m", "v")
    assert parse_json("[" * MAX_DEPTH + "]" * MAX_DEPTH, "x", "m", "v") is not None
    assert check_toml_text(REFERENCE.read_text()) is None


def test_a_10_mb_csv_cell(tmp_path, capsys):
    path = tmp_path / "m.csv"
    path.write_text("sequence_id,turn_index,side,planar_angle_deg\na,1,L," + "x" * 10_000_000 + "\n")
    code, err = run(["calibrate", REFERENCE, "--measurements", path, "--out", tmp_path / "c.json"], capsys)
    assert code == 2
    assert "line 2" in err and "field larger than field limit" in err
    assert not (tmp_path / "c.json").exists()


def test_calibration_json_with_a_huge_factor(tmp_path, capsys):
    path = tmp_path / "cal.json"
    path.write_text('{"format": "vinedesign-calibration", "version": 1, "factor": ' + BIG + "}")
    for argv in (["predict", REFERENCE, "--calibration", path],
                 ["config", REFERENCE, "--calibration", path, "--out", tmp_path / "ctl"]):
        code, err = run(argv, capsys)
        assert code == 2 and "an integer of 400 digits" in err
    assert not (tmp_path / "ctl").exists()


def test_config_plan_deeply_nested(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    plan.write_text('{"steps": ' + "[" * 100_000 + "]" * 100_000 + "}")
    code, err = run(["config", REFERENCE, "--plan", plan, "--out", tmp_path / "ctl"], capsys)
    assert code == 2 and f"--plan {plan}: is nested more than" in err


def test_negative_zero_hashes_as_zero():
    a = load_design(REFERENCE, ["wrinkle_inducer.pivot_z_mm=0.0"])
    b = load_design(REFERENCE, ["wrinkle_inducer.pivot_z_mm=-0.0"])
    assert a.hash == b.hash == load_design(REFERENCE).hash
    assert load_design(REFERENCE, ["wrinkle_inducer.pivot_z_mm=1e-9"]).hash != a.hash


# ---- sane fits ---------------------------------------------------------------------------------

def _synthetic(transform) -> str:
    out = []
    for line in SYNTHETIC.read_text().splitlines():
        if line.startswith("#") or line.startswith("sequence_id"):
            out.append(line)
            continue
        cells = line.split(",")
        out.append(",".join(transform(cells)))
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def reference():
    return load_design(REFERENCE)


def test_the_shipped_measurements_still_calibrate(reference):
    cal = calibrate(parse_measurements(SYNTHETIC.read_text()), reference, derive(reference).nominal_planar_turn_deg)
    assert cal.factor == pytest.approx(0.969, abs=0.001)


def test_right_turns_written_negative_are_a_sign_error(reference):
    text = _synthetic(lambda c: c[:3] + [str(-float(c[3])) if c[2] == "R" else c[3]] + c[4:])
    with pytest.raises(MeasurementError, match=r"right turns are negative.*sign error") as exc:
        calibrate(parse_measurements(text, "neg.csv"), reference, derive(reference).nominal_planar_turn_deg)
    assert "median -21." in str(exc.value)


def test_all_zero_angles_are_no_turn(reference):
    text = _synthetic(lambda c: c[:3] + ["0"] + c[4:])
    with pytest.raises(Exception, match=r"factor 0 \+/- 0: not clearly above 0"):
        calibrate(parse_measurements(text, "zero.csv"), reference, derive(reference).nominal_planar_turn_deg)


def test_turns_beyond_the_fold_limit(reference):
    limit = largest_planar_turn_deg(reference)
    assert limit == pytest.approx(90 * 2 ** -0.5)  # 90 deg cos 45 deg, the paper's projection
    exact = reference.with_values({"model.planar_projection": "exact"})
    assert largest_planar_turn_deg(exact) == pytest.approx(90.0)
    text = _synthetic(lambda c: c[:3] + ["178.5"] + [""] * len(c[4:]))
    with pytest.raises(MeasurementError, match=r"larger than any turn one wrinkle makes.*at most 63.6 deg"):
        calibrate(parse_measurements(text, "big.csv"), reference, derive(reference).nominal_planar_turn_deg)


def test_a_fit_whose_turn_exceeds_the_limit(reference):
    # turns of 60 deg (allowed) on a design whose nominal is 22 deg, from folds that say 10 deg:
    # the factor is measured against the folds, the design's calibrated turn is then 6 x 22 deg
    text = _synthetic(lambda c: c[:3] + ["60"] + ["7"] * len(c[4:]))
    with pytest.raises(Exception, match=r"more than one wrinkle can turn \(63.6 deg"):
        calibrate(parse_measurements(text, "folds.csv"), reference, derive(reference).nominal_planar_turn_deg)


def test_a_calibration_file_with_factor_zero_is_refused(tmp_path):
    d = load_design(REFERENCE)
    cal = calibrate(parse_measurements(SYNTHETIC.read_text()), d, derive(d).nominal_planar_turn_deg)
    d = cal.as_dict()
    d["factor"] = 0.0
    path = tmp_path / "c.json"
    path.write_text(json.dumps(d))
    with pytest.raises(Exception, match=r"factor = 0.0 must be > 0"):
        load_calibration(path)


def test_calibrate_out_onto_a_folder_exits_2(tmp_path, capsys):
    code, err = run(["calibrate", REFERENCE, "--measurements", SYNTHETIC, "--out", tmp_path], capsys)
    assert code == 2 and f"--out {tmp_path}: is a folder" in err
    assert os.listdir(tmp_path) == []


def test_without_a_parts_folder_the_packaged_reference_loads(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d = load_design()
    assert d.hash == load_design(REFERENCE).hash and "designs" in d.source
