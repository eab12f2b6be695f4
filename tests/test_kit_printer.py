"""The design's printer (issue 11): profiles, --printer, the layer rule and the bed-fit check."""

import pytest

from vinedesign.cli import main, make_parser
from vinedesign.device import load_design
from vinedesign.errors import DesignError
from vinedesign.exchange.printer import PROFILE_KEYS, Printer, fit_problems, profile_overrides, profiles


def test_every_profile_is_a_valid_printer(reference_path):
    assert {"generic-220", "prusa-mk4", "prusa-mini", "creality-ender-3", "bambu-x1c"} <= set(profiles())
    for name, table in profiles().items():
        d = load_design(reference_path, profile_overrides(name))
        assert d.printer.name == name
        for key in PROFILE_KEYS:
            assert getattr(d.printer, key) == table[key], (name, key)


def test_the_reference_prints_on_the_smallest_common_bed(reference):
    p = Printer.of(reference)
    assert (p.name, p.bed_x_mm, p.bed_y_mm, p.build_height_mm) == ("generic-220", 220.0, 220.0, 250.0)


@pytest.mark.parametrize("argv, bed_x", [
    (["--printer", "prusa-mini", "--set", "printer.bed_x_mm=200"], 200.0),  # a later --set wins
    (["--set", "printer.bed_x_mm=200", "--printer", "prusa-mini"], 180.0),  # a later profile wins
])
def test_printer_shortcut_expands_in_command_line_order(reference_path, argv, bed_x):
    args = make_parser().parse_args(["predict", str(reference_path), *argv])
    d = load_design(args.design, args.overrides)
    assert d.printer.bed_x_mm == bed_x and d.printer.bed_y_mm == 180.0


def test_unknown_printer_profile_is_refused_with_the_valid_names(reference_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["predict", str(reference_path), "--printer", "makerbot-9000"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--printer 'makerbot-9000': unknown printer profile" in err and "prusa-mk4" in err


def test_a_layer_too_thick_for_the_nozzle_is_refused(reference_path):
    with pytest.raises(DesignError) as exc:
        load_design(reference_path, ["printer.layer_height_mm=0.4", "printer.nozzle_diameter_mm=0.4"])
    (p,) = exc.value.problems
    assert p.key == "printer.layer_height_mm" and p.value == 0.4 and "<= 0.32" in p.valid


def test_fits_turns_a_part_a_quarter_turn_if_that_helps(reference):
    p = Printer("t", 250.0, 210.0, 220.0, 0.4, 0.2, "PLA", 1.75, 45.0)
    assert p.fits((230, 200, 10)) and p.fits((200, 230, 10))
    assert not p.fits((240, 215, 10)) and not p.fits((100, 100, 221))
    (prob,) = fit_problems(p, {"ok": (10, 10, 10), "big": (240.0, 215.0, 10.0)})
    assert prob.key == "printer.bed_y_mm" and "part 'big' is 240.0 x 215.0 x 10.0 mm" in prob.rule


def test_build_refuses_a_printer_too_small_and_writes_nothing(reference_path, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["build", str(reference_path), "--out", str(out), "--set", "printer.bed_x_mm=120",
                 "--set", "printer.bed_y_mm=120"])
    err = capsys.readouterr().err
    assert code == 2
    # refused when the design loads (the rule printed_parts_fit_the_printer), before anything is built
    assert "part 'frame_rear' is 147 x 141.81 x 83.5 mm in its print pose" in err
    assert "printer.bed_x_mm = 120.0" in err and "Traceback" not in err
    assert not out.exists()


def test_slice_without_prusaslicer_is_refused_before_building(reference_path, tmp_path, capsys, monkeypatch):
    from vinedesign.kit import slicer

    monkeypatch.setattr(slicer, "EXECUTABLE", "no-such-slicer-on-this-machine")
    code = main(["build", str(reference_path), "--out", str(tmp_path / "out"), "--slice"])
    err = capsys.readouterr().err
    assert code == 2 and "--slice: PrusaSlicer ('prusa-slicer') is not installed" in err
    assert not (tmp_path / "out").exists()
