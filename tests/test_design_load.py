"""Loading the design file: values, hash, overrides."""

import tomllib

import pytest

from vinedesign.design import SECTIONS, all_keys, parse_overrides
from vinedesign.device import design_from_dict, load_design
from vinedesign.errors import DesignError


def test_reference_has_every_key_with_the_papers_values(reference):
    assert reference.tube.flat_width_mm == 105.0
    assert reference.tube.material == "PVC"
    assert reference.tape.angle_deg == 45.0
    assert reference.wrinkle_inducer.rotation_deg == 15.0
    assert reference.model.planar_projection == "paper"
    for dotted in all_keys():
        reference.value(dotted)  # every schema key is present
    assert set(reference.as_dict()) == set(SECTIONS)


def test_every_reference_value_is_marked_paper_or_default(reference_path):
    """Each value line of the reference names its provenance, directly or in its section's first line."""
    text = reference_path.read_text()
    sections = text.split("\n[")[1:]
    for block in sections:
        lines = [ln for ln in block.splitlines()[1:] if "=" in ln and not ln.lstrip().startswith("#")]
        assert lines, block
        assert "[paper]" in lines[0] or "[default]" in lines[0], lines[0]


def test_integers_and_floats_are_normalised(reference_raw):
    reference_raw["tube"]["flat_width_mm"] = 105  # TOML integer for a length
    reference_raw["rollers"]["gear_teeth"] = 25.0  # whole float for a count
    d = design_from_dict(reference_raw)
    assert isinstance(d.tube.flat_width_mm, float) and d.tube.flat_width_mm == 105.0
    assert isinstance(d.rollers.gear_teeth, int) and d.rollers.gear_teeth == 25


def test_hash_is_stable_under_formatting_and_changes_with_values(reference, reference_path, tmp_path):
    raw = tomllib.loads(reference_path.read_text())
    # same values, different order and no comments
    lines = []
    for section in reversed(list(raw)):
        lines.append(f"[{section}]")
        for key in reversed(list(raw[section])):
            v = raw[section][key]
            lines.append(f"{key} = {v!r}" if not isinstance(v, str) else f'{key} = "{v}"')
    other = tmp_path / "same.toml"
    other.write_text("\n".join(lines))
    assert load_design(other).hash == reference.hash
    assert len(reference.hash) == 16 and int(reference.hash, 16) >= 0
    changed = reference.with_values({"rollers.core_diameter_mm": 30.5})
    assert changed.hash != reference.hash
    assert reference.rollers.core_diameter_mm == 30.0  # immutable original


def test_overrides_parse_toml_values_and_bare_words():
    problems = []
    out = parse_overrides(["rollers.core_diameter_mm=32", "tube.material=LDPE", 'servo.model="MG90S"',
                           "rollers.gear_teeth=25"], problems)
    assert problems == []
    assert out == {"rollers.core_diameter_mm": 32, "tube.material": "LDPE", "servo.model": "MG90S",
                   "rollers.gear_teeth": 25}


def test_override_is_validated_like_the_file(reference_path):
    d = load_design(reference_path, ["rollers.core_diameter_mm=29.5"])
    assert d.rollers.core_diameter_mm == 29.5
    with pytest.raises(DesignError) as err:
        load_design(reference_path, ["rollers.core_diameter_mm=-31"])
    assert "rollers.core_diameter_mm = -31" in str(err.value)
    assert "out of range" in str(err.value)


def test_override_problems_are_reported_with_the_files_own(reference_path):
    with pytest.raises(DesignError) as err:
        load_design(reference_path, ["tube.flat_wdth_mm=3", "rollers.core_diameter_mm=-1", "bad"])
    keys = [p.key for p in err.value.problems]
    assert keys == ["--set", "tube.flat_wdth_mm", "rollers.core_diameter_mm"]


def test_design_is_read_only(reference):
    with pytest.raises(AttributeError):
        reference.tube.flat_width_mm = 3.0
