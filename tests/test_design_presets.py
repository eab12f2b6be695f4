"""Presets and partial design files: ``extends = "<preset or file>"`` and only what differs."""

import tomllib
from pathlib import Path

import pytest

from vinedesign.design import PACKAGED_REFERENCE_DESIGN, presets
from vinedesign.device import design_from_dict, load_design
from vinedesign.cli import main
from vinedesign.errors import DesignError

from conftest import cli_json

ROOT = Path(__file__).resolve().parents[1]


def test_the_shipped_designs_are_presets():
    names = presets()
    assert {"two-tape-prototype", "four-tape"} <= set(names)
    assert names["two-tape-prototype"] == PACKAGED_REFERENCE_DESIGN


def test_a_one_key_file_is_its_base_with_that_key(tmp_path):
    f = tmp_path / "longer.toml"
    f.write_text('extends = "two-tape-prototype"\n[wrinkle_inducer]\nrotation_deg = 20\n')
    d = load_design(f)
    ref = load_design(PACKAGED_REFERENCE_DESIGN)
    # the merged design is exactly the reference with the one override, and hashed as such
    assert d.as_dict() == ref.with_values({"wrinkle_inducer.rotation_deg": 20.0}).as_dict()
    assert d.hash == ref.with_values({"wrinkle_inducer.rotation_deg": 20.0}).hash
    assert d.source == str(f)


def test_four_tape_is_the_reference_with_both_layers():
    four = load_design(ROOT / "vinedesign" / "designs" / "four-tape.toml")
    ref = load_design(PACKAGED_REFERENCE_DESIGN)
    assert four.hash == ref.with_values({"tape.layers": "both"}).hash
    assert load_design("four-tape").hash == four.hash  # a preset's name, outside a folder holding such a file


def test_a_chain_of_files_relative_to_the_extending_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.toml").write_text('extends = "four-tape"\n[frame]\nwall_mm = 4.5\n')
    (tmp_path / "sub" / "b.toml").write_text('extends = "../a.toml"\n[frame]\nwall_mm = 5\n[rollers]\n')
    d = load_design(tmp_path / "sub" / "b.toml")
    ref = load_design(PACKAGED_REFERENCE_DESIGN)
    assert d.hash == ref.with_values({"tape.layers": "both", "frame.wall_mm": 5.0}).hash


def test_the_merged_design_is_validated_like_a_whole_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('extends = "two-tape-prototype"\n[rollers]\ndiameter_typo = 3\n[wrinkle_inducer]\nrotation_deg = 400\n')
    with pytest.raises(DesignError) as e:
        load_design(f)
    keys = [p.key for p in e.value.problems]
    assert keys == ["rollers.diameter_typo", "wrinkle_inducer.rotation_deg"]  # no "missing" problems


@pytest.mark.parametrize("text, words", [
    ('extends = "no-such-preset"\n', ["no such shipped design or file", "two-tape-prototype"]),
    ("extends = 3\n", ["must be a non-empty string, not int"]),
    ('extends = ""\n', ["must be a non-empty string"]),
    ('extends = "self.toml"\n', ["cycle"]),
])
def test_bad_bases_are_refused_with_the_rule(tmp_path, text, words):
    f = tmp_path / "self.toml"
    f.write_text(text)
    with pytest.raises(DesignError) as e:
        load_design(f)
    msg = str(e.value)
    assert "extends" in msg and all(w in msg for w in words), msg


def test_a_two_file_cycle_names_both(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(DesignError) as e:
        load_design(tmp_path / "a.toml")
    msg = str(e.value)
    assert "cycle" in msg and "a.toml -> " in msg and "b.toml" in msg


def test_extends_in_a_dict_is_an_unknown_section():
    # design_from_dict takes a merged document: an extends there is not silently dropped
    raw = tomllib.loads(PACKAGED_REFERENCE_DESIGN.read_text())
    raw["extends"] = "four-tape"
    with pytest.raises(DesignError, match="extends"):
        design_from_dict(raw)


def test_partial_files_work_in_commands(tmp_path, capsys):
    f = tmp_path / "turn.toml"
    f.write_text('extends = "two-tape-prototype"\n[wrinkle_inducer]\nrotation_deg = 20\n')
    a = cli_json(["predict", str(f), "--json"])
    b = cli_json(["predict", str(PACKAGED_REFERENCE_DESIGN), "--set", "wrinkle_inducer.rotation_deg=20", "--json"])
    assert a["design_hash"] == b["design_hash"] and a["planar_turn_angle_deg"] == b["planar_turn_angle_deg"]
    checked = cli_json(["check", str(f), "--json"])
    assert checked["design_hash"] == a["design_hash"] and checked["ok"] is True
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "missing.toml"\n')
    capsys.readouterr()
    assert main(["predict", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "extends = 'missing.toml'" in err, err
