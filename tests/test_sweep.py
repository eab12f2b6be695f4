"""The sweep: --vary parsing, the bad-input table, CSV values against the model, reasons, plots, CLI."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from conftest import REFERENCE

from vinedesign.cli import main
from vinedesign.device import load_design
from vinedesign.errors import DesignError, InputError
from vinedesign.device import predict_design
from vinedesign.model.calibration import fit_turn_model
from vinedesign.sweep import make_grid, parse_vary, run_sweep
from vinedesign.sweep.evaluate import PREDICTION_COLUMNS, check_columns
from vinedesign.sweep.grid import MAX_DESIGNS
from vinedesign.sweep.validity import REASON_SEPARATOR

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def read_rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_range_includes_stop_and_has_no_float_noise():
    assert parse_vary("wrinkle_inducer.rotation_deg=0.1:0.3:0.1").values.tolist() == [0.1, 0.2, 0.3]
    assert parse_vary("tube.flat_width_mm=120:100:-10").values.tolist() == [120.0, 110.0, 100.0]
    assert parse_vary("wrinkle_inducer.rotation_deg=5:6:2").values.tolist() == [5.0]
    assert parse_vary("rollers.gear_teeth=20:24:2").values.tolist() == [20, 22, 24]
    axis = parse_vary("model.planar_projection=paper,exact")
    assert axis.values.tolist() == ["paper", "exact"] and axis.in_range.all()


def test_out_of_range_values_are_kept_and_marked():
    axis = parse_vary("wrinkle_inducer.rotation_deg=0,15,95")
    assert axis.values.tolist() == [0.0, 15.0, 95.0]
    assert axis.in_range.tolist() == [False, True, False]


@pytest.mark.parametrize("text, words", [
    ("wrinkle_inducer.rotaton_deg=1:2:1", ["unknown design key", "did you mean 'wrinkle_inducer.rotation_deg'"]),
    ("nosuch.key=1,2", ["unknown design key", "section.key"]),
    ("wrinkle_inducer.rotation_deg=5:30", ["START:STOP:STEP"]),
    ("wrinkle_inducer.rotation_deg=5:30:x", ["'x' must be a number"]),
    ("wrinkle_inducer.rotation_deg=5:30:-1", ["points away from STOP", "a positive STEP"]),
    ("wrinkle_inducer.rotation_deg=30:5:1", ["points away from STOP", "a negative STEP"]),
    ("wrinkle_inducer.rotation_deg=5:30:0", ["the step is 0"]),
    ("wrinkle_inducer.rotation_deg=0:90:1e-7", ["values", "at most 10,000,000 values per axis"]),
    ("rollers.gear_teeth=20:30:0.5", ["must be a whole number", "integer key"]),
    ("model.planar_projection=paper,exat", ["not a choice", "did you mean 'exact'"]),
    ("model.planar_projection=a:b:c", ["string key", "has no range"]),
    ("wrinkle_inducer.rotation_deg=1,,2", ["empty value"]),
    ("wrinkle_inducer.rotation_deg", ["must look like KEY="]),
])
def test_bad_vary_names_argument_value_rule_and_valid(text, words):
    with pytest.raises(InputError) as err:
        parse_vary(text)
    msg = str(err.value)
    assert msg.startswith(f"--vary {text!r}:") and "valid:" in msg
    for w in words:
        assert w in msg, msg


def test_grid_level_errors():
    with pytest.raises(InputError, match="varied twice"):
        make_grid(["tube.flat_width_mm=100,105", "tube.flat_width_mm=110"])
    with pytest.raises(InputError, match="also given with --set"):
        make_grid(["tube.flat_width_mm=100,105"], ["tube.flat_width_mm=110"])
    big = ["wrinkle_inducer.rotation_deg=1:90:0.0001", "tube.flat_width_mm=1:1000:0.01"]
    with pytest.raises(InputError, match=f"at most {MAX_DESIGNS:,} designs"):
        make_grid(big)


def test_grid_too_big_for_memory_is_refused_before_any_work(tmp_path, reference, monkeypatch):
    import vinedesign.sweep.run as run

    monkeypatch.setattr(run, "_available_memory_bytes", lambda: 10_000)
    grid = make_grid(["wrinkle_inducer.rotation_deg=1:40:1", "wrinkle_inducer.support_arm_length_mm=40:100:1"])
    with pytest.raises(InputError, match="more than half the memory available"):
        run_sweep(reference, grid, tmp_path, progress=False)
    assert not (tmp_path / "results.csv").exists()


@pytest.fixture(scope="module")
def two_key_sweep(tmp_path_factory):
    """rotation x arm length around the reference, with values out of range and rule-breaking folds."""
    base = load_design(REFERENCE)
    grid = make_grid(["wrinkle_inducer.rotation_deg=0,5,15,30,60,95",
                      "wrinkle_inducer.support_arm_length_mm=20:140:30"])
    out = tmp_path_factory.mktemp("sweep2")
    return base, grid, run_sweep(base, grid, out, progress=False)


def test_one_row_per_design_in_grid_order(two_key_sweep):
    base, grid, result = two_key_sweep
    rows = read_rows(result.csv_path)
    assert len(rows) == grid.size == 6 * 5
    for i, row in enumerate(rows):
        expected = grid.row_values(i)
        assert int(row["index"]) == i
        for k, v in expected.items():
            assert float(row[k]) == v


def test_csv_values_equal_the_model_for_valid_rows(two_key_sweep):
    base, grid, result = two_key_sweep
    rows = read_rows(result.csv_path)
    checked = 0
    for i, row in enumerate(rows):
        if row["valid"] != "true":
            continue
        design = base.with_values(grid.row_values(i))
        pred = predict_design(design)
        for col in PREDICTION_COLUMNS:
            assert float(row[col]) == pytest.approx(pred[col], rel=1e-12, abs=1e-12), col
        for col in check_columns(base):
            name, _, key = col.partition(".")
            if key == "status":
                assert row[col] == pred["checks"][name]["status"]
            else:
                want = pred["checks"][name][key]
                assert float(row[col]) == pytest.approx(want, rel=1e-12, abs=1e-12) or (
                    math.isinf(want) and math.isinf(float(row[col]))), col
        failing = [n for n, c in pred["checks"].items() if c["status"] == "fail"]
        assert (row["feasible"] == "true") == (not failing)
        assert row["reason"] == ("" if not failing else "checks failed: " + ", ".join(failing))
        checked += 1
    assert checked >= 8


def test_invalid_rows_are_recorded_with_the_loaders_reasons(two_key_sweep):
    base, grid, result = two_key_sweep
    rows = read_rows(result.csv_path)
    invalid = [(i, r) for i, r in enumerate(rows) if r["valid"] == "false"]
    assert len(invalid) >= 10  # rotation 0 and 95 (range) and the long arms (fold rules)
    for i, row in invalid:
        values = grid.row_values(i)
        with pytest.raises(DesignError) as loader:
            base.with_values(values)
        assert row["feasible"] == "false" and row["reason"]
        if values["wrinkle_inducer.rotation_deg"] in (0.0, 95.0):
            assert row["reason"].startswith("wrinkle_inducer.rotation_deg = ")
            assert "out of range" in row["reason"]
        else:
            # the loader's cross-field problems, word for word (the rules run on the derived device)
            assert row["reason"] == REASON_SEPARATOR.join(str(p) for p in loader.value.problems)
        # the numbers are still the model's (computed for every row)
        assert row["fold_length_mm"] != ""


def test_heat_maps_and_record_written(two_key_sweep):
    base, grid, result = two_key_sweep
    names = {p.name for p in result.plots}
    assert {"planar_turn_angle_deg.png", "fold_length_mm.png", "feasibility.png", "torque.margin.png"} <= names
    for p in result.plots:
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000
    assert result.record["designs"] == 30 and result.record["valid"] == result.n_valid
    assert (result.out_dir / "sweep.json").stat().st_size > 0


def test_one_key_line_plots_and_string_axis(tmp_path, reference):
    grid = make_grid(["tube.flat_width_mm=60:160:20"])
    result = run_sweep(reference, grid, tmp_path / "a", progress=False)
    assert len(result.plots) >= 9 and all(p.read_bytes().startswith(PNG_MAGIC) for p in result.plots)
    rows = read_rows(result.csv_path)
    # rollers 115 mm long: widths of 120 mm and more break rollers_span_tube
    for row in rows:
        wide = float(row["tube.flat_width_mm"]) >= 115.0
        assert (row["valid"] == "false") == wide
        if wide:
            assert "rollers must be longer than the flat tube is wide" in row["reason"]
    grid = make_grid(["model.planar_projection=paper,exact", "wrinkle_inducer.rotation_deg=10,20"])
    result = run_sweep(reference, grid, tmp_path / "b", progress=False)
    rows = read_rows(result.csv_path)
    exact = [r for r in rows if r["model.planar_projection"] == "exact"]
    theta = math.radians(float(exact[0]["bend_angle_deg"]))
    assert float(exact[0]["planar_turn_angle_deg"]) == pytest.approx(
        math.degrees(math.atan(math.tan(theta) * math.cos(math.radians(45.0)))), rel=1e-12)
    assert any(p.name == "feasibility.png" for p in result.plots)


def test_three_keys_stream_without_plots_and_chunks_agree(tmp_path, reference):
    varies = ["wrinkle_inducer.rotation_deg=5:25:5", "wrinkle_inducer.support_arm_length_mm=50:90:10",
              "rollers.centre_distance_mm=36,37.5,40"]
    grid = make_grid(varies)
    small = run_sweep(reference, grid, tmp_path / "small", progress=False, chunk_rows=7)
    one = run_sweep(reference, grid, tmp_path / "one", progress=False)
    assert small.plots == [] and one.plots == []
    assert small.csv_path.read_text() == one.csv_path.read_text()
    rows = read_rows(one.csv_path)
    # centre distance 36 (the gears need 37.5) breaks side_gears_mesh on every row
    assert all("side gears mesh only if" in r["reason"] for r in rows if r["rollers.centre_distance_mm"] == "36.0")


def test_calibrated_sweep_scales_the_planar_turn(tmp_path, reference):
    nominal = predict_design(reference)["nominal_planar_turn_angle_deg"]
    streak = np.zeros(20)
    angles = 0.9 * nominal + np.linspace(-1.0, 1.0, 20)
    cal = fit_turn_model(angles, np.full(20, nominal), streak)
    grid = make_grid(["wrinkle_inducer.rotation_deg=10,15,20"])
    result = run_sweep(reference, grid, tmp_path, progress=False, plots=False, calibration=cal)
    for row in read_rows(result.csv_path):
        assert float(row["planar_turn_angle_deg"]) == pytest.approx(
            float(row["nominal_planar_turn_angle_deg"]) * cal.factor, rel=1e-12)


def test_rules_reason_mode_names_the_rules(tmp_path, reference):
    grid = make_grid(["wrinkle_inducer.support_arm_length_mm=60,300"])
    result = run_sweep(reference, grid, tmp_path, progress=False, plots=False, reasons="rules")
    rows = read_rows(result.csv_path)
    assert rows[0]["reason"] == ""
    assert "breaks rule fold_fits_the_tube" in rows[1]["reason"]


def test_cli_sweep_writes_results_and_reports(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["sweep", str(REFERENCE), "--vary", "wrinkle_inducer.rotation_deg=10:20:5",
               "--vary", "wrinkle_inducer.support_arm_length_mm=60,70", "--out", str(out), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "6 designs (3 x 2)" in text and "feasible" in text
    assert len(read_rows(out / "results.csv")) == 6
    assert (out / "plots" / "feasibility.png").exists()


@pytest.mark.parametrize("args, words", [
    (["--vary", "wrinkle_inducer.rotaton_deg=1:2:1"], "did you mean 'wrinkle_inducer.rotation_deg'"),
    (["--vary", "wrinkle_inducer.rotation_deg=5:1:1"], "a negative STEP"),
    ([], "no key is varied"),
    (["--vary", "wrinkle_inducer.rotation_deg=5,6", "--workers", "0"], "--workers 0"),
    (["--vary", "wrinkle_inducer.rotation_deg=5,6", "--scheduler", "tcp://127.0.0.1:1"], "add --geometry"),
])
def test_cli_bad_input_exits_2_without_traceback(tmp_path, capsys, args, words):
    rc = main(["sweep", str(REFERENCE), "--out", str(tmp_path), "--no-progress", *args])
    assert rc == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_a_huge_whole_number_in_a_vary_list_is_refused_not_overflowed():
    """Found by the CLI fuzz in random mode: 10^23 for an integer key overflowed the grid's int64."""
    for spec in ("rollers.gear_teeth=20,100000000000000000000000", "rollers.gear_teeth=-1e30,20"):
        with pytest.raises(InputError, match=r"out of range \(a whole number must be below 2\^53\)"):
            parse_vary(spec)
    assert parse_vary("rollers.gear_teeth=20,9007199254740991").values.tolist() == [20, 9007199254740991]
