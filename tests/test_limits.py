"""Every user-sized input has a limit (vinedesign.limits), a message naming the field, the value,
the rule and what is valid, and exit 2; and the messages that misled now say what is true.

Each limit is tested on both sides where that is cheap (the limit itself accepted, one more
refused); where the accepted side would be slow the limit is lowered with monkeypatch and the
same code path is exercised. Inputs are SYNTHETIC.
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from vinedesign import limits
from vinedesign.cli import main
from vinedesign.commands import controller as controller_cmd
from vinedesign.controller import session
from vinedesign.inputs import split_value_message
from vinedesign.design.schema import field
from vinedesign.errors import DesignError, InputError, Problem
from vinedesign.exchange.printer import Printer, fit_problems
from vinedesign.model import bend3d
from vinedesign.model.calibration import MeasurementError, parse_measurements
from vinedesign.plan.maps import parse_map
from vinedesign.plan3d import scene as scene_mod
from vinedesign.plan3d.scene import Scene, load_scene

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "parts" / "two-tape-prototype.toml"


def run(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse-level usage errors
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# ---------------------------------------------------------------- strings in a design
def _with_servo_model(value: str) -> str:
    """The reference design's text with ``[servo] model`` set to ``value``."""
    out, section = [], None
    for ln in REFERENCE.read_text().splitlines():
        s = ln.strip()
        if s.startswith("[") and s.endswith("]"):
            section = s[1:-1]
        if section == "servo" and s.split("=")[0].strip() == "model":
            ln = f'model = "{value}"'
        out.append(ln)
    return "\n".join(out) + "\n"


def test_a_huge_string_in_a_design_is_refused_at_once_with_a_short_message(tmp_path, capsys):
    design = tmp_path / "big.toml"
    design.write_text(_with_servo_model("x" * 1_000_000))
    t0 = time.perf_counter()
    code, out, err = run(["predict", design], capsys)
    assert code == 2
    assert "servo.model" in err and f"more than {limits.MAX_DESIGN_STRING_CHARS}" in err
    assert "1,000,000 characters long" in err
    assert len(err) < 2000, "the value is named, not echoed"
    assert time.perf_counter() - t0 < 60  # generous: the refusal is in the loader (150 s before)


def test_a_string_at_the_limit_is_accepted_and_one_more_is_not(tmp_path):
    from vinedesign.device import load_design

    ok = load_design(str(REFERENCE), [f"servo.model={'m' * limits.MAX_DESIGN_STRING_CHARS}"])
    assert ok.servo.model == "m" * limits.MAX_DESIGN_STRING_CHARS
    big = tmp_path / "d.toml"
    big.write_text(_with_servo_model("m" * (limits.MAX_DESIGN_STRING_CHARS + 1)))
    with pytest.raises(DesignError) as e:
        load_design(str(big), [])
    (p,) = [p for p in e.value.problems if p.key == "servo.model"]
    assert p.valid == f"a string of at most {limits.MAX_DESIGN_STRING_CHARS} characters"
    assert field("servo.model").range_text() == p.valid


def test_a_problem_names_a_huge_value_instead_of_echoing_it():
    text = str(Problem("servo.model", "y" * 100_000, "too long", "short"))
    assert len(text) < 300 and "100,002 characters" in text  # repr adds the two quotes


# ---------------------------------------------------------------- measurement rows and kinds
def _rows(n: int) -> str:
    lines = ["sequence_id,turn_index,side,planar_angle_deg"]
    lines += [f"s{k // 4},{k % 4 + 1},{'L' if k % 2 else 'R'},{20 + k % 3}" for k in range(n)]
    return "\n".join(lines) + "\n"


def test_measurement_rows_at_the_limit_are_read_and_one_more_is_refused(monkeypatch):
    monkeypatch.setattr("vinedesign.model.calibration.MAX_MEASUREMENT_ROWS", 400)
    assert len(parse_measurements(_rows(400), "m.csv")) == 400
    with pytest.raises(MeasurementError) as e:
        parse_measurements(_rows(401), "m.csv")
    assert "more than 400 measured turns" in str(e.value) and "at most 400 rows" in str(e.value)


def test_a_300000_row_file_is_refused_quickly():
    t0 = time.perf_counter()
    with pytest.raises(MeasurementError) as e:
        parse_measurements(_rows(300_000), "big.csv")
    assert f"more than {limits.MAX_MEASUREMENT_ROWS:,} measured turns" in str(e.value)
    assert time.perf_counter() - t0 < 20  # it stops reading at the limit


def test_calibrate_given_a_plan_says_what_the_file_is_and_what_it_wants(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    steps = [{"op": "grow", "length_mm": 100.0 + k} for k in range(60)]
    plan.write_text(json.dumps({"steps": steps, "length_mm": 7000.0, "centreline": [[0, 0]] * 50}))
    assert len(plan.read_text()) > 2000
    code, out, err = run(["calibrate", "--measurements", plan, "--out", tmp_path / "c.json"], capsys)
    assert code == 2
    assert "is a plan" in err and "not a CSV file of measured turns" in err
    assert "sequence_id, turn_index, side, planar_angle_deg" in err
    assert '"steps"' not in err and len(err) < 700
    assert not (tmp_path / "c.json").exists()


def test_a_calibration_given_as_measurements_is_named():
    with pytest.raises(MeasurementError) as e:
        parse_measurements(json.dumps({"format": "vinedesign-calibration", "factor": 1.0}), "cal.json")
    assert "is a calibration" in str(e.value)


# ---------------------------------------------------------------- planar maps
def _map(n: int, ring_points: int = 5) -> dict:
    feats = []
    for i in range(n):
        x, y = (i % 100) * 40.0, (i // 100) * 40.0 + 2000.0
        if ring_points == 5:
            ring = [[x, y], [x + 10, y], [x + 10, y + 10], [x, y + 10], [x, y]]
        else:
            a = np.linspace(0, 2 * np.pi, ring_points, endpoint=False)
            ring = np.column_stack([x + 10 * np.cos(a), y + 10 * np.sin(a)]).tolist()
            ring.append(ring[0])
        feats.append({"type": "Feature", "properties": {"role": "obstacle"},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
    return {"type": "FeatureCollection", "features": feats}


def test_map_obstacles_at_the_limit_are_read_and_one_more_is_refused(monkeypatch):
    monkeypatch.setattr("vinedesign.plan.maps.MAX_MAP_OBSTACLES", 50)
    assert len(parse_map(_map(50)).obstacles) == 50
    with pytest.raises(InputError) as e:
        parse_map(_map(51))
    assert "more than 50 obstacle" in str(e.value) and "valid: at most 50 obstacle polygons" in str(e.value)


def test_a_map_of_10000_obstacles_is_refused_before_its_polygons_are_built():
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        parse_map(_map(10_000))
    assert "10,000 features" in str(e.value)
    assert time.perf_counter() - t0 < 5


def test_map_positions_have_a_limit(monkeypatch):
    monkeypatch.setattr("vinedesign.plan.maps.MAX_MAP_VERTICES", 1000)
    assert parse_map(_map(3, ring_points=300)).obstacles
    with pytest.raises(InputError) as e:
        parse_map(_map(4, ring_points=300))  # 4 x 301 positions
    assert "1,000 positions" in str(e.value) and "features[3]" in str(e.value)


# ---------------------------------------------------------------- 3D scenes and meshes
def test_a_scene_nested_50000_deep_is_refused_without_a_traceback(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text('{"boxes": ' + "[" * 50_000 + "]" * 50_000 + "}")
    with pytest.raises(InputError, match="nested more than"):
        load_scene(deep)
    code, out, err = run(["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--scene", deep], capsys)
    assert code == 2 and "--scene" in err


def test_scene_obstacles_at_the_limit_and_over(tmp_path, monkeypatch):
    monkeypatch.setattr(scene_mod, "MAX_SCENE_OBSTACLES", 20)
    boxes = [{"min_mm": [i * 20.0, 500, 0], "max_mm": [i * 20.0 + 5, 505, 5]} for i in range(21)]
    at, over = tmp_path / "at.json", tmp_path / "over.json"
    at.write_text(json.dumps({"boxes": boxes[:20]}))
    over.write_text(json.dumps({"boxes": boxes}))
    assert len(load_scene(at).obstacles) == 20
    with pytest.raises(InputError) as e:
        load_scene(over)
    assert "holds 21 obstacles, more than 20" in str(e.value)
    s = load_scene(at)  # and --box on top of a full scene
    with pytest.raises(InputError, match="more than 20 obstacles"):
        s.add_box([0, 0, 0], [1, 1, 1], "--box 1")


def test_mesh_triangles_and_file_size_have_limits(tmp_path, monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=50.0)  # 320 triangles
    path = tmp_path / "rock.stl"
    sphere.export(path)
    monkeypatch.setattr(scene_mod, "MAX_MESH_TRIANGLES", len(sphere.faces))
    s = Scene().add_mesh_file(path)
    with pytest.raises(InputError) as e:
        s.add_mesh_file(path)  # a second one: 640 in all
    assert f"more than {len(sphere.faces)} triangles" in str(e.value) and "simplify" in str(e.value)
    monkeypatch.setattr(scene_mod, "MAX_MESH_FILE_BYTES", os.path.getsize(path) - 1)
    with pytest.raises(InputError, match="a mesh file of at most"):
        Scene().add_mesh_file(path)
    for bad in (tmp_path, "/dev/zero", tmp_path / "missing.stl"):
        with pytest.raises(InputError):
            Scene().add_mesh_file(bad)


def test_a_scene_mesh_path_that_is_not_text_is_refused(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"meshes": [{"path": 5}]}))
    with pytest.raises(InputError, match="needs a path"):
        load_scene(p)


# ---------------------------------------------------------------- plan3d turns and the one-sided tapes
def test_plan3d_max_turns_100000_is_refused_at_once(capsys):
    t0 = time.perf_counter()
    code, out, err = run(["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--max-turns", "100000"], capsys)
    assert code == 2 and "max_turns = 100,000" in err and "valid: 0..16 for 2 tapes" in err
    assert time.perf_counter() - t0 < 30  # a minute before, and then a traceback


def test_plan3d_search_effort_is_limited(capsys):
    code, out, err = run(["plan3d", "--start", "0,0,0,0", "--goal", "1500,0,200", "--box", "600,-400,-400,700,400,400",
                          "--max-expansions", str(limits.MAX_PLAN3D_EXPANSIONS + 1)], capsys)
    assert code == 2 and f"--max-expansions = {limits.MAX_PLAN3D_EXPANSIONS + 1:,}" in err
    assert f"1..{limits.MAX_PLAN3D_EXPANSIONS:,}" in err


def test_plan3d_max_turns_at_the_limit_is_accepted():
    from vinedesign.plan3d.device import make_device
    from vinedesign.plan3d.path import MAX_SEQUENCES, Pose3D, Problem3D

    dev = make_device("top", 45.0, 30.0, 150.0, 66.8)
    most = max(n for n in range(64) if sum(2 ** j for j in range(n + 1)) <= MAX_SEQUENCES)
    assert sum(2 ** j for j in range(most + 1)) <= MAX_SEQUENCES < sum(2 ** j for j in range(most + 2))
    Problem3D(start=Pose3D(0, 0, 0, 0), goal_xyz=(1000, 0, 0), device=dev, max_turns=most).validate()
    with pytest.raises(InputError):
        Problem3D(start=Pose3D(0, 0, 0, 0), goal_xyz=(1000, 0, 0), device=dev, max_turns=most + 1).validate()


def test_top_tapes_bend_the_tube_up_so_a_goal_below_is_explained(capsys):
    # the model: from a level start, a wrinkle on either top tape turns the heading upward
    for psi in bend3d.tape_positions_deg(45.0, "top").values():
        heading = bend3d.wrinkle_rotation_body(psi, 30.0) @ np.array([1.0, 0.0, 0.0])
        assert heading[2] > 0.0
    code, out, err = run(["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,-300"], capsys)
    assert code == 1
    assert "300 mm below the start's plane" in err and "bends the tube up" in err
    assert "--tapes both" in err and "raise --max-turns" not in err
    # a goal above it is planned, so the message is about the side, not the distance
    code, out, err = run(["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300"], capsys)
    assert code == 0, err


# ---------------------------------------------------------------- chord error, output paths
def test_the_chord_error_floor_is_the_named_limit(capsys):
    from vinedesign.device import load_design

    f = field("print_fit.chord_error_mm")
    assert f.lo == limits.MIN_CHORD_ERROR_MM
    load_design(str(REFERENCE), [f"print_fit.chord_error_mm={limits.MIN_CHORD_ERROR_MM}"])
    code, out, err = run(["predict", "--set", "print_fit.chord_error_mm=0.001"], capsys)
    assert code == 2 and "print_fit.chord_error_mm = 0.001" in err and "[0.01, 1]" in err


def test_build_out_with_a_300_character_name_is_refused_before_building(tmp_path, capsys):
    name = tmp_path / ("a" * 300)
    code, out, err = run(["build", "--out", name], capsys)
    assert code == 2 and "300 bytes long" in err and "names of at most" in err
    assert "building" not in out and not list(tmp_path.iterdir())
    assert name.name.encode() and len(name.name.encode()) > limits.MAX_NAME_BYTES


def test_build_out_a_file_is_refused_before_anything_is_built(tmp_path, capsys):
    target = tmp_path / "afile"
    target.write_text("mine")
    code, out, err = run(["build", "--out", target], capsys)
    assert code == 2 and "is a file, not a folder" in err
    assert "building" not in out  # refused first, not after every part and the kit
    assert target.read_text() == "mine"


def test_the_longest_allowed_name_is_written(tmp_path):
    from vinedesign import output
    from vinedesign.output import transaction

    longest = max(len(x) for x in (output.STAGING_SUFFIX, output.BACKUP_SUFFIX, output.JOURNAL_SUFFIX))
    assert limits.MAX_NAME_BYTES == 255 - 1 - longest

    target = tmp_path / ("n" * limits.MAX_NAME_BYTES)
    with transaction(target) as stage:
        (stage / "f.txt").write_text("x")
    assert (target / "f.txt").read_text() == "x"
    with pytest.raises(InputError):
        with transaction(tmp_path / ("n" * (limits.MAX_NAME_BYTES + 1))):
            pass


# ---------------------------------------------------------------- the printer axis named
@pytest.mark.parametrize("bed,part,key", [
    ((120.0, 220.0), (147.0, 141.8), "printer.bed_x_mm"),   # the case: the short axis is x
    ((220.0, 120.0), (147.0, 141.8), "printer.bed_y_mm"),
    ((120.0, 220.0), (230.0, 100.0), "printer.bed_y_mm"),   # the long side beyond the long axis
    ((220.0, 120.0), (230.0, 100.0), "printer.bed_x_mm"),
])
def test_a_part_that_does_not_fit_names_the_bed_axis_that_is_too_small(bed, part, key):
    p = Printer("t", bed[0], bed[1], 250.0, 0.4, 0.2, "PLA", 1.75, 45.0)
    (problem,) = fit_problems(p, {"frame_rear": (part[0], part[1], 80.0)})
    assert problem.key == key
    # enlarging that axis to the part's side it must meet makes the part fit: the key is the fix
    need = max(part) if (bed[0] >= bed[1]) == (key == "printer.bed_x_mm") else min(part)
    grown = Printer("t", need if key.endswith("x_mm") else bed[0], need if key.endswith("y_mm") else bed[1],
                    250.0, 0.4, 0.2, "PLA", 1.75, 45.0)
    assert grown.fits((part[0], part[1], 80.0))


# ---------------------------------------------------------------- a value split by the shell
def test_a_pose_split_by_spaces_says_how_to_write_it(capsys):
    code, out, err = run(["plan", "--start", "0,", "0,", "90", "--goal", "100,100"], capsys)
    assert code == 2
    assert "--start 0,0,90" in err and "--start '0, 0, 90'" in err and "usage: vinedesign [-h]" not in err
    assert split_value_message(["plan", "--start", "-100,0,90", "--goal", "1,2"]) is None
    assert split_value_message(["plan", "--goal", "100", ",100"]).startswith("--goal '100' ',100'")


# ---------------------------------------------------------------- drive's scripts
def test_drive_script_keys_mean_what_the_keys_mean():
    keys = list(session.keys(io.StringIO("w\nw 35\na\nd\nz\nc\nwait 5\ng 10\ns\nq\n")))
    assert keys == [("grow", None), ("grow", "35"), ("wrinkle", "left"), ("wrinkle", "right"),
                    ("wrinkle", "lower_left"), ("wrinkle", "lower_right"), ("wait", "5"), ("grow", "10"),
                    ("stop", None), ("quit", None)]
    assert "w/up grow" in controller_cmd.DRIVE_HELP and "wait [S]" in controller_cmd.DRIVE_HELP
    assert "w [S]" not in controller_cmd.DRIVE_HELP


class _SilentLink:
    """A link whose board never ends its move (SYNTHETIC)."""

    def __init__(self):
        self.requests = []

    def poll_events(self, seconds):
        time.sleep(0.001)

    def request(self, op, args=None):
        self.requests.append(op)
        return {}


def test_a_wait_that_runs_out_names_the_script_not_an_option_drive_lacks():
    lk = _SilentLink()
    with pytest.raises(InputError) as e:
        session.follow(lk, [], 0.05, out=lambda *a: None, limit_name="the script's 'wait 0.05'")
    assert "the script's 'wait 0.05'" in str(e.value) and "--max-seconds" not in str(e.value)
    assert lk.requests[-1] == "stop"  # the robot was stopped


def test_the_dotted_key_check_takes_linear_time_on_a_long_string():
    from vinedesign.inputs import check_toml_text

    t0 = time.perf_counter()
    assert check_toml_text('model = "' + "x" * 1_000_000 + '"\n') is None
    assert time.perf_counter() - t0 < 10  # 33 s at 20,000 characters before; about 0.25 s now
    assert check_toml_text("a." * 50_000 + "b = 1\n") is not None  # still refused
    assert check_toml_text(".".join(["k"] * limits_parts()) + " = 1\n") is not None
    assert check_toml_text(".".join(["k"] * (limits_parts() - 1)) + " = 1\n") is None


def limits_parts() -> int:
    from vinedesign.inputs import MAX_KEY_PARTS

    return MAX_KEY_PARTS + 1  # MAX_KEY_PARTS dots: one part more than the limit allows


# ---------------------------------------------------------------- the docs say what the tool does
def _shown(name: str, value) -> str:
    if name.endswith("_BYTES") and value >= 1 << 20:
        return f"{value >> 20} MB"
    return f"{value:,}" if isinstance(value, int) else f"{value:g}"


def test_docs_limits_lists_every_limit_with_its_value():
    text = (ROOT / "docs" / "limits.md").read_text()
    names = [n for n in dir(limits) if n.isupper()]
    assert len(names) >= 12
    for n in names:
        row = [ln for ln in text.splitlines() if ln.startswith(f"| `{n}` |")]
        assert row, f"{n} is not in docs/limits.md's table"
        assert f"| {_shown(n, getattr(limits, n))} |" in row[0], (n, row[0])
    assert "docs/limits.md" in (ROOT / "README.md").read_text()


def test_the_plan_command_docs_web_names_parses():
    """docs/web.md's plan commands name only options plan has, and its full one parses."""
    import re
    import shlex

    from vinedesign.cli import make_parser

    parser = make_parser()
    plan_parser = parser._subparsers._group_actions[0].choices["plan"]
    options = {o for a in plan_parser._actions for o in a.option_strings}
    text = " ".join((ROOT / "docs" / "web.md").read_text().split())
    commands = re.findall(r"`vinedesign plan ([^`]*)`", text)
    assert commands
    for cmd in commands:
        named = [w for w in shlex.split(cmd) if w.startswith("--")]
        assert set(named) <= options, (cmd, set(named) - options)
    full = [c for c in commands if "--start" in c]
    assert full
    argv = ["plan"] + [{"D": str(REFERENCE), "M": "m.json", "X,Y,H": "0,0,0", "X,Y": "1,1"}.get(w, w)
                       for w in shlex.split(full[0])]
    args = parser.parse_args(argv)
    assert args.design == str(REFERENCE) and args.json


# ---------------------------------------------------------------- sweeps
def test_sweep_grid_workers_and_geometry_sizes_are_limited(tmp_path, capsys):
    from vinedesign.sweep.grid import MAX_DESIGNS, make_grid

    assert MAX_DESIGNS == limits.MAX_SWEEP_DESIGNS
    # 4,000 x 2,501 = 10,004,000 designs: just over the limit, refused before any work
    with pytest.raises(InputError, match=f"at most {limits.MAX_SWEEP_DESIGNS:,} designs"):
        make_grid(["wrinkle_inducer.rotation_deg=1:40.99:0.01", "tube.flat_width_mm=50:300:0.1"])
    code, out, err = run(["sweep", "--vary", "wrinkle_inducer.rotation_deg=1:11:0.01", "--geometry", "--no-plots",
                          "--no-progress", "--out", tmp_path / "s2"], capsys)  # 1,001 designs
    assert code == 2 and f"at most {limits.MAX_GEOMETRY_DESIGNS:,} designs with --geometry" in err
    assert "1,001 designs" in err and not (tmp_path / "s2").exists()
    code, out, err = run(["sweep", "--vary", "wrinkle_inducer.rotation_deg=5,6", "--workers", "1000",
                          "--out", tmp_path / "s3"], capsys)
    assert code == 2 and f"1..{limits.MAX_SWEEP_WORKERS}" in err


@pytest.mark.parametrize("argv", [["push", "{long}", "--port", "socket://127.0.0.1:1"], ["track", "--camera", "{long}"],
                                  ["plan", "--start", "0,0,0", "--goal", "300,300", "--plot", "{long}.png"],
                                  ["track", "--sheet", "{long}.pdf"]])
def test_an_input_or_output_name_too_long_is_said_not_raised(argv, tmp_path, capsys):
    """Found by trying 300-character names on every file argument: these raised ENAMETOOLONG."""
    long = str(tmp_path / ("c" * 300))
    code, out, err = run([a.replace("{long}", long) for a in argv], capsys)
    assert code == 2 and ("File name too long" in err or "300 bytes long" in err or "304 bytes long" in err), err
