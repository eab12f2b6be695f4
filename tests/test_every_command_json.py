"""Every command takes --json (issue 10: commands that agree), and push refuses a mismatched pair."""

from __future__ import annotations

import json

import pytest

from vinedesign.cli import main, make_parser


def subcommands():
    parser = make_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_every_command_has_json(name):
    sub = subcommands()[name]
    assert any("--json" in a.option_strings for a in sub._actions), f"vinedesign {name} has no --json"


def test_push_refuses_a_program_made_for_another_design(tmp_path, capsys):
    assert main(["config", "--out", str(tmp_path / "a")]) == 0
    assert main(["config", "--set", "wrinkle_inducer.rotation_deg=20", "--out", str(tmp_path / "b")]) == 0
    (tmp_path / "a" / "program.json").write_bytes((tmp_path / "b" / "program.json").read_bytes())
    capsys.readouterr()
    # refused before any link is opened: the port does not exist
    assert main(["push", str(tmp_path / "a"), "--port", "socket://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "program.json was made for another design or turn model" in err and "design_hash" in err


def test_the_build_manifest_names_the_turn_model(tmp_path):
    assert main(["build", "--out", str(tmp_path / "out"), "--json"]) == 0
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["turn_model"]["design_hash"] == manifest["design_hash"] and len(manifest["turn_model"]["id"]) == 12
